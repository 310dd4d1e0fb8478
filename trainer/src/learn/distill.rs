//! Learning from a teacher ([`dagger`]): a team policy that reads the whole
//! state (a [`Pilot`], such as the receding-horizon planner) is distilled
//! into the one actor the pursuers share, which reads only each pursuer's
//! observation, by DAgger (Ross, Gordon and Bagnell 2011). In the first
//! round the teacher flies; from the second the student flies and the
//! teacher only labels the states it visits, so the data covers the states
//! the student's own mistakes lead to. After every round the student is
//! fitted again, by mean-squared regression, to everything gathered so far.
//!
//! The student is the actor MAPPO and MADDPG train (the same layers and
//! sizes), so it can be fine-tuned from there and exported, quantised and
//! flown like any other. It commands the pursuer directly (no base
//! policy): a residual on greedy pursuit cannot turn a pursuer away from
//! its nearest evader, which is the decision the teacher is there to teach.

use crate::baselines::interceptor::Interceptor;
use crate::baselines::reference::Planner;
use crate::learn::nn::{Adam, Mlp, Tape, shuffle};
use crate::pool;
use crate::sim::rollout::Pilot;
use anyhow::{Context, Result, bail, ensure};
use corral_core::{
    Activation, EvaderKind, Game, MAX_PURSUERS, ObservationLayout, Rng, Scenario, Vec2,
    clamp_to_unit_disk,
};
use serde::{Deserialize, Serialize};
use std::time::Instant;

/// How a training run's actor starts (`teacher`: distilled from
/// [`teacher_for`] by [`dagger`], then fine-tuned); the core's type, since
/// the actor file records it.
pub use corral_core::Init;

/// DAgger's settings.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DaggerConfig {
    /// Rounds of gathering then fitting; the teacher flies the first.
    pub rounds: usize,
    /// Episodes gathered per round.
    pub episodes: usize,
    /// Passes over everything gathered, after each round.
    pub epochs: usize,
    /// Rows per minibatch.
    pub batch: usize,
    /// Adam's learning rate.
    pub lr: f32,
    /// The seed of the student's weights and of the episodes; none: the
    /// training's seed. An evolution gives every candidate the run's seed
    /// here, so all of them start from one student and differ only by what
    /// their reward makes of it.
    pub seed: Option<u64>,
}

impl Default for DaggerConfig {
    /// 10 rounds of 500 episodes and 20 passes: the settings of the probe in
    /// `results/README.md` that cloned the planner in 4v2 (99.2% success,
    /// 58% of the gap between greedy pursuit and the planner closed).
    fn default() -> Self {
        Self {
            rounds: 10,
            episodes: 500,
            epochs: 20,
            batch: 256,
            lr: 1e-3,
            seed: None,
        }
    }
}

impl DaggerConfig {
    /// The first setting that cannot work, as (field, why).
    pub(crate) fn invalid(&self) -> Option<(&'static str, &'static str)> {
        let checks = [
            (self.rounds >= 1, "dagger.rounds", "must be at least 1"),
            (self.episodes >= 1, "dagger.episodes", "must be at least 1"),
            (self.epochs >= 1, "dagger.epochs", "must be at least 1"),
            (self.batch >= 1, "dagger.batch", "must be at least 1"),
            (
                self.lr.is_finite() && self.lr > 0.0,
                "dagger.lr",
                "must be positive",
            ),
        ];
        checks
            .iter()
            .find(|(ok, _, _)| !ok)
            .map(|(_, field, why)| (*field, *why))
    }
}

/// The teacher of a scenario: the receding-horizon planner against greedy
/// evaders (obstacles included: it plays the real game forward), the
/// interceptor against nonlinear ones.
pub fn teacher_for(scenario: &Scenario) -> Result<Box<dyn Pilot>> {
    Ok(match scenario.params().evader {
        EvaderKind::Greedy => Box::new(Planner::new(scenario)),
        EvaderKind::Nonlinear => Box::new(Interceptor::new(scenario)?),
    })
}

/// One round of [`dagger`].
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct DaggerRound {
    /// Rows (one pursuer's observation and the teacher's command) gathered
    /// in all rounds so far.
    pub samples: usize,
    /// Share of this round's episodes in which every evader was captured,
    /// by whoever flew (the teacher in round 0, the student after).
    pub success_rate: f64,
    /// Mean squared error (summed over the two axes) of the student on
    /// everything gathered, before this round's fit.
    pub loss_before: f64,
    /// The same over the fit's last pass.
    pub loss: f64,
    /// States the teacher labelled per wall second this round.
    pub labels_per_s: f64,
    /// Wall seconds of this round (gathering and fitting).
    pub seconds: f64,
    /// Whether the round was read back with a student an earlier training
    /// distilled with the same settings (its seconds are that training's).
    #[serde(default)]
    pub cached: bool,
}

/// The rows one episode gives: every pursuer's observation at every step
/// and the teacher's command for it.
struct Gathered {
    obs: Vec<f32>,
    targets: Vec<f32>,
    success: bool,
    states: usize,
}

