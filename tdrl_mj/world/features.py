"""The egocentric feature vector f(s) of thesis §3.4.1, §4.1, shared by the grid and the physics.

For each subgoal type, a fixed number of slots hold (distance, bearing) of the nearest
*visible* instances of that type, nearest first (ties by instance id). Empty slots hold the
placeholders (maximum distance, maximum angle) — the thesis's choice. The default layout is
the thesis's: gold 1, door 3, corner 5 → 18 inputs.

Distances are Euclidean, in cells; bearings are radians counter-clockwise from east (the
robot's heading is held fixed, so egocentric and map bearings coincide). Both backends call
`feature_vector` with their own notion of position and visibility, which is what makes their
features comparable.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np

from tdrl_mj.world.geometry import bearing
from tdrl_mj.world.subgoals import Subgoal, SubgoalType

PLACEHOLDER_ANGLE = math.pi


@dataclass(frozen=True)
class FeatureLayout:
    """Which subgoal types fill the vector, and how many slots each gets."""

    slots: tuple[tuple[SubgoalType, int], ...] = (
        (SubgoalType.GOLD, 1), (SubgoalType.DOOR, 3), (SubgoalType.CORNER, 5))

    @classmethod
    def split(cls) -> FeatureLayout:
        """The split-corner variant (thesis §4.3.2): convex and concave get their own slots."""
        return cls(slots=((SubgoalType.GOLD, 1), (SubgoalType.DOOR, 3),
                          (SubgoalType.CONVEX_CORNER, 3), (SubgoalType.CONCAVE_CORNER, 3)))

    @classmethod
    def for_corners(cls, split_corners: bool) -> FeatureLayout:
        """The default layout for unsplit corners, or `split` for convex/concave ones."""
        return cls.split() if split_corners else cls()

    @property
    def size(self) -> int:
        return 2 * sum(n for _, n in self.slots)

    @property
    def types(self) -> tuple[SubgoalType, ...]:
        return tuple(t for t, _ in self.slots)

    def describe(self) -> dict:
        """A JSON-able description, stored with priors so they refuse another layout."""
        return {"slots": [[t.value, n] for t, n in self.slots], "size": self.size,
                "encoding": "distance_cells,bearing_rad"}


def max_distance(shape: tuple[int, int]) -> float:
    """Placeholder distance: the map's diagonal, longer than any real distance."""
    return float(math.hypot(*shape))


def instance_feature(position: tuple[float, float], target: tuple[float, float]
                     ) -> tuple[float, float]:
    """(distance, bearing) of a target point seen from `position`: f_g(s)."""
    dx, dy = target[0] - position[0], target[1] - position[1]
    return math.hypot(dx, dy), bearing(dx, dy)


def feature_vector(position: tuple[float, float],
                   visible: Iterable[tuple[Subgoal, tuple[float, float]]],
                   layout: FeatureLayout, placeholder_distance: float) -> np.ndarray:
    """f(s) from the robot's position and the visible instances with their points."""
    by_type: dict[SubgoalType, list[tuple[float, int, float]]] = {t: [] for t in layout.types}
    for subgoal, point in visible:
        if subgoal.kind in by_type:
            dist, angle = instance_feature(position, point)
            by_type[subgoal.kind].append((dist, subgoal.id, angle))
    out = np.empty(layout.size, dtype=np.float32)
    i = 0
    for kind, count in layout.slots:
        entries = sorted(by_type[kind])[:count]
        for k in range(count):
            if k < len(entries):
                out[i], out[i + 1] = entries[k][0], entries[k][2]
            else:
                out[i], out[i + 1] = placeholder_distance, PLACEHOLDER_ANGLE
            i += 2
    return out
