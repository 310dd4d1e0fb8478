"""The table of bench/regress.sh: per game, the median ns per env step of REV
and of the tree over the rounds, and the speed ratio REV/tree.

Usage: regress_table.py RUNS_DIR REV ROUNDS "GAME ..."

Reads the criterion results that regress.sh wrote under RUNS_DIR/{old,new}/ROUND.
"""

import json
import pathlib
import statistics
import sys


def per_step_ns(home: pathlib.Path) -> dict[str, float]:
    """Median ns per env step of every benchmark criterion measured under `home`."""
    found = {}
    for meta in home.glob("**/new/benchmark.json"):
        full_id = json.loads(meta.read_text())["full_id"]
        estimates = json.loads((meta.parent / "estimates.json").read_text())
        ns = estimates["median"]["point_estimate"]
        name = full_id.removeprefix("env_step/")
        # A batch iteration steps 1024 games.
        found[name] = ns / 1024 if name.startswith("batch1024/") else ns
    return found


def main() -> None:
    runs, rev, rounds, games = pathlib.Path(sys.argv[1]), sys.argv[2], int(sys.argv[3]), sys.argv[4].split()
    times = {w: [per_step_ns(runs / w / str(r)) for r in range(1, rounds + 1)] for w in ("old", "new")}
    print(f"| game | {rev} ns/step (median, rounds) | tree ns/step | {rev} / tree |")
    print("|---|---|---|---|")
    for g in games:
        old = [t[g] for t in times["old"] if g in t]
        new = [t[g] for t in times["new"] if g in t]
        if not old or not new:
            side = "REV" if not old else "the tree"
            print(f"| {g} | not measured: no such benchmark in {side} | | |")
            continue
        mo, mn = statistics.median(old), statistics.median(new)
        spread = lambda xs: "-".join(f"{x:.0f}" for x in (min(xs), max(xs)))
        print(f"| {g} | {mo:.1f} ({spread(old)}) | {mn:.1f} ({spread(new)}) | {mo / mn:.2f} |")


if __name__ == "__main__":
    main()
