"""Tasks (a map family or named map, a seed, transposed or not) and the paired run list.

A `Task` is pure data with a stable id such as ``M9-s0012-T`` (family, map seed, T for
transposed / N for not), so a results directory can be read without the code that wrote it.

Pairing (thesis §4.11: "pair seeds across methods"): `make_tasks` returns one `RunSlot` per
run index i; every method's run i uses the same task and the same agent seed, derived from
(base_seed, i) by `numpy.random.SeedSequence`, so differences between methods are not
differences of luck in the map or in the random stream's origin.
"""

from __future__ import annotations

import re
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from tdrl_mj.world import generate
from tdrl_mj.world.generate import DEFAULT_SIZE, NAMED_LAYOUTS
from tdrl_mj.world.layout import Layout

ALL_FAMILIES: tuple[str, ...] = tuple(generate.FAMILIES)
"""M1–M10, in order (the generator's families)."""
TRAIN_FAMILIES: tuple[str, ...] = ALL_FAMILIES[:8]
"""Families the priors learn on (M1–M8)."""
HELD_OUT_FAMILIES: tuple[str, ...] = ALL_FAMILIES[8:]
"""Families evaluated with priors that never saw them (M9–M10)."""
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
        """The task's validated `Layout` (start and gold placed)."""
        if self.family in NAMED_LAYOUTS:
            return generate.named_layout(self.family, seed=self.seed,
                                         transposed=self.transposed)
        return generate.generate(self.family, self.seed, size=size, transposed=self.transposed)

    def to_dict(self) -> dict[str, Any]:
        return {"family": self.family, "seed": self.seed, "transposed": self.transposed}

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> Task:
        return cls(str(data["family"]), int(data["seed"]), bool(data["transposed"]))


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


def make_tasks(families: Sequence[str] | str, runs: int, base_seed: int = 0) -> list[RunSlot]:
    """`runs` paired run slots spread round-robin over `families`.

    Run i uses family ``families[i % F]`` and map seed ``base_seed * 10_000 + i`` (distinct
    maps, readable ids); within each family the runs alternate between normal and transposed,
    so half of every family's runs are transposed (one more normal run when its count is odd).
    """
    fams = parse_families(families)
    if runs <= 0:
        raise ValueError(f"runs must be positive, got {runs}")
    if base_seed < 0:
        raise ValueError(f"seed must be non-negative, got {base_seed}")
    slots = []
    for i in range(runs):
        family = fams[i % len(fams)]
        transposed = (i // len(fams)) % 2 == 1
        task = Task(family, base_seed * 10_000 + i, transposed)
        slots.append(RunSlot(i, task, agent_seed(base_seed, i)))
    return slots
