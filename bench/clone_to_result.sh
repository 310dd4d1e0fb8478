#!/usr/bin/env bash
# Wall time from a fresh clone to the main job's result, step by step:
# `git clone` of HEAD into a temporary folder, then what `scripts/run` does
# there (the set-up it needs, the release build, the main job), each timed,
# with empty caches (the embedding model is fetched, the student distilled).
# This machine's rustup toolchain and cargo registry are reused: a fresh
# machine also downloads those. Extra arguments go to `corral evolve`.
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
commit=$(git -C "$root" rev-parse --short HEAD)
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
export CORRAL_CACHE_DIR=$work/cache
now() { date +%s.%N; }
minutes() { echo "($2 - $1) / 60" | bc -l | xargs printf '%.1f'; }
t0=$(now)
git clone -q "$root" "$work/corral"
cd "$work/corral"
t1=$(now)
scripts/setup run
t2=$(now)
cargo build --release --locked -p corral-evolve
t3=$(now)
target/release/corral evolve --scenario 3v1 --evader greedy --out "$work/run" "$@" >/dev/null
t4=$(now)
grep "^best:\|^greedy" "$work/run/summary.md"
printf '\nclone to result: %s minutes on %s (%s cores), commit %s\n' "$(minutes "$t0" "$t4")" \
  "$(lscpu | sed -n 's/^Model name: *//p')" "$(nproc)" "$commit"
printf '  clone %s, set-up %s, release build %s, main job %s\n' "$(minutes "$t0" "$t1")" \
  "$(minutes "$t1" "$t2")" "$(minutes "$t2" "$t3")" "$(minutes "$t3" "$t4")"
