"""The per-primitive sensing fast path agrees with its slow, obvious reference.

`PhysicsWorld` observes with `mj_kinematics` + one `mj_multiRay` (`SubgoalSensor.observe`)
and a plain-float feature assembly (`_FeatureTables`); `PhysicsWorld.reference_observation` is the
old path (`mj_forward` with the MJCF rangefinders, `SubgoalSensor.visible`, the grid model's
`feature_vector`). These tests hold the two together, and the controller's fast health check
together with its reference.
"""

import math

import mujoco
import numpy as np
import pytest

from tdrl_mj.envs.foraging import ForagingEnv
from tdrl_mj.sim.physics import SimulationError
from tdrl_mj.sim.sensors import _near_corner, _slab_1d
from tdrl_mj.sim.world import PhysicsWorld
from tdrl_mj.world.features import feature_vector
from tdrl_mj.world.generate import generate, named_layout
from tdrl_mj.world.geometry import GRAZE_TOLERANCE

MAPS = ["M1", "M4", "M6", "M10", "thesis_table1"]


def _world(name: str, **kwargs) -> PhysicsWorld:
    layout = named_layout(name) if name == "thesis_table1" else generate(name, 0)
    return PhysicsWorld(layout, **kwargs)


def _assert_same(world: PhysicsWorld, where) -> None:
    mask, features, scan = world.visible_mask(), world.features(), world.scan()
    ref_mask, ref_features, ref_scan = world.reference_observation()
    assert (mask == ref_mask).all(), (where, np.flatnonzero(mask != ref_mask))
    assert np.abs(features - ref_features).max() <= 1e-6, where
    assert np.abs(scan - ref_scan).max() <= 1e-6, where


@pytest.mark.parametrize("native", [True, False], ids=["compiled", "python"])
@pytest.mark.parametrize("name", MAPS)
def test_fast_observation_equals_reference_everywhere(name, native):
    """Every free cell, settled there by set_task and after a random primitive from it, on
    the compiled path (`tdrl_mj.sim.native`) and on the Python one."""
    world = _world(name, native=native)
    rng = np.random.default_rng(1)
    for cell in world.layout.free_cells:
        world.reset(cell)
        _assert_same(world, (name, cell))
        world.step(int(rng.integers(0, 5)))
        _assert_same(world, (name, cell, "after"))


@pytest.mark.parametrize("offset", [1e-4, 3e-3, 0.08])
def test_fast_visible_equals_reference_off_centre(offset):
    """Off-centre robots exercise the grazes: rays through lattice corners clip them. Both
    fast paths, Python (`observe`) and compiled (`NativeSensor.observe`, which runs its own
    `mj_kinematics`), against the reference."""
    world = _world("M10")
    physics, sensor, compiled = world.physics, world._sensor, world._native_sensor
    rng = np.random.default_rng(7)
    q = physics.ids.base_q
    for cell in world.layout.free_cells:
        world.reset(cell)
        physics.data.qpos[q:q + 2] += rng.uniform(-offset, offset, size=2)
        mujoco.mj_kinematics(physics.model, physics.data)
        want = sensor.visible(physics.data)
        fast, _ = sensor.observe(physics.data)
        assert (fast == want).all(), (cell, offset)
        if compiled is not None:
            assert (compiled.observe()[0] == want).all(), (cell, offset, "compiled")


def test_all_wall_chords_equal_following_the_ray():
    """`_clear_of_all_walls` (every box at once) equals the reference's wall-by-wall walk."""
    world = _world("M10")
    sensor, data = world._sensor, world.physics.data
    rng = np.random.default_rng(5)
    free = [world.physics.cell_center(c) for c in world.layout.free_cells]
    vecs, origins = [], []
    for _ in range(400):
        a, b = (free[i] for i in rng.choice(len(free), 2, replace=False))
        jitter = rng.choice([0.0, 1e-4, 1e-3])
        origins.append(np.array([a[0], a[1], 0.1]) + np.r_[rng.uniform(-jitter, jitter, 2), 0])
        vecs.append(np.array([b[0], b[1], 0.1]) - origins[-1])
    outcomes = set()
    for origin, vec in zip(origins, vecs, strict=True):
        fast = sensor._clear_of_all_walls(data, origin, float(vec[0]), float(vec[1]))
        assert fast == sensor._clear_ray_reference(data, origin, vec), (origin, vec)
        outcomes.add(fast)
    assert outcomes == {True, False}


