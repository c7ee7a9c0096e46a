"""The interface every learner implements, so one harness runs flat Q(λ) and TDRL alike.

An agent sees only `Observation`s and a `TaskInfo` (the grid's shape, the action count, the
feature layout, the subgoal type names) — never the map, the gold's cell or the BFS optimum.
The harness builds the costly parts of an observation (feature vector, visible instances and
their (distance, bearing)) only for agents whose `needs_features` is True, so the flat
baseline pays nothing for sensing.

Randomness: `begin_task` hands the agent one explicit `numpy.random.Generator`; an agent draws
every random number from it and never from the global `np.random` state, which is what makes
a run a pure function of its seed (and lets the sweep compare executors bitwise).

Call order per task::

    begin_task(info, rng)
    for each episode:
        begin_episode(obs)
        repeat: a = act(obs); ...world steps...; observe(a, reward, next_obs, terminated)
        log = end_episode()
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Protocol, runtime_checkable

import numpy as np

from tdrl_mj.world.layout import Cell
from tdrl_mj.world.subgoals import Subgoal


@dataclass(frozen=True, slots=True)
class Observation:
    """What the agent perceives after a primitive (or at the start of an episode)."""

    cell: Cell
    """The robot's grid cell (row, col): the flat baseline's whole state."""
    features: np.ndarray | None = None
    """f(s), the egocentric feature vector (thesis §3.4.1, §4.1); None unless `needs_features`."""
    visible: tuple[Subgoal, ...] | None = None
    """FindSubgoals(s): instances in line of sight; None unless `needs_features`."""
    subgoal_features: tuple[tuple[float, float], ...] | None = None
    """f_g(s) = (distance in cells, bearing in rad) of each entry of `visible`, same order."""


@dataclass(frozen=True)
class TaskInfo:
    """What an agent may know about a task before acting: sizes and vocabularies, no map."""

    shape: tuple[int, int]
    """(rows, cols) of the grid, outer wall ring included; tables index cells r*cols + c."""
    num_actions: int
    """Number of primitives (5: N, E, S, W, GRAB)."""
    feature_layout: dict[str, Any] = field(default_factory=dict)
    """`FeatureLayout.describe()` of the world's f(s), so priors can refuse another layout."""
    subgoal_types: tuple[str, ...] = ()
    """Names of the subgoal types the world reports (split or unsplit corners)."""
    split_corners: bool = False
    """Whether convex and concave corners are separate types (thesis §4.3.2)."""


@runtime_checkable
class Agent(Protocol):
    """A learner driven by `tdrl_mj.experiments.runner`; TDRL implements the same methods."""

    name: str
    needs_features: bool

    def begin_task(self, info: TaskInfo, rng: np.random.Generator) -> None:
        """Start learning a new world from scratch (tables sized by `info.shape`)."""
        ...

    def begin_episode(self, obs: Observation) -> None:
        """A new episode starts at `obs` (traces and per-episode counters reset)."""
        ...

    def act(self, obs: Observation) -> int:
        """The next primitive at `obs`."""
        ...

    def observe(self, action: int, reward: float, next_obs: Observation,
                terminated: bool) -> None:
        """Learn from the outcome of `action` (`terminated`: the gold was grabbed)."""
        ...

    def end_episode(self) -> dict[str, Any]:
        """Close the episode; return JSON-able per-episode log entries."""
        ...

    def state_dict(self) -> dict[str, Any]:
        """Everything needed to continue learning later (arrays may be numpy)."""
        ...

    def load_state_dict(self, state: dict[str, Any]) -> None:
        """Restore what `state_dict` returned."""
        ...
