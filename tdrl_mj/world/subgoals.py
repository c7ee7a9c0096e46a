"""Subgoal types and instances (thesis §3.4.1, §4.1), found by local structural rules on the grid.

Rules, applied to every free cell (N, E, S, W are its four neighbours):

- **door**: walls on both sides along one axis and free cells on both sides along the other
  (a gap in a wall; a passage through a thicker wall is a chain of door cells);
- **concave corner**: walls on two orthogonal sides (a room's inside corner; dead ends too);
- **convex corner**: not a door or concave corner, and diagonal to a wall cell whose two
  cells between it and this cell are free and are not doors (the outside of a wall's end or
  a pillar's corner; cells flanking a doorway are left to the door).

The gold's cell is the `gold` instance only. Unsplit, both corner kinds are type `corner`.

**Instance ids** are stable: a layout carrying explicit annotations (the thesis's own
numbering) uses their labels; otherwise every subgoal cell of the task, gold included, is
numbered from 1 in row-major order — the convention of thesis Table 1.

The structural rules and the room flood run on bitboards (`paths.GridBits`): map generation
classifies thousands of grids per second. The per-cell loops they replace are kept as
`classify_cells_reference`, `rooms_reference` and `door_chains_reference`, tested equal.
"""

from __future__ import annotations

import enum
from collections import deque
from dataclasses import dataclass

import numpy as np

from tdrl_mj.world.layout import Cell, Layout, LayoutError
from tdrl_mj.world.paths import GridBits


class SubgoalType(enum.StrEnum):
    GOLD = "gold"
    DOOR = "door"
    CORNER = "corner"
    CONVEX_CORNER = "convex_corner"
    CONCAVE_CORNER = "concave_corner"


UNSPLIT_TYPES = (SubgoalType.GOLD, SubgoalType.DOOR, SubgoalType.CORNER)
SPLIT_TYPES = (SubgoalType.GOLD, SubgoalType.DOOR, SubgoalType.CONVEX_CORNER,
               SubgoalType.CONCAVE_CORNER)


def subgoal_types(split_corners: bool) -> tuple[SubgoalType, ...]:
    """The type set of the unsplit (thesis default) or split (thesis §4.3.2) variant."""
    return SPLIT_TYPES if split_corners else UNSPLIT_TYPES


@dataclass(frozen=True, order=True)
class Subgoal:
    """One instance: a cell with a type and a stable id."""

    id: int
    kind: SubgoalType
    cell: Cell


def _padded(walls: np.ndarray) -> np.ndarray:
    return np.pad(walls, 1, constant_values=True)


def subgoal_bits(bits: GridBits) -> tuple[int, int, int]:
    """(door, concave corner, convex corner) cells as bitboards — the rules above.

    Outside the grid counts as wall (the padding ring of `GridBits`), as in the reference.
    """
    s, wall, free = bits.stride, bits.wall, bits.free
    north, south, west, east = wall << s, wall >> s, wall << 1, wall >> 1
    door = free & ((north & south & ~(east | west)) | (east & west & ~(north | south)))
    open_ = free & ~door
    concave = open_ & (north | south) & (east | west)
    convex = 0
    for dr in (-1, 1):
        for dc in (-1, 1):
            convex |= (_shifted(wall, dr * s + dc) & _shifted(open_, dr * s)
                       & _shifted(open_, dc))
    return door, concave, convex & open_ & ~concave


def _shifted(bits: int, offset: int) -> int:
    """Bit i of the result is bit i + offset of `bits` (the cell `offset` away)."""
    return bits >> offset if offset > 0 else bits << -offset


def classify_cells(walls: np.ndarray) -> dict[Cell, SubgoalType]:
    """Structural type of every free cell that is a subgoal (split corner kinds).

    Same dict, same order, as `classify_cells_reference` (doors and concave corners in
    row-major order, then convex corners), from the bitboard rules of `subgoal_bits`.
    """
    bits = GridBits(np.asarray(walls, dtype=bool))
    door, concave, convex = subgoal_bits(bits)
    kinds: dict[Cell, SubgoalType] = {}
    for index in bits.indices(door | concave).tolist():
        kind = SubgoalType.DOOR if door >> index & 1 else SubgoalType.CONCAVE_CORNER
        kinds[bits.cell(index)] = kind
    for cell in bits.cells(convex):
        kinds[cell] = SubgoalType.CONVEX_CORNER
    return kinds


def classify_cells_reference(walls: np.ndarray) -> dict[Cell, SubgoalType]:
    """The per-cell loops behind `classify_cells`: slow and obviously the rules."""
    w = _padded(walls)
    height, width = walls.shape
    kinds: dict[Cell, SubgoalType] = {}

    def wall(r: int, c: int) -> bool:
        return bool(w[r + 1, c + 1])

    doors = set()
    for r in range(height):
        for c in range(width):
            if walls[r, c]:
                continue
            n, e, s, west = wall(r - 1, c), wall(r, c + 1), wall(r + 1, c), wall(r, c - 1)
            if (n and s and not e and not west) or (e and west and not n and not s):
                doors.add((r, c))
                kinds[(r, c)] = SubgoalType.DOOR
            elif (n or s) and (e or west):
                kinds[(r, c)] = SubgoalType.CONCAVE_CORNER
    for r in range(height):
        for c in range(width):
            if walls[r, c] or (r, c) in kinds:
                continue
            for dr in (-1, 1):
                for dc in (-1, 1):
                    between = ((r + dr, c), (r, c + dc))
                    if (wall(r + dr, c + dc) and not any(wall(*b) for b in between)
                            and not any(b in doors for b in between)):
                        kinds[(r, c)] = SubgoalType.CONVEX_CORNER
    return kinds


