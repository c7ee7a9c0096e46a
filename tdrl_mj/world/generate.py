"""The ten procedural map families M1..M10 and the thesis's start/gold placement (§4.1).

A family is a pure function from a seeded `numpy.random.Generator` and a size to a wall grid;
`generate(family, seed)` adds a start and a gold and returns a frozen `Layout`. Nothing here
imports MuJoCo, and no global RNG is touched: one Generator is passed down, and every set is
sorted (row-major) before an element is drawn from it, so a seed gives the same map on every
machine and in every process.

Families, in increasing complexity (size 17 = the thesis's 15x15 interior; larger sizes get
proportionally more rooms, doors, pillars and dead ends):

- M1: two rooms joined by one door (thesis Figure 8).
- M2: three rooms joined by two doors.
- M3: four rooms, doors forming a tree.
- M4: four rooms with a loop (one door more than a tree) and a pillar.
- M5: five rooms, one L-shaped, a loop and one or two pillars.
- M6: a corridor across the map with four rooms off it, each opening onto it, and a pillar.
- M7: six rooms, one or two L-shaped, loops and pillars (some 2-cell or 2x2).
- M8: a corridor with five rooms, a loop, pillars, a dead end, maybe an L-shaped room.
- M9: a T-shaped corridor with five rooms, loops, pillars, a dead end, maybe an L-shaped room.
- M10: a T-shaped corridor, six rooms or more, several doors, pillars and dead ends.

How walls are laid: the interior is cut into rectangular rooms by one-cell-thick walls
(binary space partitioning; rooms at least 3 cells across, corridors 2), optionally after a
corridor strip; an L-shaped room is a room cut in three by two perpendicular walls, two of
the pieces joined by removing the wall between them; a random spanning tree of the room
graph (corridor doors first) gets one-cell doors, plus extra doors that close loops; then
dead ends (a wall stub parallel to a room wall, leaving a blind one-cell passage) and
pillars (1x1 to 2x2, two free cells clear of every other wall, so no accidental one-cell
gap appears). The result is checked — free space connected, every door chain touches two
different rooms, no two wall cells touching only at a corner (sight would leak through) —
and made again on failure, at most `MAX_WALL_TRIES` times, then `LayoutError`.

Start and gold (`place_task`), both drawn from the **admissible** cells:

- *far apart*: BFS distance ≥ ``min_fraction`` (0.6) x the diameter (longest shortest path);
- *not a subgoal cell*: no cell `classify_cells` returns (door, concave or convex corner);
  a door's neighbour is allowed;
- *not the middle of a wall*: for each side (N, E, S, W), every maximal straight run of free
  cells that all have a wall on that side excludes its middle cell (odd length) or its two
  middle cells (even length) — `middle_of_wall`;
- *not a room's centre*: for each room of `rooms`, the cell(s) nearest its centroid
  (Euclidean, exact ties all excluded) — `room_centres`.

The gold is drawn first, then the start among the admissible cells far enough from it; a
gold without such a start is dropped and another drawn (at most ``max_tries``).

`place_task` is strict: a map with no admissible pair (one made only of corridors, where
every free cell is a subgoal, a wall middle or a room centre) raises. `place_on_map` — for
user map files — never fails on a map with two connected free cells: it tries the rules
above, then relaxes them one at a time in the fixed order of `RELAXATIONS`, keeping the
distance rule, and as a last resort takes a farthest reachable pair (its `Placement.rule`
says which step placed the task):

1. ``thesis``: every rule above;
2. ``room-centres-allowed``: a room's centre may be used;
3. ``wall-middles-allowed``: ... and the middle of a wall;
4. ``subgoals-allowed``: ... and a subgoal cell (any free cell, still far apart);
5. ``farthest-pair``: any free cells as far apart as the map allows (the diameter; from a
   fixed gold or start: the cells farthest from it).

A cell the file gives (``G``, ``S``) is kept; only the missing one(s) are placed.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable
from dataclasses import dataclass, replace
from importlib import resources

import numpy as np

from tdrl_mj.world.layout import Cell, Layout, LayoutError, MapFile, parse_layout
from tdrl_mj.world.paths import GridBits, grid_diameter, rows_to_walls
from tdrl_mj.world.subgoals import room_bits, subgoal_bits

MIN_SIZE = 7
"""Smallest map side (outer ring included) any family accepts."""
DEFAULT_SIZE = 17
"""Map side in cells, outer wall ring included (thesis §4.1): the one default everywhere."""
MAX_WALL_TRIES = 300
"""Wall attempts per family build before `LayoutError` (on average 1 to 1.6 are needed)."""
MAX_LAYOUT_TRIES = 20
"""Fresh wall grids `generate_layout` tries when no start/gold pair can be placed."""
CORRIDOR_WIDTH = 2
PILLAR_CLEARANCE = 2
"""Free cells between a pillar and any other wall: 1 would make a door inside one room."""
PILLAR_ROOM = 2 * PILLAR_CLEARANCE + 1
"""Smallest room side that can hold a pillar; partitions keep one such room when needed."""
DEAD_END_LENGTHS = (2, 3, 4)
_NAMED_GOLDS: dict[str, Cell] = {"thesis_table1": (9, 9)}
"""Each shipped map with the gold it must keep (thesis Table 1: instance 15)."""

Rect = tuple[int, int, int, int]
"""A rectangular room as inclusive bounds of its free cells: (r0, r1, c0, c1)."""


@dataclass(frozen=True)
class Family:
    """A map family: a name, one line of description, and its wall builder."""

    name: str
    doc: str
    build: Callable[[np.random.Generator, int], tuple[str, ...]]
    """(rng, size) -> wall rows of '#'/'.' (no start or gold), valid by the rules above."""


@dataclass(frozen=True)
class _Recipe:
    """What a family puts into a map (counts for size 17)."""

    name: str
    doc: str
    min_size: int
    rooms: int
    """Rooms, L-shaped ones included, corridors apart."""
    corridor: int = 0
    """0: none; 1: a straight corridor across the map; 2: a T-shaped one."""
    hotel: bool = False
    """Rooms are cut across the corridor only, so every room lies on it."""
    l_shapes: tuple[int, int] = (0, 0)
    """(at least, at most) L-shaped rooms; likewise for the counts below."""
    loops: tuple[int, int] = (0, 0)
    """Doors beyond a spanning tree of the rooms."""
    pillars: tuple[int, int] = (0, 0)
    pillar_shapes: tuple[tuple[int, int], ...] = ((1, 1),)
    dead_ends: tuple[int, int] = (0, 0)

    def scaled(self, size: int) -> _Recipe:
        """More of everything on maps larger than 17 (by interior area; rooms along a hotel
        corridor by its length); M1 stays M1."""
        linear = (size - 2) / (DEFAULT_SIZE - 2)
        factor = linear ** 2
        if factor <= 1.0 or self.rooms <= 2:
            return self

        def more(span: tuple[int, int]) -> tuple[int, int]:
            return round(span[0] * factor), round(span[1] * factor)

        rooms = round(self.rooms * (linear if self.hotel else factor))
        return replace(self, rooms=rooms, l_shapes=more(self.l_shapes),
                       loops=more(self.loops), pillars=more(self.pillars),
                       dead_ends=more(self.dead_ends))


_MIXED_PILLARS = ((1, 1), (1, 2), (2, 1), (2, 2))
_RECIPES: tuple[_Recipe, ...] = (
    _Recipe("M1", "two rooms joined by one door (thesis Figure 8)", 7, rooms=2),
    _Recipe("M2", "three rooms joined by two doors", 9, rooms=3),
    _Recipe("M3", "four rooms, doors forming a tree", 9, rooms=4),
    _Recipe("M4", "four rooms with a loop (one door more than a tree) and a pillar", 11,
            rooms=4, loops=(1, 1), pillars=(1, 1)),
    _Recipe("M5", "five rooms, one L-shaped, a loop and one or two pillars", 15, rooms=5,
            l_shapes=(1, 1), loops=(1, 1), pillars=(1, 2)),
    _Recipe("M6", "a corridor across the map with four rooms off it, each opening onto it, "
            "and a pillar", 15, rooms=4, corridor=1, hotel=True, pillars=(1, 1)),
    _Recipe("M7", "six rooms, one or two L-shaped, loops and pillars (some 2-cell or 2x2)",
            15, rooms=6, l_shapes=(1, 2), loops=(1, 2), pillars=(1, 2),
            pillar_shapes=_MIXED_PILLARS),
    _Recipe("M8", "a corridor with five rooms, a loop, pillars, a dead end, maybe an L-shaped "
            "room", 15, rooms=5, corridor=1, l_shapes=(0, 1), loops=(1, 1), pillars=(1, 2),
            pillar_shapes=_MIXED_PILLARS, dead_ends=(1, 1)),
    _Recipe("M9", "a T-shaped corridor with five rooms, loops, pillars, a dead end, maybe an "
            "L-shaped room", 15, rooms=5, corridor=2, l_shapes=(0, 1), loops=(1, 2),
            pillars=(1, 2), pillar_shapes=_MIXED_PILLARS, dead_ends=(1, 1)),
    _Recipe("M10", "a T-shaped corridor, six rooms or more, several doors, pillars and dead "
            "ends", 17, rooms=6, corridor=2, l_shapes=(0, 1), loops=(1, 3), pillars=(1, 3),
            pillar_shapes=_MIXED_PILLARS, dead_ends=(1, 2)),
)


# =========================================================================== public API
@dataclass(frozen=True)
class _RecipeBuild:
    """`Family.build` of a built-in family (a callable, so `generate_layout` can reach the
    recipe and reuse the analysis it made while checking the walls)."""

    recipe: _Recipe

    def __call__(self, rng: np.random.Generator, size: int = DEFAULT_SIZE) -> tuple[str, ...]:
        return _rows(_build(self.recipe, rng, size).walls)


FAMILIES: dict[str, Family] = {
    r.name: Family(name=r.name, doc=r.doc, build=_RecipeBuild(r)) for r in _RECIPES}
NAMED_LAYOUTS: tuple[str, ...] = tuple(_NAMED_GOLDS)


def generate(family: str, seed: int, *, size: int = DEFAULT_SIZE,
             transposed: bool = False) -> Layout:
    """The layout of `family` for `seed` (start and gold placed); `transposed` swaps them.

    Unknown family: `ValueError`. A size below `MIN_SIZE` (or below the family's own
    minimum, e.g. 17 for M10), or a map that cannot be made within the bounded tries:
    `LayoutError`.
    """
    layout = _generate(family, np.random.default_rng(seed), size, seed)
    return layout.transposed() if transposed else layout


def generate_layout(family: str, rng: np.random.Generator, *,
                    size: int = DEFAULT_SIZE) -> Layout:
    """One layout of `family` from `rng`: its walls, then `place_task` on them.

    Same draws as ``FAMILIES[family].build(rng, size)`` followed by ``place_task(rows, rng)``
    (repeated with fresh walls if no pair can be placed, at most `MAX_LAYOUT_TRIES` times).
    """
    return _generate(family, rng, size, None)


def place_task(rows_or_layout: Layout | tuple[str, ...] | list[str], rng: np.random.Generator,
               *, min_fraction: float = 0.6, max_tries: int = 200) -> tuple[Cell, Cell]:
    """(start, gold) on admissible cells at least ``min_fraction`` x diameter apart.

    A layout's own start and gold are ignored. Raises `LayoutError` when `max_tries` gold
    cells have been tried without a far-enough admissible start.
    """
    rows = rows_or_layout.rows if isinstance(rows_or_layout, Layout) else tuple(rows_or_layout)
    return _place(_Analysis.of_walls(rows_to_walls(rows)), rng, min_fraction, max_tries)


def named_layout(name: str, *, seed: int = 0, transposed: bool = False) -> Layout:
    """A shipped map, with a start placed by `place_task`'s rules from `default_rng(seed)`.

    ``thesis_table1`` keeps the thesis's gold (instance 15 at (9, 9)) and its [instances]
    annotations; only the start is drawn: an admissible cell at least 0.6 x diameter from the
    gold if there is one, else one of the farthest admissible cells.
    """
    if name not in NAMED_LAYOUTS:
        raise ValueError(f"unknown named layout {name!r}; known: {', '.join(NAMED_LAYOUTS)}")
    path = resources.files("tdrl_mj.world").joinpath("maps", f"{name}.txt")
    layout = parse_layout(path.read_text(encoding="utf-8"), source=f"{name}.txt",
                          family="named", seed=seed, name=name)
    if layout.gold != _NAMED_GOLDS[name]:
        raise LayoutError(f"gold at {layout.gold}, expected {_NAMED_GOLDS[name]}",
                          source=f"{name}.txt")
    analysis = _Analysis.of_walls(rows_to_walls(layout.rows))
    start = _place_start(analysis, layout.gold, np.random.default_rng(seed), 0.6)
    layout = layout.with_task(start=start, gold=layout.gold)
    return layout.transposed() if transposed else layout


def middle_of_wall(walls: np.ndarray) -> np.ndarray:
    """Boolean array of the "middle of a wall" cells (module docstring); outside = wall."""
    bits = GridBits(np.asarray(walls, dtype=bool))
    return bits.to_array(_middle_of_wall_bits(bits))


def _middle_of_wall_bits(bits: GridBits) -> int:
    """`middle_of_wall` on bitboards: the cells with a wall north and those with a wall south
    form runs along rows; those with a wall west or east, runs along columns. Each side is a
    separate plane of one int (the padding ring keeps runs from crossing planes), and
    `_run_middles` erodes all runs of a direction at once."""
    s, wall, free = bits.stride, bits.wall, bits.free
    plane = (bits.height + 2) * s
    full = (1 << plane) - 1
    rows = (free & (wall << s)) | ((free & (wall >> s)) << plane)
    cols = (free & (wall << 1)) | ((free & (wall >> 1)) << plane)
    middles = _run_middles(rows, 1) | _run_middles(cols, s)
    return (middles | (middles >> plane)) & full


def _run_middles(runs: int, step: int) -> int:
    """Middle cell (odd length) or two middle cells (even) of every run of consecutive bits
    `step` apart: strip both ends of every run until a run is one or two cells long."""
    out = 0
    while runs:
        ahead, behind = runs >> step, runs << step
        starts = runs & ~behind
        single = starts & ~ahead
        pair = starts & ahead & ~(runs >> 2 * step)
        out |= single | pair | (pair << step)
        runs &= ahead & behind
    return out


def room_centres(layout: Layout) -> set[Cell]:
    """The cell(s) nearest each room's centroid (rooms as `subgoals.rooms`)."""
    analysis = _Analysis.of_walls(rows_to_walls(layout.rows))
    return set(analysis.bits.cells(_room_centre_bits(analysis.bits, analysis.rooms)))


