#!/usr/bin/env bash
# Env-steps/s of Corral's core against mpe2 and JaxMARL, side by side on one
# pinned core in one run. Writes target/bench/env-step.md and prints it.
# Takes about five minutes (the peers' environment is installed on first use).
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
cd "$root"
core=${BENCH_CORE:-0}
bench/peers/setup.sh
mkdir -p target/bench
# One thread for XLA as well as one core for the process.
export XLA_FLAGS="--xla_cpu_multi_thread_eigen=false intra_op_parallelism_threads=1"
taskset -c "$core" target/peer-venv/bin/python bench/peers/peers.py 2>/dev/null | tee target/bench/peers.jsonl
taskset -c "$core" cargo bench -p corral-core --bench step
{
  echo "Measured $(date -u +%Y-%m-%d) on $(nproc) cores ($(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | xargs)), pinned to core $core, commit $(git rev-parse --short HEAD 2>/dev/null || echo unknown)."
  echo
  python3 bench/report.py target/bench/peers.jsonl target/criterion
} > target/bench/env-step.md
cat target/bench/env-step.md