def test_slab_follows_numpy_division():
    """`_slab_1d` gives what the numpy slab test gives, parallel rays included, and marks
    the one ambiguous case (a ray exactly along a face line) for the reference."""
    for lo, hi, delta in [(-0.3, 0.2, 0.5), (-0.3, 0.2, -0.5), (0.1, 0.4, 0.0),
                          (-0.4, -0.1, 0.0), (-0.1, 0.1, 0.0), (-0.1, 0.1, -0.0)]:
        with np.errstate(divide="ignore"):
            a, b = np.float64(lo) / np.float64(delta), np.float64(hi) / np.float64(delta)
        assert _slab_1d(lo, hi, delta) == (min(a, b), max(a, b)), (lo, hi, delta)
    assert _slab_1d(0.0, 0.5, 0.0)[0] is None
    assert _slab_1d(-0.5, 0.0, 0.0)[0] is None


def test_far_from_a_corner_means_blocked():
    """The lemma behind `_near_corner`: a hit that is not near a corner has a long chord."""
    world = _world("M10")
    sensor, data = world._sensor, world.physics.data
    rng = np.random.default_rng(11)
    free = [world.physics.cell_center(c) for c in world.layout.free_cells]
    skipped = 0
    for _ in range(300):
        a, b = (free[i] for i in rng.choice(len(free), 2, replace=False))
        origin = np.array([a[0], a[1], 0.1]) + np.r_[rng.uniform(-1e-3, 1e-3, 2), 0]
        vec = np.array([b[0], b[1], 0.1]) - origin
        geom = np.zeros(1, dtype=np.int32)
        d = mujoco.mj_ray(world.physics.model, data, origin, vec, sensor.geomgroup, 1, -1, geom)
        if not 0.0 <= d < 1.0:
            continue
        band = sensor._corner_band[int(geom[0])]
        near = _near_corner(*origin[:2].tolist(), *vec[:2].tolist(), d, band)
        if not near:
            skipped += 1
            chord = sensor._chords(origin, vec[None], geom)[0]
            assert chord > GRAZE_TOLERANCE * world.config.cell_size
    assert skipped > 0


def test_ring_rays_equal_the_rangefinders_while_grabbing():
    """The ring cast from the sensor site reads what the MJCF rangefinders read, also with
    the lift down, the fingers closed and the gold held (all inside the ring)."""
    world = _world("M4")
    gold = world.layout.gold
    world.reset(gold)
    outcome = world.step(4)  # GRAB
    assert outcome.grabbed
    _assert_same(world, "holding the gold")
    physics = world.physics
    physics.data.qpos[physics.ids.lift_q] = physics.config.lift_down  # lowered, mid-grab
    mujoco.mj_forward(physics.model, physics.data)
    world._invalidate()
    _assert_same(world, "lift down")


def test_observing_does_not_perturb_the_physics():
    def run(observe: bool) -> list[str]:
        world = _world("M6")
        hashes = []
        for a in np.random.default_rng(2).integers(0, 5, size=60):
            outcome = world.step(int(a))
            if observe:
                world.features(), world.scan()
            hashes.append(world.physics.state_hash())
            if outcome.grabbed:
                world.reset()
        return hashes

    assert run(True) == run(False)


