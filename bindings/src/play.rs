//! Playing the game from Python: whole recorded episodes (`rollout`), the
//! trainer's evaluation (`evaluate`), and `Game`, one step at a time with the
//! trainer's rewards (behind `corral.ParallelEnv`). Whole-episode calls run
//! with the GIL released.

use crate::actor::Actor;
use crate::arrays::{f32_array, shape_text, to_numpy};
use crate::errors::{ActorFileError, ScenarioError};
use crate::scenario::Scenario;
use corral_core::{Evaders, ObservationLayout, State, StepInfo, Vec2, observe_team, step};
use corral_trainer::reward::expert::ExpertReward;
use corral_trainer::reward::program::{CheckedProgram, Limits};
use corral_trainer::reward::{Reward, RewardInput};
use corral_trainer::sim::eval;
use corral_trainer::sim::rollout::Policy;
use corral_trainer::sim::rollout::{Observer, Step};
use pyo3::exceptions::{PyRuntimeError, PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PySequence};
use std::sync::Mutex;

type CoreActor<'a> = corral_core::Actor<'a>;

/// The `actor` argument: `None` (greedy pursuit), one `Actor` shared by the
/// team, or a sequence of one `Actor` per pursuer.
fn actor_list<'py>(obj: &Bound<'py, PyAny>) -> PyResult<Vec<Bound<'py, Actor>>> {
    if obj.is_none() {
        return Ok(Vec::new());
    }
    if let Ok(a) = obj.cast::<Actor>() {
        return Ok(vec![a.clone()]);
    }
    let wrong = || {
        PyTypeError::new_err(
            "actor must be an Actor, a list of Actors (one per pursuer) or None for greedy pursuit",
        )
    };
    let seq = obj.cast::<PySequence>().map_err(|_| wrong())?;
    (0..seq.len()?)
        .map(|k| seq.get_item(k)?.cast_into::<Actor>().map_err(|_| wrong()))
        .collect()
}

