"""Every bad input raises a Python exception that says what was expected."""

from __future__ import annotations

import numpy as np
import pytest

import corral
from conftest import random_layers


# --- Actor.act -------------------------------------------------------------

@pytest.mark.parametrize("dtype", [np.float64, np.float16, np.int32, np.int64, bool])
def test_act_rejects_other_dtypes(random_actor, dtype) -> None:
    with pytest.raises(TypeError, match="float32"):
        random_actor.act(np.zeros(11, dtype=dtype))


@pytest.mark.parametrize("obs", [[0.0] * 11, (0.0,) * 11, 3.0, "obs", None])
def test_act_rejects_non_arrays(random_actor, obs) -> None:
    with pytest.raises(TypeError, match="numpy array of dtype float32"):
        random_actor.act(obs)


@pytest.mark.parametrize("shape", [(10,), (12,), (0,), (4, 10), (2, 3, 11), (), (11, 1)])
def test_act_rejects_wrong_shapes(random_actor, shape) -> None:
    with pytest.raises(ValueError, match=r"shape \(11,\) or \(N, 11\)"):
        random_actor.act(np.zeros(shape, dtype=np.float32))


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_act_rejects_non_finite_values(random_actor, bad) -> None:
    obs = np.zeros((100, 11), dtype=np.float32)
    obs[70, 4] = bad
    with pytest.raises(ValueError, match="row 70: observation value 4 is not a finite number"):
        random_actor.act(obs)
    with pytest.raises(ValueError, match="not a finite"):
        random_actor.act(obs[70])


# --- actor files -------------------------------------------------------------

def test_missing_file(tmp_path) -> None:
    with pytest.raises(FileNotFoundError, match="nope.crla"):
        corral.load_actor(tmp_path / "nope.crla")
    with pytest.raises(OSError):
        corral.load_actor(tmp_path)


def test_corrupt_files_name_what_is_wrong(random_actor, tmp_path) -> None:
    blob = random_actor.to_bytes()
    assert issubclass(corral.ActorFileError, ValueError)
    cases = {
        b"": "truncated",
        b"CRL": "truncated",
        b"XXXX" + blob[4:]: "bad magic",
        blob[:-1]: "truncated",
        blob + b"\0": "header implies",
        blob[:200] + bytes([blob[200] ^ 1]) + blob[201:]: "corrupt: checksum",
        blob[:4] + b"\x08\x00" + blob[6:]: "version 8 is not supported",
    }
    for data, words in cases.items():
        path = tmp_path / "bad.crla"
        path.write_bytes(data)
        with pytest.raises(corral.ActorFileError, match=words) as e:
            corral.load_actor(path)
        assert "bad.crla" in str(e.value)
        with pytest.raises(corral.ActorFileError, match=words):
            corral.Actor.from_bytes(data)


def test_every_truncation_and_byte_flip_raises(random_actor) -> None:
    blob = random_actor.to_bytes()
    for n in range(len(blob)):
        with pytest.raises(corral.ActorFileError):
            corral.Actor.from_bytes(blob[:n])
    for at in range(0, len(blob), 7):
        flipped = bytearray(blob)
        flipped[at] ^= 0x5A
        with pytest.raises(corral.ActorFileError):
            corral.Actor.from_bytes(bytes(flipped))


def test_from_bytes_wants_bytes() -> None:
    with pytest.raises(TypeError):
        corral.Actor.from_bytes("CRLA")  # type: ignore[arg-type]


# --- export_actor ------------------------------------------------------------

def good() -> list[dict]:
    return random_layers([11, 8, 2], ["relu", "tanh"])


def test_export_rejects_wrong_dtypes(scenario) -> None:
    layers = good()
    layers[0]["weights"] = layers[0]["weights"].astype(np.float64)
    with pytest.raises(TypeError, match="layer 0 weights must have dtype float32, got float64"):
        corral.export_actor(layers, scenario)
    layers = good()
    layers[1]["biases"] = [0.0, 0.0]
    with pytest.raises(TypeError, match="layer 1 biases must be a numpy array"):
        corral.export_actor(layers, scenario)


def test_export_rejects_wrong_shapes(scenario) -> None:
    layers = good()
    layers[0]["biases"] = np.zeros(7, dtype=np.float32)
    with pytest.raises(ValueError, match=r"layer 0 biases must have shape \(8,\)"):
        corral.export_actor(layers, scenario)
    layers = good()
    layers[0]["weights"] = np.zeros(88, dtype=np.float32)
    with pytest.raises(ValueError, match="must be 2-D"):
        corral.export_actor(layers, scenario)
    with pytest.raises(corral.ActorFileError, match="first layer reads 12 inputs, the observation has 11"):
        corral.export_actor(random_layers([12, 8, 2], ["relu", "tanh"]), scenario)
    with pytest.raises(corral.ActorFileError, match="last layer gives 3 outputs"):
        corral.export_actor(random_layers([11, 8, 3], ["relu", "tanh"]), scenario)
    with pytest.raises(corral.ActorFileError, match="layer 1"):
        corral.export_actor(random_layers([11, 8, 2], ["relu", "tanh"])[:1]
                            + random_layers([9, 2], ["tanh"]), scenario)
    with pytest.raises(corral.ActorFileError, match="0 layers"):
        corral.export_actor([], scenario)


