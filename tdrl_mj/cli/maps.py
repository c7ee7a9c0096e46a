"""`tdrl-mj map show FAMILY --seed N` and `tdrl-mj map check FILE`.

`map check` accepts exactly what `run --maps`, `video --map` and ``layout=PATH`` accept:
the start and gold may be left out (placed per seed, `world.mapfiles`)."""

from __future__ import annotations

import argparse

from tdrl_mj.cli import validate
from tdrl_mj.cli.errors import CliError
from tdrl_mj.world.describe import describe
from tdrl_mj.world.generate import DEFAULT_SIZE, FAMILIES, NAMED_LAYOUTS, generate, named_layout
from tdrl_mj.world.layout import Layout
from tdrl_mj.world.subgoals import extract_subgoals


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the `map` subcommand and its two actions."""
    parser = subparsers.add_parser("map", help="show or check world maps")
    sub = parser.add_subparsers(dest="map_command", required=True, metavar="ACTION")
    show = sub.add_parser("show", help="print a generated or named layout with subgoals marked")
    show.add_argument("family", help="M1..M10 or a named layout (thesis_table1)")
    show.add_argument("--seed", default="0", help="map seed (default: 0)")
    show.add_argument("--size", default=str(DEFAULT_SIZE),
                      help=f"map side in cells (default: {DEFAULT_SIZE})")
    show.add_argument("--transposed", action="store_true", help="swap start and gold")
    show.add_argument("--split", action="store_true", help="mark convex/concave corners apart")
    show.set_defaults(func=_show)
    check = sub.add_parser("check", help="validate a map file (exit 2 with line:col on error); "
                                         "its start and gold may be left out (docs/MAPS.md)")
    check.add_argument("file")
    check.set_defaults(func=_check)


def resolve_layout(name: str, *, seed: int, size: int = DEFAULT_SIZE,
                   transposed: bool = False) -> Layout:
    """A family name (generated with `seed`) or a named layout."""
    if name in NAMED_LAYOUTS:
        return named_layout(name, seed=seed, transposed=transposed)
    if name in FAMILIES:
        return generate(name, seed, size=size, transposed=transposed)
    raise CliError(f"unknown map {name!r} (use one of {', '.join([*FAMILIES, *NAMED_LAYOUTS])})")


def _show(args: argparse.Namespace) -> int:
    layout = resolve_layout(args.family, seed=validate.seed(args.seed),
                            size=validate.map_size(args.size),
                            transposed=args.transposed)
    print(describe(layout, split=args.split))
    return 0


def _check(args: argparse.Namespace) -> int:
    source = validate.map_source(args.file)
    layout, placement = source.task(0)
    parsed = source.parsed
    how = {"gold": "file" if parsed.gold is not None else placement.rule,
           "start": "file" if parsed.start is not None else placement.rule}
    seed = "" if placement.rule == "file" else ", placed for seed 0"
    print(f"{args.file}: ok ({layout.shape[0]}x{layout.shape[1]}, tasks {source.name}-s*, "
          f"gold {layout.gold} ({how['gold']}), start {layout.start} ({how['start']}){seed}, "
          f"{len(extract_subgoals(layout))} subgoals)")
    return 0
