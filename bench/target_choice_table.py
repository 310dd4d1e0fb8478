"""The target-choice table from bench/target_choice.sh's units: per game,
fine-tuning reward and seed, success and mean steps over all trials (a failed trial counts as the
step limit) of the distilled student, the fine-tuned actor and its int8
form, then the mean over the seeds, and training wall time.

usage: target_choice_table.py RESULTS_DIR MACHINE
"""

import json
import pathlib
import statistics
import sys

LIMIT = 50
FORMS = ["student", "fine_tuned", "int8"]


def evaluation(unit: dict, form: str) -> dict:
    # `corral train --json` nests its evaluation; `corral eval --json` does not.
    e = unit[form]
    return e.get("eval", e)


def steps_all(e: dict) -> float:
    # No capture at all leaves no mean capture steps: every trial ran out.
    caught = e["mean_capture_steps"] or LIMIT
    return e["success_rate"] * caught + (1 - e["success_rate"]) * LIMIT


def cell(e: dict) -> str:
    lo, hi = e["success_ci"]
    return f"{100 * e['success_rate']:.1f}% [{100 * lo:.1f}, {100 * hi:.1f}], {steps_all(e):.2f}"


def main() -> None:
    out, machine = pathlib.Path(sys.argv[1]), sys.argv[2]
    games = {}
    for f in sorted((out / "units").glob("*__*__*.json")):
        game, reward, seed = f.stem.split("__")
        games.setdefault((game, reward), []).append((int(seed), json.loads(f.read_text())))
    commits = sorted({u["commit"] for us in games.values() for _, u in us})
    print(f"Made by `bench/target_choice.sh` on {machine}; units from commit(s) {', '.join(commits)}.")
    print("Each cell: success [95% interval], mean steps over all trials, on the 1000 evaluation trials.")
    print()
    print("| game | reward | seed | distilled student | fine-tuned | fine-tuned, int8 | train s |")
    print("|---|---|---|---|---|---|---|")
    for (game, reward), units in sorted(games.items()):
        units.sort(key=lambda u: u[0])
        for seed, u in units:
            cells = " | ".join(cell(evaluation(u, f)) for f in FORMS)
            print(f"| {game} | {reward} | {seed} | {cells} | {u['fine_tuned']['train_seconds']:.0f} |")
        means = []
        for form in FORMS:
            es = [evaluation(u, form) for _, u in units]
            success = statistics.mean(e["success_rate"] for e in es)
            steps = statistics.mean(steps_all(e) for e in es)
            means.append(f"{100 * success:.2f}%, {steps:.2f}")
        seconds = statistics.mean(u["fine_tuned"]["train_seconds"] for _, u in units)
        print(f"| {game} | {reward} | mean of {len(units)} | {' | '.join(means)} | {seconds:.0f} |")


if __name__ == "__main__":
    main()