def admissible_cells(layout: Layout) -> list[Cell]:
    """Cells a start or gold may occupy (all rules but the distance), row-major."""
    analysis = _Analysis.of_walls(rows_to_walls(layout.rows))
    return analysis.bits.cells(analysis.admissible)


# =========================================================================== generation
def _family(name: str) -> Family:
    try:
        return FAMILIES[name]
    except KeyError:
        raise ValueError(f"unknown map family {name!r}; known: {', '.join(FAMILIES)}") from None


def _check_size(size: int, recipe: _Recipe | None) -> None:
    if size < MIN_SIZE:
        raise LayoutError(f"size {size} is too small: maps need at least {MIN_SIZE}x{MIN_SIZE}",
                          source="generate")
    if recipe is not None and size < recipe.min_size:
        raise LayoutError(f"family {recipe.name} needs size >= {recipe.min_size}, got {size}",
                          source="generate")


def _generate(family: str, rng: np.random.Generator, size: int, seed: int | None) -> Layout:
    fam = _family(family)
    recipe = fam.build.recipe if isinstance(fam.build, _RecipeBuild) else None
    _check_size(size, recipe)
    for _ in range(MAX_LAYOUT_TRIES):
        if recipe is not None:
            analysis = _build(recipe, rng, size)
        else:
            analysis = _Analysis.of_walls(rows_to_walls(fam.build(rng, size)))
        try:
            start, gold = _place(analysis, rng, 0.6, 200)
        except LayoutError:
            continue
        return Layout(rows=_rows(analysis.walls), gold=gold, start=start, family=family,
                      seed=seed)
    raise LayoutError(f"no start/gold pair placed on {MAX_LAYOUT_TRIES} maps", source=family)


