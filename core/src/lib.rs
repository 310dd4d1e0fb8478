//! The part of Corral that runs on a pursuer.
//!
//! Everything here is `no_std` and allocation-free: the pursuit-evasion game
//! (scenario, dynamics, evader strategies), the observation builder shared by
//! training and firmware, the greedy pursuit policy, and compact actor inference
//! (f32, or integer-only int8) over the versioned actor file format. Callers
//! pass every buffer; running out of room is an error value, never a panic.
//!
//! A game in brief:
//!
//! ```
//! use corral_core::{EvaderKind, Game, GreedyPursuit, Scenario, ScenarioParams, Vec2};
//!
//! let scenario = Scenario::new(&ScenarioParams::new(3, 1, EvaderKind::Greedy), &[]).unwrap();
//! let mut game = Game::new(&scenario, 7).unwrap();
//! let mut actions = [Vec2::ZERO; 3];
//! while !game.state().done() {
//!     GreedyPursuit::default().act(&scenario, game.state(), &mut actions).unwrap();
//!     game.step(&actions).unwrap();
//! }
//! assert!(game.state().success());
//! ```
#![cfg_attr(not(test), no_std)]

mod game;
mod nn;
mod num;

// The public API, each name from the file that defines it (see
// scripts/check-cycles): the same names as before the crate was split into
// folders, so no caller changes.
pub use game::Game;
pub use game::dynamics::{StepError, StepInfo, step};
pub use game::evader::{EvaderStrategy, Evaders, GreedyEscape, NonlinearPath};
pub use game::geometry::{Circle, ConvexPolygon, GeometryError, MAX_POLYGON_VERTICES, Obstacle};
pub use game::observation::{ObservationError, ObservationLayout, observe, observe_team};
pub use game::params::{
    EvaderKind, MAX_EVADERS, MAX_OBSTACLE_SLOTS, MAX_OBSTACLES, MAX_PURSUERS, MAX_STEPS, Placement,
    ScenarioParams,
};
pub use game::placement::PlacementError;
pub use game::presets::{PRESETS, Preset, Shape, preset};
pub use game::pursuit::{Assignment, GreedyPursuit, PursuitError, chosen_command, greedy_command};
pub use game::roadmap::{CORNERS_PER_OBSTACLE, Route};
pub use game::scenario::{Scenario, ScenarioError};
pub use game::state::State;
pub use nn::actor::{Actor, InferenceError, Outputs};
pub use nn::format::f32::{LayerSpec, encoded_len};
pub use nn::format::file::{widen_int8_actor, widened_len, write_actor, write_int8_actor};
pub use nn::format::header::{
    ACTOR_FORMAT_VERSION, Activation, ActorError, ActorMeta, BASE_POLICY_FORMAT_VERSION,
    BasePolicy, INIT_FORMAT_VERSION, INT8_ACTOR_FORMAT_VERSION, Init, LayerView,
    STARTS_FORMAT_VERSION, ScenarioSummary, Starts, TARGET_CHOICE_FORMAT_VERSION,
    WIDE_ACTOR_FORMAT_VERSION, WeightType,
};
pub use nn::format::int8::{Channel, Int8LayerSpec, TensorQuant, encoded_len_int8};
pub use nn::partition::{
    BOARDS, Board, PARTITION_FORMAT_VERSION, PARTITION_HEADER, PartitionError, Region, board,
    partition_len, read_partition, write_partition,
};
pub use nn::quant::{
    multiply_by_quantized_multiplier, quantize, quantize_multiplier, requantize_wide,
    rounding_divide_by_pot, saturating_rounding_doubling_high_mul,
};
pub use num::crc32::crc32;
#[cfg(feature = "fixed")]
pub use num::fixed::{Fixed, FixedVec2};
pub use num::real::{Real, Vec2, Vector, clamp_to_unit_disk};
pub use num::rng::Rng;
