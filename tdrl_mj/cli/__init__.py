"""`tdrl-mj`: the command line, the top layer. Each subcommand is a module of this package
with a `register(subparsers)` function; this module wires them up and turns expected
failures (`errors.USER_ERRORS`: bad input, bad maps, priors or results directories) into one
line on stderr and exit status 2. Library code below raises ordinary exceptions and never
knows it is being run from here.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

from tdrl_mj.cli import bench, demo, maps, reproduce, run, train_priors, video
from tdrl_mj.cli.errors import USER_ERRORS, CliError, first_line

COMMANDS = (maps, bench, run, train_priors, video, demo, reproduce)
"""The subcommands, in the order `tdrl-mj --help` lists them."""

__all__ = ["COMMANDS", "CliError", "build_parser", "main"]


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="tdrl-mj", description="MuJoCo foraging testbed for hierarchical RL (TDRL).")
    subparsers = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for command in COMMANDS:
        command.register(subparsers)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        result = args.func(args)
    except USER_ERRORS as exc:
        print(f"tdrl-mj: error: {first_line(exc)}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("tdrl-mj: interrupted", file=sys.stderr)
        return 130
    return int(result or 0)
