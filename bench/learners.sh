#!/usr/bin/env bash
# The learner matrix (results/learners/): in each Table I cell, the expert
# reward, the full method's committed final reward
# of the MADDPG tables (kept in results/learners/rewards/CELL-final.rhai, as
# committed in results/table1/figures/ at commit 648e854) and, in the 3v1
# cells, the paper's final 3v1 reward (knowledge/rewards/final_3v1.rhai,
# `paper`), each trained by every
# method (learner and base policy from scratch, or learner from the
# cell's teacher: `mappo:teacher`) on three seeds at one budget, and
# evaluated over the 1000 trials. Two units at a time, one per core; each
# unit's figures go to results/learners/units/, so rerunning the script
# goes on where it stopped (delete a unit's file to run it again).
#
#   METHODS="maddpg:none mappo:teacher"  only these methods
#   ENV_STEPS=300000 SEEDS="0 1 2"        the budget and seeds
#   REWARDS="expert final paper"          only these rewards
#   CELLS="3v1:nonlinear 3v1:greedy"       only these cells
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
cd "$root"
cargo build --release --locked --quiet -p corral-evolve
corral=$root/target/release/corral
out=results/learners
runs=target/bench/learners
methods=${METHODS:-maddpg:none maddpg:greedy mappo:none mappo:greedy maddpg:teacher mappo:teacher}
steps=${ENV_STEPS:-300000}
seeds=${SEEDS:-0 1 2}
rewards=${REWARDS:-expert final paper}
mkdir -p "$out/units" "$runs"
cells=${CELLS:-3v1:nonlinear 3v1:greedy 4v2:nonlinear 4v2:greedy}

for cell in $cells; do
  s=${cell%%:*} e=${cell##*:}
  f="$out/units/$s-${e}__greedy-pursuit.json"
  [ -f "$f" ] || { $corral eval --baseline greedy --scenario "$s" --evader "$e" --json > "$f.tmp" && mv "$f.tmp" "$f"; }
done

# One line per unit still to run: cell, reward, algo, base, seed.
todo=()
for cell in $cells; do
  for reward in $rewards; do
    [ "$reward" = paper ] && [ "${cell%%:*}" != 3v1 ] && continue
    for m in $methods; do
      for seed in $seeds; do
        name="${cell/:/-}__${reward}__${m/:/-}__$seed"
        [ -f "$out/units/$name.json" ] || todo+=("$cell $reward $m $seed $name")
      done
    done
  done
done
echo "learners: ${#todo[@]} units to run at $steps env steps"

unit() {
  read -r cell reward m seed name <<< "$1"
  local s=${cell%%:*} e=${cell##*:} algo=${m%%:*} base=${m##*:}
  local r=expert
  [ "$reward" = final ] && r="results/learners/rewards/$s-$e-final.rhai"
  [ "$reward" = paper ] && r=knowledge/rewards/final_3v1.rhai
  local start=(--base "$base" --init scratch)
  [ "$base" = teacher ] && start=(--init teacher)
  local cmd=(corral train --scenario "$s" --evader "$e" --reward "$r" --algo "$algo"
    "${start[@]}" --seed "$seed" --env-steps "$steps")
  local result
  # A unit without its figures file never finished: start its run afresh.
  rm -rf "${runs:?}/$name"
  result=$("$corral" "${cmd[@]:1}" --out "$runs/$name" --json) || { echo "failed $name" >&2; return 1; }
  # The form the actors took (from the teacher, the defaults choose it per cell).
  local base
  base=$(python3 -c 'import json, sys; print(json.load(open(sys.argv[1]))["train"]["base"])' \
    "$runs/$name/manifest.json")
  printf '{"commit": "%s", "command": "%s", "base": "%s", "result": %s}\n' \
    "$commit" "${cmd[*]}" "$base" "$result" > "$out/units/$name.json.tmp"
  mv "$out/units/$name.json.tmp" "$out/units/$name.json"
  echo "done $name"
}
export -f unit
commit=$(git rev-parse --short HEAD)$(git diff --quiet HEAD || echo -dirty)
export corral out runs steps commit
printf '%s\n' "${todo[@]}" | xargs -r -P 2 -I{} bash -c 'unit "$@"' _ {}

machine="$(lscpu | sed -n 's/^Model name: *//p') ($(nproc) cores)"
python3 bench/learners_table.py "$out" "$machine" | tee "$out/table.md"
