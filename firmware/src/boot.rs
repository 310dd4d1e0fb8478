//! Boot: the actor in the board's flash partition, checked before it flies:
//! the partition header (see `corral_core::read_partition`), the actor file,
//! the game it was trained for against the build's, and the scratch it needs.
//! The first failure is logged by name and the caller flies greedy pursuit.

use crate::config::{BOARD, BuildScenario, SCRATCH};
use crate::log;
use corral_core::{Actor, read_partition};

unsafe extern "C" {
    /// The first byte of the actor partition (memory.x's `.corral_actor`).
    static __corral_actor: u8;
}

/// The board's whole actor partition.
fn partition() -> &'static [u8] {
    // SAFETY: memory.x places `__corral_actor` at the partition's origin, a
    // flash region of `BOARD.partition.length` bytes that is mapped, never
    // written while the firmware runs, and holds no Rust values.
    unsafe {
        core::slice::from_raw_parts(&raw const __corral_actor, BOARD.partition.length as usize)
    }
}

/// The partition's actor if it passes every check, or `None` after logging
/// the first that failed.
pub fn actor(scenario: &BuildScenario<f32>) -> Option<Actor<'static>> {
    let bytes = read_partition(partition(), BOARD)
        .map_err(|e| log::error("actor partition", &e))
        .ok()?;
    let actor = Actor::parse(bytes)
        .map_err(|e| log::error("actor file", &e))
        .ok()?;
    actor
        .check_game(scenario)
        .map_err(|e| log::error("actor's game", &e))
        .ok()?;
    if actor.scratch_len() > SCRATCH {
        log::error("actor", "needs more scratch memory than the firmware has");
        return None;
    }
    Some(actor)
}
