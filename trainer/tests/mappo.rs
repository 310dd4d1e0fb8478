//! MAPPO: generalised advantage estimation, the clipped surrogate and the
//! Gaussian log-density against hand-computed cases, value normalisation,
//! and a short run that learns the 3v1 game.

mod common;

use common::Collect;
use corral_core::{BasePolicy, EvaderKind, Scenario, ScenarioParams};
use corral_trainer::learn::mappo::{Steps, ValueNorm, gae, log_prob, surrogate};
use corral_trainer::learn::train::{Learner, TrainConfig, train};
use corral_trainer::reward::expert::ExpertReward;
use corral_trainer::sim::eval::{EVAL_SEED, evaluate};
use corral_trainer::sim::rollout::Policy;

fn close(a: &[f32], b: &[f32]) {
    assert_eq!(a.len(), b.len());
    for (x, y) in a.iter().zip(b) {
        assert!((x - y).abs() < 1e-5, "{a:?} against {b:?}");
    }
}

#[test]
fn gae_matches_hand_computed_returns() {
    let (rewards, values, next) = ([1.0, 0.0, 2.0], [0.5, 0.4, 0.3], [0.4, 0.3, 0.9]);
    let (gamma, lambda) = (0.9, 0.8);
    let run = |terminal: [bool; 3], done: [bool; 3]| {
        let steps = Steps {
            rewards: &rewards,
            values: &values,
            next_values: &next,
            terminal: &terminal,
            done: &done,
            slots: 1,
        };
        gae(&steps, gamma, lambda).unwrap()
    };
    // delta = r + 0.9 V' - V: 0.86, -0.13, 2.51; A_t = delta_t + 0.72 A_{t+1}.
    close(&run([false; 3], [false; 3]), &[2.067_584, 1.6772, 2.51]);
    // A capture at step 1: no future value there, nothing carried back past it.
    close(
        &run([false, true, false], [false, true, false]),
        &[0.572, -0.4, 2.51],
    );
    // The step limit at step 1: its next value counts, the next game's
    // advantages do not.
    close(
        &run([false, false, false], [false, true, false]),
        &[0.7664, -0.13, 2.51],
    );
    // Two sequences interleaved step-major are independent.
    let steps = Steps {
        rewards: &[1.0, 0.0, 0.0, 0.0, 2.0, 0.0],
        values: &[0.5, 0.0, 0.4, 0.0, 0.3, 0.0],
        next_values: &[0.4, 0.0, 0.3, 0.0, 0.9, 0.0],
        terminal: &[false; 6],
        done: &[false; 6],
        slots: 2,
    };
    let two = gae(&steps, gamma, lambda).unwrap();
    // Slices of other lengths are an error naming them.
    let short = Steps {
        done: &[false; 5],
        ..steps
    };
    let err = gae(&short, gamma, lambda).unwrap_err().to_string();
    assert!(err.contains("got 6, 6, 6, 6 and 5"), "{err}");
    close(&[two[0], two[2], two[4]], &[2.067_584, 1.6772, 2.51]);
    close(&[two[1], two[3], two[5]], &[0.0, 0.0, 0.0]);
}

#[test]
fn the_surrogate_is_clipped_only_where_it_gains() {
    let clip = 0.2;
    let at = |ratio: f32, adv: f32| surrogate(ratio.ln(), 0.0, adv, clip);
    // Inside the clip range: -r A, derivative -r A.
    let (l, g) = at(1.1, 2.0);
    assert!((l + 2.2).abs() < 1e-6 && (g + 2.2).abs() < 1e-6, "{l} {g}");
    // Too large a step in the advantage's direction: flat at the clip.
    assert_eq!(at(1.5, 2.0).1, 0.0);
    assert!((at(1.5, 2.0).0 + 2.4).abs() < 1e-6);
    assert_eq!(at(0.5, -2.0).1, 0.0);
    assert!((at(0.5, -2.0).0 - 1.6).abs() < 1e-6);
    // A step against the advantage is never clipped: it is undone.
    let (l, g) = at(0.5, 2.0);
    assert!((l + 1.0).abs() < 1e-6 && (g + 1.0).abs() < 1e-6, "{l} {g}");
    let (l, g) = at(1.5, -2.0);
    assert!((l - 3.0).abs() < 1e-6 && (g - 3.0).abs() < 1e-6, "{l} {g}");
    // The derivative is the loss's slope in the new log-probability.
    for (ratio, adv) in [(1.1, 2.0), (0.5, 2.0), (1.5, -2.0), (0.9, -1.0)] {
        let (h, lp) = (1e-3, f32::ln(ratio));
        let slope =
            (surrogate(lp + h, 0.0, adv, clip).0 - surrogate(lp - h, 0.0, adv, clip).0) / (2.0 * h);
        assert!((slope - at(ratio, adv).1).abs() < 1e-2, "{ratio} {adv}");
    }
}

