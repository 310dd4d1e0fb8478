"""Type stubs of Corral's native module (re-exported by ``corral``)."""

import os
from collections.abc import Sequence
from typing import Any, Literal, TypedDict, final

import numpy as np
import numpy.typing as npt

F32 = npt.NDArray[np.float32]
ActivationName = Literal["identity", "relu", "tanh"]

ACTOR_FORMAT_VERSION: int
"""The actor file format version this core reads and writes (1)."""
OBSERVATION_LAYOUT_VERSION: int
"""The newest observation layout version recorded in actor files (2: routes
round obstacles; an open arena's actors record 1, the same layout)."""
EVAL_SEED: int
"""Seed of the first trial of ``corral eval`` (2**40), the default of :func:`evaluate`."""

class ActorFileError(ValueError):
    """A malformed, corrupt or unfitting actor file; the message names what is wrong."""

class ScenarioError(ValueError):
    """A scenario that cannot be loaded or played; the message names the field."""

class Layer(TypedDict):
    """One layer: it computes ``activation(x @ weights + biases)``."""

    weights: F32
    """float32, shape ``(inputs, outputs)``."""
    biases: F32
    """float32, shape ``(outputs,)``."""
    activation: ActivationName

class ObservationLayoutInfo(TypedDict):
    version: int
    pursuers: int
    evaders: int
    obstacle_slots: int
    length: int

class ScenarioSummaryInfo(TypedDict):
    evader: Literal["greedy", "nonlinear"]
    step_limit: int
    arena_width: float
    arena_height: float
    pursuer_speed: float
    evader_speed: float
    dt: float
    capture_radius: float

class ActorMetadata(TypedDict):
    format_version: int
    observation_layout: ObservationLayoutInfo
    agent: int | None
    """The pursuer the actor was trained for; ``None`` when shared by the team."""
    run_id: int
    base: Literal["none", "greedy", "target-choice"]
    """What the network's outputs correct: ``"greedy"`` for a residual policy."""
    scenario: ScenarioSummaryInfo

@final
class Actor:
    """A trained actor: a small MLP read from an actor file (format versions 1 to 3).

    Inference is the core's own, so actions are bit-identical to the trainer's,
    ``corral eval``'s and the firmware's. Actors are immutable, hashable,
    comparable by their bytes and picklable.
    """

    def __init__(self, data: bytes) -> None:
        """Parses an actor from the bytes of an actor file (raises ActorFileError)."""
    @staticmethod
    def from_bytes(data: bytes) -> Actor:
        """Parses an actor from the bytes of an actor file (raises ActorFileError)."""
    def act(self, obs: F32) -> F32:
        """Velocity commands for one observation ``(obs_dim,) -> (2,)`` or a batch
        ``(N, obs_dim) -> (N, 2)``: the outputs (added to greedy pursuit's
        command for a residual actor, ``metadata["base"] == "greedy"``) limited
        to the unit disk; for a target choice (``"target-choice"``), the unit
        heading toward the free evader the outputs score highest.

        Raises TypeError unless ``obs`` is a float32 numpy array, ValueError on
        another shape or a NaN or infinite value. Batches of 64 or more run
        with the GIL released.
        """
    def forward(self, obs: F32) -> F32:
        """The network's raw outputs (before the unit-disk limit): ``(k,)`` or
        ``(N, k)``, ``k`` 2, or one score per evader for a target choice."""
    @property
    def observation_len(self) -> int:
        """Values in one observation."""
    @property
    def sizes(self) -> list[int]:
        """Layer widths from the observation to the output, e.g. ``[11, 64, 64, 2]``."""
    @property
    def layers(self) -> list[Layer]:
        """The layers as numpy arrays (copies), in the shape :func:`export_actor` takes."""
    @property
    def metadata(self) -> ActorMetadata:
        """Format version, observation layout, agent, training run id and scenario."""
    def to_bytes(self) -> bytes:
        """The actor file's bytes."""
    def fits(self, scenario: Scenario) -> bool:
        """Whether this actor reads ``scenario``'s observations."""
    def __eq__(self, other: object) -> bool: ...
    def __hash__(self) -> int: ...

def load_actor(path: str | os.PathLike[str]) -> Actor:
    """Loads an actor file (``actor.crla``). Raises OSError (FileNotFoundError, ...)
    when it cannot be read and ActorFileError naming what is wrong when it is
    malformed or corrupt."""

def export_actor(
    layers: Sequence[Layer | tuple[F32, F32, ActivationName]],
    scenario: Scenario,
    *,
    agent: int | None = None,
    run_id: int = 0,
    base: Literal["none", "greedy", "target-choice"] = "none",
) -> bytes:
    """Encodes numpy layers as an actor file for ``scenario`` and returns its bytes.

    ``layers`` holds dicts like :attr:`Actor.layers` or ``(weights, biases,
    activation)`` tuples; ``weights`` is float32 ``(inputs, outputs)`` (a
    PyTorch ``Linear.weight`` transposed), ``biases`` float32 ``(outputs,)``.
    The first layer must read the scenario's observation and the last give 2
    outputs. ``agent``: the pursuer index the actor is for, ``None`` for one
    shared by the team. Raises TypeError/ValueError on wrong dtypes or shapes
    and ActorFileError when the layers do not make a valid actor.
    """

