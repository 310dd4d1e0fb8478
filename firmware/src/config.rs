//! What this build is: its board (from the core's table) and the one game it
//! plays, fixed at build time (see build.rs), in the number type it plays in.

use corral_core::{BOARDS, Board, Game, PRESETS, Preset, Scenario, ScenarioError};

include!(concat!(env!("OUT_DIR"), "/build_config.rs"));

/// This build's board.
pub const BOARD: &Board = &BOARDS[BOARD_INDEX];

/// The number type the game is played in.
#[cfg(feature = "fixed")]
pub type Num = corral_core::Fixed;
/// The number type the game is played in.
#[cfg(not(feature = "fixed"))]
pub type Num = f32;

/// The evaders' strategy: only the build's own is compiled in (a greedy
/// build carries none of eq. 8's trigonometry).
#[cfg(corral_evader = "greedy")]
pub type Strategy = corral_core::GreedyEscape;
/// The evaders' strategy: only the build's own is compiled in.
#[cfg(corral_evader = "nonlinear")]
pub type Strategy = corral_core::NonlinearPath<Num>;

/// The build's game has an open arena: no room for obstacles.
pub const OBSTACLES: usize = 0;

/// A scenario of the build's game in the number type `S`.
pub type BuildScenario<S> = Scenario<S, OBSTACLES>;
/// A game of the build's scenario.
pub type NumGame<'s> = Game<'s, Strategy, Num, OBSTACLES>;

/// This build's game: the host's preset of the same name.
pub const PRESET: &Preset = &PRESETS[PRESET_INDEX];

/// The build's game, checked, in f32 (what an actor file is compared with)
/// and in the number type played.
pub fn scenario() -> Result<(BuildScenario<f32>, BuildScenario<Num>), ScenarioError> {
    let f = PRESET.scenario::<OBSTACLES>()?;
    let played = f.convert::<Num>()?;
    Ok((f, played))
}

/// The longest observation the build's game produces.
pub const MAX_OBSERVATION: usize = 64;
/// Scratch cells for inference: enough for a 2x64 float actor.
pub const SCRATCH: usize = 128;
