#!/usr/bin/env bash
# What a cluster costs per job on this machine: `corral evolve` runs of one
# generation of 2 candidates (3v1, a small budget, no queueing on 2 cores) on
# local threads, on the one-node Ray head and on the one-node Slurm cluster
# of scripts/ray-cluster and scripts/slurm-cluster. Per job, the time from
# submission to the directory back (cluster.json) minus the worker's own
# time (worker.json); per run, the wall time. Each repeat has seeds of its
# own (a run adopts only its own jobs, so this is for variety, not needed).
#   REPEATS=5 STEPS=3000 bench/cluster.sh   -> results/cluster/overhead.md
set -euo pipefail
cd "$(dirname "$0")/.."
REPEATS=${REPEATS:-5}
STEPS=${STEPS:-3000}
SEED_BASE=${SEED_BASE:-$(date +%s)}
cargo build --release --locked -p corral-evolve
bin=target/release/corral
out=target/bench/cluster
rm -rf "$out"
mkdir -p "$out" results/cluster
scripts/ray-cluster start
scripts/slurm-cluster start
trap 'scripts/ray-cluster stop; scripts/slurm-cluster stop' EXIT
eval "$(scripts/ray-cluster env | tr ' ' '\n' | sed 's/^/export /')"
eval "$(scripts/slurm-cluster env | sed 's/^/export /')"
printf 'generations = 1\ncandidates = 2\ntrials = 200\nworkers = 2\n[train]\nenv_steps = %s\n[train.mappo]\nenvs = 8\n' \
  "$STEPS" >"$out/evolve.toml"
for r in $(seq 1 "$REPEATS"); do
  seed=$((SEED_BASE * 100 + r))
  for ex in local ray slurm; do
    case $ex in
      local) flags=();;
      ray) flags=(--executor ray --ray-address "$RAY_ADDRESS" --ray-token-file "$RAY_TOKEN_FILE" --max-in-flight 2);;
      slurm) flags=(--executor slurm --slurm-dir "$out/spool");;
    esac
    start=$(date +%s%N)
    "$bin" evolve --seed "$seed" --config "$out/evolve.toml" --out "$out/$ex-$r" "${flags[@]}" --json >/dev/null
    end=$(date +%s%N)
    echo "$ex $r $(((end - start) / 1000000))" >>"$out/wall.txt"
  done
done
python3 bench/cluster_table.py "$out" "$(git rev-parse --short HEAD)" "$REPEATS" "$STEPS" \
  | tee results/cluster/overhead.md
