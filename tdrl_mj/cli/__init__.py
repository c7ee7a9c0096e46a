"""`tdrl-mj`: the command line, the top layer. Each subcommand is a module of this package
with a `register(subparsers)` function; this module wires them up and turns expected
failures (`errors.USER_ERRORS`: bad input, bad maps, priors or results directories) into one
line on stderr and exit status 2. Library code below raises ordinary exceptions and never
knows it is being run from here.

Only the subcommand asked for is imported (all of them for ``--help``): `reproduce` pulls in
matplotlib, and `tdrl-mj map show` should not wait seconds for it.
"""

from __future__ import annotations

import argparse
import errno
import importlib
import sys
from collections.abc import Sequence
from typing import NoReturn

from tdrl_mj.cli.errors import USER_ERRORS, CliError, first_line

COMMANDS: dict[str, str] = {
    "map": "tdrl_mj.cli.maps",
    "bench": "tdrl_mj.cli.bench",
    "run": "tdrl_mj.cli.run",
    "train-priors": "tdrl_mj.cli.train_priors",
    "train-sb3": "tdrl_mj.cli.train_sb3",
    "video": "tdrl_mj.cli.video",
    "demo": "tdrl_mj.cli.demo",
    "reproduce": "tdrl_mj.cli.reproduce",
}
"""Subcommand → the module of this package that registers and runs it, in `--help` order."""

USER_ERRNOS = frozenset({errno.EACCES, errno.EPERM, errno.EROFS, errno.ENOSPC, errno.EDQUOT,
                         errno.ENOTDIR, errno.EISDIR, errno.EEXIST})
"""Failures of the filesystem the user chose (permissions, read-only, full, a file where a
folder goes) that only show up mid-run despite the up-front path checks: one line, exit 2."""

__all__ = ["COMMANDS", "CliError", "build_parser", "main"]


class OneLineParser(argparse.ArgumentParser):
    """argparse's own usage errors as one line too (not the usage block), exit status 2,
    like every other bad input; `--help` still prints the usage in full."""

    def error(self, message: str) -> NoReturn:
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def build_parser(commands: Sequence[str] | None = None) -> argparse.ArgumentParser:
    """The parser with `commands` (default: every subcommand) registered."""
    parser = OneLineParser(
        prog="tdrl-mj", description="MuJoCo foraging testbed for hierarchical RL (TDRL).")
    subparsers = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for name in commands or COMMANDS:
        importlib.import_module(COMMANDS[name]).register(subparsers)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    chosen = next((a for a in argv if not a.startswith("-")), None)
    parser = build_parser([chosen] if chosen in COMMANDS else None)
    args = parser.parse_args(argv)
    try:
        result = args.func(args)
    except USER_ERRORS as exc:
        print(f"tdrl-mj: error: {first_line(exc)}", file=sys.stderr)
        return 2
    except OSError as exc:
        if exc.errno not in USER_ERRNOS:
            raise
        print(f"tdrl-mj: error: cannot write {exc.filename or 'an output'}: {exc.strerror} "
              "(check the path, its permissions and free space)", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("tdrl-mj: interrupted", file=sys.stderr)
        return 130
    return int(result or 0)
