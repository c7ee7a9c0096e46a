"""The world as pure data: a walled grid, a gold cell, a start cell and optional subgoal labels.

A `Layout` is frozen and validated on construction, so every other layer (grid model, MJCF
builder, agents) may assume a closed border, connected free space around start and gold, and
well-formed cells. Nothing here imports MuJoCo.

ASCII format (one character per cell, one line per row, row 0 at the top = north)::

    #  wall          .  free          G  gold (exactly one)          S  start (at most one)

A map *file* may instead be sectioned, as `thesis_table1.txt` is: a ``[map]`` section with the
rows, an optional ``[instances]`` section of ``label: row col [type]`` lines giving explicit
subgoal instances (their labels become the instance ids), and any other sections kept verbatim
in `Layout.extras`. Lines before the first section, and ``# ...`` after a section header, are
comments.

`parse_map` reads the same text into a `MapFile`, where 'G' is optional too: a user's map
file (``tdrl-mj run --maps``, ``gym.make(..., layout=PATH)``) may leave the start, the gold
or both to `generate.place_on_map`.

Errors are `LayoutError`s that name the line and column (1-based, in the text given) so a
command line can report them in one line.
"""

from __future__ import annotations

import functools
from collections import deque
from collections.abc import Iterator
from dataclasses import dataclass, field, replace

import numpy as np

Cell = tuple[int, int]
"""A grid cell as (row, col); row 0 is the northern (top) row."""

WALL, FREE, GOLD, START = "#", ".", "G", "S"
MIN_SIZE = 3
NEIGHBOUR_STEPS: tuple[Cell, ...] = ((-1, 0), (0, 1), (1, 0), (0, -1))
"""Offsets of the four neighbours in the primitive order N, E, S, W."""


class LayoutError(ValueError):
    """A map that cannot be a world. `str()` is one line: ``where: problem (fix)``."""

    def __init__(self, message: str, *, line: int | None = None, column: int | None = None,
                 source: str = "<map>") -> None:
        self.line, self.column, self.source = line, column, source
        where = source if line is None else f"{source}:{line}:{column if column else 1}"
        super().__init__(f"{where}: {message}")


@dataclass(frozen=True)
class Annotation:
    """An explicit subgoal instance carried by a map file (the thesis's own numbering)."""

    label: int
    cell: Cell
    kind: str | None = None
    """Subgoal type name, or None to classify the cell by the structural rules."""


@dataclass(frozen=True)
class Layout:
    """A validated world map. Construct with `Layout(rows=..., gold=...)` or `parse_layout`."""

    rows: tuple[str, ...]
    """The wall/free grid as strings of '#' and '.' (gold and start are kept apart)."""
    gold: Cell
    start: Cell | None = None
    annotations: tuple[Annotation, ...] = ()
    family: str = "custom"
    seed: int | None = None
    name: str = ""
    extras: tuple[tuple[str, str], ...] = field(default=(), compare=False)
    """Other sections of the map file as (name, text), e.g. the thesis's Table 2."""
    line_offset: int = field(default=0, compare=False, repr=False)
    """0-based line of row 0 in the source text, so errors can name the file's line."""
    source: str = field(default="<map>", compare=False, repr=False)

    def __post_init__(self) -> None:
        _validate(self)

    # ----------------------------------------------------------------- derived views
    @property
    def shape(self) -> tuple[int, int]:
        return len(self.rows), len(self.rows[0])

    @functools.cached_property
    def walls(self) -> np.ndarray:
        """Boolean (rows, cols) array, True on wall cells; read-only."""
        grid = np.array([[ch == WALL for ch in row] for row in self.rows], dtype=bool)
        grid.flags.writeable = False
        return grid

    @functools.cached_property
    def free_cells(self) -> tuple[Cell, ...]:
        """Every free cell in row-major order (the canonical order used everywhere)."""
        return tuple((r, c) for r, row in enumerate(self.rows) for c, ch in enumerate(row)
                     if ch == FREE)

    def is_free(self, cell: Cell) -> bool:
        r, c = cell
        return 0 <= r < len(self.rows) and 0 <= c < len(self.rows[0]) and self.rows[r][c] == FREE

    def neighbours(self, cell: Cell) -> Iterator[Cell]:
        """Free 4-neighbours of `cell`, in N, E, S, W order."""
        for dr, dc in NEIGHBOUR_STEPS:
            nxt = (cell[0] + dr, cell[1] + dc)
            if self.is_free(nxt):
                yield nxt

    @property
    def label(self) -> str:
        """A short human name: the layout's name, or family/seed."""
        if self.name:
            return self.name
        return f"{self.family}/seed{self.seed}" if self.seed is not None else self.family

    # ----------------------------------------------------------------- task variants
    def with_task(self, *, start: Cell | None, gold: Cell) -> Layout:
        """The same map with another start and gold (validated again)."""
        return replace(self, start=start, gold=gold)

    def transposed(self) -> Layout:
        """Start and gold swapped (thesis §4.3: half of the runs are transposed)."""
        if self.start is None:
            raise LayoutError("cannot transpose a layout without a start cell (place one first)",
                              source=self.label)
        return replace(self, start=self.gold, gold=self.start)


