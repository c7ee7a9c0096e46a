"""The five primitives shared by the grid model, the physics and the agents."""

from __future__ import annotations

import enum


class Action(enum.IntEnum):
    """Primitive actions in the order of `gymnasium.spaces.Discrete(5)`."""

    NORTH = 0
    EAST = 1
    SOUTH = 2
    WEST = 3
    GRAB = 4


MOVES: dict[Action, tuple[int, int]] = {
    Action.NORTH: (-1, 0),
    Action.EAST: (0, 1),
    Action.SOUTH: (1, 0),
    Action.WEST: (0, -1),
}
"""(drow, dcol) of each move; row 0 is north, so NORTH decreases the row."""

NUM_ACTIONS = len(Action)
