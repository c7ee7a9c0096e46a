"""The shared checks of command-line input: one function, and one message, per kind.

Every subcommand parses its numbers, methods, families, backends and prior directories
here, so the same mistake reads the same in `run`, `reproduce`, `video`, `train-priors` and
`demo`; each raises `CliError` (one line, exit status 2). Numbers are parsed here rather
than by argparse so that they fail the same one-line way.
"""

from __future__ import annotations

import re
from pathlib import Path

from tdrl_mj.agents.registry import method_spec
from tdrl_mj.agents.tdrl.priors import PriorsError, resolve_priors
from tdrl_mj.cli.errors import CliError, reported
from tdrl_mj.envs.backends import BACKENDS
from tdrl_mj.experiments.executor import EXECUTORS
from tdrl_mj.experiments.tasks import Task, parse_families


def count(text: object, flag: str, *, minimum: int = 1, maximum: int | None = None) -> int:
    """An integer option: '--runs must be an integer / positive / at least N / at most M'."""
    try:
        value = int(str(text))
    except ValueError:
        raise CliError(f"{flag} must be an integer, got {text!r}") from None
    if value < minimum:
        what = "positive" if minimum == 1 else f"at least {minimum}"
        raise CliError(f"{flag} must be {what}, got {value}")
    if maximum is not None and value > maximum:
        raise CliError(f"{flag} must be at most {maximum}, got {value}")
    return value


def seconds(text: str, flag: str) -> float | None:
    """A non-negative number of seconds; 0 means no limit (None)."""
    try:
        value = float(text)
    except ValueError:
        raise CliError(f"{flag} must be a number, got {text!r}") from None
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
    return int(match[1]), int(match[2])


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


def prior_dir(path: str, *, methods: tuple[str, ...]) -> str:
    """`--priors DIR` for `methods`: its absolute path, checked to hold a prior set for
    each corner variant those methods use (so a bad directory fails before any run)."""
    tdrl = [m for m in methods if m.startswith("tdrl")]
    if not tdrl:
        raise CliError("--priors only applies to TDRL methods (e.g. --method tdrl)")
    resolved = str(Path(path).resolve())
    with reported(PriorsError):
        for split in sorted({m == "tdrl_split_corners" for m in tdrl}):
            resolve_priors(resolved, split)
    return resolved
