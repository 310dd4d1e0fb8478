//! The values that choose a game, before they are checked: the limits on
//! team sizes, obstacles and episode length, the evaders' kind, where agents
//! start, and [`ScenarioParams`]. Plain data, so a host can read and write them
//! in its scenario files and manifests (the `serde` feature) instead of
//! keeping copies; [`crate::Scenario::new`] checks them.

/// Most pursuers in a scenario.
pub const MAX_PURSUERS: usize = 8;
/// Most evaders in a scenario.
pub const MAX_EVADERS: usize = 8;
/// Most static obstacles in a scenario.
pub const MAX_OBSTACLES: usize = 16;
/// Most obstacles a pursuer observes (the nearest ones).
pub const MAX_OBSTACLE_SLOTS: usize = 4;
/// Longest episode, in steps.
pub const MAX_STEPS: usize = 512;

/// How the evaders move.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize, serde::Deserialize),
    serde(deny_unknown_fields, rename_all = "lowercase")
)]
pub enum EvaderKind {
    /// The time-varying path of the paper's eq. 8, ignoring the pursuers.
    Nonlinear,
    /// Full speed straight away from the nearest pursuer.
    Greedy,
}

impl EvaderKind {
    /// Both kinds.
    pub const ALL: [Self; 2] = [Self::Nonlinear, Self::Greedy];

    /// The name in preset names, scenario files and manifests.
    #[must_use]
    pub const fn name(self) -> &'static str {
        match self {
            Self::Nonlinear => "nonlinear",
            Self::Greedy => "greedy",
        }
    }

    /// The kind a [`EvaderKind::name`] names.
    #[must_use]
    pub fn from_name(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|k| k.name() == name)
    }
}

impl core::fmt::Display for EvaderKind {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str(self.name())
    }
}

/// Where agents start. Every draw is uniform over the arena and kept only
/// in the agent's region, so both kinds use the same random stream.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize, serde::Deserialize),
    serde(deny_unknown_fields, rename_all = "lowercase")
)]
pub enum Placement {
    /// Anywhere in the arena.
    Uniform,
    /// Evaders in a central square, pursuers in a band along the walls: the
    /// pursuers start round the evaders, so how they close in matters.
    Ring {
        /// Evaders start with both coordinates within this of the centre.
        evader_half_width: f32,
        /// Pursuers start within this of a wall.
        pursuer_band: f32,
    },
}

/// The scenario's values before validation: in a scenario file or manifest
/// every field but the team sizes and the evaders' kind may be left out, for
/// its value in [`ScenarioParams::new`]. Units: the arena is centred on the
/// origin; lengths are arena units, speeds are arena units per second and
/// `dt` is seconds per step.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize, serde::Deserialize),
    serde(deny_unknown_fields)
)]
pub struct ScenarioParams {
    /// Number of pursuers, 1 to [`MAX_PURSUERS`].
    pub pursuers: usize,
    /// Number of evaders, 1 to [`MAX_EVADERS`].
    pub evaders: usize,
    /// Arena width (x extent).
    #[cfg_attr(feature = "serde", serde(default = "defaults::arena_width"))]
    pub arena_width: f32,
    /// Arena height (y extent).
    #[cfg_attr(feature = "serde", serde(default = "defaults::arena_height"))]
    pub arena_height: f32,
    /// Pursuers' maximum speed.
    #[cfg_attr(feature = "serde", serde(default = "defaults::pursuer_speed"))]
    pub pursuer_speed: f32,
    /// Evaders' maximum speed (zero gives static targets).
    #[cfg_attr(feature = "serde", serde(default = "defaults::evader_speed"))]
    pub evader_speed: f32,
    /// Length of one step in seconds.
    #[cfg_attr(feature = "serde", serde(default = "defaults::dt"))]
    pub dt: f32,
    /// An evader is captured when a pursuer ends a step within this distance.
    #[cfg_attr(feature = "serde", serde(default = "defaults::capture_radius"))]
    pub capture_radius: f32,
    /// The episode ends after this many steps.
    #[cfg_attr(feature = "serde", serde(default = "defaults::step_limit"))]
    pub step_limit: usize,
    /// How the evaders move.
    pub evader: EvaderKind,
    /// Smallest distance between any two agents at the start.
    #[cfg_attr(feature = "serde", serde(default = "defaults::min_separation"))]
    pub min_separation: f32,
    /// Smallest distance between an evader and any pursuer at the start.
    #[cfg_attr(feature = "serde", serde(default = "defaults::min_start_distance"))]
    pub min_start_distance: f32,
    /// Two pursuers closer than twice this are reported as colliding; agents
    /// also start at least this far from obstacles.
    #[cfg_attr(feature = "serde", serde(default = "defaults::agent_radius"))]
    pub agent_radius: f32,
    /// Where agents start.
    #[cfg_attr(feature = "serde", serde(default = "defaults::placement"))]
    pub placement: Placement,
}

impl ScenarioParams {
    /// The defaults for `pursuers` vs `evaders`: a 2 x 2 arena, pursuers at
    /// 0.5 and evaders at 0.35 units/s (speed ratio 0.7), dt 0.1 s, capture
    /// radius 0.1 and 50 steps.
    #[must_use]
    pub const fn new(pursuers: usize, evaders: usize, evader: EvaderKind) -> Self {
        Self {
            pursuers,
            evaders,
            arena_width: 2.0,
            arena_height: 2.0,
            pursuer_speed: 0.5,
            evader_speed: 0.35,
            dt: 0.1,
            capture_radius: 0.1,
            step_limit: 50,
            evader,
            min_separation: 0.05,
            min_start_distance: 0.2,
            agent_radius: 0.025,
            placement: Placement::Uniform,
        }
    }
}

/// The values a scenario file leaves out: those of [`ScenarioParams::new`].
#[cfg(feature = "serde")]
mod defaults {
    use super::{EvaderKind, Placement, ScenarioParams};

    const DEFAULT: ScenarioParams = ScenarioParams::new(1, 1, EvaderKind::Greedy);

    macro_rules! defaults {
        ($($field:ident: $ty:ty),*) => {
            $(pub(super) fn $field() -> $ty { DEFAULT.$field })*
        };
    }

    defaults!(
        arena_width: f32,
        arena_height: f32,
        pursuer_speed: f32,
        evader_speed: f32,
        dt: f32,
        capture_radius: f32,
        step_limit: usize,
        min_separation: f32,
        min_start_distance: f32,
        agent_radius: f32,
        placement: Placement
    );
}
