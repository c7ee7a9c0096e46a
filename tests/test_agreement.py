"""Physics agrees with the exact grid model: every map family, every free cell, every primitive.

This is what lets a user trust both backends: the grid is the reference, the physics decides
its own outcomes (contacts stop the base, fingers lift the gold), and they must coincide.
"""

import numpy as np
import pytest

from tdrl_mj.sim.world import PhysicsWorld
from tdrl_mj.world.actions import Action
from tdrl_mj.world.generate import FAMILIES, generate, named_layout
from tdrl_mj.world.grid import GridWorld

MAPS = [*(f"{f}" for f in FAMILIES), "thesis_table1"]


def _layout(name):
    return named_layout(name) if name == "thesis_table1" else generate(name, 0)


@pytest.mark.parametrize("name", MAPS)
def test_physics_equals_grid_everywhere(name):
    layout = _layout(name)
    grid, physics = GridWorld(layout), PhysicsWorld(layout)
    mismatches = []
    for cell in layout.free_cells:
        for action in Action:
            grid.reset(cell)
            physics.reset(cell)
            want, got = grid.step(action), physics.step(action)
            if (got.cell, got.blocked, got.grabbed) != (want.cell, want.blocked, want.grabbed):
                mismatches.append((cell, action.name, got, want))
            if action is Action.GRAB:
                assert got.grabbed == (cell == layout.gold), (cell, got)
        physics.reset(cell)
        seen_p = {s.id for s in physics.visible_subgoals()}
        seen_g = {s.id for s in grid.visible_subgoals(cell)}
        assert seen_p == seen_g, (name, cell, seen_p ^ seen_g)
        assert np.abs(physics.features() - grid.features(cell)).max() < 0.05, (name, cell)
        assert np.abs(physics.scan() - grid.scan(cell)).max() < 0.05, (name, cell)
    assert not mismatches, mismatches[:5]
