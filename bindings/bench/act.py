"""Actions per second for a batch of 1024 observations: corral's Actor.act
against the same MLP in numpy (x @ W + b, ReLU, tanh, unit-disk limit), on
the same machine. Not part of the tests.

    target/py-venv/bin/python bindings/bench/act.py [actor.crla]

Without an actor file it uses a 2x64 actor built from seeded weights (the
trainer's shape for 3v1: 11 -> 64 -> 64 -> 2, ReLU, ReLU, tanh).
"""

from __future__ import annotations

import os
import statistics
import sys
import time

import numpy as np

import corral

BATCH = 1024
REPEATS = 200


def numpy_actor(layers: list[dict]):
    ws = [l["weights"] for l in layers]
    bs = [l["biases"] for l in layers]
    acts = [l["activation"] for l in layers]

    def act(x: np.ndarray) -> np.ndarray:
        for w, b, a in zip(ws, bs, acts):
            x = x @ w + b
            if a == "relu":
                np.maximum(x, 0, out=x)
            elif a == "tanh":
                np.tanh(x, out=x)
        norm = np.sqrt((x * x).sum(axis=1, keepdims=True))
        return x / np.maximum(norm, np.float32(1))

    return act


def median_rate(f, obs: np.ndarray) -> float:
    for _ in range(10):
        f(obs)
    times = []
    for _ in range(REPEATS):
        t = time.perf_counter()
        f(obs)
        times.append(time.perf_counter() - t)
    return BATCH / statistics.median(times)


def main() -> None:
    scenario = corral.Scenario("3v1", "greedy")
    if len(sys.argv) > 1:
        actor = corral.load_actor(sys.argv[1])
    else:
        rng = np.random.default_rng(0)
        sizes = [scenario.observation_len, 64, 64, 2]
        layers = [
            ((rng.standard_normal((i, o)) / np.sqrt(i)).astype(np.float32),
             (rng.standard_normal(o) * 0.1).astype(np.float32), a)
            for i, o, a in zip(sizes[:-1], sizes[1:], ["relu", "relu", "tanh"])
        ]
        actor = corral.Actor.from_bytes(corral.export_actor(layers, scenario))
    # Real observations from greedy-pursuit games.
    rows = np.concatenate([corral.rollout(None, scenario, s)["observations"].reshape(-1, actor.observation_len)
                           for s in range(200)])
    obs = np.ascontiguousarray(rows[:BATCH])
    assert obs.shape == (BATCH, actor.observation_len)
    ref = numpy_actor(actor.layers)
    diff = float(np.abs(actor.act(obs) - ref(obs)).max())
    ours = median_rate(actor.act, obs)
    theirs = median_rate(ref, obs)
    threads = os.environ.get("OMP_NUM_THREADS", "default")
    print(f"actor {actor.sizes}, batch {BATCH}, {REPEATS} repeats, numpy {np.__version__} (BLAS threads: {threads})")
    print(f"corral Actor.act : {ours:>12,.0f} actions/s (median)")
    print(f"numpy MLP        : {theirs:>12,.0f} actions/s (median)")
    print(f"ratio corral/numpy: {ours / theirs:.2f}x   (max |difference| {diff:.1e})")


if __name__ == "__main__":
    main()