def _generic(kind: SubgoalType, split_corners: bool) -> SubgoalType:
    if not split_corners and kind in (SubgoalType.CONVEX_CORNER, SubgoalType.CONCAVE_CORNER):
        return SubgoalType.CORNER
    return kind


def extract_subgoals(layout: Layout, *, split_corners: bool = False) -> tuple[Subgoal, ...]:
    """All subgoal instances of `layout`'s task, sorted by id."""
    kinds = classify_cells(layout.walls)
    if layout.annotations:
        return _from_annotations(layout, kinds, split_corners)
    cells = sorted(set(kinds) | {layout.gold})
    out = []
    for number, cell in enumerate(cells, start=1):
        kind = SubgoalType.GOLD if cell == layout.gold else _generic(kinds[cell], split_corners)
        out.append(Subgoal(id=number, kind=kind, cell=cell))
    return tuple(out)


def _from_annotations(layout: Layout, kinds: dict[Cell, SubgoalType],
                      split_corners: bool) -> tuple[Subgoal, ...]:
    out = []
    for ann in layout.annotations:
        if ann.cell == layout.gold:
            kind = SubgoalType.GOLD
        elif ann.kind is not None:
            try:
                kind = SubgoalType(ann.kind)
            except ValueError:
                raise LayoutError(f"instance {ann.label}: unknown subgoal type {ann.kind!r} "
                                  f"(use one of {[t.value for t in SubgoalType]})",
                                  source=layout.source) from None
        elif ann.cell in kinds:
            kind = kinds[ann.cell]
        else:  # labelled by hand but no structural rule fires: an open-space corner
            kind = SubgoalType.CONVEX_CORNER
        out.append(Subgoal(id=ann.label, kind=_generic(kind, split_corners), cell=ann.cell))
    if layout.gold not in {s.cell for s in out}:
        out.append(Subgoal(id=max((s.id for s in out), default=0) + 1, kind=SubgoalType.GOLD,
                           cell=layout.gold))
    return tuple(sorted(out))


# --------------------------------------------------------------------------- rooms
def room_bits(bits: GridBits, door: int) -> list[int]:
    """Rooms as bitboards: components of the free non-door cells, by first cell (row-major)."""
    return bits.components(bits.free & ~door)


def rooms(layout: Layout) -> dict[Cell, int]:
    """Room index of every free non-door cell: connected components once doors are removed.

    Rooms are numbered by their first cell in row-major order (as `rooms_reference`).
    """
    bits = GridBits.from_rows(layout.rows)
    door, _, _ = subgoal_bits(bits)
    room_of: dict[Cell, int] = {}
    for index, part in enumerate(room_bits(bits, door)):
        room_of.update(dict.fromkeys(bits.cells(part), index))
    return room_of


def door_chains(layout: Layout) -> list[tuple[list[Cell], set[int]]]:
    """Each maximal chain of adjacent door cells with the set of rooms it touches.

    Chains come in the order of their first cell, each in breadth-first order (N, E, S, W)
    from it, as `door_chains_reference`.
    """
    bits = GridBits.from_rows(layout.rows)
    door, _, _ = subgoal_bits(bits)
    parts = room_bits(bits, door)
    doors = set(bits.cells(door))
    seen: set[Cell] = set()
    chains = []
    for start in sorted(doors):
        if start in seen:
            continue
        chain = _door_chain(layout, start, doors, seen)
        chain_bits = 0
        for cell in chain:
            chain_bits |= bits.bit(cell)
        around = bits.grow(chain_bits, bits.free)
        chains.append((chain, {k for k, part in enumerate(parts) if part & around}))
    return chains


# --------------------------------------------------------------------------- references
def rooms_reference(layout: Layout) -> dict[Cell, int]:
    """The queue flood behind `rooms`."""
    doors = {c for c, k in classify_cells_reference(layout.walls).items()
             if k is SubgoalType.DOOR}
    room_of: dict[Cell, int] = {}
    for cell in layout.free_cells:
        if cell in doors or cell in room_of:
            continue
        index = len(set(room_of.values()))
        room_of[cell] = index
        queue = deque([cell])
        while queue:
            here = queue.popleft()
            for nxt in layout.neighbours(here):
                if nxt not in doors and nxt not in room_of:
                    room_of[nxt] = index
                    queue.append(nxt)
    return room_of


def door_chains_reference(layout: Layout) -> list[tuple[list[Cell], set[int]]]:
    """The queue search behind `door_chains`."""
    kinds = classify_cells_reference(layout.walls)
    doors = {c for c, k in kinds.items() if k is SubgoalType.DOOR}
    room_of = rooms_reference(layout)
    seen: set[Cell] = set()
    chains = []
    for start in sorted(doors):
        if start in seen:
            continue
        chain = _door_chain(layout, start, doors, seen)
        touched = {room_of[nxt] for here in chain for nxt in layout.neighbours(here)
                   if nxt in room_of}
        chains.append((chain, touched))
    return chains


def _door_chain(layout: Layout, start: Cell, doors: set[Cell], seen: set[Cell]) -> list[Cell]:
    """The maximal chain of adjacent door cells holding `start`, breadth first (N, E, S, W
    neighbours); its cells are added to `seen`."""
    chain, queue = [], deque([start])
    seen.add(start)
    while queue:
        here = queue.popleft()
        chain.append(here)
        for nxt in layout.neighbours(here):
            if nxt in doors and nxt not in seen:
                seen.add(nxt)
                queue.append(nxt)
    return chain