def _build(recipe: _Recipe, rng: np.random.Generator, size: int) -> _Analysis:
    """Valid walls of `recipe` (and their analysis), or `LayoutError` after bounded tries."""
    _check_size(size, recipe)
    scaled = recipe.scaled(size)
    for _ in range(MAX_WALL_TRIES):
        walls = _attempt(scaled, rng, size)
        if walls is None:
            continue
        analysis = _Analysis.of_walls(walls)
        if analysis.valid:
            return analysis
    raise LayoutError(f"no valid walls in {MAX_WALL_TRIES} tries at size {size}",
                      source=recipe.name)


def _pick(rng: np.random.Generator, n: int) -> int:
    """Uniform integer in [0, n) (one float draw: several times cheaper than `integers`)."""
    return min(int(rng.random() * n), n - 1)


def _rows(walls: np.ndarray) -> tuple[str, ...]:
    text = np.where(walls, 35, 46).astype(np.uint8).tobytes().decode("ascii")
    width = walls.shape[1]
    return tuple(text[i:i + width] for i in range(0, len(text), width))


class _Plan:
    """The mutable state of one wall attempt: the grid and its rectangular rooms."""

    def __init__(self, size: int, rng: np.random.Generator) -> None:
        self.size, self.rng = size, rng
        self.side = 3 if size >= 9 else 2
        self.walls = np.ones((size, size), dtype=bool)
        self.walls[1:-1, 1:-1] = False
        self.rects: list[Rect] = []
        self.corridor: list[bool] = []
        self.parent: list[int] = []
        self.keep_roomy = False
        """Keep a piece of at least PILLAR_ROOM x PILLAR_ROOM while cutting (pillars follow)."""

    @property
    def interior(self) -> Rect:
        return 1, self.size - 2, 1, self.size - 2

    def add(self, rect: Rect, corridor: bool = False) -> int:
        self.rects.append(rect)
        self.corridor.append(corridor)
        self.parent.append(len(self.parent))
        return len(self.rects) - 1

    def find(self, i: int) -> int:
        while self.parent[i] != i:
            self.parent[i] = self.parent[self.parent[i]]
            i = self.parent[i]
        return i

    def join(self, i: int, j: int) -> None:
        self.parent[self.find(i)] = self.find(j)


