#!/usr/bin/env bash
# MADDPG update rounds/s: Corral's trainer against PyTorch on one pinned core,
# same shapes, in one run. Writes target/bench/update.md and prints it.
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
cd "$root"
core=${BENCH_CORE:-0}
bench/peers/setup.sh
target/peer-venv/bin/python -c 'import torch' 2>/dev/null || target/peer-venv/bin/pip install --quiet torch
mkdir -p target/bench
taskset -c "$core" target/peer-venv/bin/python bench/peers/maddpg_torch.py | tee target/bench/torch.jsonl
taskset -c "$core" cargo bench -p corral-trainer --bench update
taskset -c "$core" cargo bench -p corral-trainer --bench gemm_choice -- peak_512
python3 - <<'PY' | tee target/bench/update.md
import json, pathlib
crit = pathlib.Path("target/criterion")
def median_s(name):
    est = json.loads((crit / name / "new/estimates.json").read_text())
    return est["median"]["point_estimate"] * 1e-9
torch = {r["batch"]: r for r in map(json.loads, open("target/bench/torch.jsonl"))}
# Estimated FLOPs of one round, per agent and sample: the critic's target
# forward (1 pass), its loss forward and backward (3: forward, dW, dX), the
# actor loss through it (2: forward, dX); the actor's forward and backward (3)
# and the target actor's forward (1). Two flops per multiply-add.
def mlp_macs(sizes):
    return sum(a * b for a, b in zip(sizes, sizes[1:]))
n, obs, h = 3, 12, 64
critic = mlp_macs([n * (obs + 2), h, h, 1])
actor = mlp_macs([obs, h, h, 2])
peak_s = min(median_s("gemm_choice/gemm_peak_512"), median_s("gemm_choice/matrixmultiply_peak_512"))
peak = 2 * 512**3 / peak_s
print(f"single-core SGEMM peak (best of gemm and matrixmultiply, 512^3): {peak / 1e9:.1f} GFLOP/s")
print()
print("| batch | PyTorch rounds/s | Corral rounds/s (per-agent actors) | ratio | Corral GFLOP/s (est.) | of SGEMM peak | Corral shared actor rounds/s |")
print("|---|---|---|---|---|---|---|")
for b in (1024, 256):
    t = torch[b]["rounds_per_s"]
    ours = 1 / median_s(f"maddpg_update/per_agent_actors_batch{b}")
    shared = 1 / median_s(f"maddpg_update/shared_actor_batch{b}")
    macs = b * n * (6 * critic + 4 * actor)
    flops = 2 * macs * ours
    print(f"| {b} | {t:,.0f} | {ours:,.0f} | {ours / t:.1f}x | {flops / 1e9:.1f} | {100 * flops / peak:.0f}% | {shared:,.0f} |")
PY