def test_export_rejects_bad_values(scenario) -> None:
    layers = good()
    layers[1]["weights"][3, 1] = np.nan
    with pytest.raises(corral.ActorFileError, match="layer 1 holds a NaN or infinite parameter"):
        corral.export_actor(layers, scenario)
    layers = good()
    layers[0]["activation"] = "sigmoid"
    with pytest.raises(ValueError, match='unknown activation "sigmoid"'):
        corral.export_actor(layers, scenario)
    layers[0]["activation"] = 1
    with pytest.raises(TypeError, match="activation must be a string"):
        corral.export_actor(layers, scenario)
    for agent in (-1, 3, 255):
        with pytest.raises(ValueError, match="agent must be None"):
            corral.export_actor(good(), scenario, agent=agent)
    with pytest.raises(ValueError, match='no "biases" entry'):
        corral.export_actor([{"weights": good()[0]["weights"], "activation": "relu"}], scenario)
    with pytest.raises(ValueError, match=r"expected \(weights, biases, activation\)"):
        corral.export_actor([(good()[0]["weights"],)], scenario)
    with pytest.raises(TypeError, match="layers must be a list"):
        corral.export_actor(3, scenario)  # type: ignore[arg-type]
    with pytest.raises(TypeError, match="layer 0: expected a dict"):
        corral.export_actor([3], scenario)  # type: ignore[list-item]
    with pytest.raises(TypeError):
        corral.export_actor(good(), "3v1")  # type: ignore[arg-type]


# --- scenarios ---------------------------------------------------------------

def test_bad_scenarios_name_the_problem(tmp_path) -> None:
    assert issubclass(corral.ScenarioError, ValueError)
    with pytest.raises(corral.ScenarioError, match="unknown scenario `5v5-greedy`.*3v1-greedy"):
        corral.Scenario("5v5")
    with pytest.raises(corral.ScenarioError, match='evader must be "greedy" or "nonlinear"'):
        corral.Scenario("3v1", "fast")
    with pytest.raises(corral.ScenarioError, match="unknown field `speed`"):
        corral.Scenario.from_toml('pursuers = 3\nevaders = 1\nevader = "greedy"\nspeed = 2\n')
    with pytest.raises(corral.ScenarioError, match="capture_radius"):
        corral.Scenario.from_toml('pursuers = 3\nevaders = 1\nevader = "greedy"\ncapture_radius = -1.0\n')
    with pytest.raises(corral.ScenarioError, match="reading scenario file"):
        corral.Scenario(tmp_path / "missing.toml")


# --- rollout, evaluate, Game -------------------------------------------------

def test_actor_that_does_not_fit_the_scenario(random_actor) -> None:
    four = corral.Scenario("4v2")
    with pytest.raises(corral.ActorFileError, match="trained for 3v1 .* cannot run in a 4v2"):
        corral.rollout(random_actor, four, 0)
    with pytest.raises(corral.ActorFileError, match="cannot run in a 4v2"):
        corral.evaluate(random_actor, four, 10)


def test_bad_policy_arguments(random_actor, scenario) -> None:
    with pytest.raises(TypeError, match="actor must be an Actor"):
        corral.rollout("greedy", scenario, 0)
    with pytest.raises(TypeError, match="actor must be an Actor"):
        corral.evaluate([random_actor, 3], scenario, 10)
    with pytest.raises(ValueError, match="one per pursuer \\(3\\), not 2"):
        corral.evaluate([random_actor] * 2, scenario, 10)
    with pytest.raises(ValueError, match="at least 1"):
        corral.evaluate(random_actor, scenario, 0)
    with pytest.raises(OverflowError):
        corral.rollout(random_actor, scenario, -1)
    solo = corral.Actor.from_bytes(corral.export_actor(good(), scenario, agent=1))
    with pytest.raises(ValueError, match="trained for pursuer 1 alone"):
        corral.evaluate(solo, scenario, 10)
    with pytest.raises(ValueError, match="actor 0 in the list was trained for pursuer 1"):
        corral.rollout([solo] * 3, scenario, 0)


def test_game_rejects_bad_actions(scenario) -> None:
    g = corral.Game(scenario, 0)
    with pytest.raises(TypeError, match="actions must have dtype float32"):
        g.step(np.zeros((3, 2)))
    with pytest.raises(ValueError, match=r"actions must have shape \(3, 2\), got \(2, 2\)"):
        g.step(np.zeros((2, 2), dtype=np.float32))
    with pytest.raises(ValueError, match="pursuer 1"):
        g.step(np.array([[0, 0], [np.nan, 0], [0, 0]], dtype=np.float32))
    while not g.done:
        g.step(np.zeros((3, 2), dtype=np.float32))
    with pytest.raises(RuntimeError, match="episode is over"):
        g.step(np.zeros((3, 2), dtype=np.float32))
    with pytest.raises(ValueError, match="reward program"):
        corral.Game(scenario, 0, "fn reward(s) { 1 + }")
