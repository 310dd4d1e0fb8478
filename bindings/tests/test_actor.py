"""Actors from Python give the core's actions bit for bit."""

from __future__ import annotations

import pickle

import numpy as np
import pytest

import corral
from conftest import random_layers


def bits(a: np.ndarray) -> np.ndarray:
    return np.ascontiguousarray(a, dtype=np.float32).view(np.uint32)


def observations(scenario: corral.Scenario, seeds: range) -> np.ndarray:
    """Observations from real games (greedy pursuit), shape (K, obs_dim)."""
    rows = [corral.rollout(None, scenario, s)["observations"].reshape(-1, scenario.observation_len) for s in seeds]
    return np.concatenate(rows)


def numpy_reference(layers: list[dict], obs: np.ndarray) -> np.ndarray:
    """The core's inference written independently in numpy, in its order:
    bias first, then each input's contribution added in input order with a
    separate multiply and add, then the activation; then the unit-disk limit."""
    x = obs.astype(np.float32)
    for layer in layers:
        w, b = layer["weights"], layer["biases"]
        out = np.broadcast_to(b, (x.shape[0], b.shape[0])).copy()
        for i in range(w.shape[0]):
            out = out + x[:, i : i + 1] * w[i]
        if layer["activation"] == "relu":
            out = np.maximum(out, np.float32(0))
        elif layer["activation"] == "tanh":
            out = np.tanh(out)
        x = out
    len_sq = x[:, 0] * x[:, 0] + x[:, 1] * x[:, 1]
    over = len_sq > 1
    x[over] = x[over] / np.sqrt(len_sq[over])[:, None]
    return x


def test_trained_actor_metadata_and_layers(trained_actor: corral.Actor, trained_run) -> None:
    m = trained_actor.metadata
    # A float actor that records its game's starts: format version 7.
    assert corral.ACTOR_FORMAT_VERSION == 1 and m["format_version"] == 7
    assert m["observation_layout"] == {
        "version": 1, "pursuers": 3, "evaders": 1,
        "obstacle_slots": 0, "length": 11,
    }
    assert m["agent"] is None and m["base"] == "none" and m["init"] == "scratch"
    s = m["scenario"]
    assert s["evader"] == "greedy" and s["step_limit"] == 50
    assert s["capture_radius"] == pytest.approx(0.1) and s["dt"] == pytest.approx(0.1)
    ring = s["starts"]["placement"]["ring"]
    assert ring["evader_half_width"] == pytest.approx(0.3)
    assert s["starts"]["min_separation"] == pytest.approx(0.2)
    assert isinstance(m["run_id"], int)
    assert trained_actor.sizes == [11, 64, 64, 2]
    layers = trained_actor.layers
    assert [l["weights"].shape for l in layers] == [(11, 64), (64, 64), (64, 2)]
    assert [l["biases"].shape for l in layers] == [(64,), (64,), (2,)]
    assert all(l["weights"].dtype == np.float32 for l in layers)
    assert [l["activation"] for l in layers] == ["relu", "relu", "tanh"]
    assert trained_actor.to_bytes() == (trained_run / "actor.crla").read_bytes()
    assert trained_actor.observation_len == 11
    assert "Actor(sizes=[11, 64, 64, 2]" in repr(trained_actor)


def test_actions_match_the_rust_rollout_bit_for_bit(trained_actor, scenario) -> None:
    """The rollout's actions are computed in Rust by the core on each step;
    Actor.act on the recorded observations gives the same bits, batched and
    one at a time."""
    for seed in range(5):
        r = corral.rollout(trained_actor, scenario, seed)
        obs = r["observations"].reshape(-1, 11)
        want = r["actions"].reshape(-1, 2)
        assert np.array_equal(bits(trained_actor.act(obs)), bits(want))
        for k in range(0, len(obs), 7):
            assert np.array_equal(bits(trained_actor.act(obs[k])), bits(want[k]))


def test_batch_matches_the_rust_reference(trained_actor, random_actor, scenario) -> None:
    obs = observations(scenario, range(20))
    assert len(obs) > 64 * 3  # the batch runs with the GIL released
    rng = np.random.default_rng(3)
    noisy = np.concatenate([obs, rng.uniform(-3, 3, obs.shape).astype(np.float32)])
    for actor in (trained_actor, random_actor):
        ref = corral._corral._reference_actions(actor.to_bytes(), noisy)
        assert np.array_equal(bits(actor.act(noisy)), bits(ref))
        # A strided view reads the same values.
        wide = np.zeros((noisy.shape[0], 22), dtype=np.float32)
        wide[:, ::2] = noisy
        assert np.array_equal(bits(actor.act(wide[:, ::2])), bits(ref))


