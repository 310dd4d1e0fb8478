#!/usr/bin/env bash
# Time to quality against PyTorch, side by side in one run: the same game
# (3v1 against the greedy evader), the same expert reward and the same
# checkpoint trials (200 on CHECKPOINT_SEED, every 25k transitions), with
# Corral's MADDPG (`--algo maddpg --base none`) on core 0 and the PyTorch
# MADDPG of bench/peers/maddpg_train_torch.py on core 1, then Corral's
# default learner (MAPPO, residual on greedy pursuit) on core 0. Quality:
# 95% success and mean steps over all trials within 10% of greedy pursuit's
# on the same trials. Writes target/bench/ttq/ and results/time-to-quality.md.
#
#   SEEDS="0 1 2" ENV_STEPS=300000   the seeds and the budget of every run
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
cd "$root"
seeds=${SEEDS:-0 1 2}
steps=${ENV_STEPS:-300000}
out=target/bench/ttq
venv=target/torch-venv

cargo build --release --locked --quiet -p corral-evolve
bindings/install >/dev/null
[ -x "$venv/bin/python" ] || python3 -m venv "$venv"
"$venv/bin/python" -c 'import torch, numpy, mcap, zstandard' 2>/dev/null ||
  "$venv/bin/pip" install --quiet --disable-pip-version-check torch "numpy>=1.24" "mcap>=1.2,<2" "zstandard>=0.22"
"$venv/bin/pip" install --quiet --disable-pip-version-check --force-reinstall --no-deps target/bindings/wheels/corral-*.whl

rm -rf "$out" && mkdir -p "$out"
corral_run() { # core algo base seed
  taskset -c "$1" target/release/corral train --scenario 3v1 --evader greedy --algo "$2" --base "$3" --init scratch \
    --seed "$4" --env-steps "$steps" --trials 1000 --out "$out/corral-$2-$3-$4" --json > "$out/corral-$2-$3-$4.json"
}
(for s in $seeds; do corral_run 0 maddpg none "$s"; done; for s in $seeds; do corral_run 0 mappo greedy "$s"; done) &
(for s in $seeds; do
  taskset -c 1 "$venv/bin/python" bench/peers/maddpg_train_torch.py --seed "$s" --env-steps "$steps" > "$out/torch-$s.jsonl"
done) &
wait

machine="$(lscpu | sed -n 's/^Model name: *//p') ($(nproc) cores)"
commit=$(git rev-parse --short HEAD)$(git diff --quiet HEAD || echo -dirty)
"$venv/bin/python" - "$out" "$machine" "$commit" "$seeds" <<'PY' | tee results/time-to-quality.md
import json, pathlib, statistics, sys
import corral
out, machine, commit, seeds = pathlib.Path(sys.argv[1]), sys.argv[2], sys.argv[3], sys.argv[4].split()
sc = corral.Scenario("3v1", "greedy")
g = corral.evaluate(None, sc, 200, 1 << 41, threads=1)
greedy = g["success_rate"] * g["mean_capture_steps"] + (1 - g["success_rate"]) * sc.step_limit
bar = 1.1 * greedy

def lines(path):
    return [json.loads(l) for l in path.read_text().splitlines() if l.strip()]

def first(cps):
    for c in cps:
        if c["success_rate"] >= 0.95 and c["steps_all"] <= bar:
            return c
    return None

rows = {"PyTorch MADDPG": [lines(out / f"torch-{s}.jsonl") for s in seeds],
        "Corral MADDPG": [lines(out / f"corral-maddpg-none-{s}/checkpoints.jsonl") for s in seeds],
        "Corral MAPPO residual (default)": [lines(out / f"corral-mappo-greedy-{s}/checkpoints.jsonl") for s in seeds]}
print(f"Made by `bench/time_to_quality.sh` on {machine}, commit {commit}; 3v1 against the greedy evader, "
      f"expert reward, one core per learner, seeds {', '.join(seeds)}.")
print(f"Quality: at a checkpoint (200 trials on the checkpoint seeds), >= 95% success and mean steps over all "
      f"trials <= {bar:.2f} (greedy pursuit's {greedy:.2f} + 10%). Time: wall seconds of training, "
      f"checkpoint trials included.\n")
print("| learner | seconds to quality, per seed | median | env steps to quality | best steps over all trials | seconds for the whole budget |")
print("|---|---|---|---|---|---|")
med = {}
for name, runs in rows.items():
    hits = [first(r) for r in runs]
    secs = [h["seconds"] if h else None for h in hits]
    done = [s for s in secs if s is not None]
    med[name] = statistics.median(done) if len(done) == len(secs) else None
    fmt = lambda x: "not reached" if x is None else f"{x:.1f}"
    print(f"| {name} | {', '.join(fmt(s) for s in secs)} | {fmt(med[name])} | "
          f"{', '.join('-' if h is None else str(h['env_steps']) for h in hits)} | "
          f"{min(c['steps_all'] for r in runs for c in r):.2f} | "
          f"{statistics.median(r[-1]['seconds'] for r in runs):.0f} |")
# A peer that never reached quality is at least as slow as its whole budget.
t = med["PyTorch MADDPG"]
bound = t is None
if bound:
    t = statistics.median(r[-1]["seconds"] for r in rows["PyTorch MADDPG"])
for name in ("Corral MADDPG", "Corral MAPPO residual (default)"):
    if med[name]:
        ratio = f"at least {t / med[name]:.1f}x" if bound else f"{t / med[name]:.1f}x"
        print(f"\n{name}: {ratio} faster to quality than PyTorch MADDPG (medians).", end="")
print()
PY