/// The same checks as the trainer's evaluation: one shared actor or one per
/// pursuer in order, each reading the scenario's observations.
fn check_actors(scenario: &corral_core::Scenario, actors: &[CoreActor<'_>]) -> PyResult<()> {
    let n = scenario.pursuers();
    if actors.len() > 1 && actors.len() != n {
        return Err(PyValueError::new_err(format!(
            "give one shared actor or one per pursuer ({n}), not {}",
            actors.len()
        )));
    }
    for (i, a) in actors.iter().enumerate() {
        a.check_scenario(scenario)
            .map_err(|e| ActorFileError::new_err(format!("the actor does not fit: {e}")))?;
        match (actors.len(), a.meta().agent) {
            (1, Some(k)) if n > 1 => {
                return Err(PyValueError::new_err(format!(
                    "the actor was trained for pursuer {k} alone: give one actor per pursuer, in order"
                )));
            }
            (m, Some(k)) if m > 1 && usize::from(k) != i => {
                return Err(PyValueError::new_err(format!(
                    "actor {i} in the list was trained for pursuer {k}: give them in pursuer order"
                )));
            }
            _ => {}
        }
    }
    Ok(())
}

/// One recorded episode.
#[derive(Default)]
struct Episode {
    pursuers: Vec<f32>,
    evaders: Vec<f32>,
    actions: Vec<f32>,
    observations: Vec<f32>,
    captured: Vec<bool>,
    steps: usize,
    success: bool,
    capture_steps: Vec<i64>,
}

fn push_positions(out: &mut Vec<f32>, ps: &[Vec2]) {
    for p in ps {
        out.extend([p.x, p.y]);
    }
}

impl Episode {
    fn positions(&mut self, s: &State) {
        push_positions(&mut self.pursuers, s.pursuers());
        push_positions(&mut self.evaders, s.evaders());
        self.captured.extend_from_slice(s.captured());
    }
}

impl Observer for Episode {
    const OBSERVATIONS: bool = true;

    fn reset(&mut self, game: &corral_core::Game<'_>) -> anyhow::Result<()> {
        self.positions(game.state());
        Ok(())
    }

    fn step(&mut self, step: &Step<'_>) -> anyhow::Result<()> {
        self.observations.extend_from_slice(step.observations);
        push_positions(&mut self.actions, step.actions);
        self.positions(step.game.state());
        Ok(())
    }
}

/// Plays one episode through the trainer's rollout (trial `seed` of
/// `evaluate`), recording it.
fn play(
    scenario: &corral_core::Scenario,
    actors: &[CoreActor<'_>],
    seed: u64,
) -> Result<Episode, String> {
    let policy = if actors.is_empty() {
        Policy::Greedy
    } else {
        Policy::Actors(actors)
    };
    let mut ep = Episode::default();
    let end = corral_trainer::sim::rollout::play(scenario, policy, seed, &mut ep)
        .map_err(|e| format!("{e:#}"))?;
    ep.steps = end.step();
    ep.success = end.success();
    ep.capture_steps = (0..scenario.evaders())
        .map(|j| end.capture_step(j).map_or(-1, |s| s as i64))
        .collect();
    Ok(ep)
}

/// Plays one episode of `scenario` from `seed` and returns it as numpy
/// arrays (T steps played, N pursuers, M evaders, L observation values):
/// `pursuers` (T+1, N, 2) and `evaders` (T+1, M, 2) positions from the start,
/// `captured` (T+1, M) flags, `actions` (T, N, 2) and `observations`
/// (T, N, L) as each pursuer saw the game before acting, plus `steps`,
/// `success` and `capture_steps` (M,) (1-based step of each capture, -1 if
/// free). `actor` is an `Actor` shared by the team, a list with one per
/// pursuer, or `None` for greedy pursuit. The same seed plays the same
/// episode as trial `seed` of `evaluate`.
#[pyfunction]
#[pyo3(signature = (actor, scenario, seed=0))]
pub fn rollout<'py>(
    py: Python<'py>,
    actor: &Bound<'py, PyAny>,
    scenario: &Scenario,
    seed: u64,
) -> PyResult<Bound<'py, PyDict>> {
    let held = actor_list(actor)?;
    let actors: Vec<CoreActor<'_>> = held.iter().map(|a| *a.get().core()).collect();
    let s = scenario.core();
    check_actors(s, &actors)?;
    let ep = py
        .detach(|| play(s, &actors, seed))
        .map_err(|e| PyRuntimeError::new_err(format!("seed {seed}: {e}")))?;
    let (n, m) = (s.pursuers(), s.evaders());
    let len = ObservationLayout::for_scenario(s).len();
    let t = ep.steps;
    let d = PyDict::new(py);
    d.set_item("pursuers", to_numpy(py, &[t + 1, n, 2], ep.pursuers))?;
    d.set_item("evaders", to_numpy(py, &[t + 1, m, 2], ep.evaders))?;
    d.set_item("captured", to_numpy(py, &[t + 1, m], ep.captured))?;
    d.set_item("actions", to_numpy(py, &[t, n, 2], ep.actions))?;
    d.set_item("observations", to_numpy(py, &[t, n, len], ep.observations))?;
    d.set_item("steps", t)?;
    d.set_item("success", ep.success)?;
    d.set_item("capture_steps", to_numpy(py, &[m], ep.capture_steps))?;
    d.set_item("seed", seed)?;
    Ok(d)
}

