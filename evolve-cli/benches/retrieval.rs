//! Knowledge retrieval on the shipped base: building the index (lexical
//! only, and with embeddings loaded from the cache) and answering a query
//! lexically and fused. Run with `RAYON_NUM_THREADS=1` for the one-core
//! figures (candle's matrix products use that many threads).

use corral_evolve::rag::{KnowledgeBase, Mode, Options};
use criterion::{Criterion, criterion_group, criterion_main};
use std::time::Duration;

const QUERY: &str = "design a reward for three pursuers surrounding one greedy evader";

fn retrieval(c: &mut Criterion) {
    let cache = std::env::temp_dir().join("corral-bench-retrieval");
    let with_model = Options {
        cache_dir: cache,
        ..Options::default()
    };
    let lexical_only = Options {
        model: None,
        ..with_model.clone()
    };
    // Embeds once, so the timed builds below hit the cache.
    let base = KnowledgeBase::build(&with_model).expect("the shipped base (run scripts/setup)");
    assert!(base.has_dense(), "{:?}", base.warnings());
    let mut group = c.benchmark_group("retrieval");
    group.measurement_time(Duration::from_secs(10));
    group.sample_size(20);
    group.bench_function("build/lexical", |b| {
        b.iter(|| KnowledgeBase::build(&lexical_only).unwrap())
    });
    group.bench_function("build/cached_embeddings", |b| {
        b.iter(|| KnowledgeBase::build(&with_model).unwrap())
    });
    group.bench_function("query/lexical", |b| {
        b.iter(|| base.query(QUERY, 5, Mode::Lexical).unwrap().len())
    });
    group.bench_function("query/fused", |b| {
        b.iter(|| base.query(QUERY, 5, Mode::Fused).unwrap().len())
    });
    group.finish();
}

criterion_group!(benches, retrieval);
criterion_main!(benches);
