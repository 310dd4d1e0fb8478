#!/usr/bin/env bash
# The target-choice actor against greedy evaders (issue 37): in 4v2 and
# among the corridors, on three seeds, the actor that only chooses which
# evader its pursuer chases (`--base target-choice --init teacher`:
# distilled by DAgger from the planner over target choices, then fine-tuned
# by MAPPO with a reward), evaluated on the 1000 trials as the distilled
# student, as the fine-tuned actor, and as that actor quantised to int8. One unit at a time (each trains on every core); each unit's figures
# go to results/target-choice/units/, so rerunning the script goes on where
# it stopped (delete a unit's file to run it again).
#
#   REWARD=expert                    the built-in expert reward, or a program
#                                    (results/target-choice/rewards/team.rhai)
#   SCENARIOS="4v2 4v2-corridors"   only these games
#   ENV_STEPS=300000 SEEDS="0 1 2"  the budget and seeds
#   CONFIG=file.toml                 training settings over the defaults
#                                    (results/target-choice/configs/), named
#                                    in the units after the reward
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
cd "$root"
cargo build --release --locked --quiet -p corral-evolve
corral=$root/target/release/corral
out=results/target-choice
runs=target/bench/target-choice
scenarios=${SCENARIOS:-4v2 4v2-corridors}
steps=${ENV_STEPS:-300000}
seeds=${SEEDS:-0 1 2}
reward=${REWARD:-expert}
label=$(basename "$reward" .rhai)${CONFIG:+-$(basename "$CONFIG" .toml)}
config=()
[ -n "${CONFIG:-}" ] && config=(--config "$CONFIG")
mkdir -p "$out/units" "$runs"
commit=$(git rev-parse --short HEAD)$(git diff --quiet HEAD || echo -dirty)

for seed in $seeds; do
  for s in $scenarios; do
    name="$s-greedy__${label}__$seed"
    [ -f "$out/units/$name.json" ] && continue
    dir=$runs/$name
    # A unit without its figures file never finished: start its run afresh.
    rm -rf "${dir:?}"
    cmd=(corral train --scenario "$s" --evader greedy --base target-choice --init teacher
      --reward "$reward" "${config[@]}" --seed "$seed" --env-steps "$steps")
    echo "start $name $(date -u +%FT%TZ)"
    # A cache of the game and seed's own, apart from the user's: its student
    # is distilled once for every reward.
    export CORRAL_CACHE_DIR=$root/$runs/cache/$s-$seed
    tuned=$("$corral" "${cmd[@]:1}" --out "$dir" --json)
    # The student this run started from: the kept one whose rounds it logged.
    python3 - "$dir" "$CORRAL_CACHE_DIR"/students/*.json <<'EOF'
import json, sys
run, kept = sys.argv[1], sys.argv[2:]
logged = [json.loads(line)["loss"] for line in open(f"{run}/distill.jsonl")]
for path in kept:
    k = json.load(open(path))
    if [r["loss"] for r in k["rounds"]] == logged:
        open(f"{run}/student.crla", "wb").write(bytes(k["actor"]))
        break
else:
    sys.exit(f"no kept student matches {run}/distill.jsonl")
EOF
    student=$("$corral" eval --actor "$dir/student.crla" --scenario "$s" --evader greedy --json)
    "$corral" export "$dir/actor.crla" --quantize int8 --scenario "$s" \
      --out "$dir/actor-int8.crla" > /dev/null
    int8=$("$corral" eval --actor "$dir/actor-int8.crla" --scenario "$s" --evader greedy --json)
    printf '{"commit": "%s", "command": "%s", "student": %s, "fine_tuned": %s, "int8": %s}\n' \
      "$commit" "${cmd[*]}" "$student" "$tuned" "$int8" > "$out/units/$name.json.tmp"
    mv "$out/units/$name.json.tmp" "$out/units/$name.json"
    echo "done $name $(date -u +%FT%TZ)"
  done
done

machine="$(lscpu | sed -n 's/^Model name: *//p') ($(nproc) cores)"
python3 bench/target_choice_table.py "$out" "$machine" | tee "$out/table.md"
