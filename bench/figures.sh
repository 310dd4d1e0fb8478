#!/usr/bin/env bash
# The paper's figures from the experiments under results/ (bench/experiments.sh):
# for the full method's run in every cell, two recorded episodes of generation
# 0's best and of the final reward (runs made before recordings existed get
# them here), then the run's report and every figure as SVG and PNG in
# results/{table}/figures/{cell}/, and the final reward program beside them.
set -euo pipefail
cd "$(dirname "$0")/.."
# TABLE: one table only (table1 or table2). CORRAL_BIN: an already built `corral` (default: build the release one).
if [ -z "${CORRAL_BIN:-}" ]; then cargo build --release --locked -p corral-evolve; fi
corral=${CORRAL_BIN:-target/release/corral}
for run in results/${TABLE:-table*}/runs/*__full__*; do
  [ -f "$run/outcome.json" ] || continue
  table=${run%%/runs/*}
  cell=$(basename "$run"); cell=${cell%%__full__*}
  scenario=${cell%-*}; evader=${cell##*-}
  read -r first best < <(python3 -c 'import json,sys; o=json.load(open(sys.argv[1])); print(o["generations"][0]["best"], o["best"])' "$run/outcome.json")
  for label in $first $best; do
    cand=$run/$label
    [ -f "$cand/episodes.mcap" ] && continue
    "$corral" eval --actor "$cand/train/actor.crla" --scenario "$scenario" --evader "$evader" \
      --trials 2 --record "$cand/episodes.mcap" --record-episodes 2 --reward "$cand/program.rhai" >/dev/null
  done
  out=$table/figures/$cell
  mkdir -p "$out"
  "$corral" report "$run" --out "$out/report.html" --figures "$out"
  cp "$run/final/reward.rhai" "$out/final-reward.rhai"
done
