//! The trainer's pieces: gradients against finite differences, optimiser and
//! target-update invariants, the replay buffer, parity with the core's
//! inference, determinism, and a short training run.

use corral_core::{
    Activation, Actor, BasePolicy, EvaderKind, Init, Rng, Scenario, ScenarioParams, State,
    StepInfo, Vec2,
};
use corral_trainer::export::actor_bytes;
use corral_trainer::learn::replay::{Replay, Transitions};
use corral_trainer::learn::run::CHECKPOINT_SEED;
use corral_trainer::learn::train::{Learner, TrainConfig, train};
use corral_trainer::nn::{Adam, Mlp, Tape, clip_grad_norm, soft_update};
use corral_trainer::reward::expert::ExpertReward;
use corral_trainer::reward::{Reward, RewardInput};
use corral_trainer::sim::eval::{EVAL_SEED, evaluate};
use corral_trainer::sim::rollout::Policy;

mod common;
use common::Collect;

fn loss(net: &Mlp, x: &[f32], batch: usize, w: &[f32]) -> f64 {
    let mut tape = Tape::default();
    let y = net.forward(x, batch, &mut tape);
    y.iter()
        .zip(w)
        .map(|(a, b)| f64::from(*a) * f64::from(*b))
        .sum()
}

#[test]
fn gradients_match_finite_differences() {
    let mut rng = Rng::new(1);
    for acts in [
        [Activation::Relu, Activation::Tanh],
        [Activation::Tanh, Activation::Identity],
    ] {
        let net = Mlp::new(&[5, 7, 3], &acts, &mut rng);
        // A larger last layer than the default init, so gradients are not tiny.
        let mut net = net;
        let (w, _) = net.layer_offsets(1);
        for p in &mut net.params[w..] {
            *p = rng.range(-0.5, 0.5);
        }
        let batch = 4;
        let x: Vec<f32> = (0..batch * 5).map(|_| rng.range(-1.0, 1.0)).collect();
        let wts: Vec<f32> = (0..batch * 3).map(|_| rng.range(-1.0, 1.0)).collect();
        let mut tape = Tape::default();
        net.forward(&x, batch, &mut tape);
        let mut grads = vec![0.0; net.params.len()];
        let mut gx = vec![0.0; x.len()];
        net.backward(&x, batch, &mut tape, &wts, Some(&mut grads), Some(&mut gx));
        let h = 1e-3f32;
        for (k, g) in grads.iter().enumerate() {
            let mut plus = net.clone();
            plus.params[k] += h;
            let mut minus = net.clone();
            minus.params[k] -= h;
            let fd = (loss(&plus, &x, batch, &wts) - loss(&minus, &x, batch, &wts))
                / (2.0 * f64::from(h));
            let g = f64::from(*g);
            assert!(
                (fd - g).abs() <= 2e-3 + 2e-2 * g.abs(),
                "param {k}: {g} vs {fd} ({acts:?})"
            );
        }
        for k in 0..x.len() {
            let mut xp = x.clone();
            xp[k] += h;
            let mut xm = x.clone();
            xm[k] -= h;
            let fd = (loss(&net, &xp, batch, &wts) - loss(&net, &xm, batch, &wts))
                / (2.0 * f64::from(h));
            assert!(
                (fd - f64::from(gx[k])).abs() <= 2e-3 + 2e-2 * fd.abs(),
                "input {k}"
            );
        }
        // A second pass overwrites whatever the buffer held.
        let mut again = vec![f32::NAN; grads.len()];
        net.forward(&x, batch, &mut tape);
        net.backward(&x, batch, &mut tape, &wts, Some(&mut again), None);
        assert_eq!(again, grads);
    }
}

#[test]
fn adam_soft_update_and_clipping() {
    let mut p = vec![1.0f32, -2.0];
    let mut adam = Adam::new(2, 0.1);
    adam.step(&mut p, &[0.5, -4.0]);
    // First Adam step moves each parameter by lr against the gradient's sign.
    assert!(
        (p[0] - 0.9).abs() < 1e-6 && (p[1] + 1.9).abs() < 1e-6,
        "{p:?}"
    );
    let mut target = vec![0.0f32; 3];
    let source = [1.0f32, 2.0, 3.0];
    soft_update(&mut target, &source, 0.0);
    assert_eq!(target, [0.0; 3]);
    soft_update(&mut target, &source, 0.25);
    assert_eq!(target, [0.25, 0.5, 0.75]);
    soft_update(&mut target, &source, 1.0);
    assert_eq!(target, source);
    let mut g = vec![3.0f32, 4.0];
    assert_eq!(clip_grad_norm(&mut g, 0.5), 5.0);
    assert!((g[0] - 0.3).abs() < 1e-6 && (g[1] - 0.4).abs() < 1e-6);
    let mut small = vec![0.1f32, 0.1];
    clip_grad_norm(&mut small, 0.5);
    assert_eq!(small, [0.1, 0.1]);
}