def test_independent_numpy_inference_is_bit_identical_without_tanh(scenario) -> None:
    """ReLU and identity layers use only + * max, so an independent numpy
    version of the core's order of operations must agree to the bit."""
    layers = random_layers([11, 32, 16, 2], ["relu", "relu", "identity"], seed=5, scale=2.0)
    actor = corral.Actor.from_bytes(corral.export_actor(layers, scenario))
    obs = np.concatenate([observations(scenario, range(10)),
                          np.random.default_rng(0).uniform(-2, 2, (500, 11)).astype(np.float32)])
    got = actor.act(obs)
    ref = numpy_reference(actor.layers, obs)
    assert (np.hypot(ref[:, 0], ref[:, 1]) > 1).any()  # the disk limit is exercised
    assert np.array_equal(bits(got), bits(ref))


def test_a_residual_actor_corrects_greedy_pursuit_from_its_observation(scenario) -> None:
    """A residual actor's command is greedy pursuit's, computed from the
    observation alone (so the firmware can), plus the network's outputs,
    limited to the unit disk."""
    zero = [{"weights": np.zeros((11, 2), np.float32), "biases": np.zeros(2, np.float32),
             "activation": "identity"}]
    actor = corral.Actor.from_bytes(corral.export_actor(zero, scenario, base="greedy"))
    # It records the game's starts too: format version 7.
    assert actor.metadata["base"] == "greedy" and actor.metadata["format_version"] == 7
    # With nothing to add it plays greedy pursuit's games (which act on the state).
    for seed in range(5):
        greedy, residual = corral.rollout(None, scenario, seed), corral.rollout(actor, scenario, seed)
        assert residual["actions"].shape == greedy["actions"].shape
        np.testing.assert_allclose(residual["actions"], greedy["actions"], atol=1e-5)
    # With weights: greedy pursuit from the observation in numpy, plus the
    # outputs, bit for bit.
    layers = random_layers([11, 16, 2], ["relu", "identity"], seed=9, scale=2.0)
    actor = corral.Actor.from_bytes(corral.export_actor(layers, scenario, base="greedy"))
    obs = observations(scenario, range(5))
    s = actor.metadata["scenario"]
    half = np.array([s["arena_width"], s["arena_height"]], np.float32) / np.float32(2)
    rel = obs[:, 2:4] * half
    len_sq = rel[:, 0] * rel[:, 0] + rel[:, 1] * rel[:, 1]
    base = rel / np.sqrt(len_sq)[:, None]
    base[obs[:, 6] >= 0.5] = 0  # the evader is captured: nothing to chase
    x = base + actor.forward(obs)
    len_sq = x[:, 0] * x[:, 0] + x[:, 1] * x[:, 1]
    over = len_sq > 1
    x[over] = x[over] / np.sqrt(len_sq[over])[:, None]
    assert over.any() and (~over).any()
    assert np.array_equal(bits(actor.act(obs)), bits(x))
    with pytest.raises(ValueError, match="base must be one of none, greedy"):
        corral.export_actor(zero, scenario, base="residual")


def test_tanh_actor_agrees_with_numpy_closely(trained_actor, scenario) -> None:
    obs = observations(scenario, range(10))
    ref = numpy_reference(trained_actor.layers, obs)
    np.testing.assert_allclose(trained_actor.act(obs), ref, rtol=0, atol=1e-6)


def test_forward_is_act_before_the_unit_disk(random_actor, scenario) -> None:
    obs = observations(scenario, range(3))
    raw = random_actor.forward(obs)
    act = random_actor.act(obs)
    inside = np.hypot(raw[:, 0], raw[:, 1]) <= 1
    assert np.array_equal(act[inside], raw[inside])
    assert (np.hypot(act[:, 0], act[:, 1]) <= 1 + 1e-6).all()


def test_single_and_batch_shapes(random_actor) -> None:
    obs = np.zeros(11, dtype=np.float32)
    assert random_actor.act(obs).shape == (2,)
    assert random_actor.act(obs[None]).shape == (1, 2)
    assert random_actor.act(np.zeros((0, 11), dtype=np.float32)).shape == (0, 2)
    assert random_actor.act(obs).dtype == np.float32


def test_pickle_bytes_and_equality(random_actor, tmp_path) -> None:
    again = pickle.loads(pickle.dumps(random_actor))
    assert again == random_actor and hash(again) == hash(random_actor)
    assert corral.Actor(random_actor.to_bytes()) == random_actor
    path = tmp_path / "a.crla"
    path.write_bytes(random_actor.to_bytes())
    assert corral.load_actor(path) == random_actor
    assert corral.load_actor(str(path)) == random_actor
    assert random_actor.fits(corral.Scenario("3v1-nonlinear"))
    assert not random_actor.fits(corral.Scenario("4v2"))
