//! MADDPG update rounds per second (3 agents, observation 12, 2x64 actors
//! and critics, the shapes of `bench/peers/maddpg_torch.py`).

use corral_core::Rng;
use corral_trainer::learn::maddpg::{Maddpg, MaddpgConfig};
use corral_trainer::learn::replay::Replay;
use criterion::{Criterion, criterion_group, criterion_main};
use std::hint::black_box;

const AGENTS: usize = 3;
const OBS: usize = 12;

fn filled_replay(rng: &mut Rng) -> Replay {
    let mut replay = Replay::new(100_000, AGENTS, OBS);
    for _ in 0..100_000 {
        let mut v = |n: usize| (0..n).map(|_| rng.range(-1.0, 1.0)).collect::<Vec<f32>>();
        let (o, a, r, o2) = (v(AGENTS * OBS), v(AGENTS * 2), v(AGENTS), v(AGENTS * OBS));
        let terminal = rng.unit_f32() < 0.05;
        replay.push(&o, &a, &r, &o2, terminal);
    }
    replay
}

fn update_rounds(c: &mut Criterion) {
    let mut rng = Rng::new(1);
    let replay = filled_replay(&mut rng);
    let mut group = c.benchmark_group("maddpg_update");
    for share_actor in [false, true] {
        for batch in [1024, 256] {
            let cfg = MaddpgConfig {
                batch,
                share_actor,
                ..MaddpgConfig::default()
            };
            let mut learner = Maddpg::new(cfg, AGENTS, OBS, &mut rng);
            let name = if share_actor {
                "shared_actor"
            } else {
                "per_agent_actors"
            };
            group.bench_function(format!("{name}/batch{batch}"), |b| {
                b.iter(|| black_box(learner.update(&replay, 1.0, &mut rng)));
            });
        }
    }
    group.finish();
}

criterion_group!(benches, update_rounds);
criterion_main!(benches);
