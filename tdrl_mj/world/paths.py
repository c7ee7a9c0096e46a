"""Shortest paths on the grid: BFS distances, the optimal primitive count, the diameter.

The optimal number of primitives of a task is the BFS length from start to gold **plus one**
for the final GRAB; `primitives ÷ optimal` is the thesis's relative path length.
"""

from __future__ import annotations

from collections import deque

import numpy as np

from tdrl_mj.world.layout import Cell, Layout

UNREACHABLE = -1


def bfs_distances(layout: Layout, origin: Cell) -> np.ndarray:
    """Moves from `origin` to every cell (int32 array, `UNREACHABLE` for walls/other parts)."""
    height, width = layout.shape
    dist = np.full((height, width), UNREACHABLE, dtype=np.int32)
    dist[origin] = 0
    queue = deque([origin])
    while queue:
        cell = queue.popleft()
        step = dist[cell] + 1
        for nxt in layout.neighbours(cell):
            if dist[nxt] == UNREACHABLE:
                dist[nxt] = step
                queue.append(nxt)
    return dist


def optimal_primitives(layout: Layout, start: Cell | None = None) -> int:
    """Fewest primitives that finish the task: moves start→gold plus the grab."""
    start = layout.start if start is None else start
    if start is None:
        raise ValueError(f"{layout.label}: no start cell; pass start= or place one")
    moves = int(bfs_distances(layout, layout.gold)[start])
    if moves == UNREACHABLE:
        raise ValueError(f"{layout.label}: gold {layout.gold} unreachable from {start}")
    return moves + 1


def diameter(layout: Layout) -> int:
    """The longest shortest path between two free cells of the same connected part.

    Fast path: all single-source BFS run at once as bit-parallel frontiers (one bit per
    source, packed in uint64 words), so the diameter is the number of expansion rounds until
    nothing changes. `diameter_reference` is the obvious all-pairs BFS, tested equal.
    """
    free = ~layout.walls
    cells = np.argwhere(free)
    n = len(cells)
    words = (n + 63) // 64
    height, width = layout.shape
    reach = np.zeros((words, height, width), dtype=np.uint64)
    for i, (r, c) in enumerate(cells):
        reach[i // 64, r, c] |= np.uint64(1) << np.uint64(i % 64)
    mask = free.astype(np.uint64) * np.uint64(~np.uint64(0))
    rounds = 0
    while True:
        grown = reach.copy()
        grown[:, 1:, :] |= reach[:, :-1, :]
        grown[:, :-1, :] |= reach[:, 1:, :]
        grown[:, :, 1:] |= reach[:, :, :-1]
        grown[:, :, :-1] |= reach[:, :, 1:]
        grown &= mask
        if np.array_equal(grown, reach):
            return rounds
        reach = grown
        rounds += 1


def diameter_reference(layout: Layout) -> int:
    """All-pairs BFS, slow and obviously right."""
    best = 0
    for cell in layout.free_cells:
        dist = bfs_distances(layout, cell)
        best = max(best, int(dist.max()))
    return best
