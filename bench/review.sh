#!/usr/bin/env bash
# The offline review, measured (results/review/):
# - programs.md: over every trained candidate of the evolution runs left by
#   bench/experiments.sh (results/table*/runs/, or the run folders given),
#   which programs the review would have stopped and how they trained;
# - evolve.md: the main job's evolution (scripts/run's settings) with the
#   review and without it, side by side, per seed: trainings, rejections,
#   the winner. Finished evolutions are kept and reused (target/bench/review).
#
#   SEEDS="0 1 2" bench/review.sh [RUN_DIR...]
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
cd "$root"
scripts/setup run
cargo build --release --locked --quiet -p corral-evolve
corral=$root/target/release/corral
out=results/review
mkdir -p "$out"
commit=$(git rev-parse --short HEAD)$(git diff --quiet HEAD || echo -dirty)
machine="$(lscpu | sed -n 's/^Model name: *//p') ($(nproc) cores)"
runs=("$@")
if [ ${#runs[@]} -eq 0 ]; then
  mapfile -t runs < <(find results/table1/runs results/table2/runs -mindepth 1 -maxdepth 1 -type d \
    \( -name '*__full__*' -o -name '*__rag-only__*' -o -name '*__evolution-only__*' \) | sort)
fi
{
  echo "Made by \`bench/review.sh\` at commit $commit on $machine."
  echo
  python3 bench/review_programs.py "$corral" "${runs[@]}"
} > "$out/programs.md.tmp"
mv "$out/programs.md.tmp" "$out/programs.md"
cat "$out/programs.md" | head -3

seeds=${SEEDS:-0 1 2}
work=target/bench/review
for seed in $seeds; do
  for review in offline off; do
    dir=$work/evolve-$review-$seed
    if [ ! -f "$dir/outcome.json" ]; then
      rm -rf "$dir"
      start=$(date +%s)
      "$corral" evolve --scenario 3v1 --evader greedy --seed "$seed" --review "$review" --out "$dir" --json > /dev/null
      echo $(( $(date +%s) - start )) > "$dir/wall-seconds"
    fi
  done
done
python3 - "$work" "$machine" $seeds > "$out/evolve.md.tmp" <<'PY'
import json, pathlib, sys
work, machine, seeds = pathlib.Path(sys.argv[1]), sys.argv[2], sys.argv[3:]
print(f"Made by `bench/review.sh` on {machine}: `corral evolve --scenario 3v1 --evader greedy "
      f"--seed SEED --review REVIEW` (scripts/run's settings), one run after the other.")
print()
print("| seed | review | commit | candidates trained | programs stopped | rejected | generations | worst trained (success, steps) | best | success | mean capture steps | wall s |")
print("|---|---|---|---|---|---|---|---|---|---|---|---|")
for seed in seeds:
    for review in ["offline", "off"]:
        d = work / f"evolve-{review}-{seed}"
        o = json.loads((d / "outcome.json").read_text())
        commit = json.loads((d / "manifest.json").read_text())["commit"][:7]
        cands = [c for g in o["generations"] for c in g["candidates"]]
        trained = sum(c["status"] == "trained" for c in cands)
        rejected = sum(c["status"] == "rejected" for c in cands)
        stopped = sum(c.get("review_failures", 0) for c in cands)
        e = o["best_eval"]
        worst = min((c["eval"] for c in cands if c.get("eval")),
                    key=lambda x: (x["success_rate"], -x["mean_capture_steps"]))
        wall = (d / "wall-seconds").read_text().strip()
        print(f"| {seed} | {review} | {commit} | {trained} | {stopped} | {rejected} | {len(o['generations'])} | "
              f"{100 * worst['success_rate']:.1f}%, {worst['mean_capture_steps']:.2f} | "
              f"{o['best']} | {100 * e['success_rate']:.1f}% | {e['mean_capture_steps']:.2f} | {wall} |")
PY
mv "$out/evolve.md.tmp" "$out/evolve.md"
cat "$out/evolve.md"
