"""Shortest paths on the grid: BFS distances, the optimal primitive count, the diameter.

The optimal number of primitives of a task is the BFS length from start to gold **plus one**
for the final GRAB; `primitives ÷ optimal` is the thesis's relative path length.

The fast paths work on **bitboards** (`GridBits`): a grid's cells are the bits of one Python
int, so "every neighbour of a set of cells" is four shifts and an AND — one BFS layer of a
whole set at once, in C. Map generation needs thousands of BFS, floods and diameters per
second; per-cell Python loops cannot deliver that. Each fast function keeps a slow, obvious
`*_reference` beside it, tested equal.
"""

from __future__ import annotations

from collections import deque

import numpy as np

from tdrl_mj.world.layout import WALL, Cell, Layout

UNREACHABLE = -1
_ALL_ONES = np.uint64(0xFFFF_FFFF_FFFF_FFFF)


class GridBits:
    """A wall grid as bitboards, padded by one ring of walls.

    Bit ``(r + 1) * stride + (c + 1)`` stands for cell (r, c), ``stride = cols + 2``. The
    padding ring is wall, so the shifts by ±1 and ±stride that step to a neighbour never
    carry a free cell's bit anywhere but its true neighbour (the ring absorbs the row wrap),
    whatever the map's own border holds.
    """

    __slots__ = ("free", "height", "stride", "wall", "width")

    def __init__(self, walls: np.ndarray) -> None:
        self.height, self.width = walls.shape
        self.stride = self.width + 2
        padded = np.ones((self.height + 2, self.stride), dtype=bool)
        padded[1:-1, 1:-1] = walls
        self.wall = _pack(padded)
        self.free = _pack(~padded)

    @classmethod
    def from_rows(cls, rows: tuple[str, ...] | list[str]) -> GridBits:
        """From '#'/'.' strings (cheaper than building `Layout.walls` first)."""
        return cls(rows_to_walls(rows))

    # ----------------------------------------------------------------- cells <-> bits
    def index(self, cell: Cell) -> int:
        return (cell[0] + 1) * self.stride + cell[1] + 1

    def bit(self, cell: Cell) -> int:
        return 1 << self.index(cell)

    def cell(self, index: int) -> Cell:
        r, c = divmod(index, self.stride)
        return r - 1, c - 1

    def indices(self, bits: int) -> np.ndarray:
        """Bit positions of `bits`, ascending (row-major cell order)."""
        size = (self.height + 2) * self.stride
        raw = np.frombuffer(bits.to_bytes((size + 7) // 8, "little"), dtype=np.uint8)
        return np.flatnonzero(np.unpackbits(raw, bitorder="little")[:size])

    def cells(self, bits: int) -> list[Cell]:
        """The cells of `bits` in row-major order."""
        stride = self.stride
        return [(i // stride - 1, i % stride - 1) for i in self.indices(bits).tolist()]

    def pack(self, mask: np.ndarray) -> int:
        """Bitboard of the True cells of a boolean (rows, cols) array."""
        padded = np.zeros((self.height + 2, self.stride), dtype=bool)
        padded[1:-1, 1:-1] = mask
        return _pack(padded)

    def to_array(self, bits: int) -> np.ndarray:
        """Boolean (rows, cols) array of `bits`."""
        size = (self.height + 2) * self.stride
        raw = np.frombuffer(bits.to_bytes((size + 7) // 8, "little"), dtype=np.uint8)
        grid = np.unpackbits(raw, bitorder="little")[:size].reshape(self.height + 2, self.stride)
        return grid[1:-1, 1:-1].astype(bool)

    # ----------------------------------------------------------------- growth
    def grow(self, bits: int, within: int) -> int:
        """`bits` plus their 4-neighbours, restricted to `within`."""
        s = self.stride
        return (bits | (bits << 1) | (bits >> 1) | (bits << s) | (bits >> s)) & within

    def flood(self, seed: int, within: int) -> int:
        """Every cell of `within` 4-connected to `seed` (which must lie in `within`)."""
        s = self.stride
        x = seed
        while True:
            y = (x | (x << 1) | (x >> 1) | (x << s) | (x >> s)) & within
            if y == x:
                return x
            x = y

    def ball(self, seed: int, radius: int, within: int) -> int:
        """Cells of `within` at most `radius` moves from `seed`."""
        s = self.stride
        x = seed
        for _ in range(radius):
            y = (x | (x << 1) | (x >> 1) | (x << s) | (x >> s)) & within
            if y == x:
                break
            x = y
        return x

    def sweep(self, seed: int, within: int) -> tuple[int, int]:
        """(eccentricity of `seed` inside `within`, the set of cells at that distance)."""
        s = self.stride
        x, last, rounds = seed, seed, 0
        while True:
            y = (x | (x << 1) | (x >> 1) | (x << s) | (x >> s)) & within
            if y == x:
                return rounds, last
            last, x = y ^ x, y
            rounds += 1

    def balls(self, seed: int, within: int) -> list[int]:
        """ball(seed, k) for k = 0 .. eccentricity (the last one is the component)."""
        s = self.stride
        out = [seed]
        x = seed
        while True:
            y = (x | (x << 1) | (x >> 1) | (x << s) | (x >> s)) & within
            if y == x:
                return out
            out.append(y)
            x = y

    def components(self, within: int) -> list[int]:
        """4-connected components of `within`, ordered by their first cell (row-major)."""
        out = []
        rest = within
        while rest:
            part = self.flood(rest & -rest, rest)
            out.append(part)
            rest ^= part
        return out


def _pack(grid: np.ndarray) -> int:
    return int.from_bytes(np.packbits(grid.ravel(), bitorder="little").tobytes(), "little")


def rows_to_walls(rows: tuple[str, ...] | list[str]) -> np.ndarray:
    """Boolean wall array of '#'/'.' row strings."""
    flat = np.frombuffer("".join(rows).encode("ascii"), dtype=np.uint8) == ord(WALL)
    return flat.reshape(len(rows), -1)


# --------------------------------------------------------------------------- BFS
def bfs_distances(layout: Layout, origin: Cell) -> np.ndarray:
    """Moves from `origin` to every cell (int32 array, `UNREACHABLE` for walls/other parts).

    Fast path: the BFS balls of `origin` as bitboards; a cell's distance is the number of
    balls that miss it. `bfs_distances_reference` is the queue BFS, tested equal.
    """
    bits = GridBits.from_rows(layout.rows)
    seed = bits.bit(origin)
    return distances_from(bits, seed, bits.free | seed)


def distances_from(bits: GridBits, seed: int, within: int | None = None) -> np.ndarray:
    """BFS distances (int32, rows x cols, `UNREACHABLE` elsewhere) from the cells of `seed`
    through the cells of `within` (default: the free cells)."""
    layers = bits.balls(seed, bits.free if within is None else within)
    size = (bits.height + 2) * bits.stride
    nbytes = (size + 7) // 8
    raw = np.frombuffer(b"".join(b.to_bytes(nbytes, "little") for b in layers), dtype=np.uint8)
    inside = np.unpackbits(raw, bitorder="little").reshape(len(layers), -1)[:, :size]
    count = inside.sum(axis=0, dtype=np.int32)
    dist = np.where(count > 0, len(layers) - count, UNREACHABLE).astype(np.int32)
    return dist.reshape(bits.height + 2, bits.stride)[1:-1, 1:-1].copy()


def bfs_distances_reference(layout: Layout, origin: Cell) -> np.ndarray:
    """The obvious queue BFS behind `bfs_distances`."""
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


# --------------------------------------------------------------------------- diameter
def diameter(layout: Layout) -> int:
    """The longest shortest path between two free cells of the same connected part.

    See `grid_diameter`; `diameter_reference` is the obvious all-pairs BFS, tested equal.
    """
    return grid_diameter(rows_to_walls(layout.rows))


def grid_diameter(walls: np.ndarray, bits: GridBits | None = None,
                  parts: list[int] | None = None) -> int:
    """`diameter` of a wall array (`bits` and its free `parts`, if known, save work).

    Per connected part, a few bitboard BFS usually settle it exactly: a double sweep gives
    a lower bound L (the eccentricity of a cell farthest from some cell); a cell m halfway
    along that path gives the upper bound 2 ecc(m); where they differ, the iFUB rule
    (Crescenzi et al., 2013) finishes from m: every pair of cells within i - 1 of m is at
    most 2(i - 1) apart, so sweeping from the few cells of m's outermost BFS levels until
    L >= 2(i - 1) proves L. When those levels hold too many cells, all single-source BFS
    run at once as bit-parallel frontiers (`_parallel_rounds`), rounds below L skipping
    the "changed?" test.
    """
    bits = bits or GridBits(walls)
    lower, exact = 0, True
    for part in bits.components(bits.free) if parts is None else parts:
        part_lower, part_exact = _part_diameter(bits, part)
        lower = max(lower, part_lower)
        exact = exact and part_exact
    return lower if exact else _parallel_rounds(walls, lower)


def _part_diameter(bits: GridBits, part: int, centres: int = 2,
                   budget: int = 8) -> tuple[int, bool]:
    """(a lower bound on the diameter of `part`, whether it is exact) — see `grid_diameter`.

    Tries up to `centres` cells halfway along the double-sweep path and at most `budget`
    extra sweeps."""
    _, far = bits.sweep(part & -part, part)
    balls = bits.balls(far & -far, part)
    lower = len(balls) - 1
    if lower < 2:
        return lower, True
    end = balls[-1] ^ balls[-2]
    half = lower // 2
    between = (balls[half] ^ balls[half - 1]) & bits.ball(end & -end, lower - half, part)
    best: list[int] = []
    for _ in range(centres):
        if not between:
            break
        centre = between & -between
        between ^= centre
        layers = bits.balls(centre, part)
        if 2 * (len(layers) - 1) <= lower:
            return lower, True
        if not best or len(layers) < len(best):
            best = layers
    for level in range(len(best) - 1, 0, -1):
        fringe = best[level] ^ best[level - 1]
        budget -= fringe.bit_count()
        if budget < 0:
            return lower, False
        while fringe:
            cell = fringe & -fringe
            fringe ^= cell
            lower = max(lower, bits.sweep(cell, part)[0])
        if lower >= 2 * (level - 1):
            return lower, True
    return lower, not best


def _parallel_rounds(walls: np.ndarray, lower: int) -> int:
    """Rounds of all-source bit-parallel BFS until nothing changes (at least `lower`).

    The frontier is one flat uint64 array, word-major (source word w holds cells
    w*size .. w*size+size-1), so each move is an OR of two contiguous slices — numpy's
    fastest path; a shift that crosses into the next row or word lands on the wall ring and
    the mask clears it.
    """
    height, width = walls.shape
    stride = width + 2
    size = (height + 2) * stride
    padded = np.ones((height + 2, stride), dtype=bool)
    padded[1:-1, 1:-1] = walls
    flat_free = ~padded.ravel()
    cells = np.flatnonzero(flat_free)
    if len(cells) == 0:
        return 0
    words = (len(cells) + 63) // 64
    source = np.arange(len(cells))
    cur = np.zeros(words * size, dtype=np.uint64)
    cur[(source >> 6) * size + cells] = np.left_shift(np.uint64(1),
                                                      (source & 63).astype(np.uint64))
    nxt = np.empty_like(cur)
    mask = np.tile(np.where(flat_free, _ALL_ONES, np.uint64(0)), words)
    plans = (_round_views(cur, nxt, stride), _round_views(nxt, cur, stride))
    bor, band = np.bitwise_or, np.bitwise_and
    rounds = 0
    while True:
        a, b, a1, a0, b1, b0, a_s, a_0s, b_s, b_0s = plans[rounds & 1]
        bor(a1, a0, out=b1)       # itself and its west neighbour
        bor(b0, a1, out=b0)       # the east neighbour
        bor(b_s, a_0s, out=b_s)   # the north neighbour
        bor(b_0s, a_s, out=b_0s)  # the south neighbour
        band(b, mask, out=b)
        if rounds >= lower and b.tobytes() == a.tobytes():
            return rounds
        rounds += 1


def _round_views(a: np.ndarray, b: np.ndarray, stride: int) -> tuple[np.ndarray, ...]:
    return (a, b, a[1:], a[:-1], b[1:], b[:-1], a[stride:], a[:-stride], b[stride:],
            b[:-stride])


def diameter_reference(layout: Layout) -> int:
    """All-pairs BFS, slow and obviously right."""
    best = 0
    for cell in layout.free_cells:
        dist = bfs_distances_reference(layout, cell)
        best = max(best, int(dist.max()))
    return best
