"""Cover the wall cells of a grid with few axis-aligned rectangles.

Every wall geom costs collision work and compile time, so the MJCF builder emits one box per
rectangle rather than one per cell (the idea of dm_control's
``locomotion/arenas/covering.py`` ``make_walls``). The covering is exact: the rectangles are
disjoint and their union is exactly the set of wall cells, so the boxes' faces lie on cell
boundaries and the physics sees the same walls as the grid model.

Pure Python and numpy; no MuJoCo.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Box:
    """A rectangle of cells, rows ``row0 <= r < row1`` and columns ``col0 <= c < col1``."""

    row0: int
    col0: int
    row1: int
    col1: int

    @property
    def n_rows(self) -> int:
        return self.row1 - self.row0

    @property
    def n_cols(self) -> int:
        return self.col1 - self.col0

    @property
    def area(self) -> int:
        return self.n_rows * self.n_cols


def make_wall_boxes(walls: np.ndarray) -> list[Box]:
    """Greedy maximal rectangles covering exactly the True cells of `walls`.

    Cells are visited in row-major order; from each wall cell not yet covered, two candidate
    rectangles are grown (widest row run first, then downwards; tallest column run first, then
    rightwards) over uncovered wall cells only, and the larger is kept (the row-first one on a
    tie). Taking the larger of the two orientations keeps vertical walls to one box each, as
    horizontal ones are. The grid is walked as Python lists: a map is a few hundred cells,
    where numpy's per-call cost would be most of a new layout's covering time.
    """
    grid = np.asarray(walls, dtype=bool)
    if grid.ndim != 2:
        raise ValueError(f"walls must be a 2-D boolean array, got shape {grid.shape}")
    free_wall = grid.tolist()  # wall cells not yet covered by a box
    boxes: list[Box] = []
    for r, c in np.argwhere(grid).tolist():
        if not free_wall[r][c]:
            continue
        box = max(_grow_row_first(free_wall, r, c), _grow_col_first(free_wall, r, c),
                  key=lambda b: b.area)
        for row in free_wall[box.row0:box.row1]:
            row[box.col0:box.col1] = [False] * box.n_cols
        boxes.append(box)
    return boxes


def _grow_row_first(avail: list[list[bool]], r: int, c: int) -> Box:
    """The widest run of row r from column c, then as many full rows below as fit."""
    width = _run_length(avail[r][c:])
    height = _run_length(all(row[c:c + width]) for row in avail[r:])
    return Box(r, c, r + height, c + width)


def _grow_col_first(avail: list[list[bool]], r: int, c: int) -> Box:
    """The tallest run of column c from row r, then as many full columns right as fit."""
    height = _run_length(row[c] for row in avail[r:])
    block = avail[r:r + height]
    width = _run_length(all(row[k] for row in block) for k in range(c, len(avail[r])))
    return Box(r, c, r + height, c + width)


def _run_length(line: Iterable[bool]) -> int:
    """Number of leading True values (stops reading at the first False)."""
    count = 0
    for value in line:
        if not value:
            break
        count += 1
    return count


def paint_boxes(boxes: list[Box], shape: tuple[int, int]) -> np.ndarray:
    """Repaint `boxes` into a boolean grid (the inverse of `make_wall_boxes`, for checks)."""
    grid = np.zeros(shape, dtype=bool)
    for box in boxes:
        grid[box.row0:box.row1, box.col0:box.col1] = True
    return grid
