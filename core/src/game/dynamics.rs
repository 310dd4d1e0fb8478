//! One step of the game (paper eq. 1): single integrators with bounded speed.
//!
//! A velocity command is a vector in the unit disk, scaled by the team's
//! maximum step length: the same set as a speed in `[0, v_max]` with a heading,
//! without trigonometry. Motion slides along obstacle surfaces (swept, so a
//! fast agent cannot tunnel through a thin one) and is clamped to the arena.

use super::evader::EvaderStrategy;
use super::params::MAX_EVADERS;
use super::scenario::Scenario;
use super::state::State;
use crate::num::real::{Real, Vector, clamp_to_unit_disk};
use core::fmt;

/// Gap kept between an agent and a surface it slid against, so the next
/// step starts strictly outside.
const SKIN: f32 = 1e-4;
/// Contacts resolved per move; motion left after that is dropped (a crevice).
const MAX_CONTACTS: usize = 3;

/// What happened during one step. Masks hold bit `i` for agent `i`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct StepInfo {
    /// Evaders captured during this step.
    pub captured_now: u8,
    /// Pursuers whose motion was stopped by the arena wall.
    pub pursuer_wall: u8,
    /// Pursuers that touched an obstacle.
    pub pursuer_obstacle: u8,
    /// Evaders whose motion was stopped by the arena wall.
    pub evader_wall: u8,
    /// Evaders that touched an obstacle.
    pub evader_obstacle: u8,
    /// Pursuers ending the step closer than twice the agent radius to a teammate.
    pub teammate_contact: u8,
    /// The episode ended with this step.
    pub done: bool,
    /// Every evader has been captured.
    pub success: bool,
}

impl StepInfo {
    /// Whether bit `i` of `mask` is set.
    #[must_use]
    pub fn has(mask: u8, i: usize) -> bool {
        i < 8 && mask & (1 << i) != 0
    }
}

/// A step that could not be played.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[non_exhaustive]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum StepError {
    /// The episode has already ended; reset first.
    EpisodeOver,
    /// The number of actions differs from the number of pursuers.
    ActionCount {
        /// Pursuers in the scenario.
        expected: usize,
        /// Actions given.
        got: usize,
    },
    /// A pursuer's command is NaN or infinite.
    NonFiniteAction {
        /// The pursuer.
        pursuer: usize,
    },
    /// The state was made for a scenario with other team sizes.
    StateMismatch,
    /// The evader strategy returned a NaN or infinite command.
    NonFiniteEvaderCommand {
        /// The evader.
        evader: usize,
    },
}

impl fmt::Display for StepError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::EpisodeOver => f.write_str("the episode is over; reset the game first"),
            Self::ActionCount { expected, got } => {
                write!(f, "expected one action per pursuer ({expected}), got {got}")
            }
            Self::StateMismatch => f.write_str("the state's team sizes differ from the scenario's"),
            Self::NonFiniteAction { pursuer } => {
                write!(f, "the action of pursuer {pursuer} is not a finite vector")
            }
            Self::NonFiniteEvaderCommand { evader } => {
                write!(
                    f,
                    "the evader strategy gave evader {evader} a non-finite command"
                )
            }
        }
    }
}

impl core::error::Error for StepError {}

/// Where an agent at `from` ends up after trying to move by `motion`.
pub(crate) struct Moved<V> {
    pub(crate) pos: V,
    pub(crate) wall: bool,
    pub(crate) obstacle: bool,
}

/// Moves a point by `motion`, sliding along obstacles and clamping to the arena.
#[inline(always)]
pub(crate) fn move_agent<S: Real, const N: usize>(
    scenario: &Scenario<S, N>,
    from: S::Vec,
    motion: S::Vec,
) -> Moved<S::Vec> {
    if !scenario.obstacles().is_empty() {
        return slide_and_clamp(scenario, from, motion);
    }
    // The open arena, the common case: only the clamp, inlined into the step.
    // `from + 0` is not `from` for -0.0, so a still agent keeps its position
    // as it is, as in `slide_and_clamp`.
    let pos = if motion == S::Vec::ZERO {
        from
    } else {
        from + motion
    };
    let half = scenario.half_extent();
    let clamped = pos.clamp(-half, half);
    Moved {
        pos: clamped,
        wall: clamped != pos,
        obstacle: false,
    }
}