/// The trainer's evaluation: `trials` episodes on seeds `seed ..
/// seed + trials` (the default is `corral eval`'s), on `threads` threads (all
/// cores by default; the result does not depend on it). Returns the
/// trainer's metrics: `trials`, `successes`, `success_rate`, `success_ci`
/// (Wilson 95%), `mean_capture_steps` (NaN with no success),
/// `capture_steps_ci`, `seed`, `contacts_per_trial` and `bunched_share`.
/// `actor` is as for `rollout`.
#[pyfunction]
#[pyo3(signature = (actor, scenario, trials=1000, seed=corral_trainer::sim::eval::EVAL_SEED, threads=None))]
pub fn evaluate<'py>(
    py: Python<'py>,
    actor: &Bound<'py, PyAny>,
    scenario: &Scenario,
    trials: usize,
    seed: u64,
    threads: Option<usize>,
) -> PyResult<Bound<'py, PyDict>> {
    if trials == 0 {
        return Err(PyValueError::new_err("trials must be at least 1"));
    }
    let held = actor_list(actor)?;
    let actors: Vec<CoreActor<'_>> = held.iter().map(|a| *a.get().core()).collect();
    let s = scenario.core();
    check_actors(s, &actors)?;
    let threads = threads
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()))
        .max(1);
    let policy = if actors.is_empty() {
        Policy::Greedy
    } else {
        Policy::Actors(&actors)
    };
    let r = py
        .detach(|| eval::evaluate(s, policy, trials, seed, threads, &|_| {}))
        .map_err(|e| PyRuntimeError::new_err(format!("{e:#}")))?;
    let d = PyDict::new(py);
    d.set_item("trials", r.trials)?;
    d.set_item("successes", r.successes)?;
    d.set_item("success_rate", r.success_rate)?;
    d.set_item("success_ci", (r.success_ci[0], r.success_ci[1]))?;
    d.set_item("mean_capture_steps", r.mean_capture_steps)?;
    d.set_item(
        "capture_steps_ci",
        (r.capture_steps_ci[0], r.capture_steps_ci[1]),
    )?;
    d.set_item("seed", r.seed)?;
    d.set_item("contacts_per_trial", r.contacts_per_trial)?;
    d.set_item("bunched_share", r.bunched_share)?;
    Ok(d)
}

/// One game played step by step, with the trainer's reward: the engine of
/// `corral.ParallelEnv`. `reward` is `None` for the built-in expert reward or
/// the source of a Rhai reward program (as `corral reward check` takes).
#[pyclass(module = "corral")]
pub struct Game {
    scenario: corral_core::Scenario,
    state: State,
    evaders: Evaders,
    // A Mutex so the class is Sync (a pyclass may be reached from any thread).
    reward: Mutex<Box<dyn Reward>>,
    values: Vec<f32>,
}

fn mask(bits: u8, count: usize) -> Vec<bool> {
    (0..count).map(|i| StepInfo::has(bits, i)).collect()
}

#[pymethods]
impl Game {
    /// A game of `scenario` reset with `seed`.
    #[new]
    #[pyo3(signature = (scenario, seed=0, reward=None))]
    fn py_new(scenario: &Scenario, seed: u64, reward: Option<&str>) -> PyResult<Self> {
        let s = scenario.core().clone();
        let reward: Box<dyn Reward> = match reward {
            None => Box::new(ExpertReward::default()),
            Some(src) => Box::new(
                CheckedProgram::for_scenario(src, &s, Limits::default())
                    .map_err(|e| PyValueError::new_err(format!("reward program: {e}")))?
                    .reward(),
            ),
        };
        let mut evaders = Evaders::for_scenario(&s);
        let state = State::reset(&s, &mut evaders, seed)
            .map_err(|e| ScenarioError::new_err(format!("seed {seed}: {e}")))?;
        let values = vec![0.0; reward.components().len() * s.pursuers()];
        Ok(Self {
            scenario: s,
            state,
            evaders,
            reward: Mutex::new(reward),
            values,
        })
    }

    /// Starts a new episode from `seed`.
    fn reset(&mut self, seed: u64) -> PyResult<()> {
        self.state = State::reset(&self.scenario, &mut self.evaders, seed)
            .map_err(|e| ScenarioError::new_err(format!("seed {seed}: {e}")))?;
        Ok(())
    }

