//! Actor files and flash partitions, as a pursuer reads them in place. The
//! first byte picks the form: an actor file or a partition image, as given
//! or with its checksum made right (so mutations reach the checks behind it).
//! Whatever is accepted runs through inference (`exercise_actor`).
#![no_main]

use corral_core::{Actor, BOARDS, read_partition};
use corral_fuzz::{exercise_actor, seal_actor, seal_partition};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Some((&mode, rest)) = data.split_first() else {
        return;
    };
    let mut blob = rest.to_vec();
    match mode % 4 {
        0 => {}
        1 => seal_actor(&mut blob),
        2 => {}
        _ => seal_partition(&mut blob),
    }
    if mode % 4 < 2 {
        if let Ok(actor) = Actor::parse(&blob) {
            exercise_actor(&actor);
        }
        return;
    }
    for board in BOARDS {
        if let Ok(file) = read_partition(&blob, &board) {
            assert!(file.len() + 16 <= blob.len());
            if let Ok(actor) = Actor::parse(file) {
                exercise_actor(&actor);
            }
        }
    }
});
