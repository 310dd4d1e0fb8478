//! Reward programs as any text: compile them in the sandbox and run the
//! contract check on sampled states. Every outcome is a program or an error
//! that names its cause; nothing the text does may escape the sandbox's
//! limits or panic.
#![no_main]

use corral_fuzz::reward_states;
use corral_trainer::reward::program::{CheckedProgram, Limits};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|source: &str| {
    match CheckedProgram::check(source, Limits::default(), reward_states()) {
        Ok(p) => assert!(p.components().iter().all(|c| c.min <= c.max)),
        Err(e) => assert!(!e.to_string().is_empty()),
    }
});
