"""Throughput of the world layer: map generation per family and grid-model stepping.

`bench_world` is what ``tdrl-mj bench world`` (and ``make bench``) reports. Everything runs
single-threaded in this process, so the numbers are per core. Targets: at least 1,000
generated layouts per second for every family (generation, validation and start/gold
placement, i.e. one `generate` call), and at least 100,000 `GridWorld.step` per second.
"""

from __future__ import annotations

import time
from collections.abc import Callable

import numpy as np

from tdrl_mj.world.generate import FAMILIES, generate
from tdrl_mj.world.grid import GridWorld

BENCH_FAMILY = "M10"
"""The map the grid-model rows step on (the most structured family)."""
_STEP_BATCH = 10_000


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
    return rows


def print_bench_world(quick: bool = False) -> list[tuple[str, float, str]]:
    """Run `bench_world` (1 s per item, 0.2 s with `quick`) and print one aligned line per
    row; returns the rows."""
    rows = bench_world(0.2 if quick else 1.0)
    width = max(len(name) for name, _, _ in rows)
    for name, value, unit in rows:
        print(f"{name:<{width}}  {value:>12,.0f} {unit}")
    return rows


if __name__ == "__main__":
    print_bench_world()
