//! Learning from a teacher ([`dagger`]): a team policy that reads the whole
//! state (a [`Pilot`], such as the receding-horizon planner) is distilled
//! into the one actor the pursuers share, which reads only each pursuer's
//! observation, by DAgger (Ross, Gordon and Bagnell 2011). In the first
//! round the teacher flies; from the second the student flies and the
//! teacher only labels the states it visits, so the data covers the states
//! the student's own mistakes lead to. After every round the student is
//! fitted again to everything gathered so far.
//!
//! The student is the actor MAPPO and MADDPG train (the same layers and
//! sizes), so it can be fine-tuned from there and exported, quantised and
//! flown like any other. It learns one of two things ([`Teacher`]): the
//! teacher's command (no base policy: a residual on greedy pursuit cannot
//! turn a pursuer away from its nearest evader, which is the decision the
//! teacher is there to teach), by mean-squared regression; or only whom
//! each pursuer chases (the target-choice base policy), from the planner
//! restricted to that choice, by cross-entropy over the free evaders.

use crate::baselines::interceptor::Interceptor;
use crate::baselines::reference::Planner;
use crate::learn::check::{first_failed, positive};
use crate::nn::{Adam, Mlp, Tape, masked_softmax, shuffle};
use crate::pool;
use crate::sim::rollout::Pilot;
use anyhow::{Context, Result, bail, ensure};
use corral_core::{
    Activation, BasePolicy, EvaderKind, Game, MAX_PURSUERS, ObservationLayout, Rng, Scenario,
    ScenarioSummary, Vec2, chosen_command, clamp_to_unit_disk,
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
            positive(self.lr, "dagger.lr"),
        ];
        first_failed(&checks)
    }
}

/// What a student learns from, and what it learns.
pub enum Teacher {
    /// A team policy whose commands the student regresses on.
    Commands(Box<dyn Pilot>),
    /// The planner over target choices, whose choice of evader for each
    /// pursuer the student learns to score highest.
    Targets(Box<Planner>),
}

impl Teacher {
    /// The student's outputs and the activation of its last layer.
    fn head(&self, scenario: &Scenario) -> (usize, Activation) {
        match self {
            Self::Commands(_) => (2, Activation::Tanh),
            Self::Targets(_) => (scenario.evaders(), Activation::Identity),
        }
    }

    /// The teacher as a team policy that plays the game (the tables' teacher
    /// row): a target choice's planner flies at the evaders it chooses.
    #[must_use]
    pub fn pilot(&self) -> &dyn Pilot {
        match self {
            Self::Commands(pilot) => pilot.as_ref(),
            Self::Targets(planner) => planner.as_ref(),
        }
    }
}

