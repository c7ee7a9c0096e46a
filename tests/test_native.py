"""The compiled fast path (`tdrl_mj.sim.native`) is its Python reference, bitwise.

The C port of the primitives' controllers and of the ray sensing must make the same
`mj_step` batches with the same ctrl writes and the same comparisons as the Python code in
`tdrl_mj.sim.primitives` / `tdrl_mj.sim.sensors`, so the two paths end every primitive in the
same state (hash of qpos, qvel, act, warm-start and time), with the same outcome and the same
observation. These tests need a C compiler (gcc/cc); without one they skip, saying so, and
everything runs on the Python path.
"""

import shutil

import numpy as np
import pytest

from tdrl_mj.sim import native
from tdrl_mj.sim.physics import Physics
from tdrl_mj.sim.world import PhysicsWorld
from tdrl_mj.world.generate import generate, named_layout

pytestmark = pytest.mark.skipif(shutil.which("cc") is None and shutil.which("gcc") is None,
                                reason="no C compiler: the compiled fast path is not built")


def _pair(name: str) -> tuple[PhysicsWorld, PhysicsWorld]:
    layout = named_layout(name) if name == "thesis_table1" else generate(name, 0)
    return PhysicsWorld(layout, native=True), PhysicsWorld(layout, native=False)


@pytest.mark.parametrize("name", ["M1", "M4", "M7", "M10", "thesis_table1"])
def test_compiled_primitives_equal_the_python_reference_bitwise(name):
    """Random primitives with grabs everywhere (blocked moves, failed and successful grabs):
    every outcome, state hash, visible set, feature vector and scan is equal."""
    compiled, reference = _pair(name)
    assert compiled.physics.native is not None and reference.physics.native is None
    rng = np.random.default_rng(11)
    seen = {"blocked": 0, "grabbed": 0, "failed grab": 0}
    gold = compiled.layout.gold
    for k in range(400):
        if k % 50 == 0:  # now and then start next to the gold so that grabs succeed
            start = next(compiled.layout.neighbours(gold))
            compiled.reset(start), reference.reset(start)
        action = int(rng.integers(0, 5))
        got, want = compiled.step(action), reference.step(action)
        assert got == want, (name, k)
        assert compiled.physics.state_hash() == reference.physics.state_hash(), (name, k)
        assert (compiled.visible_mask() == reference.visible_mask()).all(), (name, k)
        assert np.array_equal(compiled.features(), reference.features()), (name, k)
        assert np.array_equal(compiled.scan(), reference.scan()), (name, k)
        seen["blocked"] += got.blocked
        seen["grabbed"] += got.grabbed
        seen["failed grab"] += action == 4 and not got.grabbed
        if got.grabbed:
            compiled.reset(), reference.reset()
    assert all(seen.values()), seen


def test_switch_off_gives_the_python_path(monkeypatch):
    monkeypatch.setenv(native.ENV_SWITCH, "0")
    assert native.library() is None
    assert Physics(generate("M1", 0)).native is None
    assert Physics(generate("M1", 0), native=True).native is not None  # asked for explicitly
    monkeypatch.setenv(native.ENV_SWITCH, "maybe")
    with pytest.raises(ValueError, match="TDRL_MJ_NATIVE='maybe'"):
        native.mode()


def test_failed_build_warns_and_falls_back_or_raises_when_required(monkeypatch, tmp_path):
    monkeypatch.setenv("TDRL_MJ_CACHE_DIR", str(tmp_path))  # nothing cached there
    monkeypatch.setenv("CC", str(tmp_path / "no-such-compiler"))
    monkeypatch.setattr(native, "_failed", [])
    monkeypatch.setattr(native, "_loaded", [])
    monkeypatch.setenv(native.ENV_SWITCH, "1")
    with pytest.raises(native.NativeBuildError, match="TDRL_MJ_NATIVE=0"):
        native.library()
    monkeypatch.delenv(native.ENV_SWITCH)
    with pytest.warns(RuntimeWarning, match="using the Python controller"):
        assert native.library() is None
    assert Physics(generate("M1", 0)).native is None


def test_build_is_cached_by_mujoco_version_and_source(monkeypatch, tmp_path):
    monkeypatch.setenv("TDRL_MJ_CACHE_DIR", str(tmp_path))
    path = native.build()
    assert path.parent == tmp_path and path.exists()
    assert native.mujoco.__version__ in path.name
    stamp = path.stat().st_mtime_ns
    assert native.build() == path and path.stat().st_mtime_ns == stamp  # not rebuilt
    assert list(tmp_path.iterdir()) == [path]  # no temporary left behind


