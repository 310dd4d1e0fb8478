//! MCAP recordings. One that reads must write out again and read back to
//! the same episodes.
#![no_main]

use corral_trainer::record::Recording;
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Ok(recording) = Recording::read(data, "fuzz.mcap") else {
        return;
    };
    let bytes = recording
        .to_mcap()
        .expect("a recording that was read writes");
    let again = Recording::read(&bytes, "rewritten").expect("a written recording reads");
    assert_eq!(format!("{recording:?}"), format!("{again:?}"));
});
