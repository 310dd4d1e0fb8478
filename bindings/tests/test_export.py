"""Numpy weights exported into the core's actor format and back."""

from __future__ import annotations

import json
import subprocess

import numpy as np
import pytest

import corral
from conftest import random_layers


def test_trained_actor_round_trips_byte_for_byte(trained_actor, scenario) -> None:
    m = trained_actor.metadata
    again = corral.export_actor(trained_actor.layers, scenario, agent=m["agent"], run_id=m["run_id"])
    assert again == trained_actor.to_bytes()


def test_numpy_weights_round_trip(scenario, tmp_path) -> None:
    layers = random_layers([11, 24, 2], ["tanh", "identity"], seed=9)
    blob = corral.export_actor(layers, scenario, agent=2, run_id=2**63 + 5)
    path = tmp_path / "exported.crla"
    path.write_bytes(blob)
    actor = corral.load_actor(path)
    for want, got in zip(layers, actor.layers):
        assert np.array_equal(want["weights"], got["weights"])
        assert np.array_equal(want["biases"], got["biases"])
        assert want["activation"] == got["activation"]
    assert actor.metadata["agent"] == 2
    assert actor.metadata["run_id"] == 2**63 + 5
    assert actor.to_bytes() == blob
    # Tuples and the reloaded actor's own layers give the same file.
    tuples = [(l["weights"], l["biases"], l["activation"]) for l in layers]
    assert corral.export_actor(tuples, scenario, agent=2, run_id=2**63 + 5) == blob


def test_pytorch_style_linear_layers_run_as_x_at_w_plus_b(scenario) -> None:
    """A torch.nn.Linear stores (out, in): export its transpose. The actor
    then computes x @ W.T + b, as torch does (to float rounding)."""
    rng = np.random.default_rng(4)
    w_torch = rng.standard_normal((2, 11)).astype(np.float32) * 0.1
    b = rng.standard_normal(2).astype(np.float32) * 0.1
    actor = corral.Actor.from_bytes(
        corral.export_actor([(np.ascontiguousarray(w_torch.T), b, "identity")], scenario)
    )
    x = rng.uniform(-1, 1, (100, 11)).astype(np.float32)
    np.testing.assert_allclose(actor.forward(x), x @ w_torch.T + b, atol=1e-6)


def test_exported_actor_runs_in_the_rust_binary(corral_bin, scenario, tmp_path) -> None:
    """`corral eval` (the Rust binary) loads an actor exported from numpy and
    reports exactly what corral.evaluate reports for it."""
    layers = random_layers([11, 16, 2], ["relu", "tanh"], seed=2, scale=3.0)
    path = tmp_path / "numpy.crla"
    path.write_bytes(corral.export_actor(layers, scenario))
    out = subprocess.run(
        [str(corral_bin), "eval", "--actor", str(path), "--scenario", "3v1", "--evader",
         "greedy", "--trials", "40", "--json"],
        check=True, capture_output=True, text=True,
    ).stdout
    rust = json.loads(out.strip().splitlines()[-1])
    py = corral.evaluate(corral.load_actor(path), scenario, 40)
    for k, v in rust.items():
        if v is None:
            assert np.all(np.isnan(py[k]))
        else:
            assert np.array_equal(np.asarray(py[k]), np.asarray(v)), k


def test_a_target_choice_scores_each_evader_and_flies_at_the_best() -> None:
    """A target-choice actor's forward gives one score per evader; act flies
    the unit heading toward the free evader scored highest."""
    scenario = corral.Scenario.from_toml(
        'name = "3v3"\npursuers = 3\nevaders = 3\nevader = "greedy"\n'
    )
    obs_len = 2 + 5 * 3 + 2 * 2
    layers = random_layers([obs_len, 8, 3], ["relu", "identity"], seed=5)
    layers[-1]["weights"][:] = 0.0
    layers[-1]["biases"][:] = np.array([0.2, -0.4, 0.7], dtype=np.float32)
    actor = corral.Actor.from_bytes(corral.export_actor(layers, scenario, base="target-choice"))
    assert actor.metadata["base"] == "target-choice"
    obs = np.zeros((2, obs_len), dtype=np.float32)
    obs[:, 2:17:5] = [[0.5, 0.0, -0.3]]  # evaders' x offsets
    obs[:, 3:18:5] = [[0.0, 0.4, 0.4]]  # and y offsets
    obs[1, 6 + 5 * 2] = 1.0  # row 1: evader 2 captured
    np.testing.assert_allclose(actor.forward(obs), [[0.2, -0.4, 0.7]] * 2)
    heading = actor.act(obs)
    np.testing.assert_allclose(heading[0], np.array([-0.3, 0.4]) / 0.5, atol=1e-6)
    np.testing.assert_allclose(heading[1], [1.0, 0.0], atol=1e-6)
    # Two scores cannot choose among three evaders.
    with pytest.raises(corral.ActorFileError, match="reads 3"):
        corral.export_actor(random_layers([obs_len, 2], ["identity"], seed=1), scenario,
                            base="target-choice")
