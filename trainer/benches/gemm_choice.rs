//! Which matrix-multiply crate: `matrixmultiply` against `gemm` (with its
//! AVX-512 kernels) on the products one MADDPG update makes, single-threaded;
//! and both at 512^3, where the better is the machine's single-core SGEMM peak.

use criterion::{Criterion, criterion_group, criterion_main};
use std::hint::black_box;

/// (name, m, k, n, A row stride, A column stride): C (m x n) = A (m x k) B (k x n).
const SHAPES: [(&str, usize, usize, usize, usize, usize); 5] = [
    ("peak_512", 512, 512, 512, 512, 1),
    ("critic_in_1024x42x64", 1024, 42, 64, 42, 1),
    ("hidden_1024x64x64", 1024, 64, 64, 64, 1),
    ("grad_w_64x1024x64_transposed", 64, 1024, 64, 1, 64),
    ("hidden_256x64x64", 256, 64, 64, 64, 1),
];

fn compare(c: &mut Criterion) {
    let mut group = c.benchmark_group("gemm_choice");
    for (name, m, k, n, rsa, csa) in SHAPES {
        let a: Vec<f32> = (0..m * k).map(|i| (i % 7) as f32 * 0.1).collect();
        let b: Vec<f32> = (0..k * n).map(|i| (i % 5) as f32 * 0.1).collect();
        let mut out = vec![0.0f32; m * n];
        group.bench_function(format!("matrixmultiply/{name}"), |bench| {
            bench.iter(|| {
                // SAFETY: a is m x k with strides (rsa, csa), b is k x n, out is m x n.
                unsafe {
                    matrixmultiply::sgemm(
                        m,
                        k,
                        n,
                        1.0,
                        a.as_ptr(),
                        rsa as isize,
                        csa as isize,
                        b.as_ptr(),
                        n as isize,
                        1,
                        0.0,
                        out.as_mut_ptr(),
                        n as isize,
                        1,
                    );
                }
                black_box(&out);
            });
        });
        group.bench_function(format!("gemm/{name}"), |bench| {
            bench.iter(|| {
                // SAFETY: the same buffers; gemm takes column then row strides.
                unsafe {
                    gemm_f32::gemm::f32::get_gemm_fn()(
                        m,
                        n,
                        k,
                        out.as_mut_ptr(),
                        1,
                        n as isize,
                        false,
                        a.as_ptr(),
                        csa as isize,
                        rsa as isize,
                        b.as_ptr(),
                        1,
                        n as isize,
                        0.0,
                        1.0,
                        false,
                        false,
                        false,
                        gemm_common::Parallelism::None,
                    );
                }
                black_box(&out);
            });
        });
    }
    group.finish();
}

criterion_group!(benches, compare);
criterion_main!(benches);
