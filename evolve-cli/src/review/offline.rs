//! The offline reviewer: the three steps checked by running the program.
//! 1. Format: the contract checks, on states of the real game.
//! 2. The game: every component reads something that varies here. None is
//!    the same non-negative value at every state, none that speaks at most
//!    steps ignores what the pursuers do (event terms, such as a penalty at
//!    the step limit, answer to the whole episode instead), none pays a
//!    pursuer only for its teammates' moves, and none that reads an evader
//!    ignores another one of the game's.
//! 3. The task: the incentive test ([`super::incentive`]).

use super::{ReviewRequest, Reviewer, incentive};
use crate::run_dir::evolve::{Review, ReviewStep, StepVerdict};
use anyhow::Result;
use corral_core::{Evaders, Scenario, State, Vec2};
use corral_trainer::reward::RewardInput;
use corral_trainer::reward::program::{
    CheckedProgram, ComponentRange, Components, ProgramError, ProgramState, SampledStep,
    sample_steps,
};

/// Episodes the states come from: greedy and random pursuers in turn.
const EPISODES: usize = 16;
/// States whose commands and evaders are perturbed in step 2, besides every
/// state a capture was made from.
const PROBES: usize = 48;
/// A component reads an evader when moving that evader changes it at this
/// share of the probes at least; it ignores one it never responds to.
const READS: f64 = 0.25;

/// The offline reviewer for one game and one learner's discount.
pub struct OfflineReviewer {
    scenario: Scenario,
    gamma: f64,
    seed: u64,
    before: Vec<SampledStep>,
    states: Vec<ProgramState>,
}

impl OfflineReviewer {
    /// A reviewer for `scenario` whose learner discounts by `gamma`; its
    /// states and games derive from `seed`.
    pub fn new(scenario: &Scenario, gamma: f64, seed: u64) -> Result<Self> {
        let before = sample_steps(scenario, EPISODES, seed)?;
        let states = before.iter().map(|s| s.program_state(scenario)).collect();
        Ok(Self {
            scenario: scenario.clone(),
            gamma,
            seed,
            before,
            states,
        })
    }

    /// The three steps on `source`, compiled here: for a program no stage
    /// has compiled yet.
    #[cfg(test)]
    pub fn check(&self, source: &str) -> Review {
        self.steps(CheckedProgram::check(
            source,
            corral_trainer::reward::program::Limits::default(),
            &self.states,
        ))
    }

    /// The three steps on a program another stage compiled and checked:
    /// the format check runs it on the review's own states.
    #[must_use]
    pub fn review_program(&self, program: &CheckedProgram) -> Review {
        self.steps(program.on_states(&self.states))
    }

    /// The three steps, the format check's outcome on the review's own
    /// states given; a step after a failed one is not run.
    fn steps(&self, format: Result<CheckedProgram, ProgramError>) -> Review {
        let mut steps = Vec::new();
        let mut incentive = None;
        let checked =
            match format {
                Ok(c) => {
                    steps.push(verdict(ReviewStep::Format, vec![format!(
                    "compiles and returns the same finite components at {} states of the game.",
                    self.states.len()
                )], Vec::new(), true));
                    Some(c)
                }
                Err(e) => {
                    steps.push(verdict(
                        ReviewStep::Format,
                        vec![e.to_string()],
                        Vec::new(),
                        false,
                    ));
                    None
                }
            };
        if let Some(c) = &checked {
            let game = self.game(c);
            let passed = game.passed;
            steps.push(game);
            if passed {
                match incentive::measure(c, &self.scenario, self.gamma, self.seed) {
                    Ok(i) => {
                        steps.push(incentive::verdict(&i, &self.scenario));
                        incentive = Some(i);
                    }
                    Err(e) => steps[0] = verdict(ReviewStep::Format, vec![e], Vec::new(), false),
                }
            }
        }
        Review {
            reviewer: "offline".into(),
            passed: steps.len() == 3 && steps.iter().all(|s| s.passed),
            steps,
            incentive,
            reply: None,
            unreadable: None,
        }
    }