    /// Every pursuer's observation, shape `(N, L)` float32.
    fn observe<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let n = self.scenario.pursuers();
        let len = ObservationLayout::for_scenario(&self.scenario).len();
        let mut out = vec![0.0f32; n * len];
        observe_team(&self.scenario, &self.state, &mut out)
            .map_err(|e| PyRuntimeError::new_err(e.to_string()))?;
        Ok(to_numpy(py, &[n, len], out).into_any())
    }

    /// Plays one step with `actions`, float32 of shape `(N, 2)`: one velocity
    /// command per pursuer, limited to the unit disk. Returns a dict with
    /// `rewards` (N,), `components` (name to (N,) array), `captured_now`
    /// (M,), `teammate_contact`, `pursuer_wall`, `pursuer_obstacle` (N,),
    /// `done` and `success`.
    fn step<'py>(
        &mut self,
        py: Python<'py>,
        actions: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyDict>> {
        let n = self.scenario.pursuers();
        let a = f32_array(actions, "actions")?;
        if a.shape != [n, 2] {
            return Err(PyValueError::new_err(format!(
                "actions must have shape ({n}, 2), got {}",
                shape_text(&a.shape)
            )));
        }
        let cmds: Vec<Vec2> = a
            .data
            .chunks_exact(2)
            .map(|c| Vec2::new(c[0], c[1]))
            .collect();
        let info = step(&self.scenario, &mut self.state, &mut self.evaders, &cmds).map_err(
            |e| match e {
                corral_core::StepError::NonFiniteAction { .. } => {
                    PyValueError::new_err(e.to_string())
                }
                _ => PyRuntimeError::new_err(e.to_string()),
            },
        )?;
        let input = RewardInput {
            scenario: &self.scenario,
            state: &self.state,
            info: &info,
            actions: &cmds,
        };
        self.values.fill(0.0);
        let reward = self.reward.get_mut().unwrap_or_else(|p| p.into_inner());
        reward
            .evaluate(&input, &mut self.values)
            .map_err(|e| PyRuntimeError::new_err(format!("reward: {e}")))?;
        let mut total = vec![0.0f32; n];
        let comps = PyDict::new(py);
        for (c, name) in reward.components().iter().enumerate() {
            let v = &self.values[c * n..(c + 1) * n];
            for (t, x) in total.iter_mut().zip(v) {
                *t += x;
            }
            comps.set_item(name, to_numpy(py, &[n], v.to_vec()))?;
        }
        let m = self.scenario.evaders();
        let d = PyDict::new(py);
        d.set_item("rewards", to_numpy(py, &[n], total))?;
        d.set_item("components", comps)?;
        d.set_item(
            "captured_now",
            to_numpy(py, &[m], mask(info.captured_now, m)),
        )?;
        d.set_item(
            "teammate_contact",
            to_numpy(py, &[n], mask(info.teammate_contact, n)),
        )?;
        d.set_item(
            "pursuer_wall",
            to_numpy(py, &[n], mask(info.pursuer_wall, n)),
        )?;
        d.set_item(
            "pursuer_obstacle",
            to_numpy(py, &[n], mask(info.pursuer_obstacle, n)),
        )?;
        d.set_item("done", info.done)?;
        d.set_item("success", info.success)?;
        Ok(d)
    }

    /// Pursuer positions, `(N, 2)` float32.
    #[getter]
    fn pursuers<'py>(&self, py: Python<'py>) -> Bound<'py, PyAny> {
        let mut v = Vec::new();
        push_positions(&mut v, self.state.pursuers());
        to_numpy(py, &[self.scenario.pursuers(), 2], v).into_any()
    }

    /// Evader positions, `(M, 2)` float32.
    #[getter]
    fn evaders<'py>(&self, py: Python<'py>) -> Bound<'py, PyAny> {
        let mut v = Vec::new();
        push_positions(&mut v, self.state.evaders());
        to_numpy(py, &[self.scenario.evaders(), 2], v).into_any()
    }

    /// Whether each evader has been captured, `(M,)` bool.
    #[getter]
    fn captured<'py>(&self, py: Python<'py>) -> Bound<'py, PyAny> {
        let c = self.state.captured().to_vec();
        to_numpy(py, &[c.len()], c).into_any()
    }

    /// Steps played in this episode.
    #[getter]
    fn steps(&self) -> usize {
        self.state.step()
    }

    /// Whether the episode has ended.
    #[getter]
    fn done(&self) -> bool {
        self.state.done()
    }

    /// Whether every evader has been captured.
    #[getter]
    fn success(&self) -> bool {
        self.state.success()
    }

    /// The reward's component names.
    #[getter]
    fn reward_components(&self) -> Vec<String> {
        let reward = self.reward.lock().unwrap_or_else(|p| p.into_inner());
        reward.components().to_vec()
    }
}
