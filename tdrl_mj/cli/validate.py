"""The shared checks of command-line input: one function, and one message, per kind.

Every subcommand parses its numbers, methods, families, backends and prior directories
here, so the same mistake reads the same in `run`, `reproduce`, `video`, `train-priors` and
`demo`; each raises `CliError` (one line, exit status 2). Numbers are parsed here rather
than by argparse so that they fail the same one-line way.
"""

from __future__ import annotations

import contextlib
import errno
import json
import math
import os
import re
import shutil
import socket
import zipfile
from collections.abc import Iterator
from pathlib import Path

from tdrl_mj.agents.registry import method_spec
from tdrl_mj.agents.sb3 import SB3_METHODS, sb3_available
from tdrl_mj.agents.sb3.model import INSTALL_HINT, PretrainedError, read_manifest
from tdrl_mj.agents.tdrl.priors import PriorsError, resolve_priors
from tdrl_mj.cli.errors import CliError, reported
from tdrl_mj.envs.backends import BACKENDS
from tdrl_mj.experiments.executor import EXECUTORS
from tdrl_mj.experiments.tasks import Task, parse_families
from tdrl_mj.world.features import FeatureLayout
from tdrl_mj.world.layout import LayoutError
from tdrl_mj.world.mapfiles import MapFileError, MapSource, load_map, load_maps

MAX_MAP_SIZE = 100
"""Largest map side: generation grows steeply (101 cells ~2 s, 201 cells ~70 s and GBs)."""
MAX_RUNS = 10_000
"""Most runs or training tasks: every task is generated up front, so 10^9 would hang."""
MAX_EPISODES = 100_000
"""Most episodes per run (or before a filmed one): more would run for weeks."""
MAX_WORKERS = 1024
"""Most parallel workers: each is a process (or Ray task) with its own MuJoCo model."""
MAX_SEED = 2**31 - 1
"""Largest seed: seeds are offset per run and must stay in every RNG's range."""
MAX_PRIMITIVES = 10_000_000
"""Largest per-episode cap: beyond it one episode would run for hours."""
MAX_FRAME = 4096
"""Largest video width or height, in pixels (an EGL frame buffer of 4096² is ~64 MB)."""


def count(text: object, flag: str, *, minimum: int = 1, maximum: int | None = None,
          reason: str = "") -> int:
    """An integer option: '--runs must be an integer / positive / at least N / at most M'."""
    try:
        value = int(str(text))
    except ValueError:
        raise CliError(f"{flag} must be an integer, got {text!r}") from None
    if value < minimum:
        what = "positive" if minimum == 1 else f"at least {minimum}"
        raise CliError(f"{flag} must be {what}, got {value}")
    if maximum is not None and value > maximum:
        why = f" ({reason})" if reason else ""
        raise CliError(f"{flag} must be at most {maximum:,}{why}, got {value:,}")
    return value


def map_size(text: object, flag: str = "--size") -> int:
    """A map side in cells, 5 to `MAX_MAP_SIZE`."""
    return count(text, flag, minimum=5, maximum=MAX_MAP_SIZE,
                 reason="larger maps take minutes and gigabytes to generate")


def runs(text: object, flag: str = "--runs") -> int:
    """A number of runs or tasks, 1 to `MAX_RUNS` (all generated before the first run)."""
    return count(text, flag, maximum=MAX_RUNS, reason="every task is generated up front")


def episodes(text: object, flag: str = "--episodes", minimum: int = 1) -> int:
    """A number of episodes, `minimum` to `MAX_EPISODES`."""
    return count(text, flag, minimum=minimum, maximum=MAX_EPISODES,
                 reason="more would run for weeks")


def workers(text: object, flag: str = "--workers") -> int:
    """A number of parallel workers, 1 to `MAX_WORKERS`."""
    return count(text, flag, maximum=MAX_WORKERS, reason="each worker is a process")


def seed(text: object, flag: str = "--seed") -> int:
    """A seed, 0 to `MAX_SEED`."""
    return count(text, flag, minimum=0, maximum=MAX_SEED, reason="the range of every RNG")


def seconds(text: str, flag: str) -> float | None:
    """A non-negative number of seconds; 0 means no limit (None)."""
    try:
        value = float(text)
    except ValueError:
        raise CliError(f"{flag} must be a number, got {text!r}") from None
    if not math.isfinite(value):
        raise CliError(f"{flag} must be a finite number of seconds (0: no limit), got {text!r}")
    if value < 0:
        raise CliError(f"{flag} must be at least 0, got {value:g}")
    return value or None