/// Plays one episode from `seed`, flown by the teacher or by `student`,
/// every state labelled by the teacher.
fn gather(
    scenario: &Scenario,
    teacher: &dyn Pilot,
    student: Option<&Mlp>,
    seed: u64,
) -> Result<Gathered> {
    let n = scenario.pursuers();
    let d = ObservationLayout::for_scenario(scenario).len();
    let mut game = Game::new(scenario, seed).context("placing the agents")?;
    let mut obs = vec![0.0; n * d];
    let mut labels = [Vec2::ZERO; MAX_PURSUERS];
    let mut flown = [Vec2::ZERO; MAX_PURSUERS];
    let mut tape = Tape::default();
    let mut out = Gathered {
        obs: Vec::new(),
        targets: Vec::new(),
        success: false,
        states: 0,
    };
    while !game.state().done() {
        game.observe_team(&mut obs)?;
        teacher.act(scenario, game.state(), &mut labels[..n])?;
        out.obs.extend_from_slice(&obs);
        for l in &labels[..n] {
            out.targets.extend_from_slice(&[l.x, l.y]);
        }
        out.states += 1;
        let actions = match student {
            None => &labels[..n],
            Some(mlp) => {
                let mu = mlp.forward(&obs, n, &mut tape);
                for (a, m) in flown.iter_mut().zip(mu.chunks_exact(2)) {
                    *a = clamp_to_unit_disk(Vec2::new(m[0], m[1]));
                }
                &flown[..n]
            }
        };
        game.step(actions)?;
    }
    out.success = game.state().success();
    Ok(out)
}

/// Distils `teacher` into a fresh actor of the layout the learners use
/// (`hidden`-wide, two hidden layers, tanh outputs), seeded by `seed`;
/// `round` sees every round as it ends. Deterministic for a seed, whatever
/// `threads` plays the episodes.
pub fn dagger(
    scenario: &Scenario,
    teacher: &dyn Pilot,
    cfg: &DaggerConfig,
    hidden: usize,
    seed: u64,
    threads: usize,
    round: &mut dyn FnMut(&DaggerRound) -> Result<()>,
) -> Result<Mlp> {
    if let Some((field, why)) = cfg.invalid() {
        bail!("invalid training setting `{field}`: {why}");
    }
    ensure!(hidden >= 1, "the student needs at least one hidden unit");
    let d = ObservationLayout::for_scenario(scenario).len();
    // A stream of its own, so the student's weights and the episodes do not
    // depend on each other's draws.
    let mut rng = Rng::new(seed);
    let mut episodes = Rng::new(seed ^ 0x6461_6767_6572_0001);
    let mut student = Mlp::new(
        &[d, hidden, hidden, 2],
        &[Activation::Relu, Activation::Relu, Activation::Tanh],
        &mut rng,
    );
    let mut opt = Adam::new(student.params.len(), cfg.lr);
    let (mut xs, mut ys) = (Vec::<f32>::new(), Vec::<f32>::new());
    let mut tape = Tape::default();
    for r in 0..cfg.rounds {
        let start = Instant::now();
        let seeds: Vec<u64> = (0..cfg.episodes).map(|_| episodes.next_u64()).collect();
        let flier = (r > 0).then_some(&student);
        let played = pool::map(threads, seeds.len(), |k| {
            gather(scenario, teacher, flier, seeds[k])
        });
        let (mut successes, mut states) = (0, 0);
        for g in played {
            let g = g?;
            xs.extend_from_slice(&g.obs);
            ys.extend_from_slice(&g.targets);
            successes += usize::from(g.success);
            states += g.states;
        }
        let labelled = start.elapsed().as_secs_f64();
        let loss_before = error(&student, &xs, &ys, cfg.batch, &mut tape);
        let loss = fit(&mut student, &mut opt, &xs, &ys, cfg, &mut rng, &mut tape);
        round(&DaggerRound {
            samples: ys.len() / 2,
            success_rate: successes as f64 / cfg.episodes as f64,
            loss_before,
            loss,
            labels_per_s: states as f64 / labelled.max(1e-9),
            seconds: start.elapsed().as_secs_f64(),
            cached: false,
        })?;
    }
    Ok(student)
}

/// The squared error of `mlp` on rows `xs` against targets `ys`, per row.
fn error(mlp: &Mlp, xs: &[f32], ys: &[f32], batch: usize, tape: &mut Tape) -> f64 {
    let d = mlp.inputs();
    let mut sum = 0.0;
    for (x, y) in xs.chunks(batch * d).zip(ys.chunks(batch * 2)) {
        let out = mlp.forward(x, y.len() / 2, tape);
        sum += out
            .iter()
            .zip(y)
            .map(|(o, t)| f64::from((o - t) * (o - t)))
            .sum::<f64>();
    }
    sum / (ys.len() / 2).max(1) as f64
}

/// `cfg.epochs` passes of minibatch regression of `mlp` on rows `xs` to
/// targets `ys`; the mean squared error over the last pass.
fn fit(
    mlp: &mut Mlp,
    opt: &mut Adam,
    xs: &[f32],
    ys: &[f32],
    cfg: &DaggerConfig,
    rng: &mut Rng,
    tape: &mut Tape,
) -> f64 {
    let (d, rows) = (mlp.inputs(), ys.len() / 2);
    let mut order: Vec<usize> = (0..rows).collect();
    let (mut x, mut grad) = (Vec::new(), Vec::new());
    let mut grads = vec![0.0; mlp.params.len()];
    let mut loss = 0.0;
    for _ in 0..cfg.epochs {
        shuffle(&mut order, rng);
        loss = 0.0;
        for idx in order.chunks(cfg.batch) {
            let m = idx.len();
            x.clear();
            for &k in idx {
                x.extend_from_slice(&xs[k * d..(k + 1) * d]);
            }
            let out = mlp.forward(&x, m, tape);
            grad.clear();
            for (j, &k) in idx.iter().enumerate() {
                for axis in 0..2 {
                    let e = out[2 * j + axis] - ys[2 * k + axis];
                    loss += f64::from(e * e);
                    grad.push(2.0 * e / m as f32);
                }
            }
            mlp.backward(&x, m, tape, &grad, Some(&mut grads), None);
            opt.step(&mut mlp.params, &grads);
        }
    }
    loss / rows.max(1) as f64
}
