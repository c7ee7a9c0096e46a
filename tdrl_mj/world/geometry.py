"""Grid geometry in cell units: cell centres, bearings, and exact line of sight.

Frame (shared with the physics, which scales it by the cell size): x east, y north, the map
covering [0, cols] x [0, rows]; cell (r, c) is the unit square with centre
(c + 0.5, rows - r - 0.5).

**Line of sight** from point p to point q is blocked when the segment pq crosses the interior
of a wall square by more than `GRAZE_TOLERANCE` (the chord length inside the square). A
segment that only grazes a wall's corner — common: every diagonal neighbour's segment passes
through a lattice vertex — is therefore *not* blocked. The tolerance is what lets the physics
agree with the grid: a robot settled 1e-4 cell off centre clips such a corner by ~1e-4,
far below 0.01, while a genuine crossing between cell centres of a ≤ 64-cell map always cuts
more than 0.01 (the smallest nonzero offset of a lattice vertex from such a line is 1/(2|d|)).
"""

from __future__ import annotations

import functools
import math
from collections.abc import Sequence

import numpy as np

from tdrl_mj.world.layout import Cell

NUM_SCAN_RAYS = 16
"""Rays of the rangefinder ring, evenly spaced counter-clockwise from east (`scan_angles`)."""
GRAZE_TOLERANCE = 0.01
"""Chord length (cells) a segment may cut through a wall square and still see past it."""


def scan_angles(count: int = NUM_SCAN_RAYS) -> np.ndarray:
    """Angles of the rangefinder ring: (k + ½)·2π/count, counter-clockwise from east.

    The half-step offset keeps every ray off the axes and diagonals, which from a cell
    centre would run along wall faces or through wall corners (see robot.xml).
    """
    return (np.arange(count) + 0.5) * (2.0 * math.pi / count)


def cell_center(cell: Cell, rows: int) -> tuple[float, float]:
    """Centre of `cell` in the (x east, y north) frame, in cell units."""
    return cell[1] + 0.5, rows - cell[0] - 0.5


def bearing(dx: float, dy: float) -> float:
    """Angle of (dx, dy) counter-clockwise from east, in (-pi, pi]; 0 for a zero vector."""
    if dx == 0.0 and dy == 0.0:
        return 0.0
    return math.atan2(dy, dx)


def segment_square_chord(p: tuple[float, float], q: tuple[float, float],
                         x0: float, y0: float) -> float:
    """Length of segment pq inside the unit square [x0, x0+1] x [y0, y0+1] (Liang–Barsky)."""
    t_in, t_out = 0.0, 1.0
    for start, delta, lo in ((p[0], q[0] - p[0], x0), (p[1], q[1] - p[1], y0)):
        if delta == 0.0:
            if not lo <= start <= lo + 1.0:
                return 0.0
            continue
        a, b = (lo - start) / delta, (lo + 1.0 - start) / delta
        t_in, t_out = max(t_in, min(a, b)), min(t_out, max(a, b))
        if t_in >= t_out:
            return 0.0
    return (t_out - t_in) * math.hypot(q[0] - p[0], q[1] - p[1])


def line_of_sight_reference(walls: np.ndarray, p: tuple[float, float],
                            q: tuple[float, float]) -> bool:
    """Slow and obvious: test the segment against every wall square of the map."""
    rows = walls.shape[0]
    for r, c in np.argwhere(walls):
        if segment_square_chord(p, q, float(c), float(rows - r - 1)) > GRAZE_TOLERANCE:
            return False
    return True


