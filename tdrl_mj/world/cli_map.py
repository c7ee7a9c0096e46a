"""`tdrl-mj map show FAMILY --seed N` and `tdrl-mj map check FILE`."""

from __future__ import annotations

import argparse

from tdrl_mj.world.layout import Layout, format_layout, load_layout
from tdrl_mj.world.paths import diameter, optimal_primitives
from tdrl_mj.world.subgoals import SubgoalType, extract_subgoals, rooms

MARKS = {SubgoalType.DOOR: "D", SubgoalType.CORNER: "c", SubgoalType.CONVEX_CORNER: "x",
         SubgoalType.CONCAVE_CORNER: "v"}
LEGEND = "# wall  . free  S start  G gold  D door  c corner (x convex / v concave with --split)"


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser("map", help="show or check world maps")
    sub = parser.add_subparsers(dest="map_command", required=True, metavar="ACTION")
    show = sub.add_parser("show", help="print a generated or named layout with subgoals marked")
    show.add_argument("family", help="M1..M10 or a named layout (thesis_table1)")
    show.add_argument("--seed", type=int, default=0)
    show.add_argument("--size", type=int, default=17)
    show.add_argument("--transposed", action="store_true", help="swap start and gold")
    show.add_argument("--split", action="store_true", help="mark convex/concave corners apart")
    show.set_defaults(func=_show)
    check = sub.add_parser("check", help="validate a map file (exit 2 with line:col on error)")
    check.add_argument("file")
    check.set_defaults(func=_check)


def resolve_layout(name: str, *, seed: int, size: int = 17, transposed: bool = False) -> Layout:
    """A family name (generated with `seed`) or a named layout."""
    from tdrl_mj.world.generate import FAMILIES, NAMED_LAYOUTS, generate, named_layout

    if name in NAMED_LAYOUTS:
        return named_layout(name, seed=seed, transposed=transposed)
    if name in FAMILIES:
        return generate(name, seed, size=size, transposed=transposed)
    from tdrl_mj.cli import CliError

    raise CliError(f"unknown map {name!r} (use one of {', '.join([*FAMILIES, *NAMED_LAYOUTS])})")


def describe(layout: Layout, *, split: bool = False) -> str:
    """The ASCII map with subgoals marked, then a few facts about it."""
    subgoals = extract_subgoals(layout, split_corners=split)
    marks = {s.cell: MARKS[s.kind] for s in subgoals if s.kind in MARKS}
    counts: dict[str, int] = {}
    for s in subgoals:
        counts[s.kind.value] = counts.get(s.kind.value, 0) + 1
    facts = [f"layout {layout.label}  {layout.shape[0]}x{layout.shape[1]}  "
             f"rooms {len(set(rooms(layout).values()))}  diameter {diameter(layout)}",
             "subgoals " + ", ".join(f"{k} {v}" for k, v in sorted(counts.items()))]
    if layout.start is not None:
        facts.append(f"start {layout.start}  gold {layout.gold}  "
                     f"optimal primitives {optimal_primitives(layout)} (moves + grab)")
    return format_layout(layout, marks=marks) + "\n".join(facts) + "\n" + LEGEND


def _show(args: argparse.Namespace) -> int:
    layout = resolve_layout(args.family, seed=args.seed, size=args.size,
                            transposed=args.transposed)
    print(describe(layout, split=args.split))
    return 0


def _check(args: argparse.Namespace) -> int:
    layout = load_layout(args.file)
    print(f"{args.file}: ok ({layout.shape[0]}x{layout.shape[1]}, gold {layout.gold}, "
          f"start {layout.start}, {len(extract_subgoals(layout))} subgoals)")
    return 0
