"""Layout → MjModel: the arena (floor, merged wall boxes, gold, lights, cameras) plus the robot.

The builder only emits geometry; it makes no decisions about dynamics. It is called once per
*layout*; a new start or gold in the same layout is a state write (`Physics.set_task`), never
a rebuild (dm_control's split of ``initialize_episode_mjcf`` and ``initialize_episode``).

World frame (shared with `tdrl_mj.world.geometry`, scaled by ``cell_size``): x east, y north,
z up; the map covers ``[0, cols*s] x [0, rows*s]`` and cell (r, c) has its centre at
``((c + 0.5) s, (rows - r - 0.5) s)``.

Named elements others may rely on:

* bodies ``base``, ``lift``, ``finger_left``, ``finger_right`` (robot), ``gold`` (free body)
* joints ``base_x``, ``base_y`` (their qpos are the world x, y of the base centre), ``lift``,
  ``finger_left``, ``finger_right``, ``gold`` (free joint)
* geoms ``floor``, ``wall_000``.. (all in geom group `WALL_GROUP`), ``gold``
* sites ``sensor`` (base centre), ``grip``, ``range_site_00``..``range_site_15``
* sensors ``range_00``..``range_15`` (rangefinders, range_00 at 11.25° east of north, clockwise)
* cameras ``top`` (fixed, top-down over the whole map, image up = north) and ``robot``
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from importlib import resources

import mujoco
import numpy as np

from tdrl_mj.sim.covering import Box, make_wall_boxes
from tdrl_mj.world.layout import Cell, Layout

WALL_GROUP = 1
"""Geom group of every wall geom, so rays (`mj_ray` geomgroup) can be filtered to walls."""
FLOOR_GROUP = 0
GOLD_GROUP = 2

# Collision bits (see the comment block in robot.xml). A pair collides when the contype of
# either geom meets the conaffinity of the other.
BIT_WALL, BIT_FLOOR, BIT_BASE, BIT_FINGER, BIT_GOLD = 1, 2, 4, 8, 16

ROBOT_PREFIX = "robot/"
"""Namespace used while attaching robot.xml; stripped afterwards so names stay short."""

MIN_CELL_SIZE = 0.45
"""Smallest cell, m: the 0.34 m robot frame then covers 76 % of it (68 % at the 0.5 default)."""

MAX_NOISE_STD = 0.03
"""Largest allowed `SimConfig.actuator_noise_std`, m (tested to keep grid-exact outcomes)."""

ROBOT_RESOURCE = ("tdrl_mj", "assets/mjcf/robot.xml")
"""Package and path of the robot MJCF shipped with the package."""


@dataclass(frozen=True)
class SimConfig:
    """Everything about the simulated world that is not the layout. Frozen: build once, share."""

    cell_size: float = 0.5
    """Edge of one grid cell, metres; at least `MIN_CELL_SIZE` for the 0.34 m robot frame."""
    wall_height: float = 0.3
    """Height of the wall boxes, metres (above the 0.2 m robot frame, so contact is certain)."""
    timestep: float = 0.01
    """Physics step, seconds. 0.01 s with implicitfast is stable for the servos and grasp."""
    integrator: str = "implicitfast"
    """MuJoCo integrator name; implicitfast integrates the servo damping implicitly."""
    cone: str = "elliptic"
    """Friction cone; elliptic cones give a firmer grasp than pyramidal at this timestep."""
    sleep: bool = True
    """Enable MuJoCo sleeping islands: the resting gold then costs (almost) nothing per step.
    State save/restore must then use `mj_copyData` (as `Physics.capture_state` does)."""
    sensors_in_step: bool = False
    """Evaluate sensors inside every `mj_step`. Off by default: the 16 rangefinders cost
    ~20-30 % of a step and are only needed at decision points, where
    `Physics.sensordata` evaluates them for the current state."""
    gold_half_size: float = 0.02
    """Half edge of the gold cube, metres (a 4 cm cube)."""
    gold_mass: float = 0.15
    """Mass of the gold cube, kg (a gilded block; solid gold would be 1.2 kg)."""

    base_kp: float = 25000.0
    """Position gain of the base servos, N/m."""
    base_damping_ratio: float = 1.0
    """Damping ratio of the base servos (1 = critically damped: no overshoot)."""
    base_slew: float = 1.6
    """Rate limit of the base setpoint, m/s: the speed of a move's ramp."""
    base_force: float = 200.0
    """Force limit of each base servo, N; also bounds how hard the base pushes a wall."""
    lift_kp: float = 3000.0
    """Position gain of the lift servo, N/m."""
    lift_slew: float = 1.0
    """Rate limit of the lift setpoint, m/s."""
    lift_force: float = 60.0
    """Force limit of the lift servo, N."""
    finger_kp: float = 800.0
    """Position gain of each finger servo, N/m (squeeze = kp x remaining closing travel)."""
    finger_slew: float = 0.4
    """Rate limit of the finger setpoints, m/s."""
    finger_force: float = 8.0
    """Force limit of each finger servo, N (the maximum squeeze)."""

    batch_steps: int = 10
    """Physics steps per `mj_step(nstep=...)` call between controller checks."""
    move_budget_steps: int = 200
    """Most physics steps one move may take (drive, and retreat if blocked)."""
    grab_budget_steps: int = 300
    """Most physics steps one grab may take (lower, close, lift, and release if failed)."""
    settle_pos_tol: float = 1e-4
    """A move has settled when the base is within this of the cell centre (per axis), m."""
    settle_vel_tol: float = 2e-3
    """... and its speed is below this, m/s."""
    joint_settle_tol: float = 5e-4
    """Lift/finger phases end when the joint is within this of its target (or stalled), m."""
    stall_speed: float = 0.02
    """Base speed, m/s, below which a base in contact counts as stopped by that contact."""
    lift_down: float = -0.068
    """Lift target when grasping, m (fingertips 4 mm above the floor)."""
    finger_closed: float = 0.035
    """Finger target when grasping, m (fully closed; the gold stops them at ~0.026)."""
    grab_clearance: float = 0.03
    """A grab succeeds only if the gold's bottom is this far above the floor, m."""
    actuator_noise_std: float = 0.0
    """Std of Gaussian noise (m) added to the base position targets in each control batch of
    a move's drive phase; the settle phase uses exact targets, so cells stay exact. Needs an
    explicit `numpy.random.Generator` passed to `execute`; 0 disables it. At most
    `MAX_NOISE_STD`: larger noise is comparable to the 8 cm wall clearance and can wedge
    the frame against walls, outcomes the grid model does not have."""
    offwidth: int = 640
    """Offscreen framebuffer width, pixels (caps renderer size)."""
    offheight: int = 480
    """Offscreen framebuffer height, pixels."""
    top_camera_fovy: float = 45.0
    """Vertical field of view of the top camera, degrees."""

    def __post_init__(self) -> None:
        if self.cell_size < MIN_CELL_SIZE:
            raise ValueError(f"cell_size {self.cell_size} m is too small for the 0.34 m robot "
                             f"frame (use >= {MIN_CELL_SIZE})")
        if self.timestep <= 0 or self.batch_steps < 1:
            raise ValueError("timestep must be > 0 and batch_steps >= 1")
        if not 0.0 <= self.actuator_noise_std <= MAX_NOISE_STD:
            raise ValueError(f"actuator_noise_std {self.actuator_noise_std} outside "
                             f"[0, {MAX_NOISE_STD}] m")


