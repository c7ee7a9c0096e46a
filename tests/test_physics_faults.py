"""Faults and bad input on the physics backend: clear errors, never NaN."""

import numpy as np
import pytest

from tdrl_mj.sim.mjcf import SimConfig
from tdrl_mj.sim.physics import SimulationError
from tdrl_mj.sim.world import PhysicsWorld
from tdrl_mj.world.generate import FAMILIES, generate


def test_ten_thousand_random_primitives_over_twenty_worlds():
    rng = np.random.default_rng(0)
    families = sorted(FAMILIES)
    for k in range(20):
        layout = generate(families[k % len(families)], 100 + k)
        world = PhysicsWorld(layout)
        world.reset()
        warnings_before = world.physics.data.warning.number.copy()
        for _ in range(500):
            outcome = world.step(int(rng.integers(0, 5)))
            if outcome.grabbed:
                world.reset()
        data = world.physics.data
        assert np.isfinite(data.qpos).all() and np.isfinite(data.qvel).all()
        assert (data.warning.number == warnings_before).all(), layout.label
        assert np.isfinite(world.features()).all()


def test_unstable_world_names_layout_task_and_primitive():
    world = PhysicsWorld(generate("M2", 3))
    world.reset()
    world.physics.data.qvel[0] = np.nan
    with pytest.raises(SimulationError) as info:
        world.step(1)
    message = str(info.value)
    assert "M2/seed3" in message and "EAST" in message and "gold=" in message


def test_cell_too_small_for_the_robot():
    with pytest.raises(ValueError, match=r"too small for the 0\.34 m robot"):
        SimConfig(cell_size=0.3)


def test_action_outside_the_space():
    world = PhysicsWorld(generate("M1", 0))
    world.reset()
    with pytest.raises(ValueError, match="outside Discrete"):
        world.step(7)


def test_noise_needs_an_explicit_generator():
    with pytest.raises(ValueError, match="explicit numpy Generator"):
        PhysicsWorld(generate("M1", 0), sensor_noise_std=0.01)
    noisy = PhysicsWorld(generate("M1", 0), sensor_noise_std=0.01,
                         rng=np.random.default_rng(0))
    noisy.reset()
    clean = PhysicsWorld(generate("M1", 0))
    clean.reset()
    diff = noisy.features() - clean.features()
    diff[1::2] = (diff[1::2] + np.pi) % (2 * np.pi) - np.pi  # bearings wrap at ±pi
    assert np.abs(diff).max() > 0 and np.abs(diff).max() < 0.1


def test_vectorised_chords_equal_the_slab_reference():
    """`SubgoalSensor._chords` (numpy over all hit rays) equals the per-ray `_slab`."""
    import math

    world = PhysicsWorld(generate("M10", 0))
    sensor = world._sensor
    walls = np.flatnonzero(~np.isnan(sensor._wall_lo[:, 0]))
    rng = np.random.default_rng(3)
    origin = np.array([4.1, 3.7, 0.1])
    vecs = np.zeros((200, 3))
    vecs[:, :2] = rng.uniform(-4.0, 4.0, size=(200, 2))
    vecs[:5, 1] = 0.0  # axis-parallel rays exercise the flat-slab branch
    geoms = rng.choice(walls, size=200)
    fast = sensor._chords(origin, vecs, geoms)
    for k in range(200):
        t_in, t_out = sensor._slab(origin, vecs[k], int(geoms[k]))
        slow = max(0.0, t_out - t_in) * math.hypot(vecs[k, 0], vecs[k, 1])
        assert fast[k] == pytest.approx(slow, abs=1e-12), k
    assert (fast > 0).any() and (fast == 0).any()
