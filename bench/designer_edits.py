"""What each of the offline designer's edits did in an experiment's evolving
runs: every candidate after generation 0 against the parent it edited, by
the kind of edit (its note's opening words), in mean steps over all trials
(a failure counting as the step limit). Usage:

    python3 bench/designer_edits.py EXPERIMENT_DIR [STEP_LIMIT]

EXPERIMENT_DIR is what `corral experiment --out` made (its `runs/`).
"""

import json
import pathlib
import re
import statistics
import sys

CHANGE = re.compile(r"^// Change from (iter-\d+/cand-\d+) \([^)]*\): (.*)\.$", re.M)

KINDS = [
    ("assignment in place of closing", "in place of the closing term"),
    ("bonus and formation dropped", "the capture bonus and the formation terms"),
    ("bonus and time dropped", "the capture bonus and the time penalties"),
    ("bonus dropped", "component removed: the capture bonus"),
    ("bonus shrunk", "capture bonus x0."),
    ("bonus doubled", "capture bonus x2"),
    ("formation added", "new component: a formation term"),
    ("formation x1.5", "formation term x1.5"),
    ("time penalty added", "new component: a time penalty"),
    ("collision penalty", "collision penalty"),
    ("closing x1.5", "closing term x1.5"),
    ("dominant halved", "dominates"),
]


def steps_all(e, limit):
    sr = e["success_rate"]
    return sr * (e["mean_capture_steps"] if e["successes"] else 0.0) + (1 - sr) * limit


def main():
    root = pathlib.Path(sys.argv[1]) / "runs"
    limit = float(sys.argv[2]) if len(sys.argv) > 2 else 50.0
    by_kind = {}
    for run in sorted(root.iterdir()):
        if "__full__" not in run.name and "__evolution-only__" not in run.name:
            continue
        cands = {}
        for res in run.glob("iter-*/cand-*/result.json"):
            r = json.loads(res.read_text())
            if r["status"] == "trained" and r.get("eval"):
                cands[r["label"]] = (res.parent, r["eval"])
        for label, (d, e) in cands.items():
            m = CHANGE.search((d / "program.rhai").read_text())
            if not m or m.group(1) not in cands:
                continue
            note = m.group(2)
            kind = next((k for k, key in KINDS if key in note), "other (random edits)")
            delta = steps_all(e, limit) - steps_all(cands[m.group(1)][1], limit)
            by_kind.setdefault(kind, []).append((run.name.split("__")[0], delta))
    print("| edit | candidates | cells | median change in steps over all trials | better than the parent |")
    print("|---|---|---|---|---|")
    for kind, rows in sorted(by_kind.items(), key=lambda kv: -len(kv[1])):
        deltas = [d for _, d in rows]
        cells = ", ".join(sorted({c for c, _ in rows}))
        better = sum(d < 0 for d in deltas)
        print(f"| {kind} | {len(rows)} | {cells} | {statistics.median(deltas):+.2f} | {better} of {len(rows)} |")


if __name__ == "__main__":
    main()
