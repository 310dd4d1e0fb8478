"""Which programs of finished evolution runs the offline review would have
stopped, and how those trained: each candidate's program (program.rhai) is
reviewed with `corral reward check --review` in its run's game, with its
run's learner's discount, and set beside its recorded success.

usage: review_programs.py CORRAL RUN_DIR... > table.md
"""

import json
import statistics
import pathlib
import subprocess
import sys

LOW = 0.9


def review(corral: str, program: pathlib.Path, scenario: str, evader: str | None, algo: str) -> dict:
    cmd = [corral, "reward", "check", str(program), "--scenario", scenario, "--review", "--json",
           "--algo", algo]
    if evader:
        cmd += ["--evader", evader]
    out = subprocess.run(cmd, capture_output=True, text=True, check=False)
    if not out.stdout.strip():
        raise SystemExit(f"{program}: {out.stderr.strip()}")
    return json.loads(out.stdout)


def main() -> None:
    corral, runs = sys.argv[1], [pathlib.Path(p) for p in sys.argv[2:]]
    rows = []
    for run in runs:
        config = json.loads((run / "manifest.json").read_text())["config"]
        algo = config["train"].get("algo", "maddpg")
        first = len(rows)
        for result in sorted(run.glob("iter-*/cand-*/result.json")):
            r = json.loads(result.read_text())
            program = result.parent / "program.rhai"
            if not r.get("eval") or not program.exists():
                continue
            v = review(corral, program, config["scenario"], config.get("evader"), algo)
            failed = [s["step"] for s in v["steps"] if not s["passed"]]
            rows.append([run.name, r["label"], r["eval"]["success_rate"], v["passed"], failed, 0.0])
        best = max((row[2] for row in rows[first:]), default=0.0)
        for row in rows[first:]:
            row[5] = best
    stopped = [r for r in rows if not r[3]]
    low = [r for r in rows if r[2] < LOW]
    print(f"{len(rows)} trained programs from {len(runs)} runs; the offline review stops {len(stopped)}, "
          f"of which {sum(r[2] < LOW for r in stopped)} trained to under {LOW:.0%} success; "
          f"{len(low)} programs trained to under {LOW:.0%}, of which the review stops {sum(not r[3] for r in low)}.")
    short = lambda rs: statistics.mean(100 * (r[5] - r[2]) for r in rs) if rs else float("nan")
    passed = [r for r in rows if r[3]]
    print(f"Success below the best of the program's own run, mean: {short(stopped):.1f} points for the "
          f"stopped programs, {short(passed):.1f} for the others.")
    print()
    print("The programs the review stops:")
    print()
    print("| run | candidate | success | the run's best | failed steps |")
    print("|---|---|---|---|---|")
    for run, label, success, passed, failed, best in rows:
        if not passed:
            print(f"| {run} | {label} | {100 * success:.1f}% | {100 * best:.1f}% | {', '.join(failed)} |")


if __name__ == "__main__":
    main()
