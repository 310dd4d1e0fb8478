//! Reward programs from a grammar of the ones designers write (see
//! `rhai_program`), so most compile and the fuzzer explores the sandbox and
//! the contract check rather than Rhai's parser.
#![no_main]

use arbitrary::Unstructured;
use corral_fuzz::{reward_states, rhai_program};
use corral_trainer::reward::program::{CheckedProgram, Limits};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Ok(source) = rhai_program(&mut Unstructured::new(data)) else {
        return;
    };
    match CheckedProgram::check(&source, Limits::default(), reward_states()) {
        Ok(p) => assert!(p.components().iter().all(|c| c.min <= c.max), "{source}"),
        Err(e) => assert!(!e.to_string().is_empty()),
    }
});