def choice(value: str, what: str, choices: tuple[str, ...]) -> str:
    """One of a fixed set: "unknown --camera 'side' (use one of top, robot)"; `what` names
    the flag, or the thing where the library says it the same way ('backend')."""
    if value not in choices:
        raise CliError(f"unknown {what} {value!r} (use one of {', '.join(choices)})")
    return value


def backend(name: str, flag: str = "--backend") -> str:
    """A world backend: "unknown backend 'lego' (use one of grid, physics)", the message
    of `envs.backends.make_world` (`--train-backend` is named as such)."""
    return choice(name, "backend" if flag == "--backend" else flag, BACKENDS)


def executor(kind: str) -> str:
    """An executor: "unknown executor 'dask' (use one of local, ray)", as `make_executor`."""
    return choice(kind, "executor", EXECUTORS)


def size(text: str, flag: str) -> tuple[int, int]:
    """'320x240' → (320, 240)."""
    match = re.fullmatch(r"\s*(\d+)\s*[xX]\s*(\d+)\s*", text)
    if match is None:
        raise CliError(f"{flag} must be WIDTHxHEIGHT (e.g. 320x240), got {text!r}")
    width, height = int(match[1]), int(match[2])
    if max(width, height) > MAX_FRAME:
        raise CliError(f"{flag} must be at most {MAX_FRAME}x{MAX_FRAME} pixels, got {text!r}")
    return width, height


def method(name: str) -> str:
    """A registered method name (the registry's message lists the known ones)."""
    with reported(ValueError):
        method_spec(name)
    return name


def methods(text: str, flag: str = "--method") -> tuple[str, ...]:
    """'ql,tdrl' → ('ql', 'tdrl'): registered names, in order, repeats dropped."""
    names = tuple(dict.fromkeys(m.strip() for m in text.split(",") if m.strip()))
    if not names:
        raise CliError(f"{flag} is empty (e.g. {flag} ql)")
    return tuple(method(name) for name in names)


def families(text: str) -> tuple[str, ...]:
    """Map families ('M9,M10', 'M1-M8', 'train', ...; `tasks.parse_families`)."""
    with reported(ValueError):
        return parse_families(text)


def task(text: str) -> Task:
    """A task id such as 'M9-s0001-T'."""
    with reported(ValueError):
        return Task.parse(text)


PRIORS_DAMAGE = (OSError, ValueError, KeyError, TypeError, AttributeError, EOFError,
                 zipfile.BadZipFile)
"""What a truncated, random or hand-edited prior directory raises on load (JSON and pickled
data errors are `ValueError`s): reported as one line naming the directory."""


def prior_dir(path: str, *, methods: tuple[str, ...]) -> str:
    """`--priors DIR` for `methods`: its absolute path, each corner variant those methods
    use loaded and matched to that variant's feature layout now, so that a damaged or
    wrong-variant set fails before any run (and before a manifest pins it)."""
    tdrl = [m for m in methods if m.startswith("tdrl")]
    if not tdrl:
        raise CliError("--priors only applies to TDRL methods (e.g. --method tdrl)")
    resolved = str(Path(path).resolve())
    for split in sorted({m == "tdrl_split_corners" for m in tdrl}):
        _check_priors(resolved, split)
    return resolved


def _check_priors(path: str, split: bool) -> None:
    with reported(PriorsError):
        try:
            priors = resolve_priors(path, split)
        except PriorsError:
            raise
        except PRIORS_DAMAGE as exc:
            raise CliError(f"--priors {path}: damaged prior set ({type(exc).__name__}: "
                           f"{_one_line(exc)}); retrain it with tdrl-mj train-priors") from None
        priors.check_layout(FeatureLayout.for_corners(split).describe(), split)


def sb3_methods(methods: tuple[str, ...]) -> None:
    """The SB3 baselines need stable-baselines3 installed: say so before any run."""
    if any(m in SB3_METHODS for m in methods) and not sb3_available():
        raise CliError(INSTALL_HINT)


def sb3_model(path: str, *, methods: tuple[str, ...] | None = None) -> str:
    """`--sb3-model DIR`: its absolute path, its manifest read and checked now (format,
    feature layout) so a wrong directory fails before any run."""
    if methods is not None and not any(m in SB3_METHODS for m in methods):
        raise CliError("--sb3-model only applies to the SB3 baselines (e.g. --method sb3_dqn)")
    resolved = Path(path).resolve()
    with reported(PretrainedError):
        try:
            manifest = read_manifest(resolved)
        except PretrainedError:
            raise
        except PRIORS_DAMAGE as exc:
            raise CliError(f"--sb3-model {resolved}: damaged model ({type(exc).__name__}: "
                           f"{_one_line(exc)}); pretrain it again with tdrl-mj train-sb3"
                           ) from None
        if not (resolved / "weights.npz").is_file():
            raise CliError(f"--sb3-model {resolved}: no weights.npz (pretrain it again with "
                           "tdrl-mj train-sb3)")
        layout = FeatureLayout.for_corners(False).describe()
        if json.loads(json.dumps(manifest.get("feature_layout"), sort_keys=True)) != (
                json.loads(json.dumps(layout, sort_keys=True))):
            raise CliError(f"--sb3-model {resolved}: pretrained on another feature layout "
                           "(pretrain one with tdrl-mj train-sb3)")
    return str(resolved)


