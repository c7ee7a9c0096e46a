"""The physics primitives agree with the grid rules, are deterministic and stay healthy.

The layout is consulted only here, in the tests, to compute the expected outcomes; the
primitives themselves never look at it (contact decides).
"""

import math
import os
import subprocess
import sys
from pathlib import Path

import mujoco
import numpy as np
import pytest

from tdrl_mj.sim.mjcf import SimConfig, build_model, robot_xml
from tdrl_mj.sim.physics import ROBOT_ACTUATORS, Physics, SimulationError
from tdrl_mj.sim.primitives import PrimitiveOutcome, execute
from tdrl_mj.world.actions import MOVES, Action
from tdrl_mj.world.layout import Layout, parse_layout, reachable_from

ROOT = Path(__file__).resolve().parents[1]

TWO_ROOMS = """
##########
#S...#...#
#....#...#
#........#
#....#..G#
##########
"""

MOVE_ACTIONS = (Action.NORTH, Action.EAST, Action.SOUTH, Action.WEST)


@pytest.fixture(scope="module")
def layout() -> Layout:
    return parse_layout(TWO_ROOMS)


@pytest.fixture(scope="module")
def physics(layout: Layout) -> Physics:
    return Physics(layout)


def _settle_error(physics: Physics, outcome: PrimitiveOutcome) -> float:
    return float(np.abs(physics.base_xy() - physics.cell_center(outcome.cell)).max())


def _expected(layout: Layout, cell: tuple[int, int], action: Action) -> tuple[int, int]:
    dr, dc = MOVES[action]
    nxt = (cell[0] + dr, cell[1] + dc)
    return nxt if layout.is_free(nxt) else cell


# --------------------------------------------------------------------------- assets
def test_packaged_robot_xml_matches_assets() -> None:
    source = (ROOT / "assets" / "mjcf" / "robot.xml").read_text("utf-8")
    assert robot_xml() == source


def test_model_has_named_parts(layout: Layout) -> None:
    model = build_model(layout)
    for name in (f"range_{i:02d}" for i in range(16)):
        assert model.sensor(name).type == mujoco.mjtSensor.mjSENS_RANGEFINDER
    assert model.site("sensor").id >= 0
    assert {model.cam(i).name for i in range(model.ncam)} == {"top", "robot"}
    assert model.body("gold").jntnum[0] == 1
    assert model.vis.global_.offwidth >= 640 and model.vis.global_.offheight >= 480
    walls = np.flatnonzero(model.geom_group == 1)
    assert walls.size > 0 and all(model.geom(int(g)).name.startswith("wall_") for g in walls)


def test_robot_xml_gains_equal_config_defaults(layout: Layout) -> None:
    """robot.xml documents the same servo gains the default SimConfig writes over it."""
    robot = mujoco.MjModel.from_xml_string(robot_xml())
    world = build_model(layout)
    for name in ROBOT_ACTUATORS:
        a, b = robot.actuator(name), world.actuator(name)
        assert np.allclose(a.biasprm[:3], b.biasprm[:3]), name
        assert np.allclose(a.dynprm[:2], b.dynprm[:2]), name
        assert np.allclose(a.forcerange, b.forcerange), name


def test_wall_geoms_are_the_wall_cells(layout: Layout) -> None:
    model = build_model(layout)
    s, (rows, cols) = SimConfig().cell_size, layout.shape
    painted = np.zeros((rows, cols), dtype=bool)
    for g in np.flatnonzero(model.geom_group == 1):
        (x, y, _), (hx, hy, _) = model.geom_pos[g], model.geom_size[g]
        edges = np.array([x - hx, x + hx, y - hy, y + hy]) / s
        assert np.allclose(edges, np.round(edges), atol=1e-12)  # faces on cell boundaries
        c0, c1, y0, y1 = np.rint(edges).astype(int)
        painted[rows - y1:rows - y0, c0:c1] = True
    assert np.array_equal(painted, layout.walls)


def test_top_camera_sees_the_whole_map(layout: Layout) -> None:
    model = build_model(layout)
    cam = model.cam("top")
    s, (rows, cols) = SimConfig().cell_size, layout.shape
    half_v = np.tan(np.radians(cam.fovy[0]) / 2) * cam.pos[2]
    half_h = half_v * model.vis.global_.offwidth / model.vis.global_.offheight
    assert np.allclose(cam.pos[:2], (cols * s / 2, rows * s / 2))
    assert half_h >= cols * s / 2 and half_v >= rows * s / 2


