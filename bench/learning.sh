#!/usr/bin/env bash
# The trainer's learning figure: the default learner with the expert reward on 3v1 against
# greedy and nonlinear evaders, three training seeds each at the default
# budget, every actor evaluated over 1000 trials next to greedy pursuit on the
# same trial seeds. Two runs at a time (one per core). About 4 minutes.
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
cd "$root"
cargo build --release --quiet -p corral-evolve
corral=target/release/corral
out=target/bench/learning
rm -rf "$out" && mkdir -p "$out"
for evader in greedy nonlinear; do
  $corral eval --baseline greedy --scenario 3v1 --evader "$evader" --json > "$out/greedy-pursuit-$evader.json"
  (
    for seed in 0 1 2; do
      $corral train --scenario 3v1 --evader "$evader" --seed "$seed" --out "$out/$evader-$seed" --json \
        > "$out/$evader-$seed.json"
    done
  ) &
done
wait
python3 - "$out" <<'PY' | tee "$out/summary.md"
import json, pathlib, sys
out = pathlib.Path(sys.argv[1])
print("| evader | greedy pursuit steps | seed | train s | success | capture steps | vs greedy |")
print("|---|---|---|---|---|---|---|")
for evader in ("greedy", "nonlinear"):
    base = json.loads((out / f"greedy-pursuit-{evader}.json").read_text())
    for seed in range(3):
        r = json.loads((out / f"{evader}-{seed}.json").read_text())
        e = r["eval"]
        gap = e["mean_capture_steps"] / base["mean_capture_steps"] - 1
        print(f"| {evader} | {base['mean_capture_steps']:.2f} | {seed} | {r['train_seconds']:.0f} | "
              f"{100 * e['success_rate']:.1f}% | {e['mean_capture_steps']:.2f} | {100 * gap:+.1f}% |")
PY