#[test]
fn the_log_density_is_the_normal_one() {
    let ln_tau = std::f32::consts::TAU.ln();
    assert!((log_prob([0.0, 0.0], [0.0, 0.0], [0.0, 0.0]) + ln_tau).abs() < 1e-6);
    // One standard deviation off on x, std e^-1 on y and exactly on the mean.
    let (a, mu, ls) = ([1.5, 2.0], [1.0, 2.0], [0.5f32.ln(), -1.0]);
    let want = -0.5 * 1.0 - 0.5f32.ln() - 0.5 * ln_tau + 1.0 - 0.5 * ln_tau;
    assert!((log_prob(a, mu, ls) - want).abs() < 1e-5);
}

#[test]
fn value_normalisation_learns_the_targets_scale() {
    let mut norm = ValueNorm::new();
    // Before data it changes nothing.
    assert_eq!(norm.normalize(3.5), 3.5);
    assert_eq!(norm.stats(), (0.0, 1.0));
    // Batches of mean 5 and standard deviation 2.
    let batch: Vec<f32> = (0..1000)
        .map(|k| if k % 2 == 0 { 3.0 } else { 7.0 })
        .collect();
    for _ in 0..20 {
        norm.update(&batch);
    }
    let (mean, std) = norm.stats();
    assert!(
        (mean - 5.0).abs() < 1e-6 && (std - 2.0).abs() < 1e-6,
        "{mean} {std}"
    );
    assert!((norm.normalize(9.0) - 2.0).abs() < 1e-6);
    for v in [-4.0, 0.0, 5.0, 123.0] {
        assert!((norm.denormalize(norm.normalize(v)) - v).abs() < 1e-4);
    }
    // A constant target cannot divide by zero: the variance has a floor.
    let mut flat = ValueNorm::new();
    flat.update(&[2.0; 10]);
    assert!(flat.normalize(3.0).is_finite());
}

#[test]
fn mappo_learns_the_3v1_game() {
    let sc = Scenario::new(&ScenarioParams::new(3, 1, EvaderKind::Greedy), &[]).unwrap();
    let mut cfg = TrainConfig {
        algo: Learner::Mappo,
        checkpoint_every: 0,
        ..common::small_config(0, 100_000)
    };
    cfg.mappo.envs = 64;
    let play = |cfg: &TrainConfig| {
        let mut rec = Collect::default();
        let team = train(&sc, &mut ExpertReward::default(), cfg, &mut rec).unwrap();
        let blobs = team.bytes(&sc, BasePolicy::None, 0).unwrap();
        let actors = corral_trainer::export::parse_team(&blobs).unwrap();
        let r = evaluate(&sc, Policy::Actors(&actors), 200, EVAL_SEED, 1, &|_| {}).unwrap();
        (blobs, r, rec)
    };
    let (blobs, trained, rec) = play(&cfg);
    // A fresh actor commands about zero and captures nothing; 100,000
    // transitions make a team that captures in most trials.
    assert!(trained.success_rate >= 0.8, "{trained:?}");
    assert!(rec.progress.iter().all(|p| p.losses.critic.is_finite()));
    // The same seed gives the same actor.
    assert_eq!(play(&cfg).0, blobs);
}
