"""Episode recordings (MCAP files from ``corral eval --record`` and evolution
runs) as numpy arrays, read with the ``mcap`` package.

Each episode has the keys of :func:`corral.rollout`'s trajectory where they
mean the same thing (``pursuers``, ``evaders``, ``captured``, ``actions``,
``steps``, ``success``, ``seed``), plus ``rewards``: each logged component's
value per step and pursuer.
"""

from __future__ import annotations

import json
import os
from typing import Any, TypedDict

import numpy as np
import numpy.typing as npt

METADATA_NAME = "corral.recording"
_TOPICS = ("/state", "/actions", "/reward")


class RecordedEpisode(TypedDict):
    """One recorded episode: T steps, N pursuers, M evaders."""

    seed: int
    pursuers: npt.NDArray[np.float32]
    """(T+1, N, 2) positions, from the start."""
    evaders: npt.NDArray[np.float32]
    """(T+1, M, 2)."""
    captured: npt.NDArray[np.bool_]
    """(T+1, M)."""
    actions: npt.NDArray[np.float32]
    """(T, N, 2) velocity commands."""
    rewards: dict[str, npt.NDArray[np.float32]]
    """Component name to (T, N) values."""
    steps: int
    success: bool


class Recording(TypedDict):
    """A recording's metadata and episodes."""

    metadata: dict[str, str]
    """The ``corral.recording`` record: scenario (name and TOML), seeds, actor,
    reward and its program."""
    components: list[str]
    episodes: list[RecordedEpisode]


class RecordingError(ValueError):
    """A file that is not a readable Corral recording; the message names it."""


def load_recording(path: str | os.PathLike[str]) -> Recording:
    """Reads an MCAP recording into numpy arrays.

    Raises :class:`RecordingError` naming the file when it is not MCAP, is
    truncated or damaged, or lacks Corral's metadata or messages.
    """
    from mcap.reader import make_reader

    name = os.fspath(path)
    try:
        with open(name, "rb") as f:
            reader = make_reader(f)
            metadata = next(
                (dict(m.metadata) for m in reader.iter_metadata() if m.name == METADATA_NAME),
                None,
            )
            if metadata is None:
                raise RecordingError(f"{name}: no `{METADATA_NAME}` metadata record")
            messages = [
                (channel.topic, json.loads(message.data))
                for _, channel, message in reader.iter_messages(topics=list(_TOPICS))
            ]
    except RecordingError:
        raise
    except Exception as e:  # the mcap package raises many kinds
        raise RecordingError(f"{name} is not a readable Corral recording: {e}") from e
    try:
        return _assemble(metadata, messages)
    except (KeyError, IndexError, TypeError, ValueError) as e:
        raise RecordingError(f"{name}: inconsistent recording: {e!r}") from e


def _assemble(metadata: dict[str, str], messages: list[tuple[str, Any]]) -> Recording:
    seeds = json.loads(metadata["seeds"])
    components = json.loads(metadata["components"])
    state: list[list[dict]] = [[] for _ in seeds]
    actions: list[dict[int, dict]] = [{} for _ in seeds]
    rewards: list[dict[int, dict]] = [{} for _ in seeds]
    for topic, m in messages:
        k = m["episode"]
        if topic == "/state":
            if m["step"] != len(state[k]):
                raise ValueError(f"/state step {m['step']} of episode {k} is out of order")
            state[k].append(m)
        elif topic == "/actions":
            actions[k][m["step"]] = m
        else:
            rewards[k][m["step"]] = m
    episodes: list[RecordedEpisode] = []
    for k, seed in enumerate(seeds):
        frames = state[k]
        if not frames:
            raise ValueError(f"episode {k} has no steps")
        steps = len(frames) - 1

        def xy(items: list[dict]) -> list[list[float]]:
            return [[p["x"], p["y"]] for p in items]

        pursuers = np.array([xy(f["pursuers"]) for f in frames], dtype=np.float32)
        evaders = np.array([xy(f["evaders"]) for f in frames], dtype=np.float32)
        captured = np.array([f["captured"] for f in frames], dtype=np.bool_)
        n = pursuers.shape[1]
        acts = np.array(
            [xy(actions[k][t]["pursuers"]) for t in range(1, steps + 1)], dtype=np.float32
        ).reshape(steps, n, 2)
        per = {
            c: np.array(
                [[p[c] for p in rewards[k][t]["pursuers"]] for t in range(1, steps + 1)],
                dtype=np.float32,
            ).reshape(steps, n)
            for c in components
        }
        episodes.append(
            {
                "seed": seed,
                "pursuers": pursuers,
                "evaders": evaders,
                "captured": captured,
                "actions": acts,
                "rewards": per,
                "steps": steps,
                "success": bool(captured[-1].all()),
            }
        )
    return {"metadata": metadata, "components": components, "episodes": episodes}
