"""Scores an experiment against issue 37's goals, cell by cell, from its
units (the per-seed results), so the check is the same for anyone:

    python3 bench/goals.py EXPERIMENT_DIR [STEP_LIMIT]

Steps are over all trials (a failure counts as STEP_LIMIT, 50 in every
preset). Table I: the full method at >= 99.5% success, fewer steps than
every baseline (greedy pursuit, Apollonius + the table's learner, QMIX) and
than the distilled student, and >= 50% of greedy pursuit's gap to the
reference row closed (75%: the moonshot). Table II: >= 95% success against
nonlinear evaders and >= 90% against greedy ones, fewer steps than every
baseline (greedy pursuit, AAPC+APF). The designer matters in a cell when
the full method is ahead of Apollonius with the same learner by more than
the half-width of the 95% interval of the difference of their seed means
(pooled two-sample t); Table II has no such row.
"""

import json
import math
import pathlib
import statistics
import sys

T975 = [12.706, 4.303, 3.182, 2.776, 2.571, 2.447, 2.365, 2.306, 2.262, 2.228]
BASELINES = {
    "table1": ["greedy", "apollonius-maddpg", "apollonius-qmix"],
    "table2": ["greedy", "aapc-apf"],
}


def steps_all(e, limit):
    sr = e["success_rate"]
    return sr * (e["mean_capture_steps"] if e["successes"] else 0.0) + (1 - sr) * limit


def ahead_by_more_than_interval(a, b):
    """Whether the mean of `a` is below that of `b` by more than the 95%
    interval's half-width of the difference (pooled two-sample t)."""
    n, m = len(a), len(b)
    if n < 2 or m < 2:
        return None, None
    pooled = ((n - 1) * statistics.variance(a) + (m - 1) * statistics.variance(b)) / (n + m - 2)
    half = T975[min(n + m - 3, len(T975) - 1)] * math.sqrt(pooled * (1 / n + 1 / m))
    diff = statistics.mean(b) - statistics.mean(a)
    return diff > half, (diff, half)


def main():
    root = pathlib.Path(sys.argv[1])
    limit = float(sys.argv[2]) if len(sys.argv) > 2 else 50.0
    table = json.loads((root / "manifest.json").read_text())["config"]["table"]
    table = "table1" if table.lower() in ("table1", "tablei") else "table2"
    cells = {}
    for f in sorted((root / "units").glob("*.json")):
        u = json.loads(f.read_text())
        cell = f"{u['scenario']} {u['evader']}"
        cells.setdefault(cell, {}).setdefault(u["method"], []).append(
            (u["eval"]["success_rate"], steps_all(u["eval"], limit))
        )
    print("| cell | full: success, steps | success goal | ahead of | behind | gap closed | designer matters |")
    print("|---|---|---|---|---|---|---|")
    matters = []
    for cell, rows in cells.items():
        if "full" not in rows:
            continue
        mean = lambda m, k: statistics.mean(x[k] for x in rows[m])  # noqa: E731
        sr, st = mean("full", 0), mean("full", 1)
        need = 0.995 if table == "table1" else (0.95 if "nonlinear" in cell else 0.90)
        others = BASELINES[table] + (["student"] if table == "table1" else [])
        present = [m for m in others if m in rows]
        ahead = [m for m in present if st < mean(m, 1)]
        behind = [f"{m} ({mean(m, 1):.2f})" for m in present if st >= mean(m, 1)]
        missing = [m for m in others if m not in rows]
        gap = "-"
        if "greedy" in rows and "reference" in rows:
            g, r = mean("greedy", 1), mean("reference", 1)
            if g - r > 1e-9:
                share = (g - st) / (g - r)
                gap = f"{share:.0%}" + (" (met)" if share >= 0.5 or table == "table2" else " (missed)")
        dm = "-"
        if table == "table1" and "apollonius-maddpg" in rows:
            ok, d = ahead_by_more_than_interval(
                [x[1] for x in rows["full"]], [x[1] for x in rows["apollonius-maddpg"]]
            )
            if ok is not None:
                matters.append(ok)
                dm = f"{'yes' if ok else 'no'} ({d[0]:+.2f} against ±{d[1]:.2f})"
        print(
            f"| {cell} | {sr:.1%}, {st:.2f} | {'met' if sr >= need else 'missed'} (>= {need:.1%}) "
            f"| {', '.join(ahead) or 'none'} | {', '.join(behind) or 'none'}"
            f"{' (not run: ' + ', '.join(missing) + ')' if missing else ''} | {gap} | {dm} |"
        )
    if matters:
        print(f"\nThe designer matters in {sum(matters)} of {len(matters)} cells (the goal: half).")


if __name__ == "__main__":
    main()