    /// The program's components after playing `actions` from `b` (or from
    /// `b` with its evaders placed at `evaders`, all free).
    fn call(
        &self,
        c: &CheckedProgram,
        b: &SampledStep,
        actions: &[Vec2],
        evaders: Option<&[Vec2]>,
    ) -> Option<Components> {
        let sc = &self.scenario;
        let (mut state, mut ev) = match evaders {
            Some(e) => (
                State::from_positions(sc, b.before.pursuers(), e).ok()?,
                Evaders::for_scenario(sc),
            ),
            None => (b.before.clone(), b.evaders.clone()),
        };
        let info = corral_core::step(sc, &mut state, &mut ev, actions).ok()?;
        c.program()
            .call(&ProgramState::of(&RewardInput {
                scenario: sc,
                state: &state,
                info: &info,
                actions,
            }))
            .ok()
    }

    /// Step 2: every component reads something this game varies, and the
    /// pursuers can move it (the module's rules, one function each).
    fn game(&self, c: &CheckedProgram) -> StepVerdict {
        let m = self.scenario.evaders();
        let probes = self.probes();
        let commands = self.commands(c, &probes);
        let evaders = self.evader_reads(c, &probes);
        let (mut notes, mut ok_notes, mut blamed) = (Vec::new(), Vec::new(), Vec::new());
        for (ci, range) in c.components().iter().enumerate() {
            let name = &range.name;
            let finding = if range.min == range.max {
                Some(constant(range))
            } else {
                ignores_commands(ci, &commands, probes.len())
                    .or_else(|| teammates_only(ci, &commands))
                    .or_else(|| ignored_evaders(ci, &evaders, m))
                    .map(Finding::Fails)
            };
            match finding {
                Some(Finding::Fails(why)) => {
                    notes.push(format!("`{name}` {why}."));
                    blamed.push(name.clone());
                }
                Some(Finding::Note(what)) => ok_notes.push(format!("`{name}` {what}.")),
                None => {}
            }
        }
        let passed = blamed.is_empty();
        if passed {
            ok_notes.insert(
                0,
                format!(
                    "every component varies in this game and responds to the pursuers' commands{}.",
                    if m > 1 {
                        ", and none that reads an evader ignores another"
                    } else {
                        ""
                    }
                ),
            );
            notes = ok_notes;
        }
        verdict(ReviewStep::Game, notes, blamed, passed)
    }

    /// The states step 2 perturbs: every `PROBES`th, and every state a
    /// capture was made from, as sparse terms speak at captures.
    fn probes(&self) -> Vec<&SampledStep> {
        let every = (self.before.len() / PROBES).max(1);
        self.before
            .iter()
            .enumerate()
            .filter(|(k, b)| k % every == 0 || b.info.captured_now != 0)
            .map(|(_, b)| b)
            .collect()
    }

    /// What changes in each component when one pursuer's command changes.
    fn commands(&self, c: &CheckedProgram, probes: &[&SampledStep]) -> CommandResponse {
        let n = self.scenario.pursuers();
        let k = c.names().len();
        let mut r = CommandResponse {
            moves: vec![false; k],
            own: vec![false; k],
            others: vec![false; k],
            per_pursuer: vec![false; k],
            nonzero: vec![0; k],
            based: 0,
        };
        let turns = [Vec2::X, Vec2::Y, -Vec2::X, -Vec2::Y, Vec2::ZERO];
        for b in probes {
            let Some(base) = self.call(c, b, &b.actions, None) else {
                continue;
            };
            r.based += 1;
            for (ci, flag) in r.per_pursuer.iter_mut().enumerate() {
                let v = &base.values[ci * n..(ci + 1) * n];
                *flag |= v.iter().any(|x| *x != v[0]);
                r.nonzero[ci] += usize::from(v.iter().any(|x| *x != 0.0));
            }
            for i in 0..n {
                for t in turns {
                    let mut actions = b.actions.clone();
                    actions[i] = t;
                    let Some(other) = self.call(c, b, &actions, None) else {
                        continue;
                    };
                    for ci in 0..k {
                        for q in 0..n {
                            if other.values[ci * n + q] != base.values[ci * n + q] {
                                r.moves[ci] = true;
                                if q == i {
                                    r.own[ci] = true;
                                } else {
                                    r.others[ci] = true;
                                }
                            }
                        }
                    }
                }
            }
        }
        r
    }

