#!/usr/bin/env bash
# The default learner on games beyond the presets (bench/scenarios/: more
# pursuers and evaders, a wide arena, another obstacle layout) with the
# expert reward at every default, against greedy pursuit on the same 1000
# evaluation trials. Two runs at a time, one per core; finished runs are
# kept, so rerunning goes on where it stopped. Writes results/beyond/.
#
#   SEEDS="0 1 2"   training seeds
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
cd "$root"
cargo build --release --locked --quiet -p corral-evolve
corral=$root/target/release/corral
out=results/beyond
runs=target/bench/beyond
seeds=${SEEDS:-0 1 2}
commit=$(git rev-parse --short HEAD)$(git diff --quiet HEAD || echo -dirty)
mkdir -p "$out/units" "$runs"
todo=()
for f in bench/scenarios/*.toml; do
  name=$(basename "$f" .toml)
  g="$out/units/${name}__greedy-pursuit.json"
  [ -f "$g" ] || { $corral eval --baseline greedy --scenario "$f" --json > "$g.tmp" && mv "$g.tmp" "$g"; }
  for seed in $seeds; do
    [ -f "$out/units/${name}__default__$seed.json" ] || todo+=("$f $name $seed")
  done
done
echo "beyond: ${#todo[@]} runs to do"
unit() {
  read -r f name seed <<< "$1"
  local result
  rm -rf "${runs:?}/${name}__$seed"
  result=$("$corral" train --scenario "$f" --seed "$seed" --out "$runs/${name}__$seed" --json) ||
    { echo "failed $name $seed" >&2; return 1; }
  printf '{"commit": "%s", "command": "corral train --scenario %s --seed %s", "result": %s}\n' \
    "$commit" "$f" "$seed" "$result" > "$out/units/${name}__default__$seed.json.tmp"
  mv "$out/units/${name}__default__$seed.json.tmp" "$out/units/${name}__default__$seed.json"
  echo "done $name $seed"
}
export -f unit
export corral out runs commit
printf '%s\n' "${todo[@]}" | xargs -r -P 2 -I{} bash -c 'unit "$@"' _ {}
python3 - "$out" "$(lscpu | sed -n 's/^Model name: *//p') ($(nproc) cores)" <<'PY' | tee "$out/table.md"
import json, pathlib, statistics, sys
out, machine = pathlib.Path(sys.argv[1]), sys.argv[2]
def steps_all(e, limit=50):
    return e["success_rate"] * e["mean_capture_steps"] + (1 - e["success_rate"]) * limit
units = sorted((out / "units").glob("*__default__*.json"))
commits = sorted({json.loads(f.read_text())["commit"] for f in units})
print(f"Made by `bench/beyond.sh` on {machine}; runs from commit(s) {', '.join(commits)}.")
print("Expert reward, every training default; 1000 evaluation trials per run.\n")
print("| game | greedy pursuit: success | steps over all trials | default learner: success (min) | steps over all trials | train s |")
print("|---|---|---|---|---|---|")
for g in sorted((out / "units").glob("*__greedy-pursuit.json")):
    name = g.name.split("__")[0]
    base = json.loads(g.read_text())
    runs = [json.loads(f.read_text())["result"] for f in units if f.name.startswith(name + "__")]
    if not runs:
        continue
    ev = [r["eval"] for r in runs]
    s = [steps_all(e) for e in ev]
    print(f"| {name} ({len(runs)} seeds) | {100 * base['success_rate']:.1f}% | {steps_all(base):.2f} | "
          f"{100 * statistics.mean(e['success_rate'] for e in ev):.1f}% ({100 * min(e['success_rate'] for e in ev):.1f}%) | "
          f"{statistics.mean(s):.2f} | {statistics.mean(r['train_seconds'] for r in runs):.0f} |")
PY