# --------------------------------------------------------------------------- validation
def _validate(layout: Layout) -> None:
    _validate_map(layout.rows, layout.gold, layout.start, layout.annotations,
                  layout.source, layout.line_offset)


def _validate_map(rows: tuple[str, ...], gold: Cell | None, start: Cell | None,
                  annotations: tuple[Annotation, ...], src: str, off: int) -> None:
    """The checks of a `Layout` (and of a `MapFile`, whose gold may be absent)."""

    def err(message: str, r: int | None = None, c: int | None = None) -> LayoutError:
        if r is None:
            return LayoutError(message, line=off + 1, column=1, source=src)
        return LayoutError(message, line=off + r + 1, column=(c or 0) + 1, source=src)

    if len(rows) < MIN_SIZE:
        raise err(f"map has {len(rows)} rows, needs at least {MIN_SIZE}x{MIN_SIZE}")
    width = len(rows[0])
    for r, row in enumerate(rows):
        if len(row) != width:
            raise err(f"ragged rows: row has {len(row)} cells, the first row has {width} "
                      "(make every row the same length)", r, min(len(row), width))
        for c, ch in enumerate(row):
            if ch not in (WALL, FREE):
                raise err(f"unknown character {ch!r} in the wall grid (use '#' or '.')", r, c)
    if width < MIN_SIZE:
        raise err(f"map has {width} columns, needs at least {MIN_SIZE}x{MIN_SIZE}")
    height = len(rows)
    for r, row in enumerate(rows):
        for c, ch in enumerate(row):
            on_border = r in (0, height - 1) or c in (0, width - 1)
            if on_border and ch != WALL:
                raise err("open border: every border cell must be a wall '#'", r, c)
    for what, cell in (("gold", gold), ("start", start)):
        if cell is None:
            continue
        r, c = cell
        if not (0 <= r < height and 0 <= c < width) or rows[r][c] != FREE:
            raise err(f"{what} cell {cell} is not a free cell", *_clamp(cell, height, width))
    if start is not None and gold is not None:
        if start == gold:
            raise err("start and gold are on the same cell", *start)
        if start not in _reachable(rows, gold):
            raise err(f"gold {gold} is unreachable from the start {start} "
                      "(open a door between them)", *gold)
    for ann in annotations:
        r, c = ann.cell
        if not (0 <= r < height and 0 <= c < width) or rows[r][c] != FREE:
            raise err(f"instance {ann.label} at {ann.cell} is not a free cell",
                      *_clamp(ann.cell, height, width))
    labels = [a.label for a in annotations]
    if len(set(labels)) != len(labels):
        raise err("repeated instance label in [instances]")


def _clamp(cell: Cell, height: int, width: int) -> tuple[int, int]:
    return min(max(cell[0], 0), height - 1), min(max(cell[1], 0), width - 1)


def reachable_from(layout: Layout, origin: Cell) -> set[Cell]:
    """Free cells reachable from `origin` by the four moves (breadth-first)."""
    return _reachable(layout.rows, origin)


def _reachable(rows: tuple[str, ...], origin: Cell) -> set[Cell]:
    seen = {origin}
    queue = deque([origin])
    height, width = len(rows), len(rows[0])
    while queue:
        r, c = queue.popleft()
        for dr, dc in NEIGHBOUR_STEPS:
            nxt = (r + dr, c + dc)
            if (0 <= nxt[0] < height and 0 <= nxt[1] < width and rows[nxt[0]][nxt[1]] == FREE
                    and nxt not in seen):
                seen.add(nxt)
                queue.append(nxt)
    return seen


# --------------------------------------------------------------------------- ASCII format
@dataclass(frozen=True)
class MapFile:
    """A map file's content before a task is placed: the gold and start may be absent
    (`run --maps` and ``layout=PATH`` place what the file leaves out). Validated like a
    `Layout` on construction (line:column errors), less the gold being required."""

    rows: tuple[str, ...]
    gold: Cell | None
    start: Cell | None
    annotations: tuple[Annotation, ...] = ()
    extras: tuple[tuple[str, str], ...] = field(default=(), compare=False)
    line_offset: int = field(default=0, compare=False, repr=False)
    source: str = field(default="<map>", compare=False, repr=False)

    def __post_init__(self) -> None:
        _validate_map(self.rows, self.gold, self.start, self.annotations, self.source,
                      self.line_offset)

    def error_at(self, message: str, cell: Cell | None = None) -> LayoutError:
        """A `LayoutError` naming this file's line and column of `cell` (row 0 if None)."""
        r, c = cell if cell is not None else (0, 0)
        return LayoutError(message, line=self.line_offset + r + 1, column=c + 1,
                           source=self.source)

    def layout(self, *, start: Cell | None, gold: Cell, **kwargs) -> Layout:
        """This map as a `Layout` with the given task (`kwargs`: family, seed, name)."""
        return Layout(rows=self.rows, gold=gold, start=start, annotations=self.annotations,
                      extras=self.extras, line_offset=self.line_offset, source=self.source,
                      **kwargs)