def test_set_task_is_a_state_write(layout: Layout) -> None:
    physics = Physics(layout)
    fresh = physics.state_hash()
    model = physics.model
    physics.set_task((3, 4), (1, 7))
    execute(physics, Action.EAST)
    physics.set_task(layout.start, layout.gold)
    assert physics.model is model and physics.state_hash() == fresh
    assert physics.base_cell() == layout.start
    assert np.allclose(physics.gold_pos()[:2], physics.cell_center(layout.gold))


# --------------------------------------------------------------------------- moves and grab
def test_every_move_from_every_cell_matches_grid(physics: Physics, layout: Layout) -> None:
    tol = 1e-3 * physics.cell_size
    for cell in layout.free_cells:
        for action in MOVE_ACTIONS:
            physics.set_task(cell, layout.gold)
            outcome = execute(physics, action)
            expected = _expected(layout, cell, action)
            assert outcome.cell == expected, (cell, action.name)
            assert outcome.blocked == (expected == cell), (cell, action.name)
            assert _settle_error(physics, outcome) < tol, (cell, action.name)
            assert outcome.physics_steps < physics.config.move_budget_steps  # settled
            if outcome.blocked:                    # the wall stopped the base by contact
                assert outcome.peak_contact_force > 0.0, (cell, action.name)


def test_grab_succeeds_only_on_gold(physics: Physics, layout: Layout) -> None:
    ids = physics.ids
    for cell in layout.free_cells:
        physics.set_task(cell, layout.gold)
        gold_before = physics.gold_pos()
        outcome = execute(physics, Action.GRAB)
        assert outcome.grabbed == (cell == layout.gold), cell
        assert outcome.cell == cell and not outcome.blocked
        if outcome.grabbed:
            assert physics.gold_pos()[2] > physics.config.gold_half_size + 0.03
            continue
        d = physics.data
        assert abs(d.qpos[ids.lift_q]) < 1e-3, "lift back up after a failed grab"
        assert max(abs(d.qpos[q]) for q in ids.finger_q) < 1e-3, "fingers open again"
        assert np.allclose(physics.gold_pos(), gold_before, atol=1e-3)
        # the world is still valid: a move works as the grid says
        action = next(a for a in MOVE_ACTIONS if _expected(layout, cell, a) != cell)
        assert execute(physics, action).cell == _expected(layout, cell, action)


def test_robot_passes_over_gold_without_moving_it(physics: Physics, layout: Layout) -> None:
    gold = layout.gold
    physics.set_task((gold[0], gold[1] - 1), gold)
    before = physics.gold_pos()
    assert execute(physics, Action.EAST).cell == gold
    assert execute(physics, Action.WEST).cell == (gold[0], gold[1] - 1)
    after = physics.gold_pos()
    assert np.allclose(after[:2], before[:2], atol=1e-6)
    assert after[2] == pytest.approx(before[2], abs=5e-4)  # only settled into the floor


def test_held_gold_travels_with_the_robot(physics: Physics, layout: Layout) -> None:
    physics.set_task(layout.gold, layout.gold)
    assert execute(physics, Action.GRAB).grabbed
    out = execute(physics, Action.WEST)
    assert out.cell == (layout.gold[0], layout.gold[1] - 1)
    assert np.allclose(physics.gold_pos()[:2], physics.base_xy(), atol=0.01)


# --------------------------------------------------------------------------- state
def _random_run(physics: Physics, n: int, seed: int = 0) -> list[str]:
    actions = np.random.default_rng(seed).integers(0, len(Action), size=n)
    hashes = []
    for a in actions:
        execute(physics, int(a))
        hashes.append(physics.state_hash())
    return hashes


SUBPROCESS_SCRIPT = """
import os
os.environ.setdefault("MUJOCO_GL", "egl")
import numpy as np
from tdrl_mj.sim.physics import Physics
from tdrl_mj.sim.primitives import execute
from tdrl_mj.world.layout import parse_layout
physics = Physics(parse_layout({text!r}))
for a in np.random.default_rng(0).integers(0, 5, size=200):
    execute(physics, int(a))
print(physics.state_hash())
"""


def test_determinism_in_process_and_across_processes(layout: Layout) -> None:
    """Same machine, same build: bitwise-equal states (cross-machine hashes may differ)."""
    physics = Physics(layout)
    first = _random_run(physics, 200)
    physics.set_task(layout.start, layout.gold)
    second = _random_run(physics, 200)
    assert first == second
    path = [str(ROOT), *filter(None, [os.environ.get("PYTHONPATH")])]
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(path))
    result = subprocess.run([sys.executable, "-c", SUBPROCESS_SCRIPT.format(text=TWO_ROOMS)],
                            capture_output=True, text=True, env=env, cwd=ROOT, timeout=120,
                            check=True)
    assert result.stdout.strip().splitlines()[-1] == first[-1]


