//! int8 quantisation of really trained actors (the firmware's committed
//! 2x64 actors, made by `firmware/make-actors`): integer inference against
//! the float reference of the quantised model, and the evaluation loss; the
//! same for the 3v1 actor's wide form (`corral export --quantize int8-wide`).

use corral_core::{
    Actor, EvaderKind, Game, Scenario, Vec2, WeightType, widen_int8_actor, widened_len,
};
use corral_trainer::export::quantize::{
    CALIBRATION_SEED, calibrate, quantize_actor, quantize_int8, reference_forward,
};
use corral_trainer::scenario_file::load;
use corral_trainer::sim::eval::{EVAL_SEED, evaluate};
use corral_trainer::sim::rollout::Policy;

/// A committed actor of the firmware's.
fn committed(name: &str) -> Vec<u8> {
    let dir = concat!(env!("CARGO_MANIFEST_DIR"), "/../firmware/actors");
    std::fs::read(format!("{dir}/{name}.crla")).unwrap()
}

fn trained() -> Vec<u8> {
    committed("3v1-greedy")
}

fn widen(int8: &[u8]) -> Vec<u8> {
    let mut wide = vec![0; widened_len(int8).unwrap()];
    widen_int8_actor(int8, &mut wide).unwrap();
    wide
}

fn scenario_of(actor: &Actor<'_>) -> Scenario {
    Scenario::new(&actor.meta().scenario_params(), &[]).unwrap()
}

#[test]
fn int8_inference_is_within_one_step_of_the_float_reference_on_played_states() {
    let blob = trained();
    let float = Actor::parse(&blob).unwrap();
    let sc = scenario_of(&float);
    let q = quantize_int8(&float, &sc, 50).unwrap();
    let wide = widen(&q);
    for (blob, kind) in [(&q, WeightType::Int8), (&wide, WeightType::Wide)] {
        let quantised = Actor::parse(blob).unwrap();
        assert_eq!(quantised.weight_type(), kind);
        assert_eq!(quantised.meta(), float.meta());
        within_one_step_on_played_states(&quantised, &sc);
    }
}

fn within_one_step_on_played_states(int8: &Actor<'_>, sc: &Scenario) {
    let last = int8.layer(int8.layer_count() - 1).unwrap();
    let step = f64::from(last.output_quant().unwrap().scale);
    let mut scratch = vec![0.0; int8.scratch_len()];
    let mut obs = vec![0.0; int8.observation_len()];
    let (mut states, mut exact) = (0, 0);
    for seed in 0..20 {
        let mut game = Game::new(sc, EVAL_SEED + seed).unwrap();
        let mut actions = [Vec2::ZERO; 3];
        while !game.state().done() {
            for (i, a) in actions.iter_mut().enumerate() {
                game.observe(i, &mut obs).unwrap();
                let got = int8.forward(&obs, &mut scratch).unwrap();
                let want = reference_forward(int8, &obs).unwrap();
                for (g, w) in got.iter().zip(&want) {
                    // The last layer is tanh, which shrinks differences.
                    let diff = (f64::from(*g) - w.tanh()).abs();
                    assert!(diff <= step * 1.0001, "{g} vs {}", w.tanh());
                    exact += usize::from(diff < 1e-6);
                }
                states += 1;
                *a = int8.act(&obs, &mut scratch).unwrap();
            }
            game.step(&actions).unwrap();
        }
    }
    // Exact but where the Q31 multiplier's rounding and the float's part
    // at a half step (1.3% of the outputs of this actor as quantised).
    assert!(
        exact * 100 >= 2 * states * 98,
        "{:?}: {exact} of {} exact",
        int8.weight_type(),
        2 * states
    );
}

#[test]
fn int8_evaluation_loses_under_a_point_and_five_percent_of_steps() {
    let blob = trained();
    let float = Actor::parse(&blob).unwrap();
    let sc = scenario_of(&float);
    let q = quantize_int8(&float, &sc, 200).unwrap();
    let int8 = Actor::parse(&q).unwrap();
    // int8 weights: about a third of the float file.
    assert!(q.len() * 2 < blob.len(), "{} vs {}", q.len(), blob.len());
    let wide = widen(&q);
    let eval = |a: Actor<'_>| evaluate(&sc, Policy::Actors(&[a]), 1000, EVAL_SEED, 2, &|_| {});
    let f = eval(float).unwrap();
    assert!(f.success_rate > 0.9, "the fixture is trained: {f:?}");
    for i in [
        eval(int8).unwrap(),
        eval(Actor::parse(&wide).unwrap()).unwrap(),
    ] {
        assert!(
            i.success_rate >= f.success_rate - 0.01,
            "success {} vs {}",
            i.success_rate,
            f.success_rate
        );
        assert!(
            i.mean_capture_steps <= f.mean_capture_steps * 1.05,
            "steps {} vs {}",
            i.mean_capture_steps,
            f.mean_capture_steps
        );
    }
}