    /// Which evaders each component reads: how often nudging one evader
    /// (every evader free) changes it. Only asked with several evaders.
    fn evader_reads(&self, c: &CheckedProgram, probes: &[&SampledStep]) -> EvaderReads {
        let (n, m) = (self.scenario.pursuers(), self.scenario.evaders());
        let mut r = EvaderReads {
            reads: vec![vec![0; m]; c.names().len()],
            tried: vec![0; m],
        };
        if m <= 1 {
            return r;
        }
        for b in probes
            .iter()
            .filter(|b| !b.before.captured().contains(&true))
        {
            let Some(base) = self.call(c, b, &b.actions, Some(b.before.evaders())) else {
                continue;
            };
            for j in 0..m {
                for t in [Vec2::X, Vec2::Y, -Vec2::X, -Vec2::Y] {
                    let mut e = b.before.evaders().to_vec();
                    e[j] += t * 0.1;
                    let Some(other) = self.call(c, b, &b.actions, Some(&e)) else {
                        continue;
                    };
                    r.tried[j] += 1;
                    for (ci, reads) in r.reads.iter_mut().enumerate() {
                        let range = ci * n..(ci + 1) * n;
                        if other.values[range.clone()] != base.values[range] {
                            reads[j] += 1;
                        }
                    }
                }
            }
        }
        r
    }
}

/// How each component (by index) answered changes of one pursuer's command.
struct CommandResponse {
    /// It changed.
    moves: Vec<bool>,
    /// It changed for the pursuer whose command changed.
    own: Vec<bool>,
    /// It changed for a teammate of that pursuer.
    others: Vec<bool>,
    /// It differed between pursuers at some state.
    per_pursuer: Vec<bool>,
    /// States at which it was non-zero for some pursuer.
    nonzero: Vec<usize>,
    /// States the program could be called at.
    based: usize,
}

/// Per component, per evader: nudges of that evader that changed it
/// (`reads`), out of the nudges tried (`tried`, per evader).
struct EvaderReads {
    reads: Vec<Vec<usize>>,
    tried: Vec<usize>,
}

/// What step 2 says of one component: why it fails, or a note on why it
/// passes although it looks odd.
enum Finding {
    Fails(String),
    Note(String),
}

/// A component that is the same at every state. A non-negative one pays
/// nothing or pays for lasting; a negative one is a time cost, which a
/// capture ends.
fn constant(range: &ComponentRange) -> Finding {
    if range.min >= 0.0 {
        Finding::Fails(if range.min == 0.0 {
            "is 0 at every state of this game: it reads nothing that happens here".into()
        } else {
            format!(
                "pays {} at every step whatever the pursuers do: a constant reward pays for lasting, not for catching",
                range.min
            )
        })
    } else {
        Finding::Note(format!(
            "is a constant {} per step: a time cost, which a capture ends",
            range.min
        ))
    }
}

/// A component that speaks at most states but never answers the pursuers'
/// commands pays for what the evaders or the clock do. Event terms (a
/// penalty at the step limit) speak at few states and answer to the whole
/// episode instead, so they pass.
fn ignores_commands(ci: usize, r: &CommandResponse, probes: usize) -> Option<String> {
    (!r.moves[ci] && 2 * r.nonzero[ci] > r.based).then(|| {
        format!(
            "never changes with the pursuers' commands (tried at {probes} states): it pays for what the evaders or the clock do, which pursuers cannot learn from"
        )
    })
}