def _attempt(recipe: _Recipe, rng: np.random.Generator, size: int) -> np.ndarray | None:
    """One try at the walls of `recipe`; None when a step finds no room for its feature."""
    plan = _Plan(size, rng)
    plan.keep_roomy = recipe.pillars[0] > 0
    transpose = rng.random() < 0.5  # corridors are laid east-west; half the maps turn
    regions = [plan.interior]
    if recipe.corridor:
        regions = _lay_corridor(plan, tee=recipe.corridor == 2)
        if regions is None:
            return None
    if not _partition(plan, regions, recipe.rooms, recipe.l_shapes, across_only=recipe.hotel):
        return None
    segments = _segments(plan.rects)
    if not (_lay_doors(plan, segments, *recipe.loops)
            and _lay_pillars(plan, *recipe.pillars, recipe.pillar_shapes)
            and _lay_dead_ends(plan, *recipe.dead_ends)):
        return None
    return np.ascontiguousarray(plan.walls.T) if transpose else plan.walls


# --------------------------------------------------------------------------- rooms
def _extent(rect: Rect, axis: int) -> int:
    """Rows (axis 0) or columns (axis 1) of a rectangle."""
    return rect[1] - rect[0] + 1 if axis == 0 else rect[3] - rect[2] + 1


def _cut(plan: _Plan, rect: Rect, axis: int, at: int) -> tuple[Rect, Rect]:
    """Wall across `rect` at row (axis 0) or column (axis 1) `at`; the two sides."""
    r0, r1, c0, c1 = rect
    if axis == 0:
        plan.walls[at, c0:c1 + 1] = True
        return (r0, at - 1, c0, c1), (at + 1, r1, c0, c1)
    plan.walls[r0:r1 + 1, at] = True
    return (r0, r1, c0, at - 1), (r0, r1, at + 1, c1)


def _cut_at(plan: _Plan, rect: Rect, axis: int, low_side: int, high_side: int) -> int | None:
    """A wall position leaving at least low_side / high_side cells on each side, drawn from
    a triangular distribution (balanced rooms are likelier than slivers)."""
    first = rect[2 * axis] + low_side
    last = rect[2 * axis + 1] - high_side
    if last < first:
        return None
    spread = (plan.rng.random() + plan.rng.random()) / 2
    return first + min(int(spread * (last - first + 1)), last - first)


def _lay_corridor(plan: _Plan, tee: bool) -> list[Rect] | None:
    """A 2-wide east-west corridor across the map (and, for `tee`, a north-south arm to one
    border, opened into it); returns the regions left for rooms."""
    side, width = plan.side, CORRIDOR_WIDTH
    at = _cut_at(plan, plan.interior, 0, side + 1, width + side)
    if at is None:
        return None
    north, rest = _cut(plan, plan.interior, 0, at - 1)
    strip, south = _cut(plan, rest, 0, at + width)
    corridor = plan.add(strip, corridor=True)
    if not tee:
        return [north, south]
    arm_north = plan.rng.random() < 0.5
    region = north if arm_north else south
    col = _cut_at(plan, region, 1, side + 1, width + side)
    if col is None:
        return None
    left, rest = _cut(plan, region, 1, col - 1)
    arm, right = _cut(plan, rest, 1, col + width)
    plan.join(plan.add(arm, corridor=True), corridor)
    plan.walls[at - 1 if arm_north else at + width, col:col + width] = False
    return [south if arm_north else north, left, right]


def _partition(plan: _Plan, regions: list[Rect], count: int, l_shapes: tuple[int, int], *,
               across_only: bool) -> bool:
    """Cut `regions` into `count` rooms, some of them L-shaped; False if they do not fit.

    Binary space partitioning first (cuts weighted by area and by the length they cross),
    then each L shape is carved out of a large piece — or, where none is large enough, two
    neighbouring pieces of different spans are joined — then more cuts restore the count.
    """
    want = l_shapes[0] + _pick(plan.rng, l_shapes[1] - l_shapes[0] + 1)
    parts, frozen = list(regions), set()
    joins: list[tuple[Rect, Rect]] = []
    if not _cut_rooms(plan, parts, frozen, joins, count - want, across_only):
        return False
    while len(joins) < want and (_carve_l(plan, parts, frozen, joins)
                                 or _join_l(plan, parts, frozen, joins)):
        pass
    if len(joins) < l_shapes[0]:
        return False
    if not _cut_rooms(plan, parts, frozen, joins, count, across_only):
        return False
    index = {part: plan.add(part) for part in parts}
    for a, b in joins:
        plan.join(index[a], index[b])
    return True