# --------------------------------------------------------------------------- geometry
def cell_center_xy(cell: Cell, rows: int, cell_size: float) -> tuple[float, float]:
    """World (x, y) of a cell's centre."""
    return (cell[1] + 0.5) * cell_size, (rows - cell[0] - 0.5) * cell_size


def cell_of_xy(x: float, y: float, rows: int, cell_size: float) -> Cell:
    """The cell containing world point (x, y), i.e. the one whose centre is nearest (the
    inverse of `cell_center_xy`; `math.floor` on Python floats, as it runs per primitive)."""
    return rows - 1 - math.floor(y / cell_size), math.floor(x / cell_size)


def box_geometry(box: Box, rows: int, cell_size: float) -> tuple[tuple[float, float],
                                                                 tuple[float, float]]:
    """Centre (x, y) and half extents (hx, hy) of a wall box: faces exactly on cell lines."""
    cx = 0.5 * (box.col0 + box.col1) * cell_size
    cy = (rows - 0.5 * (box.row0 + box.row1)) * cell_size
    return (cx, cy), (0.5 * box.n_cols * cell_size, 0.5 * box.n_rows * cell_size)


# --------------------------------------------------------------------------- robot
@functools.cache
def robot_xml() -> str:
    """The robot MJCF text shipped in the package (read once per process)."""
    return resources.files(ROBOT_RESOURCE[0]).joinpath(ROBOT_RESOURCE[1]).read_text("utf-8")


@functools.cache
def _robot_spec() -> mujoco.MjSpec:
    return mujoco.MjSpec.from_string(robot_xml())


def _strip(name: str) -> str:
    return name[len(ROBOT_PREFIX):] if name.startswith(ROBOT_PREFIX) else name


