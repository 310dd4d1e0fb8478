#!/usr/bin/env bash
# A learner on games beyond the presets (bench/scenarios/: more pursuers
# and evaders, a wide arena, another obstacle layout) with the expert reward
# at every other default, against greedy pursuit on the same 1000
# evaluation trials. Two runs at a time, one per core; finished runs are
# kept, so rerunning goes on where it stopped. Writes results/beyond/.
#
#   ALGO=mappo BASE=greedy INIT=scratch   the learner (default: the
#                            training defaults, MAPPO from the teacher,
#                            named `mappo-teacher`)
#   SEEDS="0 1 2"            training seeds
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
cd "$root"
cargo build --release --locked --quiet -p corral-evolve
corral=$root/target/release/corral
out=results/beyond
runs=target/bench/beyond
seeds=${SEEDS:-0 1 2}
flags=${ALGO:+--algo $ALGO}${BASE:+ --base $BASE}${INIT:+ --init $INIT}
method=${ALGO:-mappo}${BASE:+-$BASE}${INIT:+-$INIT}
[ -n "${ALGO:-}${BASE:-}${INIT:-}" ] || method=mappo-teacher
commit=$(git rev-parse --short HEAD)$(git diff --quiet HEAD || echo -dirty)
mkdir -p "$out/units" "$runs"
todo=()
for f in bench/scenarios/*.toml; do
  name=$(basename "$f" .toml)
  g="$out/units/${name}__greedy-pursuit.json"
  [ -f "$g" ] || { $corral eval --baseline greedy --scenario "$f" --json > "$g.tmp" && mv "$g.tmp" "$g"; }
  for seed in $seeds; do
    [ -f "$out/units/${name}__${method}__$seed.json" ] || todo+=("$f $name $seed")
  done
done
echo "beyond: ${#todo[@]} runs to do"
unit() {
  read -r f name seed <<< "$1"
  local result
  local unit="$out/units/${name}__${method}__$seed.json"
  rm -rf "${runs:?}/${name}__${method}__$seed"
  # shellcheck disable=SC2086 # $flags holds whole flags
  result=$("$corral" train --scenario "$f" $flags --seed "$seed" --out "$runs/${name}__${method}__$seed" --json) ||
    { echo "failed $name $seed" >&2; return 1; }
  # The form the game's actors took (the defaults choose it per game).
  base=$(python3 -c 'import json, sys; print(json.load(open(sys.argv[1]))["train"]["base"])' \
    "$runs/${name}__${method}__$seed/manifest.json")
  printf '{"commit": "%s", "command": "corral train --scenario %s %s --seed %s", "base": "%s", "result": %s}\n' \
    "$commit" "$f" "$flags" "$seed" "$base" "$result" > "$unit.tmp"
  mv "$unit.tmp" "$unit"
  echo "done $name $seed"
}
export -f unit
export corral out runs commit flags method
printf '%s\n' "${todo[@]}" | xargs -r -P 2 -I{} bash -c 'unit "$@"' _ {}
python3 - "$out" "$(lscpu | sed -n 's/^Model name: *//p') ($(nproc) cores)" <<'PY' | tee "$out/table.md"
import json, pathlib, statistics, sys
out, machine = pathlib.Path(sys.argv[1]), sys.argv[2]
def steps_all(e, limit=50):
    return e["success_rate"] * e["mean_capture_steps"] + (1 - e["success_rate"]) * limit
units = [f for f in sorted((out / "units").glob("*__*__*.json"))]
commits = sorted({json.loads(f.read_text())["commit"] for f in units})
print(f"Made by `bench/beyond.sh` on {machine}; runs from commit(s) {', '.join(commits)}.")
print("Expert reward; 1000 evaluation trials per run; `mappo-teacher` is the training defaults, "
      "with the form each game's actors took (`none`: the command, `target-choice`).\n")
print("| game | method | success (min over seeds) | steps over all trials | train s |")
print("|---|---|---|---|---|")
for g in sorted((out / "units").glob("*__greedy-pursuit.json")):
    name = g.name.split("__")[0]
    base = json.loads(g.read_text())
    print(f"| {name} | greedy pursuit | {100 * base['success_rate']:.1f}% | {steps_all(base):.2f} | - |")
    methods = {}
    for f in units:
        game, method, _seed = f.stem.split("__")
        if game == name:
            unit = json.loads(f.read_text())
            # Units made before the base was recorded ran the method's own.
            label = f"{method}, {unit['base']}" if "base" in unit else method
            methods.setdefault(label, []).append(unit["result"])
    for method, runs in sorted(methods.items()):
        ev = [r["eval"] for r in runs]
        s = [steps_all(e) for e in ev]
        print(f"| {name} | {method} ({len(runs)} seeds) | "
              f"{100 * statistics.mean(e['success_rate'] for e in ev):.1f}% ({100 * min(e['success_rate'] for e in ev):.1f}%) | "
              f"{statistics.mean(s):.2f} | {statistics.mean(r['train_seconds'] for r in runs):.0f} |")
PY
