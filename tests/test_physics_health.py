"""Impossible states raise `SimulationError` naming layout, task, primitive and the cell the
primitive started from, on the compiled and the Python path (`tdrl_mj.sim.health`)."""

import shutil

import numpy as np
import pytest

from tdrl_mj.sim import primitives
from tdrl_mj.sim.health import SPEED_MARGIN
from tdrl_mj.sim.physics import SimulationError
from tdrl_mj.sim.world import PhysicsWorld
from tdrl_mj.world.actions import Action
from tdrl_mj.world.generate import generate

HAVE_CC = shutil.which("cc") is not None or shutil.which("gcc") is not None
PATHS = [pytest.param(True, id="compiled", marks=pytest.mark.skipif(
    not HAVE_CC, reason="no C compiler")), pytest.param(False, id="python")]


def _world(native: bool) -> PhysicsWorld:
    world = PhysicsWorld(generate("M2", 3), native=native)
    world.reset()
    assert (world.physics.native is not None) == native
    world.step(int(Action.GRAB))  # not at the gold: a failed grab, the base stays
    return world


def _wall_centre(world: PhysicsWorld) -> tuple[float, float]:
    layout = world.layout
    rows, cols = layout.shape
    wall = next((r, c) for r in range(1, rows - 1) for c in range(1, cols - 1)
                if not layout.is_free((r, c)))
    return world.physics.cell_center(wall)


def _corrupt(kind: str, world: PhysicsWorld) -> None:
    """Write the fault `kind` into the state (after a primitive's physics)."""
    d, ids = world.physics.data, world.physics.ids
    if kind == "base too fast":
        d.qvel[ids.base_v] = 1.01 * world.physics.bounds.joint_speeds[0][1]
    elif kind == "base in a wall":
        d.qpos[ids.base_q:ids.base_q + 2] = _wall_centre(world)
    elif kind == "base outside the map":
        d.qpos[ids.base_q:ids.base_q + 2] = (-3.0, 200.0)
    elif kind == "gold flung":
        d.qpos[ids.gold_q] = 13_000.0
    elif kind == "gold too fast":
        d.qvel[ids.gold_v + 2] = -2 * world.physics.bounds.gold_speed
    elif kind == "gold spun":
        d.qvel[ids.gold_v + 4] = 1.01 * world.physics.bounds.gold_spin


AFTER = {"base too fast": "joint speed", "base in a wall": "inside wall cell",
         "base outside the map": "outside the map", "gold flung": "outside the arena",
         "gold too fast": "gold speed", "gold spun": "gold spin"}


def _assert_names(exc: pytest.ExceptionInfo, world: PhysicsWorld, action: Action,
                  start: tuple[int, int], what: str) -> None:
    message = str(exc.value)
    assert "M2/seed3" in message and f"gold={world.layout.gold}" in message, message
    assert f"primitive {action.name}" in message and f"from {start}" in message, message
    assert what in message, message


@pytest.mark.parametrize("native", PATHS)
@pytest.mark.parametrize("kind", sorted(AFTER))
@pytest.mark.parametrize("action", [Action.EAST, Action.GRAB])
def test_impossible_state_after_a_primitive(kind, action, native, monkeypatch):
    """The fault is written after the primitive's own physics (compiled or Python): the
    check after the call catches it and names the start cell."""
    world = _world(native)
    start = world.cell
    real = {"move": primitives._execute_move, "grab": primitives._execute_grab}

    def move(*args, **kwargs):
        out = real["move"](*args, **kwargs)
        _corrupt(kind, world)
        return out

    def grab(*args, **kwargs):
        out = real["grab"](*args, **kwargs)
        _corrupt(kind, world)
        return out

    monkeypatch.setattr(primitives, "_execute_move", move)
    monkeypatch.setattr(primitives, "_execute_grab", grab)
    with pytest.raises(SimulationError) as exc:
        world.step(int(action))
    _assert_names(exc, world, action, start, AFTER[kind])


