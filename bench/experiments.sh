#!/usr/bin/env bash
# The paper's tables on this machine: both tables, one after the other, each
# resumable (rerun this script to go on where it stopped; with SEEDS set, a
# finished table gains the missing seeds). The budget is recorded in each
# table's manifest. The defaults are the issue's full budget (300k
# transitions, 4 x 4 candidates, 3 seeds) with the default learner; OUT is
# the folder the tables go in (results/ holds the committed ones, copied
# there when finished).
set -euo pipefail
cd "$(dirname "$0")/.."
cargo build --release --locked -p corral-evolve
out=${OUT:-results}
budget=(--seeds "${SEEDS:-3}" --env-steps "${ENV_STEPS:-300000}" --iterations "${ITERATIONS:-4}" --candidates "${CANDIDATES:-4}")
for table in ${TABLES:-table1 table2}; do
  if [ -f "$out/$table/manifest.json" ]; then
    target/release/corral experiment --resume "$out/$table" ${SEEDS:+--seeds "$SEEDS"}
  else
    target/release/corral experiment "$table" "${budget[@]}" --out "$out/$table"
  fi
done