#[test]
fn replay_keeps_the_newest_and_samples_whole_transitions() {
    let mut r = Replay::new(5, 2, 3);
    for t in 0..8u32 {
        let v = t as f32;
        r.push(
            &[v; 6],
            &[v; 4],
            &[v; 2],
            &[v + 0.5; 6],
            t.is_multiple_of(2),
        );
    }
    assert_eq!(r.len(), 5);
    let mut out = Transitions::default();
    r.sample(200, &mut Rng::new(3), &mut out);
    let mut seen = std::collections::BTreeSet::new();
    for b in 0..200 {
        let v = out.obs[b * 6];
        assert!(
            (3.0..=7.0).contains(&v),
            "an overwritten transition came back: {v}"
        );
        assert!(out.obs[b * 6..(b + 1) * 6].iter().all(|x| *x == v));
        assert!(out.actions[b * 4..(b + 1) * 4].iter().all(|x| *x == v));
        assert!(out.rewards[b * 2..(b + 1) * 2].iter().all(|x| *x == v));
        assert!(
            out.next_obs[b * 6..(b + 1) * 6]
                .iter()
                .all(|x| *x == v + 0.5)
        );
        assert_eq!(
            out.terminal[b],
            if (v as u32).is_multiple_of(2) {
                1.0
            } else {
                0.0
            }
        );
        seen.insert(v as u32);
    }
    assert_eq!(seen.len(), 5, "every stored transition is sampled");
}

#[test]
fn trainer_and_core_agree_on_exported_actors() {
    let sc = Scenario::new(&ScenarioParams::new(3, 1, EvaderKind::Greedy), &[]).unwrap();
    let mut rng = Rng::new(9);
    let mut net = Mlp::new(
        &[11, 64, 64, 2],
        &[Activation::Relu, Activation::Relu, Activation::Tanh],
        &mut rng,
    );
    for p in &mut net.params {
        *p *= 3.0; // away from the near-zero init, so tanh is not linear
    }
    let blob = actor_bytes(&net, &sc, None, BasePolicy::None, Init::Scratch, 5).unwrap();
    let actor = Actor::parse(&blob).unwrap();
    let mut scratch = vec![0.0; actor.scratch_len()];
    let batch = 1000;
    let x: Vec<f32> = (0..batch * 11).map(|_| rng.range(-2.0, 2.0)).collect();
    let mut tape = Tape::default();
    let y = net.forward(&x, batch, &mut tape).to_vec();
    let mut worst = 0.0f32;
    for b in 0..batch {
        let core = actor
            .forward(&x[b * 11..(b + 1) * 11], &mut scratch)
            .unwrap();
        for k in 0..2 {
            worst = worst.max((core[k] - y[b * 2 + k]).abs());
        }
    }
    // Only the summation order differs (sgemm blocks, the core sums in order).
    assert!(worst < 1e-5, "worst difference {worst}");
}