def _attach_robot(spec: mujoco.MjSpec) -> None:
    """Attach robot.xml at the world origin and drop the attach prefix from its names.

    MjSpec.attach needs a non-empty prefix to keep the model savable; the robot's names do not
    clash with the arena's, so the prefix is removed again (names and the references that
    actuators and sensors hold), keeping the public names short: ``base_x``, ``range_00``.
    """
    spec.attach(_robot_spec().copy(), prefix=ROBOT_PREFIX, frame=spec.worldbody.add_frame())
    for group in (spec.bodies, spec.joints, spec.geoms, spec.sites, spec.cameras,
                  spec.actuators, spec.sensors):
        for element in group:
            element.name = _strip(element.name)
    for act in spec.actuators:
        act.target, act.refsite = _strip(act.target), _strip(act.refsite)
        act.slidersite = _strip(act.slidersite)
    for sensor in spec.sensors:
        sensor.objname, sensor.refname = _strip(sensor.objname), _strip(sensor.refname)


ROBOT_FRAME_RGBA = (0.8, 0.18, 0.15, 1.0)
"""Colour of the robot's frame (posts and top plate): robot.xml's slate blue is the walls'
colour, which hides the robot in a top-down view. Visual only."""


def _colour_robot(spec: mujoco.MjSpec) -> None:
    """Paint the frame geoms so the robot stands out from the walls (rgba: no physics)."""
    for name in ("plate", "post_ne", "post_nw", "post_se", "post_sw"):
        spec.geom(name).rgba = list(ROBOT_FRAME_RGBA)


def _set_servo(act: mujoco.MjsActuator, kp: float, damping_ratio: float, slew: float,
               force: float) -> None:
    """Override a robot.xml pid servo's gains from the config (pid: bias = [0, -kp, ratio])."""
    act.biasprm[1] = -kp
    act.biasprm[2] = damping_ratio  # positive: a damping ratio, converted to kv at compile
    act.dynprm[1] = slew
    act.forcerange = [-force, force]


def _configure_robot(spec: mujoco.MjSpec, config: SimConfig) -> None:
    _set_servo(spec.actuator("base_x"), config.base_kp, config.base_damping_ratio,
               config.base_slew, config.base_force)
    _set_servo(spec.actuator("base_y"), config.base_kp, config.base_damping_ratio,
               config.base_slew, config.base_force)
    _set_servo(spec.actuator("lift"), config.lift_kp, 1.0, config.lift_slew, config.lift_force)
    for name in ("finger_left", "finger_right"):
        _set_servo(spec.actuator(name), config.finger_kp, 1.0, config.finger_slew,
                   config.finger_force)


# --------------------------------------------------------------------------- arena
def _set_options(spec: mujoco.MjSpec, config: SimConfig) -> None:
    spec.modelname = "tdrl_mj"
    spec.option.timestep = config.timestep
    spec.option.integrator = getattr(mujoco.mjtIntegrator, f"mjINT_{config.integrator.upper()}")
    spec.option.cone = getattr(mujoco.mjtCone, f"mjCONE_{config.cone.upper()}")
    if config.sleep:
        spec.option.enableflags |= mujoco.mjtEnableBit.mjENBL_SLEEP
    if not config.sensors_in_step:
        spec.option.disableflags |= mujoco.mjtDisableBit.mjDSBL_SENSOR
    spec.visual.global_.offwidth = config.offwidth
    spec.visual.global_.offheight = config.offheight


def _add_materials(spec: mujoco.MjSpec) -> None:
    """Matte materials: the default specular highlight washes out a top-down view."""
    for name, rgba in (("floor", [0.62, 0.6, 0.55, 1.0]), ("wall", [0.3, 0.33, 0.4, 1.0]),
                       ("gold", [1.0, 0.75, 0.05, 1.0])):
        spec.add_material(name=name, rgba=rgba, specular=0.15, shininess=0.2)


FLOOR_GRID = 1.0
"""Grid spacing of the floor plane, m: a rendering-only size (collisions use the plane's
normal). MuJoCo draws a plane as a grid of quads lit per vertex; at 0.05 m a 10 m floor is
11,000 quads, ~5 ms a frame on llvmpipe, while under directional lights big quads look
the same."""


def _top_camera_height(shape: tuple[int, int], config: SimConfig) -> float:
    """Height at which the whole map (plus a half-cell margin) fits both fields of view."""
    rows, cols = shape
    s = config.cell_size
    half_v = math.tan(math.radians(config.top_camera_fovy) / 2)
    aspect = config.offwidth / config.offheight
    return max((0.5 * rows * s + 0.5 * s) / half_v,
               (0.5 * cols * s + 0.5 * s) / (half_v * aspect)) + config.wall_height