@pytest.mark.parametrize("native", PATHS)
def test_nan_base_position_is_a_simulation_error(native):
    """Not `cell_of_xy`'s ValueError: the start cell is the world's last settled one."""
    world = _world(native)
    start = world.cell
    world.physics.data.qpos[world.physics.ids.base_q] = np.nan
    with pytest.raises(SimulationError) as exc:
        world.step(int(Action.NORTH))
    _assert_names(exc, world, Action.NORTH, start, "non-finite base position")


@pytest.mark.parametrize("native", PATHS)
def test_nan_caught_by_mujoco_reset_names_the_start_cell(native):
    """MuJoCo resets the data after a bad qvel (the base jumps to the origin); the warning
    is the fault named, at the cell the primitive started from, not the origin's."""
    world = _world(native)
    start = world.cell
    world.physics.data.qvel[world.physics.ids.base_v] = np.nan
    with pytest.raises(SimulationError) as exc:
        world.step(int(Action.EAST))
    _assert_names(exc, world, Action.EAST, start, "mjWARN_BADQVEL")


@pytest.mark.parametrize("native", PATHS)
def test_base_teleported_into_a_wall(native):
    """A state write that puts the base in a wall: no primitive starts from there."""
    world = _world(native)
    d, ids = world.physics.data, world.physics.ids
    x, y = _wall_centre(world)
    d.qpos[ids.base_q:ids.base_q + 2] = (x, y)
    wall = world.physics.nearest_cell(x, y)
    with pytest.raises(SimulationError) as exc:
        world.step(int(Action.SOUTH))
    _assert_names(exc, world, Action.SOUTH, wall, "not in a free cell")


@pytest.mark.parametrize("native", PATHS)
@pytest.mark.parametrize("speed", [50.0, 200.0])
def test_base_shot_across_the_map(speed, native):
    """The tester's case: a base launched at 50 or 200 m/s ended in a border wall or outside
    the map and ran on; now the primitive it happened in raises (the physics decides what
    the fault is), naming where it started."""
    world = _world(native)
    start = world.cell
    world.physics.data.qvel[world.physics.ids.base_v] = speed
    with pytest.raises(SimulationError) as exc:
        world.step(int(Action.EAST))
    _assert_names(exc, world, Action.EAST, start, "")


def test_fast_bounds_equal_the_reference():
    """`StateBounds.holds` (plain floats, per primitive) says healthy exactly when
    `StateBounds.violation` (numpy, names the fault) finds nothing."""
    world = PhysicsWorld(generate("M6", 0), native=False)
    world.reset()
    physics, rng = world.physics, np.random.default_rng(5)
    bounds, d = physics.bounds, physics.data
    base = d.qpos.copy(), d.qvel.copy()
    rows, cols, s = bounds.rows, bounds.cols, bounds.cell_size
    verdicts = set()
    for _ in range(3000):
        qpos, qvel = base[0].copy(), base[1].copy()
        qpos[bounds.base_q:bounds.base_q + 2] = rng.uniform(-0.5, [cols * s + 0.5,
                                                                   rows * s + 0.5])
        qpos[bounds.gold_q:bounds.gold_q + 3] += rng.normal(0, [2.0, 2.0, 0.3])
        qvel[:] = rng.normal(0, 1.5 * SPEED_MARGIN, qvel.shape)
        qvel[bounds.gold_v + 3:bounds.gold_v + 6] *= rng.choice([1.0, 200.0])
        fast = bounds.holds(qpos.tolist(), qvel.tolist())
        assert fast == (bounds.violation(qpos, qvel) is None)
        verdicts.add(fast)
    assert verdicts == {True, False}


def test_healthy_runs_stay_far_inside_the_speed_bounds():
    """The margin is wide: settled primitives end orders of magnitude below the bounds."""
    world = PhysicsWorld(generate("M4", 1), native=False)
    world.reset()
    rng = np.random.default_rng(2)
    bounds = world.physics.bounds
    for a in rng.integers(0, 5, size=200):
        if world.step(int(a)).grabbed:
            world.reset()
        qvel = world.physics.data.qvel
        for adr, limit in bounds.joint_speeds:
            assert abs(qvel[adr]) < 0.1 * limit
