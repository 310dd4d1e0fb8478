//! Cost per call of reward programs against the built-in Rust reward: the
//! paper's final 3v1 reward and the iteration-0 reward on 4v2, over states
//! sampled from real episodes.

use corral_core::{EvaderKind, Evaders, Rng, Scenario, ScenarioParams, State, StepInfo, Vec2};
use corral_trainer::reward::expert::ExpertReward;
use corral_trainer::reward::program::{Limits, Program, ProgramState};
use corral_trainer::reward::{Reward, RewardInput};
use criterion::{Criterion, criterion_group, criterion_main};
use std::hint::black_box;

fn states(sc: &Scenario) -> Vec<(State, StepInfo, Vec<Vec2>)> {
    let n = sc.pursuers();
    let mut rng = Rng::new(3);
    let mut out = Vec::new();
    for seed in 0..20 {
        let mut ev = Evaders::for_scenario(sc);
        let mut state = State::reset(sc, &mut ev, seed).unwrap();
        while !state.done() {
            let a: Vec<Vec2> = (0..n).map(|_| rng.unit_vector()).collect();
            let info = corral_core::step(sc, &mut state, &mut ev, &a).unwrap();
            out.push((state.clone(), info, a));
        }
    }
    out
}

fn example(name: &str) -> String {
    std::fs::read_to_string(format!(
        "{}/../knowledge/rewards/{name}",
        env!("CARGO_MANIFEST_DIR")
    ))
    .unwrap()
}

fn per_call(c: &mut Criterion) {
    let mut group = c.benchmark_group("reward_call");
    for (label, file, n, m) in [
        ("final_3v1", "final_3v1.rhai", 3, 1),
        ("iteration0_4v2", "iteration0.rhai", 4, 2),
    ] {
        let sc = Scenario::new(&ScenarioParams::new(n, m, EvaderKind::Greedy), &[]).unwrap();
        let samples = states(&sc);
        let program = Program::compile(&example(file), Limits::default()).unwrap();
        // The samples in turn, as reward inputs.
        let mut k = 0;
        let mut next = || {
            let (state, info, actions) = &samples[k % samples.len()];
            k += 1;
            RewardInput {
                scenario: &sc,
                state,
                info,
                actions,
            }
        };
        group.bench_function(format!("program/{label}"), |b| {
            b.iter(|| black_box(program.call(&ProgramState::of(&next())).unwrap()));
        });
        let mut expert = ExpertReward::default();
        let mut values = vec![0.0f32; 3 * n];
        group.bench_function(format!("rust_expert/{n}v{m}"), |b| {
            b.iter(|| {
                expert.evaluate(&next(), &mut values).unwrap();
                black_box(&values);
            });
        });
    }
    group.finish();
}

criterion_group!(benches, per_call);
criterion_main!(benches);