#[test]
fn expert_reward_pays_for_closing_and_capturing() {
    let mut p = ScenarioParams::new(2, 1, EvaderKind::Greedy);
    p.evader_speed = 0.0;
    let sc = Scenario::new(&p, &[]).unwrap();
    let mut state = State::from_positions(
        &sc,
        &[Vec2::new(-0.5, 0.0), Vec2::new(0.8, 0.8)],
        &[Vec2::new(0.5, 0.0)],
    )
    .unwrap();
    let mut ev = corral_core::Evaders::for_scenario(&sc);
    let actions = [Vec2::X, Vec2::ONE.normalize()];
    let info = corral_core::step(&sc, &mut state, &mut ev, &actions).unwrap();
    let mut r = ExpertReward::default();
    let mut v = vec![0.0; 3 * 2];
    r.evaluate(
        &RewardInput {
            scenario: &sc,
            state: &state,
            info: &info,
            actions: &actions,
        },
        &mut v,
    )
    .unwrap();
    assert_eq!(r.components(), ["distance", "capture", "time"]);
    assert!(
        (v[0] - 1.0).abs() < 1e-4,
        "straight at the evader: {}",
        v[0]
    );
    assert!(v[1] < -0.3, "running away costs: {}", v[1]);
    assert_eq!(&v[2..4], &[0.0, 0.0]);
    // A capture pays both pursuers.
    let mut state = State::from_positions(
        &sc,
        &[Vec2::new(0.4, 0.0), Vec2::new(0.8, 0.8)],
        &[Vec2::new(0.5, 0.0)],
    )
    .unwrap();
    let info: StepInfo = corral_core::step(&sc, &mut state, &mut ev, &[Vec2::ZERO; 2]).unwrap();
    r.evaluate(
        &RewardInput {
            scenario: &sc,
            state: &state,
            info: &info,
            actions: &[Vec2::ZERO; 2],
        },
        &mut v,
    )
    .unwrap();
    assert_eq!(&v[2..4], &[2.0, 2.0]);
}

fn small_config(seed: u64) -> TrainConfig {
    common::small_config(seed, 20_000)
}

#[test]
fn training_is_deterministic_and_records_everything() {
    let sc = Scenario::new(&ScenarioParams::new(3, 1, EvaderKind::Greedy), &[]).unwrap();
    let run = |seed| {
        let mut rec = Collect::default();
        let learner = train(
            &sc,
            &mut ExpertReward::default(),
            &small_config(seed),
            &mut rec,
        )
        .unwrap();
        (
            actor_bytes(
                learner.actor(0),
                &sc,
                None,
                BasePolicy::None,
                Init::Scratch,
                seed,
            )
            .unwrap(),
            rec,
        )
    };
    let (a, rec) = run(4);
    let (b, _) = run(4);
    let (c, _) = run(5);
    assert_eq!(a, b, "same seed and config must give the same actor");
    assert_ne!(a, c);
    assert!(!rec.episodes.is_empty() && !rec.progress.is_empty());
    for e in &rec.episodes {
        assert!(e.steps >= 1 && e.steps <= 50);
        assert_eq!(e.returns.len(), 3);
        assert_eq!(e.components.len(), 3);
        assert_eq!(e.success, e.captures == 1);
    }
    let last = rec.progress.last().unwrap();
    assert!(last.updates > 0 && last.losses.critic.is_finite() && last.losses.actor.is_finite());
    // The trained actor runs in the core and the evaluation harness.
    let actor = Actor::parse(&a).unwrap();
    let r = evaluate(&sc, Policy::Actors(&[actor]), 50, 0, 2, &|_| {}).unwrap();
    assert_eq!(r.trials, 50);
}

#[test]
fn training_returns_the_best_checkpoint() {
    let sc = Scenario::new(&ScenarioParams::new(3, 1, EvaderKind::Greedy), &[]).unwrap();
    let mut cfg = small_config(2);
    cfg.checkpoint_every = 4_000;
    cfg.checkpoint_trials = 40;
    let mut rec = Collect::default();
    let learner = train(&sc, &mut ExpertReward::default(), &cfg, &mut rec).unwrap();
    // One every 4,000 transitions, the last at the end.
    assert_eq!(rec.checkpoints.len(), 5);
    assert_eq!(rec.checkpoints.last().unwrap().env_steps, 20_000);
    let mut lowest = f64::INFINITY;
    for c in &rec.checkpoints {
        assert!((0.0..=1.0).contains(&c.success_rate));
        assert!(c.steps_all > 0.0 && c.steps_all <= 50.0);
        assert_eq!(c.best, c.steps_all < lowest, "{:?}", rec.checkpoints);
        lowest = lowest.min(c.steps_all);
    }
    // The returned actor plays the checkpoint trials as the best one did.
    let blob = actor_bytes(
        learner.actor(0),
        &sc,
        None,
        BasePolicy::None,
        Init::Scratch,
        0,
    )
    .unwrap();
    let actor = Actor::parse(&blob).unwrap();
    let r = evaluate(
        &sc,
        Policy::Actors(&[actor]),
        40,
        CHECKPOINT_SEED,
        1,
        &|_| {},
    )
    .unwrap();
    let all = r.steps_all(50);
    assert!((all - lowest).abs() < 1e-9, "{all} against {lowest}");
}

