"""One world interface, two backends: the exact grid model and the MuJoCo physics.

Agents and the experiment harness talk to a `World` (this protocol), never to a backend's
internals; the Gymnasium and dm_env wrappers sit on top of a `World` too. `GridWorld`
implements it directly; `tdrl_mj.sim.world.PhysicsWorld` implements it with every primitive
run as real MuJoCo physics.
"""

from __future__ import annotations

from typing import Protocol, runtime_checkable

import numpy as np

from tdrl_mj.world.features import FeatureLayout
from tdrl_mj.world.grid import GridWorld
from tdrl_mj.world.layout import Cell, Layout
from tdrl_mj.world.subgoals import Subgoal

BACKENDS = ("grid", "physics")


class StepResult(Protocol):
    cell: Cell
    blocked: bool
    grabbed: bool


@runtime_checkable
class World(Protocol):
    """What both backends offer: primitives, the current cell, and the subgoal sensors."""

    layout: Layout
    subgoals: tuple[Subgoal, ...]
    split_corners: bool
    """Convex and concave corners as separate subgoal types."""
    feature_layout: FeatureLayout
    """The slots of f(s) (`features`)."""

    @property
    def cell(self) -> Cell: ...

    def reset(self, start: Cell | None = None) -> Cell: ...

    def set_task(self, layout: Layout) -> None:
        """Another start/gold on the same map (no rebuild)."""

    def step(self, action: int) -> StepResult: ...

    def features(self) -> np.ndarray: ...

    def visible_subgoals(self) -> tuple[Subgoal, ...]: ...

    def scan(self) -> np.ndarray:
        """The rangefinder ring: cells to the nearest wall, counter-clockwise from east."""

    def close(self) -> None:
        """Release what the backend holds (callers close every world they make)."""


def make_world(layout: Layout, backend: str = "grid", *, split_corners: bool = False,
               **backend_options) -> World:
    """A `World` for `layout` on the named backend ('grid' or 'physics')."""
    if backend == "grid":
        return GridWorld(layout, split_corners=split_corners, **backend_options)
    if backend == "physics":
        from tdrl_mj.sim.world import PhysicsWorld  # heavy (MuJoCo): only when asked for

        return PhysicsWorld(layout, split_corners=split_corners, **backend_options)
    raise ValueError(f"unknown backend {backend!r} (use one of {', '.join(BACKENDS)})")
