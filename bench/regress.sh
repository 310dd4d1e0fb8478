#!/usr/bin/env bash
# Regression guard for the core's step: builds the env-step benchmark
# (core/benches/step.rs) at REV and at the working tree, then runs the two
# builds alternately on one pinned core, game by game, for ROUNDS rounds (the
# order flips every round, so drift in the machine's speed falls on both).
# Prints per game the median time per env step of each build and the speed
# ratio REV/tree (above 1: the tree is faster). Run it before merging any
# change to the step path, and quote its table.
#
#   bench/regress.sh REV [ROUNDS]      ROUNDS defaults to 5
#   BENCH_CORE=1                       the core to pin to (default 0)
#   GAMES="single/4v2_nonlinear ..."   only these benchmarks
#
# REV's build is cached in target/regress/REV, so a rerun against the same
# REV only rebuilds the tree. Takes about ROUNDS x 2 minutes.
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
cd "$root"
if [ $# -lt 1 ] || [ $# -gt 2 ]; then
  echo "usage: bench/regress.sh REV [ROUNDS]" >&2
  exit 2
fi
rev=$(git rev-parse --short "$1^{commit}")
rounds=${2:-5}
core=${BENCH_CORE:-0}
games=${GAMES:-single/3v1_greedy single/3v1_nonlinear single/3v1_greedy_2obstacles single/4v2_greedy single/4v2_nonlinear batch1024/3v1_greedy batch1024/3v1_nonlinear batch1024/3v1_greedy_2obstacles batch1024/4v2_greedy batch1024/4v2_nonlinear}
out=target/regress
mkdir -p "$out"

# The path of the step benchmark's executable, built in $1 with target dir $2.
build() {
  (cd "$1" && CARGO_TARGET_DIR=$2 cargo bench --locked -p corral-core --bench step --no-run \
    --message-format=json 2>/dev/null) |
    python3 -c 'import json, sys
for line in sys.stdin:
    m = json.loads(line)
    if m.get("reason") == "compiler-artifact" and m["target"]["name"] == "step" and m.get("executable"):
        print(m["executable"])'
}

src=$out/$rev-src
if [ ! -d "$src" ]; then
  # A worktree removed with `cargo clean` stays registered until pruned.
  git worktree prune
  git worktree add --detach "$src" "$rev" >/dev/null
fi
old=$(build "$src" "$root/$out/$rev")
new=$(build "$root" "$root/target")
if [ -z "$old" ] || [ -z "$new" ]; then
  echo "regress: could not build the step benchmark at $rev or in the tree" >&2
  exit 1
fi
commit=$(git rev-parse --short HEAD)
dirty=$(git status --porcelain --untracked-files=no core | head -1)
runs=$out/runs-$rev-$(date -u +%Y%m%dT%H%M%S)
mkdir -p "$runs"
echo "REV $rev against the tree (HEAD $commit${dirty:+, modified}), $rounds rounds, pinned to core $core" |
  tee "$runs/about.txt"

for r in $(seq 1 "$rounds"); do
  for g in $games; do
    if [ $((r % 2)) -eq 1 ]; then order="old new"; else order="new old"; fi
    for which in $order; do
      if [ "$which" = old ]; then bin=$old; else bin=$new; fi
      # A missing benchmark (renamed at REV) writes nothing and is reported as such.
      CRITERION_HOME=$runs/$which/$r taskset -c "$core" "$bin" --bench \
        --warm-up-time 1 --measurement-time 3 --sample-size 30 "^env_step/$g\$" >/dev/null 2>&1 || true
    done
  done
  echo "round $r of $rounds done"
done
python3 bench/regress_table.py "$runs" "$rev" "$rounds" "$games" | tee "$runs/table.md"
