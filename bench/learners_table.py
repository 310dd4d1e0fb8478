"""The learner matrix's table from bench/learners.sh's units: per Table I
cell, reward and method, the mean over seeds of success, mean steps over all
trials (a failed trial counts as the step limit), the share of the gap
between greedy pursuit and the committed reference row closed, and training
wall time on one core.

usage: learners_table.py RESULTS_DIR MACHINE
"""

import json
import pathlib
import statistics
import sys

CELLS = ["3v1-nonlinear", "3v1-greedy", "4v2-nonlinear", "4v2-greedy"]
LIMIT = 50


def steps_all(e: dict) -> float:
    # No capture at all leaves no mean capture steps: every trial ran out.
    caught = e["mean_capture_steps"] or LIMIT
    return e["success_rate"] * caught + (1 - e["success_rate"]) * LIMIT


def main() -> None:
    out, machine = pathlib.Path(sys.argv[1]), sys.argv[2]
    # The reference row of the committed Table I, on the same trial seeds.
    table1 = json.loads(pathlib.Path("results/table1/table.json").read_text())
    reference = dict(table1["rows"])["reference"]
    units = {}
    for f in sorted((out / "units").glob("*__*__*__*.json")):
        cell, reward, method, _seed = f.stem.split("__")
        unit = json.loads(f.read_text())
        # From the teacher the form is the cell's; units made before it
        # was recorded name their base in the method.
        if method.endswith("-teacher") and "base" in unit:
            method = f"{method} ({unit['base']})"
        units.setdefault((cell, reward, method), []).append(unit)
    commits = sorted({u["commit"] for us in units.values() for u in us})
    print(f"Made by `bench/learners.sh` on {machine}; units from commit(s) {', '.join(commits)}.")
    print("Each row: mean over the seeds (their number in brackets) of 1000 evaluation trials.")
    print()
    print("| cell | reward | method | success | steps over all trials | gap closed | train s |")
    print("|---|---|---|---|---|---|---|")
    for k, cell in enumerate(CELLS):
        greedy = json.loads((out / "units" / f"{cell}__greedy-pursuit.json").read_text())
        g, ref = steps_all(greedy), reference[k]["steps_all"]
        print(f"| {cell} | - | greedy pursuit | {100 * greedy['success_rate']:.1f}% | {g:.2f} | - | - |")
        for (c, reward, method), us in sorted(units.items()):
            if c != cell:
                continue
            evals = [u["result"]["eval"] for u in us]
            success = statistics.mean(e["success_rate"] for e in evals)
            alls = [steps_all(e) for e in evals]
            mean = statistics.mean(alls)
            spread = f" ± {statistics.stdev(alls):.2f}" if len(alls) > 1 else ""
            gap = (g - mean) / (g - ref)
            secs = statistics.mean(u["result"]["train_seconds"] for u in us)
            print(f"| {cell} | {reward} | {method} ({len(us)}) | {100 * success:.1f}% "
                  f"(min {100 * min(e['success_rate'] for e in evals):.1f}%) | {mean:.2f}{spread} | "
                  f"{100 * gap:+.0f}% | {secs:.0f} |")
        print(f"| {cell} | - | reference row | 100.0% | {ref:.2f} | +100% | - |")


if __name__ == "__main__":
    main()
