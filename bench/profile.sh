#!/usr/bin/env bash
# Where the step's time goes, per game: samples the env-step benchmark
# (core/benches/step.rs, single env) with `perf record` on one pinned core and
# prints, per game, the share of samples in each part of the step (the
# step's own code, motion and obstacle sweeps, the evader strategy, eq. 8's
# rotation, observations, resets). Needs `perf` (linux-tools); about
# SECONDS_PER_GAME + 2 seconds per game once the benchmark is built.
#
#   BENCH_CORE=1   the core to pin to (default 0)
#   SECONDS_PER_GAME=5
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
cd "$root"
if ! command -v perf >/dev/null; then
  echo "profile: perf is not installed (apt-get install linux-perf, or linux-tools-\$(uname -r))" >&2
  exit 1
fi
core=${BENCH_CORE:-0}
secs=${SECONDS_PER_GAME:-5}
bin=$(CARGO_PROFILE_BENCH_DEBUG=true cargo bench --locked -p corral-core --bench step --no-run \
  --message-format=json 2>/dev/null | python3 -c 'import json, sys
for line in sys.stdin:
    m = json.loads(line)
    if m.get("reason") == "compiler-artifact" and m["target"]["name"] == "step" and m.get("executable"):
        print(m["executable"])')
out=target/profile
mkdir -p "$out"
echo "Profiled $(date -u +%Y-%m-%d) on $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | xargs), core $core, commit $(git rev-parse --short HEAD)$(git diff --quiet HEAD -- core || echo ', modified')."
for g in 3v1_greedy 3v1_nonlinear 3v1_greedy_2obstacles 4v2_greedy 4v2_nonlinear; do
  taskset -c "$core" perf record -q -o "$out/$g.data" "$bin" --bench --profile-time "$secs" \
    "^env_step/single/$g\$" >/dev/null 2>&1
  perf report -i "$out/$g.data" --no-children --sort symbol --stdio 2>/dev/null |
    python3 bench/profile_table.py "$g"
done