/// The 4v2 actor distilled from the interceptor and fine-tuned (issue 37):
/// its int8 form within half a point of the float form's success on the
/// preset's 1000 evaluation trials, and within 2% of its steps.
#[test]
fn a_distilled_4v2_actor_keeps_its_success_in_int8() {
    let blob = committed("4v2-nonlinear-distilled");
    let float = Actor::parse(&blob).unwrap();
    let sc = load("4v2", Some(EvaderKind::Nonlinear)).unwrap().scenario;
    let q = quantize_int8(&float, &sc, 200).unwrap();
    let eval = |a: Actor<'_>| evaluate(&sc, Policy::Actors(&[a]), 1000, EVAL_SEED, 2, &|_| {});
    let f = eval(float).unwrap();
    let i = eval(Actor::parse(&q).unwrap()).unwrap();
    assert!(f.success_rate > 0.99, "the fixture is trained: {f:?}");
    assert!(i.success_rate >= f.success_rate - 0.005, "{i:?} vs {f:?}");
    assert!(
        i.mean_capture_steps <= f.mean_capture_steps * 1.02,
        "{i:?} vs {f:?}"
    );
}

/// A target choice among six evaders has two blocks of outputs: every score
/// of the int8 and wide forms lies within one output step of the float
/// reference of the quantised model, and the pursuer mostly flies at the
/// evader the float actor chooses.
#[test]
fn a_target_choice_among_six_evaders_quantises_every_score() {
    use corral_core::{Activation, BasePolicy, Init, ObservationLayout, Rng, ScenarioParams};
    use corral_trainer::export::actor_bytes;
    use corral_trainer::nn::Mlp;
    let params = ScenarioParams::new(3, 6, EvaderKind::Greedy);
    let sc = Scenario::new(&params, &[]).unwrap();
    let d = ObservationLayout::for_scenario(&sc).len();
    let mut rng = Rng::new(11);
    let acts = [Activation::Relu, Activation::Relu, Activation::Identity];
    let mut mlp = Mlp::new(&[d, 16, 16, 6], &acts, &mut rng);
    mlp.params
        .iter_mut()
        .for_each(|p| *p = rng.range(-0.5, 0.5));
    let blob = actor_bytes(&mlp, &sc, None, BasePolicy::TargetChoice, Init::Teacher, 0).unwrap();
    let float = Actor::parse(&blob).unwrap();
    let q = quantize_int8(&float, &sc, 20).unwrap();
    let wide = widen(&q);
    for blob in [&q, &wide] {
        let int8 = Actor::parse(blob).unwrap();
        assert_eq!((int8.meta(), int8.output_len()), (float.meta(), 6));
        let step = f64::from(int8.layer(2).unwrap().output_quant().unwrap().scale);
        let mut scratch = vec![0.0; int8.scratch_len().max(float.scratch_len())];
        let (mut states, mut same) = (0, 0);
        fly(&sc, 10, |obs| {
            let got = int8.forward(obs, &mut scratch).unwrap();
            let want = reference_forward(&int8, obs).unwrap();
            assert_eq!((got.len(), want.len()), (6, 6));
            for (g, w) in got.iter().zip(&want) {
                assert!((f64::from(*g) - w).abs() <= step * 1.0001, "{g} vs {w}");
            }
            let a = int8.act(obs, &mut scratch).unwrap();
            same += usize::from(a == float.act(obs, &mut scratch).unwrap());
            states += 1;
            a
        });
        assert!(same * 10 >= states * 9, "{same} of {states} choices agree");
    }
}

