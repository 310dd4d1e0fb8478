#!/usr/bin/env bash
# Wall time of the main job (`scripts/run` on its embedded defaults), the
# build not counted: builds first, then times one run and prints the minutes,
# the commit and the winner's line. Extra arguments go to `scripts/run`.
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup run
cargo build --release --locked --quiet -p corral-evolve
commit=$(git rev-parse --short HEAD)$(git diff --quiet HEAD || echo -dirty)
log=$(mktemp)
start=$(date +%s.%N)
scripts/run "$@" | tee "$log"
end=$(date +%s.%N)
run=$(sed -n 's/^run //p' "$log" | head -1)
printf '\nmain job: %.1f minutes on %s (%s cores), commit %s\n' \
  "$(echo "($end - $start) / 60" | bc -l)" "$(lscpu | sed -n 's/^Model name: *//p')" "$(nproc)" "$commit"
[ -n "$run" ] && grep '^best:' "$run/summary.md"
rm -f "$log"
