#!/usr/bin/env python3
"""results/cluster/overhead.md from bench/cluster.sh's runs: per executor, the
median wall time of a run and, per job, the median time from submission to
result minus the worker's own time and minus its training time."""

import json
import pathlib
import platform
import statistics
import sys

out, commit, repeats, steps = pathlib.Path(sys.argv[1]), sys.argv[2], sys.argv[3], sys.argv[4]
walls = {}
for line in (out / "wall.txt").read_text().split("\n"):
    if line.strip():
        ex, _, wall = line.split()
        walls.setdefault(ex, []).append(float(wall) / 1000)

rows = []
for ex in ["local", "ray", "slurm"]:
    over_worker, over_train, worker = [], [], []
    for train in sorted(out.glob(f"{ex}-*/iter-*/cand-*/train")):
        w = json.loads((train / "worker.json").read_text())
        worker.append(w["seconds"])
        c = train / "cluster.json"
        if c.exists():
            c = json.loads(c.read_text())
            over_worker.append(c["seconds"] - w["seconds"])
            over_train.append(c["seconds"] - w["train_seconds"])
    med = lambda v: f"{statistics.median(v):.2f}" if v else "-"
    rows.append(
        f"| {ex} | {len(walls[ex])} | {med(walls[ex])} | {len(worker)} | {med(worker)} "
        f"| {med(over_worker)} | {med(over_train)} |"
    )

cpu = "unknown"
for line in open("/proc/cpuinfo"):
    if line.startswith("model name"):
        cpu = line.split(":", 1)[1].strip()
        break
print(f"""# Cluster executors: cost per job

Measured by `bench/cluster.sh` (REPEATS={repeats}, STEPS={steps}) at commit
{commit} on {cpu}, {platform.machine()}, 2 cores: each run is `corral evolve`
of one generation of 2 candidates on 3v1 ({steps} transitions, 200 trials),
on one machine that is also the one-node Ray head (Ray 2.61) and the
one-node Slurm cluster (Slurm 22.05). Medians in seconds.

| executor | runs | wall per run | jobs | worker time per job | submit to result minus worker time | submit to result minus training |
|---|---|---|---|---|---|---|
""" + "\n".join(rows) + """

"Worker time" is the job on the worker (training and evaluation); the
overhead beyond it is submission, the worker process starting (Ray: the
runtime environment and the driver; Slurm: the scheduler's cycle), polling
(every 0.5 s), and the directory coming back (Ray: base64 in the job log;
Slurm: a copy from the spool). A run's wall time adds, for the clusters,
connecting (a probe job that reports the platform; Ray: uploading the
worker binary, once per binary).
""")
