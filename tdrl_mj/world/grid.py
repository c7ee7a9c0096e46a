"""The exact grid model: the thesis's own domain and the reference the physics must match.

`GridWorld` steps the five primitives on a `Layout` (a move into a wall stays put; GRAB
succeeds only on the gold's cell) and answers the sensor questions exactly: which subgoal
instances are visible from a cell (segment between cell centres against wall squares, see
`geometry`) and the feature vector f(s). Transitions and visibility are tabulated once per
layout, so a step is a table lookup.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from tdrl_mj.world.actions import MOVES, NUM_ACTIONS, Action
from tdrl_mj.world.features import FeatureLayout, feature_vector, max_distance
from tdrl_mj.world.geometry import (
    cell_center,
    cell_visibility,
    ray_distances,
    scan_angles,
)
from tdrl_mj.world.layout import Cell, Layout
from tdrl_mj.world.paths import optimal_primitives
from tdrl_mj.world.subgoals import Subgoal, extract_subgoals


@dataclass(frozen=True)
class GridStep:
    """What one primitive did: the cell it ended in, whether a wall blocked it, the grab."""

    cell: Cell
    blocked: bool
    grabbed: bool


class GridWorld:
    """Deterministic grid dynamics and sensing for one layout (start and gold included)."""

    def __init__(self, layout: Layout, *, split_corners: bool = False,
                 feature_layout: FeatureLayout | None = None) -> None:
        self.split_corners = split_corners
        self.feature_layout = feature_layout or (
            FeatureLayout.for_corners(split_corners))
        self.cells: tuple[Cell, ...] = layout.free_cells
        self.index: dict[Cell, int] = {c: i for i, c in enumerate(self.cells)}
        self.layout = layout
        self._next = self._transition_table()
        self._scans: dict[int, np.ndarray] = {}
        self.set_task(layout)

    def set_task(self, layout: Layout) -> None:
        """Another start/gold on the same map: the transitions stay, the subgoals (the gold
        is one) and their visibility are recomputed."""
        if layout.rows != self.layout.rows:
            raise ValueError(f"set_task: {layout.label} is another map; build a new GridWorld")
        self.layout = layout
        self.subgoals: tuple[Subgoal, ...] = extract_subgoals(
            layout, split_corners=self.split_corners)
        self._gold_index = self.index[layout.gold]
        rows = layout.shape[0]
        self._points = [cell_center(s.cell, rows) for s in self.subgoals]
        self._visible = cell_visibility(layout.walls, self.cells,
                                        [s.cell for s in self.subgoals])
        self._features: dict[int, np.ndarray] = {}
        self.state: int = self.index[layout.start] if layout.start is not None else 0

    def _transition_table(self) -> np.ndarray:
        table = np.empty((len(self.cells), NUM_ACTIONS), dtype=np.int64)
        for i, (r, c) in enumerate(self.cells):
            for action in Action:
                if action is Action.GRAB:
                    table[i, action] = i
                    continue
                dr, dc = MOVES[action]
                table[i, action] = self.index.get((r + dr, c + dc), i)
        return table

    # ----------------------------------------------------------------- dynamics
    @property
    def cell(self) -> Cell:
        return self.cells[self.state]

    def reset(self, start: Cell | None = None) -> Cell:
        start = start if start is not None else self.layout.start
        if start is None or start not in self.index:
            raise ValueError(f"{self.layout.label}: start {start} is not a free cell")
        self.state = self.index[start]
        return start

    def step(self, action: int) -> GridStep:
        if not 0 <= action < NUM_ACTIONS:
            raise ValueError(f"action {action!r} outside Discrete({NUM_ACTIONS})")
        here = self.state
        if action == Action.GRAB:
            return GridStep(self.cells[here], blocked=False, grabbed=here == self._gold_index)
        nxt = int(self._next[here, action])
        self.state = nxt
        return GridStep(self.cells[nxt], blocked=nxt == here, grabbed=False)

    def next_cell(self, cell: Cell, action: int) -> Cell:
        """The cell a primitive leads to, without changing the state."""
        return self.cells[int(self._next[self.index[cell], action])]

    @property
    def transition_table(self) -> np.ndarray:
        """next_state[cell_index, action] (read-only view), GRAB staying put."""
        view = self._next.view()
        view.flags.writeable = False
        return view

    @property
    def optimal_primitives(self) -> int:
        return optimal_primitives(self.layout)

    # ----------------------------------------------------------------- sensing
    def visible_subgoals(self, cell: Cell | None = None) -> tuple[Subgoal, ...]:
        """FindSubgoals(s): instances in line of sight from the cell's centre."""
        i = self.state if cell is None else self.index[cell]
        row = self._visible[i]
        return tuple(s for s, v in zip(self.subgoals, row, strict=True) if v)

    def is_visible(self, cell: Cell, subgoal_index: int) -> bool:
        return bool(self._visible[self.index[cell], subgoal_index])

    def features(self, cell: Cell | None = None) -> np.ndarray:
        """f(s) at the cell (cached; a read-only array)."""
        i = self.state if cell is None else self.index[cell]
        cached = self._features.get(i)
        if cached is None:
            rows = self.layout.shape[0]
            here = cell_center(self.cells[i], rows)
            visible = [(s, p) for s, p, v in zip(self.subgoals, self._points, self._visible[i],
                                                 strict=True) if v]
            cached = feature_vector(here, visible, self.feature_layout,
                                    max_distance(self.layout.shape))
            cached.flags.writeable = False
            self._features[i] = cached
        return cached

    def close(self) -> None:
        """Nothing to release (tables only); the `World` protocol's hook."""

    def scan(self, cell: Cell | None = None) -> np.ndarray:
        """The rangefinder ring's exact readings (cells, counter-clockwise from east), cached."""
        i = self.state if cell is None else self.index[cell]
        cached = self._scans.get(i)
        if cached is None:
            origin = cell_center(self.cells[i], self.layout.shape[0])
            cached = ray_distances(self.layout.walls, origin, scan_angles()).astype(np.float32)
            cached.flags.writeable = False
            self._scans[i] = cached
        return cached
