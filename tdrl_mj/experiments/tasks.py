"""Tasks (a map family, a named map or a user's map file, a seed, transposed or not) and the
paired run list.

A `Task` is pure data with a stable id such as ``M9-s0012-T`` (family, map seed, T for
transposed / N for not), so a results directory can be read without the code that wrote it.
A task on a map file (`world.mapfiles.MapSource`) carries the file's text, and its id starts
with the map's name, the file's stem and a hash of its content: ``corridors-3fa9c1-s0002-N``.
Its seed places the start and gold the file leaves out; the record says how
(``task["map"]["placement"]``, a step of `world.generate.RELAXATIONS` or ``file``).

Pairing (thesis §4.11: "pair seeds across methods"): `make_tasks` returns one `RunSlot` per
run index i; every method's run i uses the same task and the same agent seed, derived from
(base_seed, i) by `numpy.random.SeedSequence`, so differences between methods are not
differences of luck in the map or in the random stream's origin.
"""

from __future__ import annotations

import functools
import re
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from tdrl_mj.world import generate
from tdrl_mj.world.generate import DEFAULT_SIZE, NAMED_LAYOUTS, Placement
from tdrl_mj.world.layout import Layout
from tdrl_mj.world.mapfiles import MapSource

ALL_FAMILIES: tuple[str, ...] = tuple(generate.FAMILIES)
"""M1–M10, in order (the generator's families)."""
TRAIN_FAMILIES: tuple[str, ...] = ALL_FAMILIES[:8]
"""Families the priors learn on (M1–M8)."""
HELD_OUT_FAMILIES: tuple[str, ...] = ALL_FAMILIES[8:]
"""Families evaluated with priors that never saw them (M9–M10)."""
PRIOR_TASKS = 40
"""Training tasks of a prior set (5 per family): `train-priors`' and `train-sb3`'s default,
the shipped set's and the full reproduction's. Measured against 24 and more on the size
sweep over three prior seeds (docs/ALGORITHM.md, "How many training tasks")."""
FAMILY_ALIASES: dict[str, tuple[str, ...]] = {"train": TRAIN_FAMILIES,
                                              "heldout": HELD_OUT_FAMILIES,
                                              "held_out": HELD_OUT_FAMILIES,
                                              "all": ALL_FAMILIES}


class TaskError(ValueError):
    """A task whose map cannot be made (an unknown family, a seed no layout fits); one line."""


_ID = re.compile(r"^(?P<family>.+)-s(?P<seed>\d+)-(?P<t>[TN])$")


@dataclass(frozen=True)
class Task:
    """One world: a generated family map (or a named map), its seed, start/gold swapped?"""

    family: str
    """'M1'..'M10', or a named layout such as 'thesis_table1'."""
    seed: int
    """Seed of the map generator (for a named map: of the start placement)."""
    transposed: bool = False
    """Start and gold swapped (thesis §4.3: half of the runs)."""
    map: MapSource | None = None
    """A user's map file (then `family` is its name); None for families and named maps."""

    def __post_init__(self) -> None:
        if self.map is not None and self.family != self.map.name:
            raise ValueError(f"task family {self.family!r} is not its map's name "
                             f"{self.map.name!r}")

    @property
    def id(self) -> str:
        return f"{self.family}-s{self.seed:04d}-{'T' if self.transposed else 'N'}"

    @classmethod
    def parse(cls, task_id: str) -> Task:
        match = _ID.match(task_id)
        if match is None:
            raise ValueError(f"bad task id {task_id!r} (want e.g. 'M9-s0012-T')")
        return cls(match["family"], int(match["seed"]), match["t"] == "T")

    def layout(self, *, size: int = DEFAULT_SIZE) -> Layout:
        """The task's validated `Layout` (start and gold placed; a map file's own size
        stands, `size` is for generated families)."""
        if self.map is not None:
            return self._map_task[0]
        if self.family in NAMED_LAYOUTS:
            return generate.named_layout(self.family, seed=self.seed,
                                         transposed=self.transposed)
        return generate.generate(self.family, self.seed, size=size, transposed=self.transposed)

    @functools.cached_property
    def _map_task(self) -> tuple[Layout, Placement]:
        assert self.map is not None
        return self.map.task(self.seed, transposed=self.transposed)

    def to_dict(self) -> dict[str, Any]:
        out: dict[str, Any] = {"family": self.family, "seed": self.seed,
                               "transposed": self.transposed}
        if self.map is not None:
            layout, placement = self._map_task
            out["map"] = {**self.map.to_dict(), "start": list(layout.start or ()),
                          "gold": list(layout.gold), "placement": placement.rule}
        return out

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> Task:
        source = MapSource.from_dict(data["map"]) if data.get("map") else None
        return cls(str(data["family"]), int(data["seed"]), bool(data["transposed"]), source)


