"""Corral from Python: trained pursuit actors and the pursuit-evasion game.

Everything runs in Corral's Rust core, so the actions an :class:`Actor` gives
here are bit-for-bit the ones the trainer, ``corral eval`` and the firmware
compute.

- :func:`load_actor` / :class:`Actor`: run an actor file on one observation or
  a batch, read its layers as numpy arrays and its metadata.
- :func:`export_actor`: write numpy weights (trained or edited anywhere, e.g.
  in PyTorch) into the core's actor format.
- :class:`Scenario`: a preset or TOML scenario and its fields.
- :func:`rollout`: one episode as numpy trajectories; :func:`evaluate`: the
  trainer's evaluation over many trials.
- :func:`load_recording`: an MCAP episode recording (``corral eval --record``,
  evolution runs) as numpy arrays (needs ``mcap``).
- :class:`ParallelEnv`: the game as a PettingZoo Parallel environment
  (needs ``pettingzoo`` and ``gymnasium``: ``pip install corral[env]``).
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from ._corral import (
    ACTOR_FORMAT_VERSION,
    EVAL_SEED,
    OBSERVATION_LAYOUT_VERSION,
    Actor,
    ActorFileError,
    Game,
    Scenario,
    ScenarioError,
    evaluate,
    export_actor,
    load_actor,
    rollout,
)
from .recording import RecordingError, load_recording

if TYPE_CHECKING:
    from .env import ParallelEnv

__all__ = [
    "ACTOR_FORMAT_VERSION",
    "EVAL_SEED",
    "OBSERVATION_LAYOUT_VERSION",
    "Actor",
    "ActorFileError",
    "Game",
    "ParallelEnv",
    "RecordingError",
    "Scenario",
    "ScenarioError",
    "evaluate",
    "export_actor",
    "load_actor",
    "load_recording",
    "rollout",
]


def __getattr__(name: str) -> Any:
    # The environment imports pettingzoo and gymnasium, so only on first use.
    if name == "ParallelEnv":
        from .env import ParallelEnv

        return ParallelEnv
    raise AttributeError(f"module 'corral' has no attribute {name!r}")
