"""What the experiment scripts of ``scripts/`` share: their common options, the pool their
runs go to, the command line they record, and the atomic writes of their results.

Each script puts the checkout's root on ``sys.path`` first (so it runs without an install),
which is also what makes ``from scripts.common import ...`` work from there.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable
from pathlib import Path
from typing import TypeVar

from tdrl_mj.experiments.executor import Executor, make_executor
from tdrl_mj.experiments.store import StoreError, atomic_write_json

T = TypeVar("T")


def experiment_parser(description: str, name: str) -> argparse.ArgumentParser:
    """``--out`` (default ``runs/<name>``), ``--report`` (the directory of ``<name>.md``),
    ``--quick`` and ``--workers``; a script adds its own options to it."""
    parser = argparse.ArgumentParser(description=description)
    parser.add_argument("--out", default=f"runs/{name}", help="output directory")
    parser.add_argument("--report", default=None,
                        help=f"directory of the table {name}.md (default: --out)")
    parser.add_argument("--quick", action="store_true", help="tiny profile (CI)")
    parser.add_argument("--workers", type=int, default=2, help="local worker processes")
    return parser


def parse_experiment_args(parser: argparse.ArgumentParser,
                          argv: list[str] | None) -> argparse.Namespace:
    """Parse, refusing a worker count below 1 in one line (argparse's exit 2)."""
    args = parser.parse_args(argv)
    if args.workers < 1:
        parser.error("--workers must be at least 1")
    return args


def recorded_command(script: str, args: argparse.Namespace, *options: str) -> str:
    """The command line a report names: `script` with ``--out``, ``--report`` when given,
    each of `options` (``--name value`` pieces the script had), and ``--quick``."""
    parts = [script, "--out", args.out]
    if args.report:
        parts += ["--report", args.report]
    parts += [o for o in options if o]
    if args.quick:
        parts.append("--quick")
    return " ".join(parts)


def write_report(args: argparse.Namespace, name: str, text: str) -> Path:
    """Write ``<name>.md`` into ``--report`` (default ``--out``) atomically: a reader never
    sees half a table, and a killed run leaves the previous one."""
    report = Path(args.report) if args.report is not None else Path(args.out)
    report.mkdir(parents=True, exist_ok=True)
    tmp = report / f"{name}.md.tmp"
    tmp.write_text(text, encoding="utf-8")
    return tmp.replace(report / f"{name}.md")


def measure_on_pool(name: str, workers: int, measure: Callable[[Executor], T],
                    errors: tuple[type[Exception], ...] = (StoreError,)) -> T | None:
    """`measure(executor)` on a pool of `workers` local processes, closed afterwards. One of
    `errors` (runs or priors made otherwise in ``--out``) is printed as one line naming the
    script, and gives None: the script then exits 2."""
    executor = make_executor("local", workers=workers)
    try:
        return measure(executor)
    except errors as exc:
        print(f"{name}.py: error: {exc}", file=sys.stderr)
        return None
    finally:
        executor.close()


def publish(args: argparse.Namespace, name: str, payload: dict, text: str) -> None:
    """Write ``<name>.json`` (`payload`) into ``--out`` and the table `text` as ``<name>.md``
    into ``--report``, both atomically, and print the table."""
    atomic_write_json(Path(args.out) / f"{name}.json", payload)
    write_report(args, name, text)
    print(text)