/// A per-pursuer component that answers teammates' commands but never the
/// pursuer's own reads the wrong pursuer index.
fn teammates_only(ci: usize, r: &CommandResponse) -> Option<String> {
    (r.per_pursuer[ci] && r.others[ci] && !r.own[ci]).then(|| {
        "pays each pursuer for its teammates' moves but never for its own: check the pursuer index it reads".into()
    })
}

/// A component that reads one evader (at `READS` of the nudges at least)
/// and never another pays nothing for chasing the ones it ignores.
fn ignored_evaders(ci: usize, r: &EvaderReads, m: usize) -> Option<String> {
    let (reads, tried) = (&r.reads[ci], &r.tried);
    let read: Vec<usize> = (0..m)
        .filter(|j| tried[*j] > 0 && reads[*j] as f64 >= READS * tried[*j] as f64)
        .collect();
    let ignored: Vec<usize> = (0..m).filter(|j| tried[*j] > 0 && reads[*j] == 0).collect();
    (!read.is_empty() && !ignored.is_empty()).then(|| {
        format!(
            "reads evader {} but never evader {} of this game's {m}: it pays nothing for chasing {}",
            list(&read),
            list(&ignored),
            if ignored.len() == 1 {
                "that one"
            } else {
                "those"
            }
        )
    })
}

fn list(v: &[usize]) -> String {
    v.iter()
        .map(ToString::to_string)
        .collect::<Vec<_>>()
        .join(", ")
}

fn verdict(step: ReviewStep, notes: Vec<String>, blamed: Vec<String>, passed: bool) -> StepVerdict {
    StepVerdict {
        step,
        passed,
        notes,
        blamed,
    }
}

impl Reviewer for OfflineReviewer {
    fn name(&self) -> String {
        "offline".into()
    }