def _cut_rooms(plan: _Plan, parts: list[Rect], frozen: set[Rect],
               joins: list[tuple[Rect, Rect]], count: int, across_only: bool) -> bool:
    """Cut unfrozen pieces until there are `count` rooms (joined pieces count once)."""
    axes = (1,) if across_only else (0, 1)
    side = plan.side
    while len(parts) - len(joins) < count:
        dims = [(p[1] - p[0] + 1, p[3] - p[2] + 1) for p in parts]
        last_roomy = _last_roomy(plan, dims)
        if last_roomy == -1:
            return False
        options, weights = [], []
        for k, (height, width) in enumerate(dims):
            if parts[k] in frozen:
                continue
            for axis in axes:
                extent = width if axis else height
                if extent >= 2 * side + 1 and (k != last_roomy
                                               or extent >= PILLAR_ROOM + 1 + side):
                    options.append((k, axis))
                    weights.append(height * width * extent)
        if not options:
            return False
        k, axis = options[_weighted(plan.rng, weights)]
        low = high = side
        if k == last_roomy:  # one side stays wide enough for a pillar
            low, high = (PILLAR_ROOM, side) if plan.rng.random() < 0.5 else (side, PILLAR_ROOM)
        at = _cut_at(plan, parts[k], axis, low, high)
        assert at is not None
        parts[k:k + 1] = _cut(plan, parts[k], axis, at)
    return True


def _last_roomy(plan: _Plan, dims: list[tuple[int, int]]) -> int | None:
    """Where pillars will follow: the index of the only piece that could hold one (its cuts
    must spare a pillar-wide side), -1 if none can, None if there is no constraint."""
    if not plan.keep_roomy:
        return None
    roomy = [k for k, (h, w) in enumerate(dims) if min(h, w) >= PILLAR_ROOM]
    if not roomy:
        return -1
    return roomy[0] if len(roomy) == 1 else None


def _carve_l(plan: _Plan, parts: list[Rect], frozen: set[Rect],
             joins: list[tuple[Rect, Rect]]) -> bool:
    """Cut a piece in two, cut one half across, join the other half to one of the quarters
    (removing the whole wall between them): an L-shaped room and a corner room."""
    side = plan.side
    last_roomy = _last_roomy(plan, [(p[1] - p[0] + 1, p[3] - p[2] + 1) for p in parts])
    options = [k for k, part in enumerate(parts) if part not in frozen and k != last_roomy
               and min(_extent(part, 0), _extent(part, 1)) >= 2 * side + 1]
    if not options:
        return False
    k = options[_weighted(plan.rng, [_extent(parts[i], 0) * _extent(parts[i], 1)
                                     for i in options])]
    axis = _pick(plan.rng, 2)
    at = _cut_at(plan, parts[k], axis, side, side)
    assert at is not None
    halves = _cut(plan, parts[k], axis, at)
    arm, other = halves if plan.rng.random() < 0.5 else halves[::-1]
    across = _cut_at(plan, other, 1 - axis, side, side)
    assert across is not None
    quarters = _cut(plan, other, 1 - axis, across)
    joined, corner = quarters if plan.rng.random() < 0.5 else quarters[::-1]
    _remove_wall(plan, arm, joined)
    parts[k:k + 1] = [arm, joined, corner]
    frozen.update((arm, joined))
    joins.append((arm, joined))
    return True


def _join_l(plan: _Plan, parts: list[Rect], frozen: set[Rect],
            joins: list[tuple[Rect, Rect]]) -> bool:
    """Join two neighbouring pieces whose union is no rectangle (different spans)."""
    options = [(a, b) for i, a in enumerate(parts) for b in parts[i + 1:]
               if a not in frozen and b not in frozen and len(_shared_wall(a, b)) >= 2
               and not _same_span(a, b)]
    if not options:
        return False
    a, b = options[_pick(plan.rng, len(options))]
    _remove_wall(plan, a, b)
    frozen.update((a, b))
    joins.append((a, b))
    return True


def _same_span(a: Rect, b: Rect) -> bool:
    """Whether two neighbours span the same rows (or columns) along their wall."""
    side_by_side = a[3] + 2 == b[2] or b[3] + 2 == a[2]
    return a[:2] == b[:2] if side_by_side else a[2:] == b[2:]


def _remove_wall(plan: _Plan, a: Rect, b: Rect) -> None:
    """The whole wall between two pieces (2+ cells wide, so no door cell appears)."""
    for cell in _shared_wall(a, b):
        plan.walls[cell] = False


def _weighted(rng: np.random.Generator, weights: list[int]) -> int:
    target = rng.random() * sum(weights)
    for k, w in enumerate(weights):
        target -= w
        if target < 0:
            return k
    return len(weights) - 1


def _segments(rects: list[Rect]) -> list[tuple[int, int, list[Cell]]]:
    """Every pair of rooms sharing a wall, with the wall cells between them."""
    out = []
    for i, a in enumerate(rects):
        for j in range(i + 1, len(rects)):
            cells = _shared_wall(a, rects[j])
            if cells:
                out.append((i, j, cells))
    return out


def _shared_wall(a: Rect, b: Rect) -> list[Cell]:
    if a[3] + 2 == b[2] or b[3] + 2 == a[2]:      # side by side: a vertical wall
        col = a[3] + 1 if a[3] + 2 == b[2] else b[3] + 1
        return [(r, col) for r in range(max(a[0], b[0]), min(a[1], b[1]) + 1)]
    if a[1] + 2 == b[0] or b[1] + 2 == a[0]:      # one above the other
        row = a[1] + 1 if a[1] + 2 == b[0] else b[1] + 1
        return [(row, c) for c in range(max(a[2], b[2]), min(a[3], b[3]) + 1)]
    return []