@dataclass(frozen=True)
class RunSlot:
    """Run i of a sweep: the same task and agent seed for every method."""

    index: int
    task: Task
    agent_seed: int


def parse_families(text: str | Iterable[str]) -> tuple[str, ...]:
    """'M9,M10', 'M1-M8', 'train', 'heldout', 'all', 'thesis_table1' → family names.

    Raises ValueError naming the known families for anything else; order is kept, repeats
    dropped.
    """
    items = [t.strip() for t in text.split(",")] if isinstance(text, str) else list(text)
    out: list[str] = []
    for item in items:
        if not item:
            continue
        for name in _expand(item):
            if name not in out:
                out.append(name)
    if not out:
        raise ValueError("no families given (e.g. --families M9,M10)")
    return tuple(out)


def _expand(item: str) -> tuple[str, ...]:
    key = item.lower()
    if key in FAMILY_ALIASES:
        return FAMILY_ALIASES[key]
    span = re.fullmatch(r"[Mm](\d+)-[Mm](\d+)", item)
    if span:
        lo, hi = int(span[1]), int(span[2])
        names = tuple(f"M{i}" for i in range(lo, hi + 1))
        if lo <= hi and all(n in ALL_FAMILIES for n in names):
            return names
    name = item.upper() if re.fullmatch(r"[Mm]\d+", item) else item
    if name in ALL_FAMILIES or name in NAMED_LAYOUTS:
        return (name,)
    raise ValueError(f"unknown family {item!r} (known: {', '.join(ALL_FAMILIES)}, "
                     f"{', '.join(NAMED_LAYOUTS)}; aliases: {', '.join(FAMILY_ALIASES)})")


def agent_seed(base_seed: int, index: int) -> int:
    """The agent seed of run `index`, from SeedSequence(base_seed, spawn_key=(index,)).

    53 bits, so the integer survives any JSON reader (doubles hold 53-bit integers exactly).
    """
    state = np.random.SeedSequence(base_seed, spawn_key=(index,)).generate_state(1, np.uint64)
    return int(state[0]) >> 11


def make_tasks(families: Sequence[str] | str, runs: int, base_seed: int = 0, *,
               maps: Sequence[MapSource] = ()) -> list[RunSlot]:
    """`runs` paired run slots spread round-robin over `families`, then `maps`.

    Run i uses world ``worlds[i % W]`` (the families, then the map files) and map seed
    ``base_seed * 10_000 + i`` (distinct maps or placements, readable ids); within each world
    the runs alternate between normal and transposed, so half of every world's runs are
    transposed (one more normal run when its count is odd).
    """
    worlds: list[str | MapSource] = []
    if families or not maps:
        worlds.extend(parse_families(families))
    worlds.extend(maps)
    if runs <= 0:
        raise ValueError(f"runs must be positive, got {runs}")
    if base_seed < 0:
        raise ValueError(f"seed must be non-negative, got {base_seed}")
    slots = []
    for i in range(runs):
        world = worlds[i % len(worlds)]
        transposed = (i // len(worlds)) % 2 == 1
        seed = base_seed * 10_000 + i
        task = (Task(world, seed, transposed) if isinstance(world, str)
                else Task(world.name, seed, transposed, world))
        slots.append(RunSlot(i, task, agent_seed(base_seed, i)))
    return slots
