"""Rollouts and evaluation agree with the trainer's Rust evaluation."""

from __future__ import annotations

import json
import subprocess
import threading
import time

import numpy as np
import pytest

import corral


def test_rollouts_match_the_trainer_evaluation_seed_by_seed(trained_actor, scenario) -> None:
    seeds = range(corral.EVAL_SEED, corral.EVAL_SEED + 50)
    succeeded, failed = 0, 0
    for s in seeds:
        r = corral.rollout(trained_actor, scenario, s)
        e = corral.evaluate(trained_actor, scenario, trials=1, seed=s, threads=1)
        assert e["successes"] == int(r["success"])
        if r["success"]:
            assert e["mean_capture_steps"] == r["steps"]
            succeeded += 1
        else:
            assert r["steps"] == scenario.step_limit
            failed += 1
    assert succeeded > 0


def test_rollouts_reproduce_the_binarys_eval_json(trained_actor, trained_eval, scenario) -> None:
    """The training run's eval.json (written by the `corral` binary over 50
    trials from EVAL_SEED) is what the rollouts add up to, and what
    corral.evaluate returns."""
    runs = [corral.rollout(trained_actor, scenario, corral.EVAL_SEED + k) for k in range(50)]
    steps = [r["steps"] for r in runs if r["success"]]
    assert trained_eval["trials"] == 50 and trained_eval["successes"] == len(steps)
    if steps:
        assert trained_eval["mean_capture_steps"] == pytest.approx(np.mean(steps), abs=1e-12)
    ev = corral.evaluate(trained_actor, scenario, 50)
    for k, v in trained_eval.items():
        if v is None:
            assert np.all(np.isnan(ev[k]))
        else:
            assert np.array_equal(np.asarray(ev[k]), np.asarray(v)), k


def test_greedy_rollouts_match_the_baseline(corral_bin, scenario) -> None:
    out = subprocess.run(
        [str(corral_bin), "eval", "--baseline", "greedy", "--scenario", "3v1", "--evader",
         "greedy", "--trials", "30", "--json"],
        check=True, capture_output=True, text=True,
    ).stdout
    rust = json.loads(out.strip().splitlines()[-1])
    runs = [corral.rollout(None, scenario, corral.EVAL_SEED + k) for k in range(30)]
    steps = [r["steps"] for r in runs if r["success"]]
    assert rust["successes"] == len(steps)
    assert rust["mean_capture_steps"] == pytest.approx(np.mean(steps), abs=1e-12)
    assert corral.evaluate(None, scenario, 30)["mean_capture_steps"] == rust["mean_capture_steps"]


def test_trajectory_arrays_are_consistent() -> None:
    s = corral.Scenario("4v2-obstacles")
    r = corral.rollout(None, s, 11)
    t = r["steps"]
    assert r["pursuers"].shape == (t + 1, 4, 2) and r["evaders"].shape == (t + 1, 2, 2)
    assert r["actions"].shape == (t, 4, 2) and r["observations"].shape == (t, 4, s.observation_len)
    assert r["captured"].shape == (t + 1, 2) and r["captured"].dtype == bool
    assert not r["captured"][0].any()
    # Captures never undo, and capture_steps says when each happened.
    assert (np.diff(r["captured"].astype(int), axis=0) >= 0).all()
    for j, cs in enumerate(r["capture_steps"]):
        if cs >= 0:
            assert not r["captured"][cs - 1, j] and r["captured"][cs, j]
        else:
            assert not r["captured"][-1, j]
    assert r["success"] == bool(r["captured"][-1].all())
    step = s.pursuer_speed * s.dt
    moved = np.linalg.norm(np.diff(r["pursuers"], axis=0), axis=-1)
    assert (moved <= step * (1 + 1e-5)).all()
    assert (np.abs(r["pursuers"]) <= 1.0).all()


def test_per_pursuer_actors_and_threads(trained_actor, scenario) -> None:
    one = corral.evaluate(trained_actor, scenario, 40, threads=1)
    assert corral.evaluate(trained_actor, scenario, 40, threads=2) == one
    team = [trained_actor] * 3
    assert corral.evaluate(team, scenario, 40) == one
    a = corral.rollout(team, scenario, 5)
    b = corral.rollout(trained_actor, scenario, 5)
    assert np.array_equal(a["actions"], b["actions"])


def test_long_calls_release_the_gil(random_actor, scenario) -> None:
    """While evaluate runs on another thread, this thread keeps running Python."""
    done = threading.Event()
    count = 0

    def work() -> None:
        corral.evaluate(random_actor, scenario, 3000, threads=1)
        done.set()

    t = threading.Thread(target=work)
    start = time.perf_counter()
    t.start()
    while not done.is_set():
        count += 1
    t.join()
    elapsed = time.perf_counter() - start
    assert elapsed > 0.05, "the evaluation was too short to tell"
    # Holding the GIL for the whole call would leave this loop a few switch
    # intervals (5 ms each) of running at best.
    assert count > 100_000, count


def test_game_steps_with_the_expert_and_program_rewards(scenario) -> None:
    g = corral.Game(scenario, 3)
    assert g.reward_components == ["distance", "capture", "time"]
    obs = g.observe()
    assert obs.shape == (3, 11) and obs.dtype == np.float32
    info = g.step(np.zeros((3, 2), dtype=np.float32))
    total = sum(info["components"].values())
    assert np.array_equal(info["rewards"], total.astype(np.float32))
    assert g.steps == 1 and not g.done
    src = (pytest.importorskip("pathlib").Path(__file__).parents[2]
           / "knowledge" / "rewards" / "final_3v1.rhai").read_text()
    p = corral.Game(scenario, 3, src)
    assert len(p.reward_components) >= 1
    info = p.step(np.full((3, 2), 0.5, dtype=np.float32))
    assert info["rewards"].shape == (3,) and np.isfinite(info["rewards"]).all()