def _lay_doors(plan: _Plan, segments: list[tuple[int, int, list[Cell]]], least: int,
               most: int) -> bool:
    """One-cell doors along a random spanning tree of the rooms (corridor doors first, so the
    corridor is the hub), then least..most loop doors between rooms not yet joined."""
    walls_between: dict[tuple[int, int], list[list[Cell]]] = {}
    for i, j, cells in segments:
        a, b = sorted((plan.find(i), plan.find(j)))
        if a != b:
            walls_between.setdefault((a, b), []).append(cells)
    pairs = list(walls_between)
    order = plan.rng.permutation(len(pairs)).tolist()
    order.sort(key=lambda k: not (plan.corridor[pairs[k][0]] or plan.corridor[pairs[k][1]]))
    linked = {g: g for pair in pairs for g in pair}

    def root(g: int) -> int:
        while linked[g] != g:
            g = linked[g]
        return g

    opened: set[tuple[int, int]] = set()
    for k in order:
        a, b = pairs[k]
        if root(a) != root(b):
            linked[root(a)] = root(b)
            _open_door(plan, walls_between[pairs[k]])
            opened.add(pairs[k])
    rest = [pair for pair in pairs if pair not in opened]
    if len(rest) < least or len({root(g) for g in linked}) > 1:
        return False
    loops = least + _pick(plan.rng, most - least + 1)
    for k in plan.rng.permutation(len(rest))[:loops].tolist():
        _open_door(plan, walls_between[rest[k]])
    return True


def _open_door(plan: _Plan, walls: list[list[Cell]]) -> None:
    cells = walls[_pick(plan.rng, len(walls))]
    plan.walls[cells[_pick(plan.rng, len(cells))]] = False


# --------------------------------------------------------------------------- dead ends
def _corner_frames(rect: Rect) -> list[tuple[Cell, Cell, Cell]]:
    """(corner cell, step along the wall, step into the room) for the 8 wall ends of a room."""
    r0, r1, c0, c1 = rect
    return [((r0, c0), (0, 1), (1, 0)), ((r0, c1), (0, -1), (1, 0)),
            ((r1, c0), (0, 1), (-1, 0)), ((r1, c1), (0, -1), (-1, 0)),
            ((r0, c0), (1, 0), (0, 1)), ((r1, c0), (-1, 0), (0, 1)),
            ((r0, c1), (1, 0), (0, -1)), ((r1, c1), (-1, 0), (0, -1))]


def _box(walls: np.ndarray, frame: tuple[Cell, Cell, Cell], along: tuple[int, int],
         inward: tuple[int, int]) -> np.ndarray:
    """The cells corner + i*inward_step + j*along_step for i, j in the inclusive ranges
    `inward` and `along`, as a view of `walls` (the frame keeps it inside the map)."""
    (r, c), (ar, ac), (nr, nc) = frame
    rows = (r + inward[0] * nr + along[0] * ar, r + inward[1] * nr + along[1] * ar)
    cols = (c + inward[0] * nc + along[0] * ac, c + inward[1] * nc + along[1] * ac)
    return walls[min(rows):max(rows) + 1, min(cols):max(cols) + 1]


def _fits_dead_end(walls: np.ndarray, frame: tuple[Cell, Cell, Cell], length: int) -> bool:
    """A stub of `length` one cell into the room from the wall, attached at the corner: the
    passage, the stub and two cells beyond it must be free (no accidental one-cell gap),
    the wall behind the passage and at its blind end solid (no door)."""
    return (not _box(walls, frame, (0, length + 1), (0, 1 + PILLAR_CLEARANCE)).any()
            and bool(_box(walls, frame, (-1, length - 1), (-1, -1)).all())
            and bool(_box(walls, frame, (-1, -1), (0, 1)).all()))


def _dead_end_options(plan: _Plan) -> list[tuple[tuple[Cell, Cell, Cell], int]]:
    """(frame, longest stub) of every room corner whose room can hold a stub's free zone."""
    options = []
    for k, (r0, r1, c0, c1) in enumerate(plan.rects):
        if plan.corridor[k]:
            continue
        height, width = r1 - r0 + 1, c1 - c0 + 1
        for frame in _corner_frames((r0, r1, c0, c1)):
            depth, span = (height, width) if frame[2][0] else (width, height)
            if depth >= 2 + PILLAR_CLEARANCE and span >= DEAD_END_LENGTHS[0] + 2:
                options.append((frame, min(DEAD_END_LENGTHS[-1], span - 2)))
    return options


def _lay_dead_ends(plan: _Plan, least: int, most: int) -> bool:
    if most <= 0:
        return True
    want = least + _pick(plan.rng, most - least + 1)
    options = _dead_end_options(plan)
    shortest = DEAD_END_LENGTHS[0]
    placed = 0
    for k in plan.rng.permutation(len(options)).tolist():
        if placed == want:
            break
        frame, longest = options[k]
        length = shortest + _pick(plan.rng, longest - shortest + 1)
        if _fits_dead_end(plan.walls, frame, length):
            _box(plan.walls, frame, (0, length - 1), (1, 1))[...] = True
            placed += 1
    return placed >= least


# --------------------------------------------------------------------------- pillars
def _free_counts(walls: np.ndarray) -> np.ndarray:
    """Integral image of the free cells: [i, j] = free cells in walls[:i, :j]."""
    counts = np.zeros((walls.shape[0] + 1, walls.shape[1] + 1), dtype=np.int32)
    counts[1:, 1:] = (~walls).cumsum(axis=0).cumsum(axis=1)
    return counts


