#!/usr/bin/env bash
# The paper's tables on this machine: both tables, one after the other, each
# resumable (rerun this script to go on where it stopped; with SEEDS set, a
# finished table gains the missing seeds). The budget is recorded in each
# table's manifest. The defaults are the issue's full budget (300k
# transitions, 4 x 4 candidates, 3 seeds) with the default learner, and a
# knowledge base without the documents that retell the paper's converged
# rewards (--no-paper-answers), so no row is handed the known answer. Then
# one cell per table (3v1 greedy, the corridors against nonlinear evaders:
# where the actors give the command, so a retrieved paper program can be
# used whole) is evolved again per seed with the full knowledge base, the
# full method's unit with that one change, for the difference.
# OUT is the folder the tables go in (results/ holds the committed ones,
# copied there when finished).
set -euo pipefail
cd "$(dirname "$0")/.."
cargo build --release --locked -p corral-evolve
# The RAG rows retrieve with the embedding model; a resumed table refuses
# to mix retrievals, so fetch it on a fresh machine.
scripts/fetch-model
corral=target/release/corral
out=${OUT:-results}
seeds=${SEEDS:-3}
steps=${ENV_STEPS:-300000}
generations=${GENERATIONS:-4}
candidates=${CANDIDATES:-4}
for table in ${TABLES:-table1 table2}; do
  if [ -f "$out/$table/manifest.json" ]; then
    $corral experiment --resume "$out/$table" ${SEEDS:+--seeds "$SEEDS"}
  else
    $corral experiment "$table" --seeds "$seeds" --env-steps "$steps" \
      --generations "$generations" --candidates "$candidates" --no-paper-answers --out "$out/$table"
  fi
done
for cell in "3v1 greedy" "4v2-corridors nonlinear"; do
  read -r scenario evader <<<"$cell"
  for seed in $(seq 0 $((seeds - 1))); do
    run=$out/paper-answers/$scenario-$evader-$seed
    if [ -f "$run/outcome.json" ]; then continue; fi
    if [ -f "$run/manifest.json" ]; then
      $corral evolve --resume "$run"
    else
      $corral evolve --scenario "$scenario" --evader "$evader" --seed "$seed" --trials 1000 \
        --env-steps "$steps" --generations "$generations" --candidates "$candidates" --out "$run"
    fi
  done
done
