//! How fast the teachers of `--init teacher` label states: one `act` call
//! labels every pursuer of a state, so labels per second are the calls per
//! second times the team's size. The states are those greedy pursuit visits
//! in the first trials of 4v2 (the states a DAgger round starts from).

use corral_core::{EvaderKind, MAX_PURSUERS, Scenario, ScenarioParams, State, Vec2};
use corral_trainer::baselines::interceptor::Interceptor;
use corral_trainer::baselines::reference::Planner;
use corral_trainer::sim::rollout::{Observer, Pilot, Policy, Step, play};
use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use std::hint::black_box;

struct Visited(Vec<State>);

impl Observer for Visited {
    fn step(&mut self, step: &Step<'_>) -> anyhow::Result<()> {
        if !step.game.state().done() {
            self.0.push(step.game.state().clone());
        }
        Ok(())
    }
}

fn states(scenario: &Scenario) -> Vec<State> {
    let mut visited = Visited(Vec::new());
    for seed in 0..8 {
        play(scenario, Policy::Greedy, seed, &mut visited).unwrap();
    }
    visited.0
}

fn label(c: &mut Criterion, name: &str, kind: EvaderKind, teacher: &dyn Pilot) {
    let scenario = Scenario::new(&ScenarioParams::new(4, 2, kind), &[]).unwrap();
    let states = states(&scenario);
    let mut group = c.benchmark_group("teacher_labels");
    group.throughput(Throughput::Elements((states.len() * 4) as u64));
    group.bench_function(name, |b| {
        let mut actions = [Vec2::ZERO; MAX_PURSUERS];
        b.iter(|| {
            for s in &states {
                teacher.act(&scenario, s, &mut actions[..4]).unwrap();
            }
            black_box(actions)
        });
    });
    group.finish();
}

fn teachers(c: &mut Criterion) {
    let greedy = Scenario::new(&ScenarioParams::new(4, 2, EvaderKind::Greedy), &[]).unwrap();
    label(
        c,
        "planner_4v2_greedy",
        EvaderKind::Greedy,
        &Planner::new(&greedy),
    );
    let nonlinear = Scenario::new(&ScenarioParams::new(4, 2, EvaderKind::Nonlinear), &[]).unwrap();
    let interceptor = Interceptor::new(&nonlinear).unwrap();
    label(
        c,
        "interceptor_4v2_nonlinear",
        EvaderKind::Nonlinear,
        &interceptor,
    );
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(10);
    targets = teachers
}
criterion_main!(benches);