/// The teacher of a scenario for an actor on `base`. Commands: the
/// receding-horizon planner against greedy evaders (obstacles included: it
/// plays the real game forward), the interceptor against nonlinear ones.
/// A target choice: the planner over target choices, which plays greedy
/// evaders only.
pub fn teacher_for(scenario: &Scenario, base: BasePolicy) -> Result<Teacher> {
    let evader = scenario.params().evader;
    Ok(match (base, evader) {
        (BasePolicy::TargetChoice, EvaderKind::Greedy) => {
            let mut planner = Planner::new(scenario);
            planner.targets_only = true;
            Teacher::Targets(Box::new(planner))
        }
        (BasePolicy::TargetChoice, EvaderKind::Nonlinear) => bail!(
            "a target choice is taught by the planner over target choices, which plays greedy \
             evaders; against nonlinear evaders distil the interceptor with base = \"none\""
        ),
        (BasePolicy::Greedy, _) => {
            bail!("a residual policy on greedy pursuit starts from scratch, not from a teacher")
        }
        (BasePolicy::None, EvaderKind::Greedy) => {
            Teacher::Commands(Box::new(Planner::new(scenario)))
        }
        (BasePolicy::None, EvaderKind::Nonlinear) => {
            Teacher::Commands(Box::new(Interceptor::new(scenario)?))
        }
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
    /// The student's loss on everything gathered, before this round's fit:
    /// the squared error summed over the two axes (commands), or the
    /// cross-entropy of the teacher's choice (targets).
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
/// and the teacher's label for it, one row of the student's width each: the
/// command, or per evader 1 for the teacher's choice, 0 for another free
/// one, -1 for a captured one.
struct Gathered {
    obs: Vec<f32>,
    labels: Vec<f32>,
    success: bool,
    states: usize,
}

/// Plays one episode from `seed`, flown by the teacher or by `student`,
/// every state labelled by the teacher.
fn gather(
    scenario: &Scenario,
    teacher: &Teacher,
    student: Option<&Mlp>,
    seed: u64,
) -> Result<Gathered> {
    let n = scenario.pursuers();
    let layout = ObservationLayout::for_scenario(scenario);
    let half_extent = ScenarioSummary::of(scenario).half_extent();
    let d = layout.len();
    let mut game = Game::new(scenario, seed).context("placing the agents")?;
    let mut obs = vec![0.0; n * d];
    let mut commands = [Vec2::ZERO; MAX_PURSUERS];
    let mut targets = [None; MAX_PURSUERS];
    let mut flown = [Vec2::ZERO; MAX_PURSUERS];
    let mut tape = Tape::default();
    let mut out = Gathered {
        obs: Vec::new(),
        labels: Vec::new(),
        success: false,
        states: 0,
    };
    while !game.state().done() {
        game.observe_team(&mut obs)?;
        let state = game.state();
        match teacher {
            Teacher::Commands(pilot) => {
                pilot.act(scenario, state, &mut commands[..n])?;
                out.obs.extend_from_slice(&obs);
                for c in &commands[..n] {
                    out.labels.extend_from_slice(&[c.x, c.y]);
                }
            }
            Teacher::Targets(planner) => {
                planner.targets(scenario, state, &mut targets[..n])?;
                for (i, t) in targets[..n].iter().enumerate() {
                    let Some(t) = t else { continue };
                    let own = &obs[i * d..(i + 1) * d];
                    let row = out.labels.len();
                    out.obs.extend_from_slice(own);
                    out.labels
                        .extend(state.captured().iter().enumerate().map(|(j, c)| {
                            if j == *t {
                                1.0
                            } else if *c {
                                -1.0
                            } else {
                                0.0
                            }
                        }));
                    // The label row scores the choice highest: the command
                    // the planner flies, read from the observation as the
                    // student's is.
                    commands[i] = chosen_command(own, &layout, half_extent, &out.labels[row..]);
                }
            }
        }
        out.states += 1;
        let actions = match student {
            None => &commands[..n],
            Some(mlp) => {
                let y = mlp.forward(&obs, n, &mut tape);
                let width = y.len() / n;
                for (i, (a, y)) in flown.iter_mut().zip(y.chunks_exact(width)).enumerate() {
                    *a = match teacher {
                        Teacher::Commands(_) => clamp_to_unit_disk(Vec2::new(y[0], y[1])),
                        Teacher::Targets(_) => {
                            chosen_command(&obs[i * d..(i + 1) * d], &layout, half_extent, y)
                        }
                    };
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
/// (`hidden`-wide, two hidden layers; tanh outputs for commands, plain
/// scores for targets), seeded by `seed`; `round` sees every round as it
/// ends. Deterministic for a seed, whatever `threads` plays the episodes.
pub fn dagger(
    scenario: &Scenario,
    teacher: &Teacher,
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
    let (width, last) = teacher.head(scenario);
    // A stream of its own, so the student's weights and the episodes do not
    // depend on each other's draws.
    let mut rng = Rng::new(seed);
    let mut episodes = Rng::new(seed ^ 0x6461_6767_6572_0001);
    let mut student = Mlp::new(
        &[d, hidden, hidden, width],
        &[Activation::Relu, Activation::Relu, last],
        &mut rng,
    );
    let mut opt = Adam::new(student.params.len(), cfg.lr);
    let (mut xs, mut ys) = (Vec::<f32>::new(), Vec::<f32>::new());
    let mut tape = Tape::default();
    let loss = match teacher {
        Teacher::Commands(_) => squared_error,
        Teacher::Targets(_) => cross_entropy,
    };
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
            ys.extend_from_slice(&g.labels);
            successes += usize::from(g.success);
            states += g.states;
        }
        let labelled = start.elapsed().as_secs_f64();
        let data = Rows {
            xs: &xs,
            ys: &ys,
            width,
        };
        let loss_before = error(&student, &data, loss, cfg.batch, &mut tape);
        let fitted = fit(
            &mut student,
            &mut opt,
            &data,
            loss,
            cfg,
            &mut rng,
            &mut tape,
        );
        round(&DaggerRound {
            samples: ys.len() / width,
            success_rate: successes as f64 / cfg.episodes as f64,
            loss_before,
            loss: fitted,
            labels_per_s: states as f64 / labelled.max(1e-9),
            seconds: start.elapsed().as_secs_f64(),
            cached: false,
        })?;
    }
    Ok(student)
}

/// Everything gathered: observations and labels, `width` labels a row.
struct Rows<'a> {
    xs: &'a [f32],
    ys: &'a [f32],
    width: usize,
}

/// A loss on one row: its value, with its gradient with respect to the
/// outputs, times `scale`, written into `grad`.
type Loss = fn(out: &[f32], label: &[f32], scale: f32, grad: &mut [f32]) -> f64;

/// Squared error of a command, summed over the axes.
fn squared_error(out: &[f32], label: &[f32], scale: f32, grad: &mut [f32]) -> f64 {
    let mut sum = 0.0;
    for ((o, t), g) in out.iter().zip(label).zip(grad) {
        let e = o - t;
        sum += f64::from(e * e);
        *g = 2.0 * e * scale;
    }
    sum
}

/// Softmax cross-entropy of the scores `out` over the free evaders against
/// the teacher's choice (labels as [`Gathered`] holds them).
fn cross_entropy(out: &[f32], label: &[f32], scale: f32, grad: &mut [f32]) -> f64 {
    masked_softmax(out, |j| label[j] >= 0.0, grad);
    let mut loss = 0.0;
    for (g, l) in grad.iter_mut().zip(label) {
        if *l == 1.0 {
            loss = -f64::from(g.max(f32::MIN_POSITIVE).ln());
        }
        // d/dz_j of -ln p_choice is p_j - [j is the choice]; zero if captured.
        *g = scale * (*g - l.max(0.0));
    }
    loss
}

/// The loss of `mlp` on every row of `data`, per row.
fn error(mlp: &Mlp, data: &Rows<'_>, loss: Loss, batch: usize, tape: &mut Tape) -> f64 {
    let (d, w) = (mlp.inputs(), data.width);
    let mut grad = vec![0.0; w];
    let mut sum = 0.0;
    for (x, y) in data.xs.chunks(batch * d).zip(data.ys.chunks(batch * w)) {
        let out = mlp.forward(x, y.len() / w, tape);
        for (o, t) in out.chunks_exact(w).zip(y.chunks_exact(w)) {
            sum += loss(o, t, 1.0, &mut grad);
        }
    }
    sum / (data.ys.len() / w).max(1) as f64
}

/// `cfg.epochs` passes of minibatch descent of `mlp` on `data`; the loss
/// per row over the last pass.
fn fit(
    mlp: &mut Mlp,
    opt: &mut Adam,
    data: &Rows<'_>,
    loss: Loss,
    cfg: &DaggerConfig,
    rng: &mut Rng,
    tape: &mut Tape,
) -> f64 {
    let (d, w) = (mlp.inputs(), data.width);
    let rows = data.ys.len() / w;
    let mut order: Vec<usize> = (0..rows).collect();
    let (mut x, mut grad) = (Vec::new(), Vec::new());
    let mut grads = vec![0.0; mlp.params.len()];
    let mut total = 0.0;
    for _ in 0..cfg.epochs {
        shuffle(&mut order, rng);
        total = 0.0;
        for idx in order.chunks(cfg.batch) {
            let m = idx.len();
            x.clear();
            for &k in idx {
                x.extend_from_slice(&data.xs[k * d..(k + 1) * d]);
            }
            let out = mlp.forward(&x, m, tape);
            grad.clear();
            grad.resize(m * w, 0.0);
            for ((o, g), &k) in out.chunks_exact(w).zip(grad.chunks_exact_mut(w)).zip(idx) {
                total += loss(o, &data.ys[k * w..(k + 1) * w], 1.0 / m as f32, g);
            }
            mlp.backward(&x, m, tape, &grad, Some(&mut grads), None);
            opt.step(&mut mlp.params, &grads);
        }
    }
    total / rows.max(1) as f64
}
