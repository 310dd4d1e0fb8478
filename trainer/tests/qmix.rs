//! The QMIX baseline end to end: it learns, it is deterministic, it refuses
//! bad settings by name, and its policy runs in the evaluation harness.
//! (Mixing monotonicity and the loss gradient are unit tests in `qmix.rs`,
//! where the mixer is visible.)

use corral_core::{EvaderKind, Scenario, ScenarioParams};
use corral_trainer::learn::qmix::{QmixConfig, QmixPolicy, train_qmix};
use corral_trainer::reward::Reward;
use corral_trainer::reward::expert::ExpertReward;
use corral_trainer::reward::program::{CheckedProgram, Limits, sample_states};
use corral_trainer::sim::eval::{EVAL_SEED, evaluate};
use corral_trainer::sim::rollout::Policy;

// `small_config` there is for MADDPG runs; this file only needs `Collect`.
#[allow(dead_code)]
mod common;
use common::Collect;

fn scenario(pursuers: usize) -> Scenario {
    Scenario::new(&ScenarioParams::new(pursuers, 1, EvaderKind::Greedy), &[]).unwrap()
}

/// A run small enough for a debug-build test.
fn small(seed: u64, env_steps: u64) -> QmixConfig {
    QmixConfig {
        seed,
        env_steps,
        envs: 8,
        warmup: 1_000,
        update_every: 8,
        hidden: 32,
        batch: 64,
        epsilon_steps: env_steps / 2,
        target_update_every: 100,
        lr: 1e-3,
        ..QmixConfig::default()
    }
}

fn run(sc: &Scenario, cfg: &QmixConfig) -> (QmixPolicy, Collect) {
    let mut rec = Collect::default();
    let policy = train_qmix(sc, &mut ExpertReward::default(), cfg, &mut rec).unwrap();
    (policy, rec)
}

#[test]
fn qmix_learns_to_capture_where_its_untrained_self_cannot() {
    let sc = scenario(2);
    let cfg = small(1, 50_000);
    let (trained, rec) = run(&sc, &cfg);
    // No update happens before the warm-up: the initial networks.
    let (untrained, _) = run(
        &sc,
        &QmixConfig {
            env_steps: 8,
            ..cfg
        },
    );
    let eval =
        |p: &QmixPolicy| evaluate(&sc, Policy::Pilot(p), 300, EVAL_SEED, 2, &|_| {}).unwrap();
    let (before, after) = (eval(&untrained), eval(&trained));
    eprintln!(
        "untrained {:.3} ({:.1} steps), trained {:.3} ({:.1} steps), last progress {:?}",
        before.success_rate,
        before.mean_capture_steps,
        after.success_rate,
        after.mean_capture_steps,
        rec.progress.last()
    );
    assert!(
        after.success_rate >= 0.6 && after.success_rate >= before.success_rate + 0.5,
        "trained {} vs untrained {}",
        after.success_rate,
        before.success_rate
    );
}

#[test]
fn training_is_deterministic_and_records_everything() {
    let sc = scenario(3);
    let cfg = small(4, 3_000);
    let (a, rec) = run(&sc, &cfg);
    let (b, _) = run(&sc, &cfg);
    let (c, _) = run(&sc, &QmixConfig { seed: 5, ..cfg });
    assert_eq!(a, b, "same seed and settings must give the same policy");
    assert_ne!(a, c);
    assert_eq!(a.agent().inputs(), 11 + 3, "observation and one-hot id");
    assert_eq!(a.agent().outputs(), 17, "stop and 16 headings");
    assert!(!rec.episodes.is_empty());
    for e in &rec.episodes {
        assert!(e.steps >= 1 && e.steps <= 50);
        assert_eq!(e.returns.len(), 3);
        assert_eq!(e.components.len(), 3);
    }
    let last = rec.progress.last().unwrap();
    assert_eq!(last.env_steps, 3_000);
    assert!(last.updates > 0 && last.losses.critic.is_finite());
    assert!((last.noise - 0.05).abs() < 1e-6, "epsilon reached its end");
    let one = evaluate(&sc, Policy::Pilot(&a), 40, EVAL_SEED, 1, &|_| {}).unwrap();
    let two = evaluate(&sc, Policy::Pilot(&a), 40, EVAL_SEED, 2, &|_| {}).unwrap();
    assert_eq!(one, two, "the greedy policy is deterministic");
}

#[test]
fn unusable_settings_are_refused_by_name() {
    let sc = scenario(2);
    type Change = fn(&mut QmixConfig);
    let bad: [(Change, &str); 11] = [
        (|c| c.envs = 0, "`envs`"),
        (|c| c.headings = 0, "`headings`"),
        (|c| c.headings = 65, "`headings`"),
        (|c| c.gamma = 1.5, "`gamma`"),
        (|c| c.lr = f32::NAN, "`lr`"),
        (|c| c.replay = 10, "`batch`"),
        (|c| c.epsilon_end = -0.1, "`epsilon_end`"),
        (|c| c.target_update_every = 0, "`target_update_every`"),
        (|c| c.grad_clip = 0.0, "`grad_clip`"),
        (|c| c.embed = 0, "`embed`"),
        (
            |c| (c.checkpoint_every, c.checkpoint_trials) = (50, 0),
            "`checkpoint_trials`",
        ),
    ];
    for (change, field) in bad {
        let mut cfg = small(0, 100);
        change(&mut cfg);
        let err = train_qmix(
            &sc,
            &mut ExpertReward::default(),
            &cfg,
            &mut Collect::default(),
        )
        .err()
        .unwrap();
        assert!(err.to_string().contains(field), "{field}: {err}");
    }
    assert!(QmixConfig::default().validate().is_ok());
    // Settings files spell every field; unknown ones are errors.
    let cfg: QmixConfig = toml::from_str("headings = 8\ngamma = 0.9").unwrap();
    assert_eq!((cfg.headings, cfg.gamma, cfg.embed), (8, 0.9, 32));
    assert!(toml::from_str::<QmixConfig>("heading = 8").is_err());
}

#[test]
fn a_policy_only_flies_the_team_it_was_trained_for() {
    let (policy, _) = run(&scenario(2), &small(0, 8));
    let err = evaluate(&scenario(3), Policy::Pilot(&policy), 5, 0, 1, &|_| {}).unwrap_err();
    assert!(err.to_string().contains("trained for 2v1"), "{err:#}");
}

#[test]
fn the_apollonius_reward_charges_for_the_dominance_area() {
    let source = include_str!("../../knowledge/rewards/apollonius.rhai");
    // What `corral reward check` runs, on both table sizes.
    for (n, m) in [(3, 1), (4, 2)] {
        let sc = Scenario::new(&ScenarioParams::new(n, m, EvaderKind::Greedy), &[]).unwrap();
        let states = sample_states(&sc, 6, 1).unwrap();
        let checked = CheckedProgram::check(source, Limits::default(), &states).unwrap();
        let area = &checked.components()[0];
        assert!(area.min < 0.0 && area.max <= 0.0, "{n}v{m} area: {area:?}");
    }
    let sc = scenario(3);
    let mut reward = CheckedProgram::for_scenario(source, &sc, Limits::default())
        .unwrap()
        .reward();
    assert_eq!(reward.components(), ["area", "capture", "time"]);
    let mut rec = Collect::default();
    train_qmix(&sc, &mut reward, &small(0, 400), &mut rec).unwrap();
    let area = rec.episodes.iter().map(|e| e.components[0]).sum::<f32>();
    assert!(area < 0.0, "free evaders have an area to pay for: {area}");
}
