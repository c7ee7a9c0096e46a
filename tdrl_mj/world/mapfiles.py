"""A user's own map files as worlds: reading them safely, naming them stably, and the task
(start and gold) each seed gives on them.

A `MapSource` is a map file's name and text, nothing else, so it travels to workers and into
records and manifests as plain data. Its `name` is the file's stem and a short hash of its
content (``corridors-3fa9c1``): renaming or editing a file gives a new name, so results of
two versions of a map are never mixed. A folder contributes its files matching `MAP_GLOBS`
(not recursively, in name order). The start and gold are the file's ``S`` and ``G`` where it
gives them, else placed from ``default_rng(seed)`` by `generate.place_on_map` (the thesis's
rule, relaxed in a fixed order where nothing satisfies it); `MapSource.task` says which rule
placed them.
"""

from __future__ import annotations

import functools
import hashlib
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from tdrl_mj.world.generate import Placement, place_on_map
from tdrl_mj.world.layout import Layout, MapFile, parse_map

MAP_GLOBS: tuple[str, ...] = ("*.txt", "*.map")
"""Files a map folder contributes (a file named on its own may have any extension)."""
MAX_MAP_BYTES = 1_000_000
"""Largest map file read: a 100x100 map with its sections is a few tens of kilobytes."""
HASH_CHARS = 6
"""Hex digits of the content hash in a map's name (24 bits: collisions need ~4,000 maps)."""


class MapFileError(ValueError):
    """A map path that cannot be read as a map file (missing, a folder without maps, binary,
    too big); one line naming the path and the fix. Bad content is a `LayoutError`."""


@dataclass(frozen=True)
class MapSource:
    """A map file as data: its stable name and its text."""

    name: str
    """``<stem>-<hash>``, e.g. ``corridors-3fa9c1`` (the task ids' prefix)."""
    text: str
    origin: str = field(default="", compare=False)
    """The path it was read from, for messages only (not part of its identity)."""

    @classmethod
    def from_text(cls, text: str, stem: str, origin: str = "") -> MapSource:
        """Name `text` after `stem` and its content, and check that it is a usable map."""
        digest = hashlib.sha256(text.encode("utf-8")).hexdigest()[:HASH_CHARS]
        clean = re.sub(r"[^A-Za-z0-9_.-]+", "_", stem).strip("._-") or "map"
        source = cls(f"{clean}-{digest}", text, origin)
        source.task(0)  # bad content, or a map that holds no task, fails here
        return source

    @functools.cached_property
    def parsed(self) -> MapFile:
        return parse_map(self.text, source=self.origin or f"{self.name}.map")

    def task(self, seed: int, *, transposed: bool = False) -> tuple[Layout, Placement]:
        """The validated `Layout` of this map for `seed` (start and gold swapped when
        `transposed`), and how its start and gold were chosen (before any swap)."""
        placement = place_on_map(self.parsed, np.random.default_rng(seed))
        layout = self.parsed.layout(start=placement.start, gold=placement.gold,
                                    family="map", seed=seed, name=self.name)
        return (layout.transposed() if transposed else layout), placement

    def to_dict(self) -> dict[str, Any]:
        return {"name": self.name, "text": self.text}

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> MapSource:
        return cls(str(data["name"]), str(data["text"]))


def read_map_text(path: str | Path) -> str:
    """A map file's text, read as bytes and decoded as UTF-8 here: a directory, a device, a
    binary or UTF-16 file is one line naming it (`MapFileError`), not a traceback."""
    where = Path(path)
    if where.is_dir():
        raise MapFileError(f"{path} is a directory, not a map file (give a text map file)")
    if where.exists() and not where.is_file():
        raise MapFileError(f"{path} is not a regular file (a device or pipe); give a map file")
    if where.is_file() and where.stat().st_size > MAX_MAP_BYTES:
        raise MapFileError(f"{path} is {where.stat().st_size:,} bytes; a map file is at most "
                           f"{MAX_MAP_BYTES:,} (maps are at most 100 cells a side)")
    try:
        data = where.read_bytes()
    except FileNotFoundError:
        raise MapFileError(f"{path}: no such map file") from None
    except OSError as exc:
        raise MapFileError(f"{path}: cannot read the map file ({exc.strerror})") from None
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise MapFileError(f"{path}: not a UTF-8 text map (undecodable byte at offset "
                           f"{exc.start}); save it as plain UTF-8 text") from None
    if "\x00" in text:
        raise MapFileError(f"{path}: binary data (NUL bytes), not a text map file")
    return text


def load_map(path: str | Path) -> MapSource:
    """One map file as a checked `MapSource` (`MapFileError` or `LayoutError` on a bad one)."""
    return MapSource.from_text(read_map_text(path), Path(path).stem, str(path))


def map_paths(paths: list[str] | tuple[str, ...]) -> list[Path]:
    """The map files `paths` name: files as given, folders' `MAP_GLOBS` files in name order;
    repeats dropped. A missing path or a folder without map files is a `MapFileError`."""
    out: list[Path] = []
    for text in paths:
        where = Path(text)
        if where.is_dir():
            found = sorted({f for pattern in MAP_GLOBS for f in where.glob(pattern)
                            if f.is_file()})
            if not found:
                raise MapFileError(f"{text}: no map files in this folder (it needs files "
                                   f"named {' or '.join(MAP_GLOBS)})")
        elif not where.exists():
            raise MapFileError(f"{text}: no such map file or folder")
        else:
            found = [where]
        out.extend(f for f in found if f.resolve() not in {o.resolve() for o in out})
    if not out:
        raise MapFileError("no map files given (e.g. --maps my_maps/)")
    return out


def load_maps(paths: list[str] | tuple[str, ...]) -> tuple[MapSource, ...]:
    """Every map `paths` name, checked, in order; two files of one name and content count
    once (their tasks would be the same)."""
    sources: dict[str, MapSource] = {}
    for path in map_paths(paths):
        source = load_map(path)
        sources.setdefault(source.name, source)
    return tuple(sources.values())