@final
class Scenario:
    """A validated scenario: team sizes, arena, speeds, timing, capture rule, obstacles."""

    def __init__(
        self,
        spec: str | os.PathLike[str] = "3v1",
        evader: Literal["greedy", "nonlinear"] | None = None,
    ) -> None:
        """A preset (``"3v1"``/``"4v2"`` with ``evader``, default greedy, or a full
        name such as ``"4v2-obstacles"``) or a TOML file. Raises ScenarioError."""
    @staticmethod
    def from_toml(text: str, name: str = "<string>") -> Scenario:
        """Parses scenario TOML (the presets' format). Raises ScenarioError naming the field."""
    @staticmethod
    def presets() -> list[str]:
        """The names of the shipped presets."""
    @property
    def name(self) -> str: ...
    @property
    def source(self) -> str:
        """The scenario as TOML text, every key written out (``from_toml`` reads it back as the same game)."""
    @property
    def pursuers(self) -> int: ...
    @property
    def evaders(self) -> int: ...
    @property
    def evader(self) -> Literal["greedy", "nonlinear"]: ...
    @property
    def arena_width(self) -> float: ...
    @property
    def arena_height(self) -> float: ...
    @property
    def pursuer_speed(self) -> float:
        """Units per second."""
    @property
    def evader_speed(self) -> float:
        """Units per second."""
    @property
    def dt(self) -> float:
        """Seconds per step."""
    @property
    def capture_radius(self) -> float: ...
    @property
    def step_limit(self) -> int: ...
    @property
    def min_separation(self) -> float: ...
    @property
    def min_start_distance(self) -> float: ...
    @property
    def agent_radius(self) -> float: ...
    @property
    def obstacle_slots(self) -> int:
        """Obstacles each pursuer observes (the nearest, at most 4)."""
    @property
    def observation_len(self) -> int:
        """Values in one pursuer's observation."""
    @property
    def obstacles(self) -> list[dict[str, Any]]:
        """``{"circle": {"center": (x, y), "radius": r}}`` or ``{"polygon": [(x, y), ...]}``."""
    def __eq__(self, other: object) -> bool: ...

class Trajectory(TypedDict):
    """One episode: T steps, N pursuers, M evaders, L observation values."""

    pursuers: F32
    """(T+1, N, 2) positions, from the start."""
    evaders: F32
    """(T+1, M, 2) positions."""
    captured: npt.NDArray[np.bool_]
    """(T+1, M)."""
    actions: F32
    """(T, N, 2) velocity commands."""
    observations: F32
    """(T, N, L), as each pursuer saw the game before acting."""
    steps: int
    success: bool
    capture_steps: npt.NDArray[np.int64]
    """(M,): 1-based step of each capture, -1 if free."""
    seed: int

class EvalResult(TypedDict):
    """The trainer's evaluation metrics."""

    trials: int
    successes: int
    success_rate: float
    success_ci: tuple[float, float]
    """Wilson 95% interval."""
    mean_capture_steps: float
    """Of the successful trials; NaN when none succeeded."""
    capture_steps_ci: tuple[float, float]
    seed: int
    contacts_per_trial: float
    bunched_share: float

Policy = Actor | Sequence[Actor] | None

def rollout(actor: Policy, scenario: Scenario, seed: int = 0) -> Trajectory:
    """Plays one episode from ``seed`` (the same as trial ``seed`` of :func:`evaluate`)
    with one shared actor, one per pursuer, or greedy pursuit (``None``);
    releases the GIL."""

def evaluate(
    actor: Policy,
    scenario: Scenario,
    trials: int = 1000,
    seed: int = ...,
    threads: int | None = None,
) -> EvalResult:
    """The trainer's evaluation over seeds ``seed .. seed + trials`` (default
    :data:`EVAL_SEED`, as ``corral eval``) on ``threads`` threads (default: all
    cores; the result does not depend on it); releases the GIL."""

class StepResult(TypedDict):
    rewards: F32
    """(N,): the sum of the components."""
    components: dict[str, F32]
    captured_now: npt.NDArray[np.bool_]
    teammate_contact: npt.NDArray[np.bool_]
    pursuer_wall: npt.NDArray[np.bool_]
    pursuer_obstacle: npt.NDArray[np.bool_]
    done: bool
    success: bool

class Game:
    """One game played step by step with the trainer's reward (the engine of ParallelEnv)."""

    def __init__(self, scenario: Scenario, seed: int = 0, reward: str | None = None) -> None:
        """``reward``: ``None`` for the expert reward or Rhai reward program source."""
    def reset(self, seed: int) -> None: ...
    def observe(self) -> F32:
        """``(N, L)`` float32: every pursuer's observation."""
    def step(self, actions: F32) -> StepResult:
        """Plays one step with float32 ``(N, 2)`` commands."""
    @property
    def pursuers(self) -> F32: ...
    @property
    def evaders(self) -> F32: ...
    @property
    def captured(self) -> npt.NDArray[np.bool_]: ...
    @property
    def steps(self) -> int: ...
    @property
    def done(self) -> bool: ...
    @property
    def success(self) -> bool: ...
    @property
    def reward_components(self) -> list[str]: ...

def _reference_actions(blob: bytes, obs: F32) -> F32:
    """Test reference: one core ``Actor::act`` call per row of a freshly parsed actor."""
