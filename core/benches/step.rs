//! Env steps per second and actor inference time.
//!
//! One env step here is what a peer simulator's `step` does: every agent
//! moves (pursuers on random commands, evaders on their strategy), captures and
//! termination are checked, every pursuer's observation is built, and a
//! finished episode is reset. `single` steps one game; `batch1024` steps 1024
//! games in turn, the shape of a vectorised peer; `single_q12_20` (with the
//! `fixed` feature) steps one game in fixed point.

use corral_core::{
    Activation, Actor, ActorMeta, BasePolicy, EvaderKind, Evaders, Init, LayerSpec,
    ObservationLayout, Obstacle, Real, Rng, Scenario, ScenarioParams, ScenarioSummary, State, Vec2,
    encoded_len, observe_team, step, write_actor,
};
use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use std::hint::black_box;

const ACTIONS: usize = 4096;

struct Env<S: Real> {
    state: State<S>,
    evaders: Evaders<S>,
    seed: u64,
}

impl<S: Real> Env<S> {
    fn new(sc: &Scenario<S>, seed: u64) -> Self {
        let mut evaders = Evaders::for_scenario(sc);
        let state = State::reset(sc, &mut evaders, seed).unwrap();
        Self {
            state,
            evaders,
            seed,
        }
    }

    fn step(&mut self, sc: &Scenario<S>, actions: &[S::Vec], obs: &mut [S]) {
        step(sc, &mut self.state, &mut self.evaders, actions).unwrap();
        observe_team(sc, &self.state, obs).unwrap();
        if self.state.done() {
            self.seed += 1;
            self.state = State::reset(sc, &mut self.evaders, self.seed).unwrap();
        }
    }
}

fn random_actions(n: usize) -> Vec<Vec2> {
    let mut rng = Rng::new(99);
    (0..ACTIONS * n)
        .map(|_| Vec2::new(rng.range(-1.0, 1.0), rng.range(-1.0, 1.0)))
        .collect()
}

fn env_steps(c: &mut Criterion) {
    let mut group = c.benchmark_group("env_step");
    // simple_tag, the peers' game, has two landmarks: `3v1_greedy_2obstacles` matches it.
    let landmarks = [
        Obstacle::circle(Vec2::new(-0.4, 0.3), 0.2).unwrap(),
        Obstacle::circle(Vec2::new(0.5, -0.4), 0.2).unwrap(),
    ];
    for (n, m, kind, obstacles, name) in [
        (3, 1, EvaderKind::Greedy, &[][..], "3v1_greedy"),
        (3, 1, EvaderKind::Nonlinear, &[][..], "3v1_nonlinear"),
        (
            3,
            1,
            EvaderKind::Greedy,
            &landmarks[..],
            "3v1_greedy_2obstacles",
        ),
        (4, 2, EvaderKind::Greedy, &[][..], "4v2_greedy"),
        (4, 2, EvaderKind::Nonlinear, &[][..], "4v2_nonlinear"),
    ] {
        let sc = Scenario::new(&ScenarioParams::new(n, m, kind), obstacles).unwrap();
        let stride = ObservationLayout::for_scenario(&sc).len();
        let actions = random_actions(n);
        let mut obs = vec![0.0f32; n * stride];

        group.throughput(Throughput::Elements(1));
        let mut env = Env::new(&sc, 0);
        let mut t = 0;
        group.bench_function(format!("single/{name}"), |b| {
            b.iter(|| {
                let a = &actions[(t % ACTIONS) * n..][..n];
                env.step(&sc, black_box(a), &mut obs);
                t += 1;
            });
            black_box(&obs);
        });

        const BATCH: usize = 1024;
        group.throughput(Throughput::Elements(BATCH as u64));
        let mut envs: Vec<Env<f32>> = (0..BATCH as u64)
            .map(|k| Env::new(&sc, k * 1_000_003))
            .collect();
        group.bench_function(format!("batch1024/{name}"), |b| {
            b.iter(|| {
                for (k, env) in envs.iter_mut().enumerate() {
                    let a = &actions[((t + k) % ACTIONS) * n..][..n];
                    env.step(&sc, black_box(a), &mut obs);
                }
                t += 1;
            });
            black_box(&obs);
        });

        #[cfg(feature = "fixed")]
        {
            use corral_core::{Fixed, FixedVec2, Vector};
            let fx = sc.convert::<Fixed>().unwrap();
            let actions: Vec<FixedVec2> =
                actions.iter().map(|a| FixedVec2::from_vec2(*a)).collect();
            let mut obs = vec![Fixed::ZERO; n * stride];
            group.throughput(Throughput::Elements(1));
            let mut env = Env::new(&fx, 0);
            group.bench_function(format!("single_q12_20/{name}"), |b| {
                b.iter(|| {
                    let a = &actions[(t % ACTIONS) * n..][..n];
                    env.step(&fx, black_box(a), &mut obs);
                    t += 1;
                });
                black_box(&obs);
            });
        }
    }
    group.finish();
}

fn actor_inference(c: &mut Criterion) {
    let mut group = c.benchmark_group("actor");
    for (n, m) in [(3, 1), (4, 2)] {
        let sc = Scenario::new(&ScenarioParams::new(n, m, EvaderKind::Greedy), &[]).unwrap();
        let layout = ObservationLayout::for_scenario(&sc);
        let sizes = [layout.len(), 64, 64, 2];
        let mut rng = Rng::new(5);
        let params: Vec<(Vec<f32>, Vec<f32>)> = sizes
            .windows(2)
            .map(|w| {
                let weights = (0..w[0] * w[1]).map(|_| rng.range(-0.3, 0.3)).collect();
                (weights, (0..w[1]).map(|_| rng.range(-0.1, 0.1)).collect())
            })
            .collect();
        let specs: Vec<LayerSpec<'_>> = sizes
            .windows(2)
            .zip(&params)
            .enumerate()
            .map(|(k, (w, (weights, biases)))| LayerSpec {
                inputs: w[0],
                outputs: w[1],
                activation: if k == 2 {
                    Activation::Tanh
                } else {
                    Activation::Relu
                },
                weights,
                biases,
            })
            .collect();
        let meta = ActorMeta {
            layout,
            agent: None,
            scenario: ScenarioSummary::of(&sc),
            run_id: 0,
            base: BasePolicy::None,
            init: Init::Scratch,
        };
        let mut blob = vec![0u8; encoded_len(&meta, &specs)];
        write_actor(&meta, &specs, &mut blob).unwrap();
        let actor = Actor::parse(&blob).unwrap();
        let mut scratch = vec![0.0f32; actor.scratch_len()];
        let obs: Vec<f32> = (0..layout.len()).map(|_| rng.range(-1.0, 1.0)).collect();
        group.throughput(Throughput::Elements(1));
        group.bench_function(format!("2x64/{n}v{m}"), |b| {
            b.iter(|| actor.act(black_box(&obs), &mut scratch).unwrap());
        });
    }
    group.finish();
}

criterion_group!(benches, env_steps, actor_inference);
criterion_main!(benches);