def parse_map(text: str, *, source: str = "<map>") -> MapFile:
    """Parse plain or sectioned ASCII map text; 'G' and 'S' are both optional here."""
    lines = text.splitlines()
    sections = _split_sections(lines)
    if "map" not in sections:
        if any(name != "" for name in sections):
            raise LayoutError("sectioned map file has no [map] section", source=source)
        sections = {"map": sections[""]}
    map_lines = _trim_blank(sections["map"])
    if not map_lines:
        raise LayoutError("empty map (give at least 3 rows of '#', '.', 'G')", source=source)
    offset = map_lines[0][0]
    rows, gold, start = _read_grid(map_lines, source)
    annotations = _read_instances(sections.get("instances", []), source)
    extras = tuple((k, "\n".join(t for _, t in v)) for k, v in sections.items()
                   if k not in ("", "map", "instances"))
    return MapFile(rows=rows, gold=gold, start=start, annotations=annotations, extras=extras,
                   line_offset=offset, source=source)


def parse_layout(text: str, *, source: str = "<map>", family: str = "custom",
                 seed: int | None = None, name: str = "") -> Layout:
    """Parse plain or sectioned ASCII map text into a validated `Layout` (gold required)."""
    parsed = parse_map(text, source=source)
    if parsed.gold is None:
        raise parsed.error_at("missing gold 'G' (mark exactly one free cell with G)")
    return parsed.layout(start=parsed.start, gold=parsed.gold, family=family, seed=seed,
                         name=name)


def _split_sections(lines: list[str]) -> dict[str, list[tuple[int, str]]]:
    sections: dict[str, list[tuple[int, str]]] = {"": []}
    current = ""
    for i, raw in enumerate(lines):
        stripped = raw.strip()
        if stripped.startswith("[") and "]" in stripped:
            current = stripped[1:stripped.index("]")].strip().lower()
            sections[current] = []
            continue
        sections[current].append((i, raw.rstrip("\r\n")))
    if len(sections) > 1:  # sectioned: the preamble is comment
        sections.pop("")
    return sections


def _trim_blank(lines: list[tuple[int, str]]) -> list[tuple[int, str]]:
    kept = [(i, t.rstrip()) for i, t in lines]
    while kept and not kept[0][1]:
        kept.pop(0)
    while kept and not kept[-1][1]:
        kept.pop()
    return kept


def _read_grid(map_lines: list[tuple[int, str]], source: str
               ) -> tuple[tuple[str, ...], Cell | None, Cell | None]:
    rows: list[str] = []
    gold: Cell | None = None
    start: Cell | None = None
    for r, (line_no, text) in enumerate(map_lines):
        if not text:
            raise LayoutError("blank line inside the map", line=line_no + 1, column=1,
                              source=source)
        chars = []
        for c, ch in enumerate(text):
            if ch in (GOLD, START):
                where = {"line": line_no + 1, "column": c + 1, "source": source}
                if ch == GOLD:
                    if gold is not None:
                        raise LayoutError("repeated gold 'G' (exactly one is allowed)", **where)
                    gold = (r, c)
                else:
                    if start is not None:
                        raise LayoutError("repeated start 'S' (at most one is allowed)", **where)
                    start = (r, c)
                ch = FREE
            elif ch not in (WALL, FREE):
                raise LayoutError(f"unknown character {ch!r} (use '#', '.', 'G' or 'S')",
                                  line=line_no + 1, column=c + 1, source=source)
            chars.append(ch)
        rows.append("".join(chars))
    return tuple(rows), gold, start


def _read_instances(lines: list[tuple[int, str]], source: str) -> tuple[Annotation, ...]:
    out = []
    for line_no, raw in lines:
        text = raw.split("#", 1)[0].strip()
        if not text:
            continue
        try:
            label_text, rest = text.split(":", 1)
            parts = rest.split()
            label, row, col = int(label_text), int(parts[0]), int(parts[1])
            kind = parts[2] if len(parts) > 2 else None
        except (ValueError, IndexError):
            raise LayoutError(f"bad instance line {text!r} (write 'label: row col [type]')",
                              line=line_no + 1, column=1, source=source) from None
        out.append(Annotation(label=label, cell=(row, col), kind=kind))
    return tuple(out)


def format_layout(layout: Layout, *, marks: dict[Cell, str] | None = None) -> str:
    """The plain ASCII text of `layout` (``parse_layout(format_layout(x))`` round-trips the
    grid, gold and start). `marks` overlays extra characters, e.g. subgoal letters."""
    grid = [list(row) for row in layout.rows]
    for cell, ch in (marks or {}).items():
        grid[cell[0]][cell[1]] = ch
    grid[layout.gold[0]][layout.gold[1]] = GOLD
    if layout.start is not None:
        grid[layout.start[0]][layout.start[1]] = START
    return "\n".join("".join(row) for row in grid) + "\n"


def load_layout(path: str, **kwargs) -> Layout:
    """Read a map file; errors name the file, line and column."""
    with open(path, encoding="utf-8") as fh:
        return parse_layout(fh.read(), source=str(path), **kwargs)
