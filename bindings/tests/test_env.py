"""corral.ParallelEnv against PettingZoo's own checks."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("pettingzoo")
from pettingzoo.test import parallel_api_test, parallel_seed_test  # noqa: E402

import corral  # noqa: E402

REWARD = Path(__file__).resolve().parents[2] / "knowledge" / "rewards" / "final_3v1.rhai"


@pytest.mark.parametrize("spec", ["3v1-greedy", "3v1-nonlinear", "4v2-greedy", "4v2-obstacles"])
def test_parallel_api_test(spec: str) -> None:
    parallel_api_test(corral.ParallelEnv(spec), num_cycles=1000)


def test_parallel_api_test_with_a_reward_program() -> None:
    env = corral.ParallelEnv("3v1", reward=REWARD)
    parallel_api_test(env, num_cycles=1000)
    assert env.reward_components != ["distance", "capture", "time"]


def test_parallel_seed_test() -> None:
    parallel_seed_test(lambda: corral.ParallelEnv("4v2-obstacles"), num_cycles=200)


@pytest.mark.parametrize("spec", ["3v1-greedy", "4v2-obstacles"])
def test_observations_and_state_stay_in_their_spaces(spec: str) -> None:
    env = corral.ParallelEnv(spec)
    rng = np.random.default_rng(0)
    obs, _ = env.reset(seed=100)
    for agent in env.possible_agents:
        env.action_space(agent).seed(1)
    for _ in range(20):
        while env.agents:
            for a, o in obs.items():
                assert env.observation_space(a).contains(o), (a, o)
            assert env.state_space.contains(env.state())
            # Mostly sampled actions, sometimes pushes hard against walls.
            actions = {a: (env.action_space(a).sample() if rng.random() < 0.7
                           else np.sign(rng.standard_normal(2)).astype(np.float32))
                       for a in env.agents}
            obs, rewards, term, trunc, infos = env.step(actions)
            for a in rewards:
                assert rewards[a] == pytest.approx(sum(infos[a]["components"].values()), abs=1e-5)
        obs, _ = env.reset()


def test_env_replays_the_rollout_for_the_same_seed(trained_actor) -> None:
    """Driving the environment with the actor plays exactly the rollout of
    the same seed, and its ends agree with the episode's outcome."""
    scenario = corral.Scenario("3v1", "greedy")
    env = corral.ParallelEnv(scenario)
    for seed in (corral.EVAL_SEED, corral.EVAL_SEED + 1, 5):
        r = corral.rollout(trained_actor, scenario, seed)
        obs, _ = env.reset(seed=seed)
        t = 0
        while env.agents:
            stacked = np.stack([obs[a] for a in env.possible_agents])
            assert np.array_equal(stacked, r["observations"][t])
            acts = trained_actor.act(stacked)
            obs, _, term, trunc, _ = env.step(dict(zip(env.possible_agents, acts)))
            t += 1
        assert t == r["steps"]
        assert all(term.values()) == r["success"] and all(trunc.values()) == (not r["success"])


def test_reset_without_seed_moves_to_the_next_trial() -> None:
    a, b = corral.ParallelEnv("3v1"), corral.ParallelEnv("3v1")
    a.reset(seed=41)
    o1, _ = a.reset()
    o2, _ = b.reset(seed=42)
    assert all(np.array_equal(o1[k], o2[k]) for k in o1)


def test_env_rejects_bad_actions() -> None:
    env = corral.ParallelEnv("3v1")
    env.reset(seed=0)
    zero = np.zeros(2, dtype=np.float32)
    with pytest.raises(ValueError, match="no action for pursuer_2"):
        env.step({"pursuer_0": zero, "pursuer_1": zero})
    with pytest.raises(ValueError, match="unknown agents"):
        env.step({a: zero for a in env.agents} | {"evader_0": zero})
    with pytest.raises(ValueError, match=r"must have shape \(2,\)"):
        env.step({a: np.zeros(3, dtype=np.float32) for a in env.agents})
    with pytest.raises(TypeError, match="numeric"):
        env.step({a: np.array(["a", "b"]) for a in env.agents})
    with pytest.raises(ValueError, match="pursuer"):
        env.step({a: np.array([np.nan, 0.0]) for a in env.agents})
    with pytest.raises(ValueError, match="seed"):
        env.reset(seed=-3)
    with pytest.raises(ValueError, match="render_mode"):
        corral.ParallelEnv("3v1", render_mode="human")
    while env.agents:
        env.step({a: zero for a in env.agents})
    with pytest.raises(RuntimeError, match="reset"):
        env.step({})
