//! The one rollout: it plays what the core plays when driven by hand, shows
//! an observer every step (observations only when asked for), and the
//! evaluation's trials are what it plays.

use anyhow::{Result, bail};
use corral_core::{
    Actor, EvaderKind, Game, GreedyPursuit, ObservationLayout, Scenario, ScenarioParams, State,
    StepInfo, Vec2, observe,
};
use corral_trainer::sim::eval::{EVAL_SEED, trial, trial_observed};
use corral_trainer::sim::rollout::{Observer, Step, play};
use corral_trainer::sim::rollout::{Pilot, Policy};

fn trained() -> Vec<u8> {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../firmware/actors/3v1-greedy.crla"
    );
    std::fs::read(path).unwrap()
}

fn scenario(n: usize, m: usize) -> Scenario {
    Scenario::new(&ScenarioParams::new(n, m, EvaderKind::Greedy), &[]).unwrap()
}

/// What one step looked like.
#[derive(Clone, Debug, PartialEq)]
struct Seen {
    state: State,
    info: StepInfo,
    actions: Vec<Vec2>,
    observations: Vec<f32>,
}

/// Keeps everything, asking for observations when `OBS`.
#[derive(Default)]
struct Keep<const OBS: bool> {
    start: Vec<State>,
    steps: Vec<Seen>,
}

impl<const OBS: bool> Observer for Keep<OBS> {
    const OBSERVATIONS: bool = OBS;

    fn reset(&mut self, game: &Game<'_>) -> Result<()> {
        self.start.push(game.state().clone());
        Ok(())
    }

    fn step(&mut self, step: &Step<'_>) -> Result<()> {
        self.steps.push(Seen {
            state: step.game.state().clone(),
            info: *step.info,
            actions: step.actions.to_vec(),
            observations: step.observations.to_vec(),
        });
        Ok(())
    }
}

/// The episode played by hand on the core: every step's observations (all
/// pursuers, before acting), actions, info and state.
fn by_hand(sc: &Scenario, actors: &[Actor<'_>], seed: u64) -> (State, Vec<Seen>) {
    let n = sc.pursuers();
    let len = ObservationLayout::for_scenario(sc).len();
    let mut game = Game::new(sc, seed).unwrap();
    let start = game.state().clone();
    let mut scratch = vec![0.0; 256];
    let mut seen = Vec::new();
    while !game.state().done() {
        let mut obs = vec![0.0; n * len];
        for (i, o) in obs.chunks_exact_mut(len).enumerate() {
            observe(sc, game.state(), i, o).unwrap();
        }
        let mut actions = vec![Vec2::ZERO; n];
        if actors.is_empty() {
            GreedyPursuit::default()
                .act(sc, game.state(), &mut actions)
                .unwrap();
        } else {
            for (i, a) in actions.iter_mut().enumerate() {
                let actor = &actors[if actors.len() == 1 { 0 } else { i }];
                *a = actor
                    .act(&obs[i * len..(i + 1) * len], &mut scratch)
                    .unwrap();
            }
        }
        let info = game.step(&actions).unwrap();
        seen.push(Seen {
            state: game.state().clone(),
            info,
            actions,
            observations: obs,
        });
    }
    (start, seen)
}

#[test]
fn greedy_rollouts_are_the_core_played_by_hand() {
    for (n, m) in [(3, 1), (4, 2)] {
        let sc = scenario(n, m);
        for seed in [0, 7, EVAL_SEED] {
            let (start, want) = by_hand(&sc, &[], seed);
            let mut keep = Keep::<true>::default();
            let end = play(&sc, Policy::Greedy, seed, &mut keep).unwrap();
            assert_eq!(keep.start, vec![start]);
            assert_eq!(keep.steps, want, "{n}v{m} seed {seed}");
            assert_eq!(&end, &want.last().unwrap().state);
            assert_eq!(end.step(), want.len());
        }
    }
}

#[test]
fn actor_rollouts_are_the_core_played_by_hand() {
    let blob = trained();
    let actor = Actor::parse(&blob).unwrap();
    let sc = Scenario::new(&actor.meta().scenario_params(), &[]).unwrap();
    let team = vec![actor; sc.pursuers()];
    for actors in [&team[..1], &team[..]] {
        for seed in [1, EVAL_SEED + 5] {
            let (_, want) = by_hand(&sc, actors, seed);
            let mut keep = Keep::<true>::default();
            play(&sc, Policy::Actors(actors), seed, &mut keep).unwrap();
            assert_eq!(keep.steps, want, "seed {seed}");
        }
    }
}

#[test]
fn observations_are_only_made_when_asked_for() {
    let blob = trained();
    let actor = Actor::parse(&blob).unwrap();
    let sc = Scenario::new(&actor.meta().scenario_params(), &[]).unwrap();
    for policy in [Policy::Greedy, Policy::Actors(&[actor])] {
        let (mut quiet, mut asking) = (Keep::<false>::default(), Keep::<true>::default());
        play(&sc, policy, 3, &mut quiet).unwrap();
        play(&sc, policy, 3, &mut asking).unwrap();
        assert!(quiet.steps.iter().all(|s| s.observations.is_empty()));
        let len = ObservationLayout::for_scenario(&sc).len();
        assert!(
            asking
                .steps
                .iter()
                .all(|s| s.observations.len() == sc.pursuers() * len)
        );
        // Asking changes nothing else.
        for s in &mut asking.steps {
            s.observations.clear();
        }
        assert_eq!(quiet.steps, asking.steps);
    }
}

/// Greedy pursuit as a `Pilot`: the same episodes as `Policy::Greedy`.
struct Greedy;

impl Pilot for Greedy {
    fn act(&self, scenario: &Scenario, state: &State, actions: &mut [Vec2]) -> Result<()> {
        Ok(GreedyPursuit::default().act(scenario, state, actions)?)
    }
}

#[test]
fn trials_count_what_the_rollout_played() {
    let sc = scenario(4, 2);
    for seed in 0..20 {
        let mut keep = Keep::<false>::default();
        let t = trial_observed(&sc, Policy::Greedy, seed, &mut keep).unwrap();
        assert_eq!(t, trial(&sc, Policy::Greedy, seed).unwrap());
        assert_eq!(t, trial(&sc, Policy::Pilot(&Greedy), seed).unwrap());
        let last = &keep.steps.last().unwrap().state;
        assert_eq!((t.steps, t.success), (keep.steps.len(), last.success()));
        let contacts: u32 = keep
            .steps
            .iter()
            .map(|s| s.info.teammate_contact.count_ones())
            .sum();
        assert_eq!(t.contacts, contacts as usize);
        assert!(t.bunched_steps <= t.steps);
    }
}

/// Fails at step `at`.
struct FailAt(usize);

impl Observer for FailAt {
    fn step(&mut self, step: &Step<'_>) -> Result<()> {
        if step.game.state().step() == self.0 {
            bail!("stop here");
        }
        Ok(())
    }
}

#[test]
fn an_observer_error_ends_the_episode() {
    let sc = scenario(3, 1);
    let e = play(&sc, Policy::Greedy, 0, &mut FailAt(2)).unwrap_err();
    assert_eq!(e.to_string(), "stop here");
    let e = trial_observed(&sc, Policy::Greedy, 0, &mut FailAt(1)).unwrap_err();
    assert_eq!(e.to_string(), "stop here");
}