def _floor_half_size(shape: tuple[int, int], config: SimConfig) -> tuple[float, float]:
    """Half extents of the drawn floor: the map plus 1 m, and at least what the top camera
    sees (else a wide frame shows black bars beside the map). Rendering only: a plane
    collides as an infinite plane whatever its size."""
    rows, cols = shape
    s = config.cell_size
    reach = _top_camera_height(shape, config) * math.tan(
        math.radians(config.top_camera_fovy) / 2)
    aspect = max(1.0, config.offwidth / config.offheight)
    return (max(0.5 * cols * s + 1.0, reach * aspect + 0.5),
            max(0.5 * rows * s + 1.0, reach + 0.5))


def _add_floor_and_walls(spec: mujoco.MjSpec, walls: np.ndarray, config: SimConfig) -> None:
    rows, cols = walls.shape
    s, h = config.cell_size, config.wall_height
    world = spec.worldbody
    half_x, half_y = _floor_half_size(walls.shape, config)
    world.add_geom(name="floor", type=mujoco.mjtGeom.mjGEOM_PLANE, group=FLOOR_GROUP,
                   pos=[0.5 * cols * s, 0.5 * rows * s, 0.0],
                   size=[half_x, half_y, FLOOR_GRID],
                   contype=BIT_FLOOR, conaffinity=BIT_GOLD, material="floor")
    for i, box in enumerate(make_wall_boxes(walls)):
        (cx, cy), (hx, hy) = box_geometry(box, rows, s)
        world.add_geom(name=f"wall_{i:03d}", type=mujoco.mjtGeom.mjGEOM_BOX, group=WALL_GROUP,
                       pos=[cx, cy, 0.5 * h], size=[hx, hy, 0.5 * h],
                       contype=BIT_WALL, conaffinity=BIT_BASE, material="wall")


def _add_gold(spec: mujoco.MjSpec, xy: tuple[float, float], config: SimConfig) -> None:
    a = config.gold_half_size
    gold = spec.worldbody.add_body(name="gold", pos=[xy[0], xy[1], a])
    gold.add_freejoint(name="gold")
    gold.add_geom(name="gold", type=mujoco.mjtGeom.mjGEOM_BOX, size=[a, a, a], group=GOLD_GROUP,
                  mass=config.gold_mass, contype=BIT_GOLD, conaffinity=BIT_FLOOR | BIT_FINGER,
                  condim=4, friction=[1.2, 0.01, 0.001], material="gold")


def _add_lights_and_camera(spec: mujoco.MjSpec, shape: tuple[int, int],
                           config: SimConfig) -> None:
    rows, cols = shape
    s = config.cell_size
    cx, cy = 0.5 * cols * s, 0.5 * rows * s
    world = spec.worldbody
    world.add_light(name="sun", type=mujoco.mjtLightType.mjLIGHT_DIRECTIONAL,
                    pos=[cx, cy, 10.0], dir=[0.3, 0.4, -1.0], diffuse=[0.55, 0.55, 0.55],
                    specular=[0.1, 0.1, 0.1], castshadow=False)  # shadow maps show acne here
    spec.visual.headlight.ambient = [0.35, 0.35, 0.35]
    spec.visual.headlight.diffuse = [0.3, 0.3, 0.3]
    spec.visual.headlight.specular = [0.0, 0.0, 0.0]
    height = _top_camera_height(shape, config)
    world.add_camera(name="top", pos=[cx, cy, height], quat=[1.0, 0.0, 0.0, 0.0],
                     fovy=config.top_camera_fovy)


def build_spec(layout: Layout, config: SimConfig | None = None) -> mujoco.MjSpec:
    """The uncompiled spec of a layout's world (for inspection or saving)."""
    config = config or SimConfig()
    spec = mujoco.MjSpec()
    _set_options(spec, config)
    _add_materials(spec)
    _add_floor_and_walls(spec, layout.walls, config)
    _add_lights_and_camera(spec, layout.shape, config)
    _attach_robot(spec)
    _colour_robot(spec)
    _configure_robot(spec, config)
    _add_gold(spec, cell_center_xy(layout.gold, layout.shape[0], config.cell_size), config)
    return spec


def build_model(layout: Layout, config: SimConfig | None = None) -> mujoco.MjModel:
    """Compile the world of `layout`. The base sits at the world origin in ``qpos0``; call
    `Physics.set_task` (or use `Physics`) to place it on a cell."""
    return build_spec(layout, config).compile()