def visibility_matrix(walls: np.ndarray, sources: np.ndarray, targets: np.ndarray) -> np.ndarray:
    """visible[i, j] for points sources[i] and targets[j] ((n, 2) arrays of x, y).

    Vectorised Liang–Barsky of every segment against every wall square in one pass (the
    fast path behind `line_of_sight_reference`, tested equal). Memory is n·m·walls floats,
    so it processes sources in chunks.
    """
    rows = walls.shape[0]
    wr, wc = np.nonzero(walls)
    x0 = wc.astype(np.float64)
    y0 = (rows - wr - 1).astype(np.float64)
    visible = np.ones((len(sources), len(targets)), dtype=bool)
    chunk = max(1, 200_000 // max(1, len(targets) * len(x0)))
    for lo in range(0, len(sources), chunk):
        p = sources[lo:lo + chunk, None, None, :]          # (s, 1, 1, 2)
        q = targets[None, :, None, :]                       # (1, t, 1, 2)
        d = q - p                                           # (s, t, 1, 2)
        t_in = np.zeros((*d.shape[:2], len(x0)))
        t_out = np.ones_like(t_in)
        miss = np.zeros_like(t_in, dtype=bool)
        for axis, lo_edge in ((0, x0), (1, y0)):
            start, delta = p[..., axis], d[..., axis]       # (s, 1, 1), (s, t, 1)
            flat = delta == 0.0
            with np.errstate(divide="ignore", invalid="ignore"):
                a = (lo_edge - start) / delta
                b = (lo_edge + 1.0 - start) / delta
            inside = (lo_edge <= start) & (start <= lo_edge + 1.0)
            a = np.where(flat, -np.inf, a)
            b = np.where(flat, np.inf, b)
            miss |= flat & ~inside
            t_in = np.maximum(t_in, np.minimum(a, b))
            t_out = np.minimum(t_out, np.maximum(a, b))
        length = np.hypot(d[..., 0], d[..., 1])             # (s, t, 1)
        chord = np.where(miss, 0.0, np.clip(t_out - t_in, 0.0, None) * length)
        visible[lo:lo + chunk] = ~(chord > GRAZE_TOLERANCE).any(axis=-1)
    return visible


@functools.lru_cache(maxsize=8)
def _crossed_squares(rows: int, cols: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """For every cell offset (dr, dc) of a rows x cols map: the squares, as (row, col)
    offsets from the source cell, that the segment between the two cells' centres cuts by
    more than `GRAZE_TOLERANCE`.

    Line of sight between cell centres is translation invariant: which squares a segment
    crosses, and by how much, depends only on the offset between its ends. So the chords
    are computed once per offset (cells and lengths of the pieces between consecutive
    crossings of the lattice lines, the pieces that `segment_square_chord` measures), and a
    map's visibility is a lookup of its walls at those squares. Returns (row offsets,
    col offsets, keep mask), each (offsets, width), row-major over dr in -(rows-1)..rows-1,
    dc in -(cols-1)..cols-1; slots past an offset's last square have keep False.
    """
    dr, dc = np.meshgrid(np.arange(1 - rows, rows), np.arange(1 - cols, cols), indexing="ij")
    dx = dc.reshape(-1, 1).astype(np.float64)
    dy = -dr.reshape(-1, 1).astype(np.float64)      # rows grow southwards, y northwards
    lines_x = np.arange(1 - cols, cols + 1, dtype=np.float64)
    lines_y = np.arange(1 - rows, rows + 1, dtype=np.float64)
    with np.errstate(divide="ignore", invalid="ignore"):   # flat axes cross no line
        cuts = np.concatenate([(lines_x - 0.5) / dx, (lines_y - 0.5) / dy], axis=1)
    cuts = np.where((cuts > 0.0) & (cuts < 1.0), cuts, 1.0)
    cuts.sort(axis=1)
    ends = np.ones((len(dx), 1))
    t_lo = np.concatenate([np.zeros_like(ends), cuts], axis=1)
    t_hi = np.concatenate([cuts, ends], axis=1)
    mid = 0.5 * (t_lo + t_hi)
    square_c = np.floor(0.5 + mid * dx).astype(np.int64)
    square_r = -np.floor(0.5 + mid * dy).astype(np.int64)
    cut = (t_hi - t_lo) * np.hypot(dx, dy) > GRAZE_TOLERANCE
    width = int(cut.sum(axis=1).max())
    order = np.argsort(~cut, axis=1, kind="stable")[:, :width]   # the cut squares first
    tables = tuple(np.take_along_axis(a, order, 1) for a in (square_r, square_c, cut))
    for table in tables:
        table.flags.writeable = False   # shared by every caller through the cache
    return tables


def cell_visibility(walls: np.ndarray, sources: Sequence[Cell],
                    targets: Sequence[Cell]) -> np.ndarray:
    """visible[i, j]: line of sight between the centres of cells sources[i] and targets[j].

    The grid's fast path (`GridWorld`, the overlay): a gather of the walls at the squares
    each offset's segment cuts (`_crossed_squares`, cached per map shape), about ten times
    faster than `visibility_matrix` on a 33 x 33 map and tested equal to it and to
    `line_of_sight_reference`. Exact because chords between cell centres are either
    grazes (0 up to rounding) or at least ~0.02 (module doc), far from the tolerance, so
    computing them from the source cell instead of the map's origin cannot flip a verdict.
    """
    rows, cols = walls.shape
    square_r, square_c, keep = _crossed_squares(rows, cols)
    src = np.asarray(sources, dtype=np.int64).reshape(-1, 2)
    tgt = np.asarray(targets, dtype=np.int64).reshape(-1, 2)
    wall_at = np.append(np.asarray(walls, dtype=bool).ravel(), False)   # [-1]: "no square"
    visible = np.empty((len(src), len(tgt)), dtype=bool)
    chunk = max(1, 400_000 // max(1, len(tgt) * square_r.shape[1]))
    for lo in range(0, len(src), chunk):
        s = src[lo:lo + chunk, None, :]                                 # (s, 1, 2)
        offset = ((tgt[None, :, 0] - s[..., 0] + rows - 1) * (2 * cols - 1)
                  + tgt[None, :, 1] - s[..., 1] + cols - 1)             # (s, t)
        square = (s[..., 0:1] + square_r[offset]) * cols + s[..., 1:2] + square_c[offset]
        blocked = wall_at[np.where(keep[offset], square, rows * cols)].any(axis=-1)
        visible[lo:lo + chunk] = ~blocked
    return visible


def cell_centers(cells: list[Cell] | tuple[Cell, ...], rows: int) -> np.ndarray:
    """(n, 2) array of the centres of `cells`."""
    return np.array([cell_center(c, rows) for c in cells], dtype=np.float64).reshape(-1, 2)


def ray_distances(walls: np.ndarray, origin: tuple[float, float],
                  angles: np.ndarray) -> np.ndarray:
    """Distance (cells) from `origin` along each angle to the first wall square it enters.

    The grid's exact counterpart of the physics rangefinder ring: per ray, the smallest
    entry parameter over all wall squares (slab method), vectorised over rays × squares.
    """
    rows = walls.shape[0]
    wr, wc = np.nonzero(walls)
    x0 = wc.astype(np.float64)[None, :]
    y0 = (rows - wr - 1).astype(np.float64)[None, :]
    dx = np.cos(angles)[:, None]
    dy = np.sin(angles)[:, None]
    with np.errstate(divide="ignore", invalid="ignore"):
        tx1, tx2 = (x0 - origin[0]) / dx, (x0 + 1.0 - origin[0]) / dx
        ty1, ty2 = (y0 - origin[1]) / dy, (y0 + 1.0 - origin[1]) / dy
    flat_x = np.abs(dx) < 1e-12
    flat_y = np.abs(dy) < 1e-12
    inside_x = (x0 <= origin[0]) & (origin[0] <= x0 + 1.0)
    inside_y = (y0 <= origin[1]) & (origin[1] <= y0 + 1.0)
    t_in_x = np.where(flat_x, np.where(inside_x, -np.inf, np.inf), np.minimum(tx1, tx2))
    t_out_x = np.where(flat_x, np.where(inside_x, np.inf, -np.inf), np.maximum(tx1, tx2))
    t_in_y = np.where(flat_y, np.where(inside_y, -np.inf, np.inf), np.minimum(ty1, ty2))
    t_out_y = np.where(flat_y, np.where(inside_y, np.inf, -np.inf), np.maximum(ty1, ty2))
    t_in = np.maximum(np.maximum(t_in_x, t_in_y), 0.0)
    t_out = np.minimum(t_out_x, t_out_y)
    t_hit = np.where(t_out > t_in, t_in, np.inf)
    return t_hit.min(axis=1)
