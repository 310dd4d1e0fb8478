#!/usr/bin/env bash
# The paper's tables on this machine, as committed under results/: both
# tables, one after the other, each resumable (rerun this script to go on
# where it stopped; with SEEDS set, a finished table gains the missing
# seeds). The budget is recorded in each table's manifest.
set -euo pipefail
cd "$(dirname "$0")/.."
cargo build --release --locked -p corral-evolve
budget=(--seeds "${SEEDS:-3}" --env-steps "${ENV_STEPS:-200000}" --iterations "${ITERATIONS:-3}" --candidates "${CANDIDATES:-3}")
for table in table1 table2; do
  if [ -f "results/$table/manifest.json" ]; then
    target/release/corral experiment --resume "results/$table" ${SEEDS:+--seeds "$SEEDS"}
  else
    target/release/corral experiment "$table" "${budget[@]}" --out "results/$table"
  fi
done
