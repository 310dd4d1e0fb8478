"""Side-by-side table of env-steps/s: Corral's criterion medians against the
peers' figures from peers.py, both measured on one pinned core in one run.

usage: report.py PEERS.jsonl CRITERION_DIR
"""

import json
import pathlib
import sys


def corral_rows(criterion: pathlib.Path):
    for bench in sorted((criterion / "env_step").glob("*/new/benchmark.json")):
        meta = json.loads(bench.read_text())
        est = json.loads((bench.parent / "estimates.json").read_text())
        per_iter = meta["throughput"]["Elements"]
        yield meta["function_id"], per_iter * 1e9 / est["median"]["point_estimate"]


def main() -> None:
    peers = [json.loads(line) for line in open(sys.argv[1]) if line.startswith("{")]
    mpe2 = max(p["steps_per_s"] for p in peers if p["peer"].startswith("mpe2"))
    jax_best = max(p["steps_per_s"] for p in peers if p["peer"].startswith("JaxMARL"))
    print("| simulator | envs | env-steps/s (one core) |")
    print("|---|---|---|")
    for p in peers:
        print(f"| {p['peer']} | {p['envs']} | {p['steps_per_s']:,.0f} |")
    print()
    print("| Corral (median) | env-steps/s | x mpe2 (goal 1000) | x JaxMARL best (goal 10) |")
    print("|---|---|---|---|")
    for name, rate in corral_rows(pathlib.Path(sys.argv[2])):
        print(f"| {name} | {rate:,.0f} | {rate / mpe2:,.0f} | {rate / jax_best:.1f} |")


if __name__ == "__main__":
    main()
