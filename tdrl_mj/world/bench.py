"""Throughput of the world layer: map generation per family and grid-model stepping.

`bench_world` is what ``tdrl-mj bench world`` (and ``make bench``) reports. Everything runs
single-threaded in this process, so the numbers are per core. Targets: at least 1,000
generated layouts per second for every family (generation, validation and start/gold
placement, i.e. one `generate` call), and at least 100,000 `GridWorld.step` per second.
It also times a big map's line of sight both ways, side by side: `cell_visibility` (the
grid's per-offset lookup) against `visibility_matrix` (Liang–Barsky over every wall), and
prints the ratio.
"""

from __future__ import annotations

import time
from collections.abc import Callable

import numpy as np

from tdrl_mj.world.generate import FAMILIES, generate
from tdrl_mj.world.geometry import cell_centers, cell_visibility, visibility_matrix
from tdrl_mj.world.grid import GridWorld
from tdrl_mj.world.subgoals import extract_subgoals

BENCH_FAMILY = "M10"
"""The map the grid-model rows step on (the most structured family)."""
_STEP_BATCH = 10_000
VISIBILITY_SIZE = 33
"""The side of the map the two line-of-sight paths are timed on (the size sweep's largest)."""


def _rate(work: Callable[[int], int], seconds: float) -> float:
    """Calls `work(i)` (which returns how many units it did) until `seconds` have passed."""
    done, i = 0, 0
    start = time.perf_counter()
    while True:
        done += work(i)
        i += 1
        elapsed = time.perf_counter() - start
        if elapsed >= seconds:
            return done / elapsed


def bench_world(seconds_per_item: float = 1.0) -> list[tuple[str, float, str]]:
    """Rows of (name, value, unit): layouts/s per family, then grid steps/s."""
    rows: list[tuple[str, float, str]] = []
    for name in FAMILIES:
        rate = _rate(lambda seed, name=name: (generate(name, seed), 1)[1], seconds_per_item)
        rows.append((f"generate {name}", rate, "layouts/s"))
    layout = generate(BENCH_FAMILY, 0)
    rows.append(("gridworld build", _rate(lambda _: (GridWorld(layout), 1)[1],
                                          seconds_per_item), "worlds/s"))
    actions = np.random.default_rng(0).integers(0, 5, size=_STEP_BATCH).tolist()
    world = GridWorld(layout)

    def steps(_: int) -> int:
        step = world.step
        for action in actions:
            step(action)
        return len(actions)

    def steps_with_features(_: int) -> int:
        step, features = world.step, world.features
        for action in actions:
            step(action)
            features()
        return len(actions)

    rows.append(("gridworld step", _rate(steps, seconds_per_item), "steps/s"))
    rows.append(("gridworld step + features", _rate(steps_with_features, seconds_per_item),
                 "steps/s"))
    rows.extend(_visibility_rows(seconds_per_item))
    return rows


def _visibility_rows(seconds_per_item: float) -> list[tuple[str, float, str]]:
    """Every free cell to every subgoal of a 33 x 33 M10 map, both paths, alternating
    (A B A B ...) so that machine noise hits both; the ratio of their best rates."""
    layout = generate(BENCH_FAMILY, 0, size=VISIBILITY_SIZE)
    rows, cells = layout.shape[0], layout.free_cells
    targets = [s.cell for s in extract_subgoals(layout)]
    points, target_points = cell_centers(cells, rows), cell_centers(targets, rows)
    paths = {"cell lookup": lambda: cell_visibility(layout.walls, cells, targets),
             "Liang–Barsky": lambda: visibility_matrix(layout.walls, points, target_points)}
    best = dict.fromkeys(paths, 0.0)
    for _ in range(3):
        for name, path in paths.items():
            best[name] = max(best[name], _rate(lambda _, path=path: (path(), 1)[1],
                                               seconds_per_item / 3))
    label = f"visibility {VISIBILITY_SIZE}x{VISIBILITY_SIZE}"
    return [*((f"{label}, {name}", rate, "maps/s") for name, rate in best.items()),
            (f"{label}, lookup speed-up", best["cell lookup"] / best["Liang–Barsky"], "x")]


def print_bench_world(quick: bool = False) -> list[tuple[str, float, str]]:
    """Run `bench_world` (1 s per item, 0.2 s with `quick`) and print one aligned line per
    row; returns the rows."""
    rows = bench_world(0.2 if quick else 1.0)
    width = max(len(name) for name, _, _ in rows)
    for name, value, unit in rows:
        number = f"{value:>12,.1f}" if value < 100 else f"{value:>12,.0f}"
        print(f"{name:<{width}}  {number} {unit}")
    return rows


if __name__ == "__main__":
    print_bench_world()