#[test]
fn evaluation_does_not_depend_on_threads_and_checks_actors() {
    let sc = Scenario::new(&ScenarioParams::new(4, 2, EvaderKind::Nonlinear), &[]).unwrap();
    let one = evaluate(&sc, Policy::Greedy, 300, 7, 1, &|_| {}).unwrap();
    let two = evaluate(&sc, Policy::Greedy, 300, 7, 2, &|_| {}).unwrap();
    assert_eq!(one, two);
    assert!(one.success_rate > 0.9);
    let sc3 = Scenario::new(&ScenarioParams::new(3, 1, EvaderKind::Greedy), &[]).unwrap();
    let mut rng = Rng::new(1);
    let net = Mlp::new(&[11, 8, 2], &[Activation::Relu, Activation::Tanh], &mut rng);
    let blob = actor_bytes(&net, &sc3, None, BasePolicy::None, Init::Scratch, 0).unwrap();
    let actor = Actor::parse(&blob).unwrap();
    let err = evaluate(&sc, Policy::Actors(&[actor]), 10, 0, 1, &|_| {}).unwrap_err();
    assert!(
        format!("{err:#}").contains("cannot run in a 4v2"),
        "{err:#}"
    );
}

#[test]
fn unusable_settings_are_refused_by_name() {
    let sc = Scenario::new(&ScenarioParams::new(3, 1, EvaderKind::Greedy), &[]).unwrap();
    type Change = fn(&mut TrainConfig);
    let bad: [(Change, &str); 7] = [
        (|c| c.update_every = 0, "`update_every`"),
        (|c| c.maddpg.gamma = 1.5, "`maddpg.gamma`"),
        (|c| c.maddpg.replay = 10, "`maddpg.batch`"),
        (|c| c.mappo.clip = 0.0, "`mappo.clip`"),
        (|c| c.mappo.minibatches = 0, "`mappo.minibatches`"),
        (|c| c.maddpg.anchor = f32::NAN, "`maddpg.anchor`"),
        // A MAPPO run shorter than one rollout would never update.
        (
            |c| {
                c.algo = Learner::Mappo;
                c.env_steps = 3_000;
            },
            "`env_steps`: must hold at least one MAPPO rollout",
        ),
    ];
    for (change, field) in bad {
        let mut cfg = small_config(0);
        change(&mut cfg);
        let mut log = Collect::default();
        let err = train(&sc, &mut ExpertReward::default(), &cfg, &mut log).err();
        assert!(err.unwrap().to_string().contains(field), "{field}");
    }
    assert!(small_config(0).validate().is_ok());
    assert!(evaluate(&sc, Policy::Greedy, 0, 0, 1, &|_| {}).is_err());
}

#[test]
fn residual_training_corrects_greedy_pursuit_from_the_start() {
    let sc = Scenario::new(&ScenarioParams::new(3, 1, EvaderKind::Greedy), &[]).unwrap();
    let mut cfg = small_config(3);
    cfg.base = Some(BasePolicy::Greedy);
    cfg.checkpoint_every = 10_000;
    cfg.checkpoint_trials = 100;
    let mut rec = Collect::default();
    let learner = train(&sc, &mut ExpertReward::default(), &cfg, &mut rec).unwrap();
    let blob = actor_bytes(
        learner.actor(0),
        &sc,
        None,
        BasePolicy::Greedy,
        Init::Scratch,
        0,
    )
    .unwrap();
    let actor = Actor::parse(&blob).unwrap();
    assert_eq!(actor.meta().base, BasePolicy::Greedy);
    // After 20,000 transitions the residual policy still captures nearly
    // always, as greedy pursuit does (100%).
    let r = evaluate(&sc, Policy::Actors(&[actor]), 200, EVAL_SEED, 1, &|_| {}).unwrap();
    assert!(r.success_rate >= 0.95, "{r:?}");
    // Checkpoints played the residual policy: the returned actor, with its
    // base, plays the checkpoint trials as the best checkpoint did.
    let best = rec
        .checkpoints
        .iter()
        .map(|c| c.steps_all)
        .fold(f64::INFINITY, f64::min);
    let again = evaluate(
        &sc,
        Policy::Actors(&[actor]),
        100,
        CHECKPOINT_SEED,
        1,
        &|_| {},
    )
    .unwrap();
    assert!(
        (again.steps_all(50) - best).abs() < 1e-9,
        "{again:?} {best}"
    );
}
