"""A layout as text: the ASCII map with subgoals marked and a few facts (`tdrl-mj map show`,
the demo's first task)."""

from __future__ import annotations

from tdrl_mj.world.layout import Layout, format_layout
from tdrl_mj.world.paths import diameter, optimal_primitives
from tdrl_mj.world.subgoals import SubgoalType, extract_subgoals, rooms

MARKS = {SubgoalType.DOOR: "D", SubgoalType.CORNER: "c", SubgoalType.CONVEX_CORNER: "x",
         SubgoalType.CONCAVE_CORNER: "v"}
LEGEND = "# wall  . free  S start  G gold  D door  c corner (x convex / v concave with --split)"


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
