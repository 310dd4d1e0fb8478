#!/usr/bin/env bash
# How much a reward can move the team fine-tuned from the teacher, by how
# long the anchor to the distilled student holds: 3v1 against the greedy
# evader, the Apollonius reward and the full method's winning program of
# Table I's seed 0 (results/anchor/designed.rhai), each under the anchor
# settings in results/anchor/*.toml, seeds 0 and 1. Resumable: a finished
# run is kept. OUT (default runs/anchor) holds the runs; the table goes to
# stdout.
set -euo pipefail
cd "$(dirname "$0")/.."
cargo build --release --locked -q -p corral-evolve
corral=target/release/corral
out=${OUT:-runs/anchor}
mkdir -p "$out"
echo "| anchor settings | reward | seed | success | steps over all trials |"
echo "|---|---|---|---|---|"
for settings in default fast none none-lr; do
  for reward in apollonius designed; do
    program=results/anchor/$reward.rhai
    [ "$reward" = apollonius ] && program=knowledge/rewards/apollonius.rhai
    for seed in 0 1; do
      run=$out/$settings-$reward-$seed
      if [ ! -f "$run/eval.json" ]; then
        rm -rf "$run"
        $corral train --scenario 3v1 --evader greedy --reward "$program" \
          --config "results/anchor/$settings.toml" --seed "$seed" --out "$run" --json >/dev/null
      fi
      python3 - "$run/eval.json" "$settings" "$reward" "$seed" <<'PY'
import json, sys
e = json.load(open(sys.argv[1]))
sr = e["success_rate"]
all_ = sr * e["mean_capture_steps"] + (1 - sr) * 50
print(f"| {sys.argv[2]} | {sys.argv[3]} | {sys.argv[4]} | {sr:.1%} | {all_:.2f} |")
PY
    done
  done
done
