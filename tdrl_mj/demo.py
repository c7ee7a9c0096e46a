"""`tdrl-mj demo`: the main job on an embedded default, as `make demo` runs it.

Today it shows a generated world of a held-out family with its subgoals and, when the
physics layer is available, runs a few primitives of real MuJoCo physics on it.
"""

from __future__ import annotations

import argparse


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser("demo", help="show a generated world (the make demo job)")
    parser.add_argument("--family", default="M9")
    parser.add_argument("--seed", type=int, default=0)
    parser.set_defaults(func=run_demo)


def run_demo(args: argparse.Namespace) -> int:
    from tdrl_mj.world.cli_map import describe, resolve_layout

    layout = resolve_layout(args.family, seed=args.seed)
    print(describe(layout))
    return 0