    fn review(&mut self, request: &ReviewRequest<'_>) -> Result<Review> {
        Ok(self.review_program(request.program))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::run_dir::evolve::ReviewStep;
    use corral_core::EvaderKind;

    fn reviewer(scenario: &str, evader: EvaderKind, gamma: f64) -> OfflineReviewer {
        let sc = corral_trainer::scenario_file::load(scenario, Some(evader))
            .unwrap()
            .scenario;
        OfflineReviewer::new(&sc, gamma, 0).unwrap()
    }

    fn step(r: &Review, s: ReviewStep) -> &StepVerdict {
        r.steps.iter().find(|v| v.step == s).unwrap()
    }

    /// Programs that trained well pass: the paper's final 3v1 reward (every
    /// residual learner caught in 99.5% of trials or more with it,
    /// results/learners; plain MAPPO failed on it, but not by hovering: its
    /// pursuers stayed 1-2 m away, earning 25 from the formation term where
    /// the `wide` script earns 190) and the full method's committed final
    /// rewards of Table I (97.7-100% success), at MAPPO's discount and
    /// MADDPG's.
    #[test]
    fn programs_that_trained_well_pass() {
        let programs = [
            (
                "3v1",
                EvaderKind::Greedy,
                include_str!("../../../knowledge/rewards/final_3v1.rhai"),
            ),
            (
                "3v1",
                EvaderKind::Nonlinear,
                include_str!("../../../knowledge/rewards/final_3v1.rhai"),
            ),
            (
                "3v1",
                EvaderKind::Greedy,
                include_str!("../../../results/table1/figures/3v1-greedy/final-reward.rhai"),
            ),
            (
                "3v1",
                EvaderKind::Nonlinear,
                include_str!("../../../results/table1/figures/3v1-nonlinear/final-reward.rhai"),
            ),
            (
                "4v2",
                EvaderKind::Greedy,
                include_str!("../../../results/table1/figures/4v2-greedy/final-reward.rhai"),
            ),
            (
                "4v2",
                EvaderKind::Nonlinear,
                include_str!("../../../results/table1/figures/4v2-nonlinear/final-reward.rhai"),
            ),
        ];
        for gamma in [0.99, 0.9] {
            for (scenario, evader, source) in programs {
                let r = reviewer(scenario, evader, gamma).check(source);
                assert!(
                    r.passed,
                    "{scenario} {evader:?} at {gamma}: {}",
                    r.reasons()
                );
                let i = r.incentive.as_ref().unwrap();
                assert!(
                    i.scripts
                        .iter()
                        .all(|s| s.branches > 0 && s.capture > s.hold),
                    "{i:?}"
                );
            }
        }
    }

    #[test]
    fn paying_for_distance_fails_the_task() {
        let wrong = "fn reward(s) { let out = []; for i in 0..s.n_pursuers { out.push(s.distance(i, 0)); } #{ distance: out, capture: 10.0 * s.captures_now } }";
        let r = reviewer("3v1", EvaderKind::Greedy, 0.99).check(wrong);
        assert!(!r.passed);
        assert!(step(&r, ReviewStep::Game).passed, "{}", r.reasons());
        let task = step(&r, ReviewStep::Task);
        assert!(!task.passed);
        assert_eq!(task.blamed, ["distance"]);
        assert!(
            task.notes[0].contains("hovering pays more than catching"),
            "{:?}",
            task.notes
        );
    }

    #[test]
    fn the_game_step_names_what_a_component_ignores() {
        let r = reviewer("3v1", EvaderKind::Greedy, 0.99);
        // A constant paid every step.
        let v = r.check("fn reward(s) { #{ distance: s.closings(0), alive: 0.5 } }");
        let game = step(&v, ReviewStep::Game);
        assert!(!game.passed && game.blamed == ["alive"], "{game:?}");
        assert!(
            game.notes[0].contains("pays 0.5 at every step"),
            "{:?}",
            game.notes
        );
        assert_eq!(
            v.steps.len(),
            2,
            "the task is not tested after a failed step"
        );
        // A constant cost is a time penalty and passes; so does a term
        // speaking only at the step limit.
        let v = r.check("fn reward(s) { #{ distance: s.closings(0), capture: 10.0 * s.captures_now, time: -0.1, late: if s.done && s.captures_now == 0 { -2.0 } else { 0.0 } } }");
        assert!(step(&v, ReviewStep::Game).passed, "{}", v.reasons());
        // A term the pursuers cannot move, and one paying pursuer i for
        // the next one's move.
        let v = r.check("fn reward(s) { let out = []; for i in 0..s.n_pursuers { out.push(s.closing((i + 1) % s.n_pursuers, 0)); } #{ evader: s.evader(0).x, echo: out, capture: 10.0 * s.captures_now } }");
        let game = step(&v, ReviewStep::Game);
        assert_eq!(game.blamed, ["echo", "evader"], "{game:?}");
        // The paper's 3v1 reward in 4v2 reads evader 0 only.
        let v = reviewer("4v2", EvaderKind::Greedy, 0.99)
            .check(include_str!("../../../knowledge/rewards/final_3v1.rhai"));
        let game = step(&v, ReviewStep::Game);
        assert_eq!(game.blamed, ["distance", "surround"], "{game:?}");
        assert!(game.notes[0].contains("never evader 1"), "{:?}", game.notes);
        // A program that breaks only where no contract check looks (standing
        // still: the sampled pursuers always move) fails step 1 there.
        let v = r.check("fn reward(s) { let x = s.closing(0, 0); if s.step > 5 && s.action(0).x == 0.0 && s.action(0).y == 0.0 { x = 0.0 / 0.0; } #{ distance: s.closings(0), capture: 10.0 * s.captures_now, odd: x } }");
        assert!(!v.passed && !v.steps[0].passed, "{}", v.reasons());
        assert!(
            v.steps[0].notes[0].contains("`still` script"),
            "{:?}",
            v.steps[0].notes
        );
        // A compile error fails step 1 and stops there.
        let v = r.check("fn reward(s) { #{ a: s.closings(0) +, } }");
        assert!(!v.passed && v.steps.len() == 1 && !v.steps[0].passed);
    }
}
