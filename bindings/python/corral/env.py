"""The game as a PettingZoo Parallel API environment.

The pursuers are the agents (``pursuer_0`` ...); the evaders follow the
scenario's scripted strategy. Observations are the core's (the layout in
``core/src/game/observation.rs``), actions are velocity commands in the unit disk
(``Box(-1, 1, (2,))``; the game limits longer ones to the disk), and rewards
are the trainer's: the built-in expert reward or a Rhai reward program.
"""

from __future__ import annotations

import os
import secrets
from typing import Any

import gymnasium
import numpy as np
from pettingzoo import ParallelEnv as _PettingZooParallelEnv

from ._corral import Game, Scenario

AgentID = str

# Observations are computed in float32; bounds get this much room for rounding.
_MARGIN = 1.0 + 1e-4


def _observation_bounds(scenario: Scenario) -> tuple[np.ndarray, np.ndarray]:
    """Low and high bounds of each observation value (see the module docs)."""
    hx, hy = scenario.arena_width / 2, scenario.arena_height / 2
    # How far obstacle surfaces reach from the origin on each axis.
    ox, oy = hx, hy
    for o in scenario.obstacles:
        if "circle" in o:
            (cx, cy), r = o["circle"]["center"], o["circle"]["radius"]
            ox, oy = max(ox, abs(cx) + r), max(oy, abs(cy) + r)
        else:
            for vx, vy in o["polygon"]:
                ox, oy = max(ox, abs(vx)), max(oy, abs(vy))
    high: list[float] = [1.0, 1.0]
    for _ in range(scenario.evaders):
        high += [2.0, 2.0, 1.0, 1.0, 1.0]
    high += [2.0, 2.0] * (scenario.pursuers - 1)
    high += [(ox + hx) / hx, (oy + hy) / hy] * scenario.obstacle_slots
    if scenario.obstacle_slots:
        # Each evader's route round the obstacles: a unit heading, a length
        # over the half width capped at 8.
        high += [1.0, 1.0, 8.0] * scenario.evaders
    hi = np.asarray(high, dtype=np.float32) * np.float32(_MARGIN)
    lo = -hi
    for j in range(scenario.evaders):
        lo[2 + 5 * j + 4] = 0.0  # captured flag
    if scenario.obstacle_slots:
        lo[len(high) - 3 * scenario.evaders + 2 :: 3] = 0.0  # route lengths
    return lo, hi


def _reward_source(reward: str | os.PathLike[str] | None) -> str | None:
    if reward is None:
        return None
    if isinstance(reward, os.PathLike) or (
        isinstance(reward, str) and "\n" not in reward and reward.endswith(".rhai")
    ):
        with open(reward, encoding="utf-8") as f:
            return f.read()
    if isinstance(reward, str):
        return reward
    raise TypeError(
        f"reward must be None (the expert reward), a .rhai path or Rhai source, got {type(reward).__name__}"
    )


