"""`tdrl-mj`: the command line. Each subcommand lives beside the code it drives and adds
itself here through a `register(subparsers)` function; this module only wires them up and
turns expected failures (bad maps, bad arguments) into one line on stderr and exit status 2.
"""

from __future__ import annotations

import argparse
import contextlib
import importlib
import sys
from collections.abc import Sequence

COMMAND_MODULES = (
    "tdrl_mj.world.cli_map",
    "tdrl_mj.bench",
    "tdrl_mj.experiments.cli_run",
    "tdrl_mj.agents.tdrl.cli_priors",
    "tdrl_mj.render.cli_video",
    "tdrl_mj.demo",
    "tdrl_mj.experiments.reproduce",
)


class CliError(Exception):
    """An expected, user-facing failure: printed as one line, exit status 2."""


def _expected_errors() -> tuple[type[BaseException], ...]:
    from tdrl_mj.world.layout import LayoutError

    errors: list[type[BaseException]] = [CliError, LayoutError, FileNotFoundError]
    for module, name in (("tdrl_mj.experiments.cli_run", "CliError"),
                         ("tdrl_mj.experiments.store", "SweepConfigError")):
        with contextlib.suppress(ImportError, AttributeError):
            errors.append(getattr(importlib.import_module(module), name))
    return tuple(errors)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="tdrl-mj", description="MuJoCo foraging testbed for hierarchical RL (TDRL).")
    subparsers = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for module_name in COMMAND_MODULES:
        try:
            module = importlib.import_module(module_name)
        except ModuleNotFoundError as exc:
            if exc.name and exc.name.startswith("tdrl_mj"):
                continue  # a command whose module is not part of this build
            raise
        module.register(subparsers)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        result = args.func(args)
    except _expected_errors() as exc:
        message = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        print(f"tdrl-mj: error: {message}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("tdrl-mj: interrupted", file=sys.stderr)
        return 130
    return int(result or 0)


if __name__ == "__main__":
    sys.exit(main())
