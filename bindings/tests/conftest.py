"""Shared fixtures: a scenario, an actor built from seeded numpy weights, and
an actor trained by the `corral` binary (a Rust reference for the tests)."""

from __future__ import annotations

import json
import os
import subprocess
from pathlib import Path

import numpy as np
import pytest

import corral

REPO = Path(__file__).resolve().parents[2]


def random_layers(
    sizes: list[int], activations: list[str], seed: int = 0, scale: float = 0.5
) -> list[dict]:
    """Seeded random layers in the shape `export_actor` takes."""
    rng = np.random.default_rng(seed)
    return [
        {
            "weights": (rng.standard_normal((i, o)) * scale / np.sqrt(i)).astype(np.float32),
            "biases": (rng.standard_normal(o) * 0.1).astype(np.float32),
            "activation": a,
        }
        for i, o, a in zip(sizes[:-1], sizes[1:], activations)
    ]


@pytest.fixture(scope="session")
def scenario() -> corral.Scenario:
    return corral.Scenario("3v1", "greedy")


@pytest.fixture(scope="session")
def random_actor(scenario: corral.Scenario) -> corral.Actor:
    layers = random_layers([11, 64, 64, 2], ["relu", "relu", "tanh"], seed=1)
    return corral.Actor.from_bytes(corral.export_actor(layers, scenario, run_id=7))


def corral_binary() -> Path | None:
    """The `corral` binary: $CORRAL_BIN, else one cargo built in target/."""
    env = os.environ.get("CORRAL_BIN")
    if env:
        return Path(env)
    for profile in ("release", "debug"):
        p = REPO / "target" / profile / "corral"
        if p.exists():
            return p
    return None


@pytest.fixture(scope="session")
def corral_bin() -> Path:
    b = corral_binary()
    if b is None:
        pytest.skip("no corral binary: build it with cargo or set CORRAL_BIN")
    return b


@pytest.fixture(scope="session")
def trained_run(corral_bin: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A short MADDPG run of the real trainer (about 10 s in a debug build),
    a plain actor: enough to capture most of the time, not always."""
    out = tmp_path_factory.mktemp("run") / "run"
    subprocess.run(
        [str(corral_bin), "train", "--scenario", "3v1", "--evader", "greedy",
         "--algo", "maddpg", "--base", "none", "--init", "scratch",
         "--env-steps", "10000", "--trials", "50", "--out", str(out)],
        check=True, capture_output=True, cwd=REPO,
    )
    return out


@pytest.fixture(scope="session")
def trained_actor(trained_run: Path) -> corral.Actor:
    return corral.load_actor(trained_run / "actor.crla")


@pytest.fixture(scope="session")
def trained_eval(trained_run: Path) -> dict:
    return json.loads((trained_run / "eval.json").read_text())