def _pillar_spots(counts: np.ndarray, width_of_map: int, height: int, width: int) -> np.ndarray:
    """Top-left cells where a height x width pillar keeps `PILLAR_CLEARANCE` free cells to
    every wall (also diagonally), as flat indices, ascending."""
    pad = PILLAR_CLEARANCE
    rows, cols = height + 2 * pad, width + 2 * pad
    window = (counts[rows:, cols:] - counts[:-rows, cols:] - counts[rows:, :-cols]
              + counts[:-rows, :-cols])
    r, c = np.nonzero(window == rows * cols)
    return (r + pad) * width_of_map + (c + pad)


def _lay_pillars(plan: _Plan, least: int, most: int,
                 shapes: tuple[tuple[int, int], ...]) -> bool:
    if most <= 0:
        return True
    want = least + _pick(plan.rng, most - least + 1)
    for placed in range(want):
        if not _lay_pillar(plan, shapes):
            return placed >= least
    return True


def _lay_pillar(plan: _Plan, shapes: tuple[tuple[int, int], ...]) -> bool:
    """One pillar of a drawn shape (or, where it fits nowhere, of the next shapes)."""
    first = _pick(plan.rng, len(shapes))
    counts = _free_counts(plan.walls)
    for height, width in shapes[first:] + shapes[:first]:
        spots = _pillar_spots(counts, plan.size, height, width)
        if len(spots):
            r, c = divmod(int(spots[_pick(plan.rng, len(spots))]), plan.size)
            plan.walls[r:r + height, c:c + width] = True
            return True
    return False


# =========================================================================== analysis
@dataclass
class _Analysis:
    """A wall grid with what checking and placement need, computed once on bitboards."""

    walls: np.ndarray
    bits: GridBits
    door: int
    subgoal: int
    rooms: list[int]
    parts: list[int]
    """Connected parts of the free space."""
    valid: bool
    """Connected, every door chain touches two rooms, no diagonal-only wall contact."""

    @classmethod
    def of_walls(cls, walls: np.ndarray) -> _Analysis:
        bits = GridBits(walls)
        door, concave, convex = subgoal_bits(bits)
        rooms = room_bits(bits, door)
        parts = bits.components(bits.free)
        valid = (len(parts) == 1 and not _diagonal_contacts(bits)
                 and _chains_join_rooms(bits, door, rooms))
        return cls(walls, bits, door, door | concave | convex, rooms, parts, valid)

    @functools.cached_property
    def diameter(self) -> int:
        return grid_diameter(self.walls, self.bits, self.parts)

    @functools.cached_property
    def admissible(self) -> int:
        middle = _middle_of_wall_bits(self.bits)
        centres = _room_centre_bits(self.bits, self.rooms)
        return self.bits.free & ~self.subgoal & ~middle & ~centres


def _diagonal_contacts(bits: GridBits) -> bool:
    """Two wall cells touching only at a corner, both other cells of the 2x2 square free."""
    w, s = bits.wall, bits.stride
    right, down, diag = w >> 1, w >> s, w >> (s + 1)
    return bool((w & diag & ~right & ~down) | (right & down & ~w & ~diag))


def _chains_join_rooms(bits: GridBits, door: int, rooms: list[int]) -> bool:
    """Every door chain touches two different rooms. A lone door cell (the usual case) fails
    exactly when both its open sides lie in one room, which is tested for all of them at
    once; longer chains are flooded one by one."""
    s = bits.stride
    linked = (door << 1) | (door >> 1) | (door << s) | (door >> s)
    lone = door & ~linked
    both_sides_in_one = 0
    for part in rooms:
        both_sides_in_one |= ((part << 1) & (part >> 1)) | ((part << s) & (part >> s))
    if lone & both_sides_in_one:
        return False
    for chain in bits.components(door & linked):
        around = bits.grow(chain, bits.free)
        if sum(1 for part in rooms if part & around) < 2:
            return False
    return True


def _room_centre_bits(bits: GridBits, rooms: list[int]) -> int:
    """Per room, the cells nearest its centroid, in exact integer arithmetic (squared
    distance times the room's size squared), so ties are real ties."""
    if not rooms:
        return 0
    nbytes = ((bits.height + 2) * bits.stride + 7) // 8
    raw = np.frombuffer(b"".join(r.to_bytes(nbytes, "little") for r in rooms), dtype=np.uint8)
    room, cell = np.divmod(np.flatnonzero(np.unpackbits(raw, bitorder="little")), nbytes * 8)
    r, c = np.divmod(cell, bits.stride)
    size = np.bincount(room)[room]
    sum_r = np.bincount(room, weights=r).astype(np.int64)[room]
    sum_c = np.bincount(room, weights=c).astype(np.int64)[room]
    dist = (size * r - sum_r) ** 2 + (size * c - sum_c) ** 2
    first = np.flatnonzero(np.r_[True, room[1:] != room[:-1]])
    nearest = cell[dist == np.minimum.reduceat(dist, first)[room]]
    out = 0
    for index in nearest.tolist():
        out |= 1 << index
    return out


# =========================================================================== placement
def _threshold(diameter: int, min_fraction: float) -> int:
    """Fewest moves that count as "far": ceil(min_fraction x diameter), at least 1."""
    return max(1, math.ceil(min_fraction * diameter - 1e-9))


def _place(analysis: _Analysis, rng: np.random.Generator, min_fraction: float,
           max_tries: int, allowed: int | None = None) -> tuple[Cell, Cell]:
    """(start, gold) both in `allowed` (default: the admissible cells), far apart."""
    bits = analysis.bits
    allowed = analysis.admissible if allowed is None else allowed
    need = _threshold(analysis.diameter, min_fraction)
    golds = bits.indices(allowed)
    parts = analysis.parts
    for k in rng.permutation(len(golds))[:max_tries].tolist():
        gold = 1 << int(golds[k])
        part = next(p for p in parts if p & gold)
        far = part & ~bits.ball(gold, need - 1, part) & allowed
        if far:
            starts = bits.indices(far)
            return bits.cell(int(starts[_pick(rng, len(starts))])), bits.cell(int(golds[k]))
    raise LayoutError(f"no admissible start/gold pair {need}+ moves apart "
                      f"(tried {min(len(golds), max_tries)} gold cells)")