class ParallelEnv(_PettingZooParallelEnv):
    """Corral's pursuit-evasion game as a PettingZoo Parallel environment.

    Args:
        scenario: a :class:`corral.Scenario`, or a preset name or TOML path
            for :class:`corral.Scenario` (with ``evader``).
        evader: ``"greedy"`` or ``"nonlinear"`` for the short preset names.
        reward: ``None`` for the trainer's expert reward, or a reward program
            (a path ending in ``.rhai`` or the Rhai source itself).
        render_mode: only ``None`` is supported.

    Seeding: ``reset(seed=s)`` plays the start that trial ``s`` of
    :func:`corral.evaluate` and ``corral.rollout(..., seed=s)`` play, and each
    later ``reset()`` without a seed moves on to ``s + 1``, ``s + 2``, ...
    An episode ends when every evader is captured (all agents terminated) or
    at the step limit (all agents truncated).
    """

    metadata: dict[str, Any] = {
        "name": "corral_pursuit_v0",
        "render_modes": [],
        "is_parallelizable": True,
    }

    def __init__(
        self,
        scenario: Scenario | str | os.PathLike[str] = "3v1",
        evader: str | None = None,
        reward: str | os.PathLike[str] | None = None,
        render_mode: str | None = None,
    ) -> None:
        if render_mode is not None:
            raise ValueError(f"render_mode must be None, got {render_mode!r}")
        if not isinstance(scenario, Scenario):
            scenario = Scenario(os.fspath(scenario), evader)
        elif evader is not None and evader != scenario.evader:
            raise ValueError(
                f"the scenario's evader is {scenario.evader!r}, not {evader!r}"
            )
        self.scenario = scenario
        self.render_mode = render_mode
        self._game = Game(scenario, 0, _reward_source(reward))
        self.possible_agents: list[AgentID] = [
            f"pursuer_{i}" for i in range(scenario.pursuers)
        ]
        self.agents: list[AgentID] = []
        self._index = {a: i for i, a in enumerate(self.possible_agents)}
        lo, hi = _observation_bounds(scenario)
        self._observation_spaces = {
            a: gymnasium.spaces.Box(lo, hi, dtype=np.float32)
            for a in self.possible_agents
        }
        self._action_spaces = {
            a: gymnasium.spaces.Box(-1.0, 1.0, shape=(2,), dtype=np.float32)
            for a in self.possible_agents
        }
        n, m = scenario.pursuers, scenario.evaders
        self.state_space = gymnasium.spaces.Box(
            low=np.asarray([-_MARGIN] * (2 * n + 2 * m) + [0.0] * m, dtype=np.float32),
            high=np.asarray([_MARGIN] * (2 * n + 2 * m) + [1.0] * m, dtype=np.float32),
            dtype=np.float32,
        )
        self._next_seed: int | None = None

    def observation_space(self, agent: AgentID) -> gymnasium.spaces.Box:
        """The observation space of ``agent`` (the same object every call)."""
        return self._observation_spaces[agent]

    def action_space(self, agent: AgentID) -> gymnasium.spaces.Box:
        """The action space of ``agent``: velocity commands in ``[-1, 1]^2``."""
        return self._action_spaces[agent]

    @property
    def reward_components(self) -> list[str]:
        """Names of the reward's components (reported per step in ``infos``)."""
        return self._game.reward_components

    def _observations(self) -> dict[AgentID, np.ndarray]:
        obs = self._game.observe()
        return {a: obs[i] for i, a in enumerate(self.possible_agents)}

    def reset(
        self, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[AgentID, np.ndarray], dict[AgentID, dict[str, Any]]]:
        """Starts an episode; returns each pursuer's observation and an empty info."""
        if seed is not None:
            if not isinstance(seed, (int, np.integer)) or seed < 0:
                raise ValueError(f"seed must be a non-negative integer, got {seed!r}")
            episode = int(seed)
        elif self._next_seed is not None:
            episode = self._next_seed
        else:
            episode = secrets.randbits(62)
        self._game.reset(episode)
        self._next_seed = (episode + 1) % 2**64
        self.agents = self.possible_agents[:]
        return self._observations(), {a: {} for a in self.agents}

    def step(self, actions: dict[AgentID, Any]) -> tuple[
        dict[AgentID, np.ndarray],
        dict[AgentID, float],
        dict[AgentID, bool],
        dict[AgentID, bool],
        dict[AgentID, dict[str, Any]],
    ]:
        """Plays one step with a velocity command (shape ``(2,)``) per live pursuer."""
        if not self.agents:
            raise RuntimeError("the episode is over: call reset() first")
        unknown = set(actions) - set(self.agents)
        if unknown:
            raise ValueError(f"actions for unknown agents {sorted(unknown)}")
        cmds = np.zeros((len(self.possible_agents), 2), dtype=np.float32)
        for a in self.agents:
            if a not in actions:
                raise ValueError(f"no action for {a}: every live pursuer needs one")
            v = np.asarray(actions[a])
            if not np.issubdtype(v.dtype, np.floating) and not np.issubdtype(
                v.dtype, np.integer
            ):
                raise TypeError(f"the action for {a} must be numeric, got dtype {v.dtype}")
            if v.shape != (2,):
                raise ValueError(f"the action for {a} must have shape (2,), got {v.shape}")
            cmds[self._index[a]] = v
        info = self._game.step(cmds)
        obs = self._observations()
        done, success = bool(info["done"]), bool(info["success"])
        agents = self.agents
        rewards = {a: float(info["rewards"][self._index[a]]) for a in agents}
        terminations = {a: done and success for a in agents}
        truncations = {a: done and not success for a in agents}
        infos: dict[AgentID, dict[str, Any]] = {}
        for a in agents:
            i = self._index[a]
            infos[a] = {
                "components": {k: float(v[i]) for k, v in info["components"].items()},
                "captured_now": int(info["captured_now"].sum()),
                "teammate_contact": bool(info["teammate_contact"][i]),
                "wall": bool(info["pursuer_wall"][i]),
                "obstacle": bool(info["pursuer_obstacle"][i]),
            }
        if done:
            self.agents = []
        return obs, rewards, terminations, truncations, infos

    def state(self) -> np.ndarray:
        """The global state for centralised critics: pursuer and evader
        positions divided by the arena's half extent, then captured flags."""
        half = np.asarray(
            [self.scenario.arena_width / 2, self.scenario.arena_height / 2],
            dtype=np.float32,
        )
        return np.concatenate(
            [
                (self._game.pursuers / half).ravel(),
                (self._game.evaders / half).ravel(),
                self._game.captured.astype(np.float32),
            ]
        ).astype(np.float32)

    def render(self) -> None:
        """Rendering is not supported (``render_mode`` must be ``None``)."""
        return None

    def close(self) -> None:
        """Nothing to release."""