def test_capture_restore_reproduces_the_future(layout: Layout) -> None:
    physics = Physics(layout)
    _random_run(physics, 15, seed=3)
    saved = physics.capture_state()
    future = _random_run(physics, 25, seed=4)
    physics.restore_state(saved)
    assert _random_run(physics, 25, seed=4) == future


def test_sensor_reads_do_not_perturb_the_physics(layout: Layout) -> None:
    physics = Physics(layout)
    plain = _random_run(physics, 30, seed=5)
    physics.set_task(layout.start, layout.gold)
    actions = np.random.default_rng(5).integers(0, len(Action), size=30)
    observed = []
    for a in actions:
        execute(physics, int(a))
        physics.sensordata()
        observed.append(physics.state_hash())
    assert observed == plain


def test_rangefinders_see_the_walls(physics: Physics, layout: Layout) -> None:
    physics.set_task(layout.start, layout.gold)  # (1, 1): walls north and west, 0.25 m away
    ranges = physics.sensordata()[:16]
    inset = 0.08  # the ring's radius in robot.xml
    slant = 0.25 / math.cos(math.radians(11.25))  # rays sit half a step off the axes
    assert ranges[0] == pytest.approx(slant - inset, abs=1e-6)   # 11.25° east of north
    assert ranges[11] == pytest.approx(slant - inset, abs=1e-6)  # 11.25° south of west
    assert ranges[7] > 1.0  # south: open room


def test_noise_is_seeded_and_keeps_cells_exact(layout: Layout) -> None:
    config = SimConfig(actuator_noise_std=0.02)
    physics = Physics(layout, config)
    with pytest.raises(ValueError):
        execute(physics, Action.EAST)
    runs = []
    for seed in (1, 1, 2):
        physics.set_task(layout.start, layout.gold)
        rng = np.random.default_rng(seed)
        hashes = []
        for action in (Action.EAST, Action.SOUTH, Action.NORTH, Action.NORTH):
            expected = _expected(layout, physics.base_cell(), action)
            assert execute(physics, action, rng=rng).cell == expected
            hashes.append(physics.state_hash())
        runs.append(hashes)
    assert runs[0] == runs[1] and runs[0] != runs[2]


# --------------------------------------------------------------------------- health
def _random_layout(rng: np.random.Generator) -> Layout:
    """A random walled grid; gold and start drawn from one connected component."""
    while True:  # bounded in practice: a 30 % wall density leaves a big component
        rows, cols = (int(x) for x in rng.integers(5, 9, size=2))
        walls = rng.random((rows, cols)) < 0.3
        walls[[0, -1], :] = True
        walls[:, [0, -1]] = True
        text = tuple("".join("#" if w else "." for w in row) for row in walls)
        free = [(r, c) for r in range(rows) for c in range(cols) if not walls[r, c]]
        if len(free) < 4:
            continue
        gold = free[int(rng.integers(len(free)))]
        probe = Layout(rows=text, gold=gold)
        component = sorted(reachable_from(probe, gold) - {gold})
        if len(component) >= 3:
            start = component[int(rng.integers(len(component)))]
            return Layout(rows=text, gold=gold, start=start)


def test_health_over_random_primitives() -> None:
    rng = np.random.default_rng(123)
    steps = {"move": [], "grab": []}
    for _ in range(4):
        layout = _random_layout(rng)
        physics = Physics(layout)
        free = layout.free_cells
        for a in rng.integers(0, len(Action), size=500):
            action, here = Action(int(a)), physics.base_cell()
            outcome = execute(physics, action)  # raises SimulationError when unhealthy
            if action is Action.GRAB:
                assert outcome.grabbed == (here == physics.gold)
            else:
                assert outcome.cell == _expected(layout, here, action)
            assert _settle_error(physics, outcome) < 1e-3 * physics.cell_size
            steps["grab" if action is Action.GRAB else "move"].append(outcome.physics_steps)
            if outcome.grabbed:  # the env would end the episode here: start a new task
                start, gold = (free[int(i)] for i in rng.choice(len(free), 2, replace=False))
                physics.set_task(start, gold)
        assert np.isfinite(physics.data.qpos).all() and np.isfinite(physics.data.qvel).all()
    assert np.mean(steps["move"]) <= 100
    assert max(steps["grab"]) <= SimConfig().grab_budget_steps


def test_check_health_names_the_context(layout: Layout) -> None:
    physics = Physics(layout)
    physics.check_health("fresh")
    physics.data.qvel[0] = np.nan
    with pytest.raises(SimulationError, match="after the storm"):
        physics.check_health("after the storm")
    physics.set_task(layout.start, layout.gold)
    physics.data.warning[mujoco.mjtWarning.mjWARN_BADQACC].number += 1
    with pytest.raises(SimulationError, match="mjWARN_BADQACC"):
        physics.check_health("warned")