def test_feature_tables_equal_feature_vector():
    """The plain-float assembly equals the shared reference for random positions and masks,
    bitwise (the same float64 operations, then one cast to float32)."""
    for split in (False, True):
        world = _world("M10", split_corners=split)
        points = world.subgoal_points()
        rng = np.random.default_rng(3)
        for _ in range(300):
            position = tuple(float(v) for v in rng.uniform(0, 17, size=2))
            mask = rng.random(len(world.subgoals)) < rng.uniform(0.0, 1.0)
            visible = [(s, (float(points[i, 0]), float(points[i, 1])))
                       for i, s in enumerate(world.subgoals) if mask[i]]
            want = feature_vector(position, visible, world.feature_layout, world._placeholder)
            got = world._tables.vector(position, mask)
            assert got.dtype == want.dtype and got.shape == want.shape
            assert np.array_equal(got, want), position


def test_fast_health_check_agrees_with_the_reference():
    world = _world("M1")
    physics = world.physics
    world.step(1)
    assert physics.is_healthy()
    physics._check_health_reference("healthy")  # does not raise
    physics.data.act[0] = math.inf
    assert not physics.is_healthy()
    with pytest.raises(SimulationError, match="non-finite act"):
        physics.check_health("inf act")
    world.reset()
    physics.data.warning[mujoco.mjtWarning.mjWARN_CONTACTFULL].number += 1
    assert not physics.is_healthy()
    with pytest.raises(SimulationError, match="mjWARN_CONTACTFULL"):
        physics.check_health("warned")
    world.reset()
    physics.data.act[0] = 1e308  # finite, but the sum overflows: the reference decides
    physics.data.act[1] = 1e308
    with np.errstate(over="ignore"):
        assert not physics.is_healthy()
        physics.check_health("huge but finite")  # does not raise
    world.reset()
    physics.data.qpos[0] = 1e308  # a base that far is finite but impossible (sim.health)
    physics.data.qpos[1] = 1e308
    with np.errstate(over="ignore"):
        assert not physics.is_healthy()
        with pytest.raises(SimulationError, match="outside the map"):
            physics.check_health("huge base position")


def test_fast_action_check_equals_contains():
    env = ForagingEnv("grid", family="M1")
    values = [0, 4, 5, -1, np.int64(2), np.int32(7), 2.0, "1", None, np.array(3), True]
    for value in values:
        assert env._valid_action(value) == env.action_space.contains(value), value


def test_bench_replay_limit_reproduces_the_primitives_bitwise() -> None:
    """`tdrl-mj bench sim`'s replayed-controls limit steps exactly the primitives' physics:
    the recorded batches replayed from the same start end in the same state (it raises
    otherwise), grabs and their resets included, and the controller's step function is
    put back afterwards."""
    import mujoco
    import numpy as np

    from tdrl_mj.sim import bench, primitives
    from tdrl_mj.sim.world import PhysicsWorld
    from tdrl_mj.world.actions import MOVES, Action
    from tdrl_mj.world.generate import generate

    layout = generate("M6", 0)
    gold = layout.gold
    start = next(layout.neighbours(gold))
    toward = next(a for a, (dr, dc) in MOVES.items()
                  if (start[0] + dr, start[1] + dc) == gold)
    world = PhysicsWorld(layout.with_task(start=start, gold=gold), native=False)
    # onto the gold, grab (a success, then a reset to the start), twice; then random moves
    plan = [toward, Action.GRAB] * 2 + list(np.random.default_rng(3).integers(0, 4, 30))
    rate, steps = bench._replayed_step_rate(world, np.array([int(a) for a in plan]))
    assert rate > 0 and steps > len(plan)
    assert primitives._mj_step is mujoco.mj_step


def test_a_mujoco_error_while_sensing_is_a_simulation_error(monkeypatch):
    """The Python sensing path reports a MuJoCo error as the compiled one does."""
    from tdrl_mj.sim import world as world_module

    world = _world("M1", native=False)

    def failing(*_):
        raise mujoco.FatalError("mj_kinematics: something broke\n  details")

    monkeypatch.setattr(world_module.mujoco, "mj_kinematics", failing)
    with pytest.raises(SimulationError, match=r"^MuJoCo error: mj_kinematics: something broke "
                                               r"details \(the data"):
        world.features()