def _one_line(exc: BaseException) -> str:
    text = str(exc).strip()
    return text.splitlines()[0][:120] if text else "unreadable"


def map_source(path: str) -> MapSource:
    """One map file whose start and gold may be left to placement (`map check`, `video`)."""
    with reported(MapFileError):
        return load_map(path)


def map_sources(paths: list[str]) -> tuple[MapSource, ...]:
    """`--maps PATH [PATH ...]`: every map file (folders: their *.txt / *.map files) read
    and checked now, so a bad one fails before any run, naming its file, line and column."""
    with reported(MapFileError, LayoutError):
        sources = load_maps(paths)
    if len(sources) > MAX_RUNS:
        raise CliError(f"--maps names {len(sources):,} maps; at most {MAX_RUNS:,}")
    return sources


def out_dir(path: str | Path, flag: str = "--out") -> Path:
    """An output directory that can be made: not a file, under a directory (not a file),
    writable; nothing is created here, so a refused path leaves nothing behind."""
    where = Path(path)
    if where.exists() and not where.is_dir():
        raise CliError(f"{flag} {path} is a file, not a directory (choose another {flag})")
    _writable_ancestor(where, flag, path)
    return where


def out_file(path: str | Path, flag: str = "--out") -> Path:
    """An output file path: not a directory, in a directory that exists or can be made."""
    where = Path(path)
    if where.is_dir():
        raise CliError(f"{flag} {path} is a directory (give a file path, e.g. {flag} "
                       f"{where / 'episode.mp4'})")
    _writable_ancestor(where.parent if str(where.parent) else Path("."), flag, path)
    return where


def _writable_ancestor(where: Path, flag: str, shown: str | Path) -> None:
    """The nearest existing ancestor of `where` must be a writable directory."""
    probe = where.absolute()
    while not probe.exists():
        probe = probe.parent
    if not probe.is_dir():
        raise CliError(f"{flag} {shown}: {probe} is a file, not a directory "
                       f"(choose another {flag})")
    if not os.access(probe, os.W_OK | os.X_OK):
        raise CliError(f"{flag} {shown}: no permission to write in {probe} "
                       f"(choose another {flag})")
    if _read_only(probe):
        raise CliError(f"{flag} {shown}: {probe} is on a read-only filesystem "
                       f"(choose another {flag})")


def _read_only(directory: Path) -> bool:
    try:
        return bool(os.statvfs(directory).f_flag & os.ST_RDONLY)
    except (OSError, AttributeError):
        return False


def ray_address(address: str | None, *, timeout: float = 3.0) -> str | None:
    """`--ray-address`: 'auto', or HOST:PORT / ray://HOST:PORT that accepts a connection
    now (checked here, so a wrong address is one line, not a minute of Ray's retry log)."""
    if address is None or address == "auto":
        return address
    match = re.fullmatch(r"(?:ray://)?\[?([^\]/]+?)\]?:(\d{1,5})", address.strip())
    if match is None or not 0 < int(match[2]) < 65536:
        raise CliError(f"--ray-address must be 'auto', HOST:PORT or ray://HOST:PORT, "
                       f"got {address!r}")
    try:
        socket.create_connection((match[1], int(match[2])), timeout=timeout).close()
    except OSError as exc:
        why = errno.errorcode.get(exc.errno or 0, "") or type(exc).__name__
        raise CliError(f"--ray-address {address}: nothing answers there ({why}); start the "
                       "cluster (ray start --head) or fix the address") from None
    return address



BOOKKEEPING = frozenset({"manifest.json", "COMMAND.txt"})
"""Files a command writes before its first result: a new folder holding only these (and
hidden temporaries) after a failure is the command's own debris."""


@contextlib.contextmanager
def no_debris(path: Path) -> Iterator[None]:
    """Remove `path` if this block created it and fails before writing any result, so a
    refused or failed command leaves no empty (or manifest-only) output folder."""
    existed = path.exists()
    try:
        yield
    except BaseException:
        if not existed and path.is_dir() and not _results_in(path):
            shutil.rmtree(path, ignore_errors=True)
        raise


def _results_in(path: Path) -> bool:
    return any(f.is_file() and f.name not in BOOKKEEPING and not f.name.startswith(".")
               for f in path.rglob("*"))