#[test]
fn calibration_records_every_tensor_and_refuses_misuse() {
    let blob = trained();
    let float = Actor::parse(&blob).unwrap();
    let sc = scenario_of(&float);
    let r = calibrate(&float, &sc, 5, 0).unwrap();
    assert_eq!(r.tensors.len(), float.layer_count() + 1);
    assert!(r.observations > 5 * 3);
    // Hidden ReLU tensors start at zero; the observation spans [-2, 2] at most.
    assert_eq!(r.tensors[1][0], 0.0);
    assert!(r.tensors[0][0] >= -2.0 && r.tensors[0][1] <= 2.0);
    assert!(calibrate(&float, &sc, 0, 0).is_err());
    let q = quantize_actor(&float, &r).unwrap();
    let int8 = Actor::parse(&q).unwrap();
    let again = calibrate(&int8, &sc, 1, 0).unwrap_err().to_string();
    assert!(again.contains("float actor"), "{again}");
    let mut short = r.clone();
    short.tensors.pop();
    assert!(quantize_actor(&float, &short).is_err());
    let other = Scenario::new(
        &corral_core::ScenarioParams::new(4, 2, corral_core::EvaderKind::Greedy),
        &[],
    )
    .unwrap();
    assert!(calibrate(&float, &other, 1, 0).is_err());
}

/// Rounding each weight up or down by the calibration inputs, with the
/// bias correction, brings the 4v2 target choice's int8 scores closer to
/// the float actor's than rounding to nearest, and changes fewer choices,
/// on states of the evaluation's episodes (not the calibration's).
#[test]
fn rounding_by_the_inputs_keeps_more_target_choices_than_rounding_to_nearest() {
    let blob = committed("4v2-greedy-target-choice");
    let float = Actor::parse(&blob).unwrap();
    let sc = load("4v2", Some(EvaderKind::Greedy)).unwrap().scenario;
    let ranges = calibrate(&float, &sc, 100, CALIBRATION_SEED).unwrap();
    let nearest = corral_trainer::export::quantize::Ranges {
        means: Vec::new(),
        moments: Vec::new(),
        ..ranges.clone()
    };
    let (by_inputs, to_nearest) = (
        quantize_actor(&float, &ranges).unwrap(),
        quantize_actor(&float, &nearest).unwrap(),
    );
    let score = |blob: &[u8]| {
        let int8 = Actor::parse(blob).unwrap();
        let mut scratch = vec![0.0; int8.scratch_len().max(float.scratch_len())];
        let (mut squared, mut flips) = (0.0, 0);
        fly(&sc, 100, |obs| {
            let got = int8.forward(obs, &mut scratch).unwrap().to_vec();
            let want = float.forward(obs, &mut scratch).unwrap().to_vec();
            squared += got
                .iter()
                .zip(&want)
                .map(|(g, w)| f64::from(g - w).powi(2))
                .sum::<f64>();
            let a = float.act(obs, &mut scratch).unwrap();
            flips += usize::from(a != int8.act(obs, &mut scratch).unwrap());
            a
        });
        (squared, flips)
    };
    // Statistics of another actor's layers are refused by name.
    let mut foreign = ranges.clone();
    foreign.moments[1].pop();
    let err = quantize_actor(&float, &foreign).unwrap_err().to_string();
    assert!(err.contains("moments") && err.contains("layer 1"), "{err}");
    foreign.moments.clear();
    foreign.means.truncate(1);
    let err = quantize_actor(&float, &foreign).unwrap_err().to_string();
    assert!(err.contains("means"), "{err}");
    let (good, bad) = (score(&by_inputs), score(&to_nearest));
    assert!(good.0 < bad.0, "squared error {} against {}", good.0, bad.0);
    assert!(
        good.1 < bad.1,
        "{} choices changed against {}",
        good.1,
        bad.1
    );
}

/// Plays the evaluation episodes of the first `episodes` seeds, each
/// pursuer in turn flying `act(its observation)`.
fn fly(sc: &Scenario, episodes: u64, mut act: impl FnMut(&[f32]) -> Vec2) {
    let mut obs = vec![0.0; corral_core::ObservationLayout::for_scenario(sc).len()];
    for seed in 0..episodes {
        let mut game = Game::new(sc, EVAL_SEED + seed).unwrap();
        let mut actions = vec![Vec2::ZERO; sc.pursuers()];
        while !game.state().done() {
            for (i, a) in actions.iter_mut().enumerate() {
                game.observe(i, &mut obs).unwrap();
                *a = act(&obs);
            }
            game.step(&actions).unwrap();
        }
    }
}
