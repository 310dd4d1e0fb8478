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

mod actor;
mod actor_format;
mod crc32;
mod dynamics;
mod evader;
#[cfg(feature = "fixed")]
mod fixed;
mod game;
mod geometry;
mod math;
mod observation;
mod pursuit;
mod quant;
mod rng;
mod scenario;

pub use actor::{Actor, InferenceError};
pub use actor_format::{
    ACTOR_FORMAT_VERSION, Activation, ActorError, ActorMeta, Channel, INT8_ACTOR_FORMAT_VERSION,
    Int8LayerSpec, LayerSpec, LayerView, ScenarioSummary, TensorQuant, WeightType, encoded_len,
    encoded_len_int8, write_actor, write_int8_actor,
};
pub use dynamics::{StepError, StepInfo, step};
pub use evader::{EvaderStrategy, Evaders, GreedyEscape, NonlinearPath};
#[cfg(feature = "fixed")]
pub use fixed::{Fixed, FixedVec2};
pub use game::{Game, PlacementError, State};
pub use geometry::{Circle, ConvexPolygon, GeometryError, MAX_POLYGON_VERTICES, Obstacle};
pub use math::{Real, Vec2, Vector};
pub use observation::{ObservationError, ObservationLayout, observe};
pub use pursuit::{Assignment, GreedyPursuit, PursuitError};
pub use quant::{
    multiply_by_quantized_multiplier, quantize, quantize_multiplier, rounding_divide_by_pot,
    saturating_rounding_doubling_high_mul,
};
pub use rng::Rng;
pub use scenario::{
    EvaderKind, MAX_EVADERS, MAX_OBSTACLE_SLOTS, MAX_OBSTACLES, MAX_PURSUERS, MAX_STEPS, Placement,
    Scenario, ScenarioError, ScenarioParams,
};