def _place_start(analysis: _Analysis, gold: Cell, rng: np.random.Generator,
                 min_fraction: float) -> Cell:
    """An admissible start far from a fixed gold, else one of the farthest admissible."""
    bits = analysis.bits
    need = _threshold(analysis.diameter, min_fraction)
    gold_bit = bits.bit(gold)
    allowed = analysis.admissible & ~gold_bit
    balls = bits.balls(gold_bit, bits.free)
    far = balls[-1] & ~balls[min(need - 1, len(balls) - 1)] & allowed
    if not far:
        for inner, outer in zip(balls[-2::-1], balls[:0:-1], strict=True):
            far = outer & ~inner & allowed
            if far:
                break
    if not far:
        raise LayoutError(f"no admissible start cell reachable from the gold {gold}")
    starts = bits.indices(far)
    return bits.cell(int(starts[_pick(rng, len(starts))]))


# =========================================================================== user maps
RELAXATIONS: tuple[str, ...] = ("thesis", "room-centres-allowed", "wall-middles-allowed",
                                "subgoals-allowed", "farthest-pair")
"""The steps `place_on_map` tries, in order (module docstring)."""
FROM_FILE = "file"
"""`Placement.rule` when the map file gives both the start and the gold."""


@dataclass(frozen=True)
class Placement:
    """A start and gold on a user map, and how they were chosen."""

    start: Cell
    gold: Cell
    rule: str
    """`FROM_FILE`, or the step of `RELAXATIONS` that placed the missing cell(s)."""


def place_on_map(map_file: MapFile, rng: np.random.Generator, *, min_fraction: float = 0.6,
                 max_tries: int = 200) -> Placement:
    """The file's start and gold, the missing one(s) placed by the thesis's rule or, where
    no cell satisfies it, the first step of `RELAXATIONS` that succeeds (module docstring).

    Always succeeds unless the map cannot hold a task at all: a given cell walled in, or no
    two connected free cells (`LayoutError` naming the file, line and column).
    """
    gold, start = map_file.gold, map_file.start
    if gold is not None and start is not None:
        return Placement(start, gold, FROM_FILE)
    analysis = _Analysis.of_walls(rows_to_walls(map_file.rows))
    levels = _relaxed_levels(analysis)
    if gold is None and start is None:
        return _place_pair(analysis, levels, rng, min_fraction, max_tries, map_file)
    anchor, role = (gold, "gold") if gold is not None else (start, "start")
    assert anchor is not None
    other, rule = _place_from(analysis, levels, anchor, role, rng, min_fraction, map_file)
    if gold is not None:
        return Placement(other, gold, rule)
    return Placement(anchor, other, rule)


def _relaxed_levels(analysis: _Analysis) -> list[int]:
    """Allowed cells of each step of `RELAXATIONS` but the last (bitboards)."""
    bits = analysis.bits
    middle = _middle_of_wall_bits(bits)
    no_subgoal = bits.free & ~analysis.subgoal
    return [analysis.admissible, no_subgoal & ~middle, no_subgoal, bits.free]


def _place_pair(analysis: _Analysis, levels: list[int], rng: np.random.Generator,
                min_fraction: float, max_tries: int, map_file: MapFile) -> Placement:
    for rule, allowed in zip(RELAXATIONS, levels, strict=False):
        if allowed:
            try:
                start, gold = _place(analysis, rng, min_fraction, max_tries, allowed)
            except LayoutError:
                continue
            return Placement(start, gold, rule)
    start, gold = _farthest_pair(analysis, rng, map_file)
    return Placement(start, gold, RELAXATIONS[-1])


def _place_from(analysis: _Analysis, levels: list[int], anchor: Cell, role: str,
                rng: np.random.Generator, min_fraction: float,
                map_file: MapFile) -> tuple[Cell, str]:
    """The cell to pair with a fixed `anchor` (the file's gold, or its start)."""
    bits = analysis.bits
    anchor_bit = bits.bit(anchor)
    balls = bits.balls(anchor_bit, bits.free)
    if len(balls) < 2:
        other = "start" if role == "gold" else "gold"
        raise map_file.error_at(f"{role} {anchor} is walled in: no free cell is reachable "
                                f"from it for the {other} (open a side)", anchor)
    need = _threshold(analysis.diameter, min_fraction)
    far = balls[-1] & ~balls[need - 1] if need - 1 < len(balls) else 0
    for rule, allowed in zip(RELAXATIONS, levels, strict=False):
        chosen = far & allowed & ~anchor_bit
        if chosen:
            cells = bits.indices(chosen)
            return bits.cell(int(cells[_pick(rng, len(cells))])), rule
    farthest = bits.indices(balls[-1] ^ balls[-2])
    return bits.cell(int(farthest[_pick(rng, len(farthest))])), RELAXATIONS[-1]


def _farthest_pair(analysis: _Analysis, rng: np.random.Generator,
                   map_file: MapFile) -> tuple[Cell, Cell]:
    """(start, gold) at the map's diameter: the first cell (row-major) whose eccentricity
    is the diameter is the gold, the start is drawn among the cells that far from it."""
    bits, diameter = analysis.bits, analysis.diameter
    if diameter < 1:
        raise map_file.error_at("no two connected free cells: a start and a gold need two "
                                "(open the map up)")
    for index in bits.indices(bits.free).tolist():
        balls = bits.balls(1 << index, bits.free)
        if len(balls) - 1 == diameter:
            far = bits.indices(balls[-1] ^ balls[-2])
            return bits.cell(int(far[_pick(rng, len(far))])), bits.cell(index)
    raise AssertionError("no cell reaches the diameter")  # grid_diameter is exact
