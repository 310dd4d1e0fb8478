//! A pursuer team as the firmware will fly it: an actor file exported by the
//! trainer, written to disk, read back as bytes, parsed in place and driving
//! every pursuer through whole games of the core; and the host demo's greedy
//! baseline against the core played directly.

use corral_core::{
    Activation, Actor, BasePolicy, EvaderKind, Game, Init, MAX_PURSUERS, ObservationLayout, Rng,
    Scenario, ScenarioParams, Vec2,
};
use corral_evolve::demo;
use corral_trainer::export::actor_bytes;
use corral_trainer::nn::Mlp;

/// An untrained (random) actor written by the trainer's exporter.
fn random_actor_file(sc: &Scenario, dir: &std::path::Path) -> std::path::PathBuf {
    let sizes = [ObservationLayout::for_scenario(sc).len(), 32, 2];
    let mut net = Mlp::new(
        &sizes,
        &[Activation::Relu, Activation::Tanh],
        &mut Rng::new(17),
    );
    for p in &mut net.params {
        *p *= 20.0; // far from the near-zero init, so the pursuers really move
    }
    let path = dir.join("actor.bin");
    std::fs::write(
        &path,
        actor_bytes(&net, sc, None, BasePolicy::None, Init::Scratch, 42).unwrap(),
    )
    .unwrap();
    path
}

#[test]
fn an_actor_file_flies_whole_games() {
    let sc = Scenario::new(&ScenarioParams::new(3, 1, EvaderKind::Nonlinear), &[]).unwrap();
    let dir = std::env::temp_dir().join(format!("corral-test-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let bytes = std::fs::read(random_actor_file(&sc, &dir)).unwrap();
    std::fs::remove_dir_all(&dir).unwrap();
    let actor = Actor::parse(&bytes).unwrap();
    actor.check_scenario(&sc).unwrap();
    assert_eq!(actor.meta().run_id, 42);

    let mut obs = vec![0.0; actor.observation_len()];
    let mut scratch = vec![0.0; actor.scratch_len()];
    let mut play = |seed| {
        let mut game = Game::new(&sc, seed).unwrap();
        let mut actions = [Vec2::ZERO; MAX_PURSUERS];
        let mut trace = Vec::new();
        while !game.state().done() {
            for (i, a) in actions[..3].iter_mut().enumerate() {
                game.observe(i, &mut obs).unwrap();
                *a = actor.act(&obs, &mut scratch).unwrap();
            }
            game.step(&actions[..3]).unwrap();
            trace.push(game.state().clone());
        }
        trace
    };
    for seed in 0..20 {
        let trace = play(seed);
        assert!(!trace.is_empty() && trace.len() <= 50);
        assert_eq!(trace, play(seed), "seed {seed} is not reproducible");
        // The actor really steers: pursuers move.
        let first = &trace[0];
        assert!(
            first
                .pursuers()
                .iter()
                .zip(first.prev_pursuers())
                .any(|(a, b)| a != b)
        );
    }
}

#[test]
fn the_demo_summary_is_the_core_played_directly() {
    let sc = Scenario::new(&ScenarioParams::new(4, 2, EvaderKind::Greedy), &[]).unwrap();
    let summary = demo::tally(&sc, 100, 100).unwrap();
    let mut successes = 0;
    let mut steps = 0;
    for seed in 100..200 {
        let outcome = demo::play(&sc, seed, |_| {}).unwrap();
        if outcome.success {
            successes += 1;
            steps += outcome.steps;
        }
    }
    assert_eq!(summary.successes, successes);
    assert!((summary.mean_capture_steps - steps as f64 / successes as f64).abs() < 1e-12);
    assert!(
        summary.successes > 80,
        "greedy pursuit should usually capture: {summary:?}"
    );
}
