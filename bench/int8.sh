#!/usr/bin/env bash
# int8 against float, success and mean steps over all trials on the 1000
# evaluation trials: the firmware's committed float actors, and target
# choices trained with the team reward (results/target-choice/rewards/team.rhai)
# in 4v2 and among the corridors, seeds 0-2. BEFORE=path/to/an/older/corral
# adds a column quantised by that binary, for a before and after. OUT
# (default runs/int8) holds the actors; a trained actor is kept and reused.
set -euo pipefail
cd "$(dirname "$0")/.."
cargo build --release --locked -q -p corral-evolve
corral=$PWD/target/release/corral
out=${OUT:-runs/int8}
mkdir -p "$out"
eval_one() { # ACTOR SCENARIO EVADER
  $corral eval --actor "$1" --scenario "$2" --evader "$3" --trials 1000 --json 2>/dev/null |
    python3 -c "import json,sys;e=json.load(sys.stdin);sr=e['success_rate'];print(f\"{sr*100:.1f}%, {sr*e['mean_capture_steps']+(1-sr)*50:.2f}\")"
}
row() { # NAME FLOAT SCENARIO EVADER
  local name=$1 float=$2 sc=$3 ev=$4 before=""
  $corral export "$float" --quantize int8 --scenario "$sc" -o "$out/$name-int8.crla" >/dev/null
  if [ -n "${BEFORE:-}" ]; then
    "$BEFORE" export "$float" --quantize int8 --scenario "$sc" -o "$out/$name-before.crla" >/dev/null
    before=" $(eval_one "$out/$name-before.crla" "$sc" "$ev") |"
  fi
  echo "| $name | $(eval_one "$float" "$sc" "$ev") |$before $(eval_one "$out/$name-int8.crla" "$sc" "$ev") |"
}
echo "| actor | float |${BEFORE:+ int8 before |} int8 |"
echo "|---|---|${BEFORE:+---|}---|"
row 3v1-greedy firmware/actors/3v1-greedy.crla 3v1 greedy
row 4v2-nonlinear-distilled firmware/actors/4v2-nonlinear-distilled.crla 4v2 nonlinear
row 4v2-greedy-target-choice firmware/actors/4v2-greedy-target-choice.crla 4v2 greedy
for sc in 4v2 4v2-corridors; do
  for seed in 0 1 2; do
    run=$out/$sc-team-$seed
    if [ ! -f "$run/actor.crla" ]; then
      rm -rf "$run"
      $corral train --scenario "$sc" --evader greedy --reward results/target-choice/rewards/team.rhai \
        --seed "$seed" --out "$run" --json >/dev/null
    fi
    row "$sc-team-$seed" "$run/actor.crla" "$sc" greedy
  done
done