def test_compiled_graze_rule_equals_the_python_one():
    """The C `clear_of_all_walls` against `SubgoalSensor._clear_of_all_walls` on random
    segments between cell centres, jittered, and on segments laid exactly along wall face
    lines, which C leaves to the reference (2) exactly where the Python slab test does."""
    world, _ = _pair("M10")
    sensor, fast, data = world._sensor, world._native_sensor, world.physics.data
    rng = np.random.default_rng(4)
    free = [world.physics.cell_center(c) for c in world.layout.free_cells]
    segments = []
    for _ in range(300):
        a, b = (free[i] for i in rng.choice(len(free), 2, replace=False))
        jitter = rng.uniform(-1e-3, 1e-3, 2) * rng.choice([0.0, 1.0])
        segments.append(((a[0] + jitter[0], a[1] + jitter[1]), (b[0] - a[0], b[1] - a[1])))
    for lo_x, lo_y, hi_x, hi_y in sensor._wall_boxes[:8]:  # along face lines
        segments.append(((lo_x, lo_y - 0.7), (0.0, hi_y - lo_y + 1.4)))
        segments.append(((lo_x - 0.7, hi_y), (hi_x - lo_x + 1.4, 0.0)))
    sensor._clear_ray_reference = lambda *_: 2  # mark where Python hands over
    outcomes = set()
    for origin, vec in segments:
        got = fast.clear_of_all_walls(origin, vec)
        want = sensor._clear_of_all_walls(data, np.array([*origin, 0.1]), *vec)
        assert got == int(want), (origin, vec)
        outcomes.add(got)
    assert outcomes == {0, 1, 2}


def test_an_undecided_ray_is_walked_by_the_reference():
    """Where C hands a ray over (2), `NativeSensor.observe` asks `_clear_ray_reference`.
    (Cell-centre targets never run along a face line, so C is made to hand one over.)"""
    world, _ = _pair("M10")
    fast, sensor = world._native_sensor, world._sensor
    real = fast._observe

    def hand_over_every_blocked_ray(*args):
        real(*args)
        blocked = fast._visible == 0
        fast._visible[blocked] = 2
        return int(blocked.sum())

    fast._observe = hand_over_every_blocked_ray
    calls = []
    walk = sensor._clear_ray_reference
    sensor._clear_ray_reference = lambda *a: calls.append(1) or walk(*a)
    for cell in world.layout.free_cells[:40]:
        world.reset(cell)
        mask = world.visible_mask()
        assert (mask == sensor.visible(world.physics.data)).all(), cell
    assert calls


def test_a_binding_failure_falls_back_like_a_build_failure(monkeypatch):
    """A mujoco whose objects lack what the binding reads (say a raw pointer attribute)
    gives the Python path with a warning, or an error when the compiled path is required."""
    def no_pointer(*_):
        raise AttributeError("'MjModel' object has no attribute '_address'")

    monkeypatch.setattr(native, "NativeController", no_pointer)
    monkeypatch.setattr(native, "_failed", [])
    monkeypatch.delenv(native.ENV_SWITCH, raising=False)
    with pytest.warns(RuntimeWarning, match="_address"):
        assert Physics(generate("M1", 0)).native is None
    with pytest.raises(native.NativeBuildError, match="TDRL_MJ_NATIVE=0"):
        Physics(generate("M1", 0), native=True)


@pytest.mark.parametrize("compiled", [True, False], ids=["compiled", "python"])
def test_a_mujoco_error_is_a_simulation_error_on_either_path(compiled):
    """An mju_error inside a step (here: an arena too small for the grasp's constraints)
    raises SimulationError naming it, on one line, on both paths; the compiled one must not
    let MuJoCo's default handler exit the process, and its handler must not take the
    Python bindings' own errors (raised in a binding call) from them."""
    from tdrl_mj.sim.mjcf import build_spec
    from tdrl_mj.sim.physics import SimulationError

    PhysicsWorld(generate("M1", 0), native=True).step(1)  # the compiled handler is in place
    layout = generate("M1", 0)
    spec = build_spec(layout)
    spec.memory = 5000
    world = PhysicsWorld(layout, native=compiled)
    world.physics = Physics(layout, model=spec.compile(), native=compiled)
    world._native_sensor = None
    with pytest.raises(SimulationError, match=r"MuJoCo error: mj_stackAlloc: out of memory") as err:
        for action in [0, 1, 2, 3, 4] * 5:
            world.step(action)
    assert "\n" not in str(err.value) and "primitive" in str(err.value)