/// [`move_agent`] among obstacles.
fn slide_and_clamp<S: Real, const N: usize>(
    scenario: &Scenario<S, N>,
    from: S::Vec,
    motion: S::Vec,
) -> Moved<S::Vec> {
    let half = scenario.half_extent();
    let mut pos = from;
    let mut rest = motion;
    let mut obstacle = false;
    let skin = S::from_f32(SKIN);
    for _ in 0..MAX_CONTACTS {
        if rest == S::Vec::ZERO {
            break;
        }
        match scenario.first_hit(pos, rest) {
            None => {
                pos += rest;
                rest = S::Vec::ZERO;
            }
            Some(hit) => {
                obstacle = true;
                pos += rest * hit.fraction + hit.normal * skin;
                rest *= S::ONE - hit.fraction;
                let into = rest.dot(hit.normal);
                if into < S::ZERO {
                    rest -= hit.normal * into; // keep only the tangential part
                }
            }
        }
    }
    let clamped = pos.clamp(-half, half);
    let wall = clamped != pos;
    if (wall || obstacle) && scenario.obstacles().iter().any(|o| o.contains(clamped)) {
        // The clamp or a slide pushed into an obstacle (one touching the wall,
        // or a neighbour): stay put rather than end inside.
        return Moved {
            pos: from,
            wall,
            obstacle: true,
        };
    }
    Moved {
        pos: clamped,
        wall,
        obstacle,
    }
}

/// Plays one step: evaders choose from the state before anyone moves, then
/// every agent moves, captures are checked at the new positions, and the
/// episode ends when all evaders are captured or the step limit is reached.
/// Captured evaders stay where they were caught.
pub fn step<S: Real, E: EvaderStrategy<S, N> + ?Sized, const N: usize>(
    scenario: &Scenario<S, N>,
    state: &mut State<S>,
    evaders: &mut E,
    actions: &[S::Vec],
) -> Result<StepInfo, StepError> {
    if state.done {
        return Err(StepError::EpisodeOver);
    }
    let (n, m) = (scenario.pursuers(), scenario.evaders());
    if !state.fits(scenario) {
        return Err(StepError::StateMismatch);
    }
    if actions.len() != n {
        return Err(StepError::ActionCount {
            expected: n,
            got: actions.len(),
        });
    }
    if let Some(pursuer) = actions.iter().position(|a| !a.is_finite()) {
        return Err(StepError::NonFiniteAction { pursuer });
    }
    // Every loop runs over slices of exactly the agents, taken once with
    // `get` (no panic on the step path, at any opt-level) and zipped, so
    // the compiler needs no index checks inside them.
    let mut commands = [S::Vec::ZERO; MAX_EVADERS];
    let free = commands.iter_mut().zip(state.captured).take(m);
    for (j, (cmd, captured)) in free.enumerate() {
        if !captured {
            let c = evaders.command(scenario, state, j);
            if !c.is_finite() {
                return Err(StepError::NonFiniteEvaderCommand { evader: j });
            }
            *cmd = clamp_to_unit_disk(c);
        }
    }

    let mut info = StepInfo::default();
    state.prev_pursuers = state.pursuers;
    state.prev_evaders = state.evaders;
    let p_step = scenario.pursuer_step();
    let pursuers = state.pursuers.get_mut(..n).unwrap_or(&mut []);
    for (i, (a, p)) in actions.iter().zip(pursuers.iter_mut()).enumerate() {
        let moved = move_agent(scenario, *p, clamp_to_unit_disk(*a) * p_step);
        *p = moved.pos;
        info.pursuer_wall |= u8::from(moved.wall) << i;
        info.pursuer_obstacle |= u8::from(moved.obstacle) << i;
    }
    let e_step = scenario.evader_step();
    let evaders = state.evaders.get_mut(..m).unwrap_or(&mut []);
    let captured = state.captured.get_mut(..m).unwrap_or(&mut []);
    for (j, ((cmd, e), caught)) in commands
        .iter()
        .zip(evaders.iter_mut())
        .zip(&*captured)
        .enumerate()
    {
        if *caught {
            continue;
        }
        let moved = move_agent(scenario, *e, *cmd * e_step);
        *e = moved.pos;
        info.evader_wall |= u8::from(moved.wall) << j;
        info.evader_obstacle |= u8::from(moved.obstacle) << j;
    }

    state.step += 1;
    let r_sq = scenario.capture_radius() * scenario.capture_radius();
    let pursuers = state.pursuers.get(..n).unwrap_or(&[]);
    let evaders = state.evaders.get(..m).unwrap_or(&[]);
    let at = state.capture_step.get_mut(..m).unwrap_or(&mut []);
    for (j, ((e, caught), at)) in evaders.iter().zip(captured.iter_mut()).zip(at).enumerate() {
        if !*caught && pursuers.iter().any(|p| (*p - *e).length_squared() <= r_sq) {
            *caught = true;
            *at = state.step;
            info.captured_now |= 1 << j;
        }
    }
    let contact = scenario.agent_radius() + scenario.agent_radius();
    for (a, pa) in pursuers.iter().enumerate() {
        for (b, pb) in pursuers.iter().enumerate().skip(a + 1) {
            if (*pa - *pb).length_squared() < contact * contact {
                info.teammate_contact |= (1 << a) | (1 << b);
            }
        }
    }
    info.success = state.success();
    info.done = info.success || state.step() >= scenario.params().step_limit;
    state.done = info.done;
    Ok(info)
}
