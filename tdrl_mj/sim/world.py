"""`PhysicsWorld`: the `World` protocol on MuJoCo — every primitive is real physics.

It owns one `Physics` per layout (a new start or gold is a state write), runs primitives
through `tdrl_mj.sim.primitives.execute`, and computes the sensors from the physics state:
the robot's position from the base joints, the visible subgoal set from rays
(`SubgoalSensor`), the feature vector with the shared `feature_vector`, and the scan from
the MJCF rangefinder ring. Observations are computed lazily once per primitive.

Nothing here consults the grid model; `tests/test_agreement.py` checks that both agree.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np

from tdrl_mj.sim.mjcf import SimConfig
from tdrl_mj.sim.physics import Physics, SimulationError
from tdrl_mj.sim.primitives import PrimitiveOutcome, StepRecorder, execute
from tdrl_mj.sim.sensors import SubgoalSensor
from tdrl_mj.world.actions import NUM_ACTIONS, Action
from tdrl_mj.world.features import FeatureLayout, feature_vector, max_distance
from tdrl_mj.world.geometry import NUM_SCAN_RAYS as NUM_RAYS
from tdrl_mj.world.layout import Cell, Layout
from tdrl_mj.world.subgoals import Subgoal, extract_subgoals

RANGE_SITE_RADIUS = 0.08
"""Distance of the rangefinder sites from the base centre, metres (robot.xml)."""


class PhysicsWorld:
    """Foraging on real physics for one layout; see the module docstring."""

    def __init__(self, layout: Layout, *, split_corners: bool = False,
                 config: SimConfig | None = None, rng: np.random.Generator | None = None,
                 sensor_noise_std: float = 0.0,
                 feature_layout: FeatureLayout | None = None) -> None:
        if sensor_noise_std < 0:
            raise ValueError(f"sensor_noise_std must be >= 0, got {sensor_noise_std}")
        if (sensor_noise_std > 0 or (config and config.actuator_noise_std > 0)) and rng is None:
            raise ValueError("sensor or actuator noise needs an explicit numpy Generator (rng=)")
        self.split_corners = split_corners
        self.feature_layout = feature_layout or (
            FeatureLayout.split() if split_corners else FeatureLayout())
        self.physics = Physics(layout, config)
        self.config = self.physics.config
        self.rng = rng
        self.sensor_noise_std = sensor_noise_std
        range_ids = [mujoco.mj_name2id(self.physics.model, mujoco.mjtObj.mjOBJ_SENSOR,
                                       f"range_{k:02d}") for k in range(NUM_RAYS)]
        # sensordata addresses in scan order (see `scan`), looked up once.
        self._scan_adr = np.array([self.physics.model.sensor_adr[range_ids[(3 - j) % NUM_RAYS]]
                                   for j in range(NUM_RAYS)])
        self.layout = layout
        self.set_task(layout)
        self.last_outcome: PrimitiveOutcome | None = None
        self.recorder: StepRecorder | None = None
        """Sees every physics step of the next primitives (videos); None: batched stepping."""

    # ----------------------------------------------------------------- task
    def set_task(self, layout: Layout) -> None:
        """Another start/gold on the same map: a state write, no recompile."""
        if layout.rows != self.physics.layout.rows:
            raise ValueError(f"set_task: {layout.label} is another map; build a new world")
        self.layout = layout
        self.subgoals: tuple[Subgoal, ...] = extract_subgoals(
            layout, split_corners=self.split_corners)
        self._sensor = SubgoalSensor(self.physics.model, self.subgoals, layout.shape[0],
                                     self.config.cell_size)
        self._placeholder = max_distance(layout.shape)
        start = layout.start if layout.start is not None else self.physics.start
        self.physics.set_task(start, layout.gold)
        self._invalidate()

    def reset(self, start: Cell | None = None) -> Cell:
        start = start if start is not None else self.layout.start
        if start is None:
            raise ValueError(f"{self.layout.label}: no start cell given")
        self.physics.set_task(start, self.layout.gold)
        self._invalidate()
        return self.cell

    def _invalidate(self) -> None:
        self._visible_mask: np.ndarray | None = None
        self._features: np.ndarray | None = None
        self._sensordata: np.ndarray | None = None
        self._scan: np.ndarray | None = None
        self._cell = self.physics.base_cell()

    # ----------------------------------------------------------------- dynamics
    @property
    def cell(self) -> Cell:
        return self._cell

    def step(self, action: int) -> PrimitiveOutcome:
        if not 0 <= int(action) < NUM_ACTIONS:
            raise ValueError(f"action {action!r} outside Discrete({NUM_ACTIONS})")
        try:
            outcome = execute(self.physics, Action(int(action)), self.rng, self.recorder)
        except SimulationError as exc:
            raise SimulationError(f"{self.layout.label} task start={self.physics.start} "
                                  f"gold={self.layout.gold} primitive {Action(int(action)).name}"
                                  f": {exc}") from exc
        self.last_outcome = outcome
        self._invalidate()
        return outcome

    # ----------------------------------------------------------------- sensing
    def position(self) -> tuple[float, float]:
        """Base centre in cell units (x east, y north), as the grid frame has it."""
        x, y = self.physics.base_xy() / self.config.cell_size
        return float(x), float(y)

    def _sense(self) -> None:
        """One `mj_forward` with sensors on, per primitive: fresh kinematics for the rays
        (`mj_step` leaves them one step stale) and the rangefinder readings."""
        if self._sensordata is None:
            self._sensordata = self.physics.sensordata()

    def visible_mask(self) -> np.ndarray:
        if self._visible_mask is None:
            self._sense()
            self._visible_mask = self._sensor.visible(self.physics.data)
        return self._visible_mask

    def visible_subgoals(self) -> tuple[Subgoal, ...]:
        mask = self.visible_mask()
        return tuple(s for s, v in zip(self.subgoals, mask, strict=True) if v)

    def subgoal_points(self) -> np.ndarray:
        """Each instance's point (its cell centre) in cell units."""
        return self._sensor.points_xy / self.config.cell_size

    def features(self) -> np.ndarray:
        if self._features is None:
            points = self.subgoal_points()
            visible = [(s, tuple(points[i])) for i, s in enumerate(self.subgoals)
                       if self.visible_mask()[i]]
            vec = feature_vector(self.position(), visible, self.feature_layout,
                                 self._placeholder)
            if self.sensor_noise_std > 0:
                vec = self._noisy(vec)
            vec.flags.writeable = False
            self._features = vec
        return self._features

    def _noisy(self, vec: np.ndarray) -> np.ndarray:
        """Seeded Gaussian noise on real (non-placeholder) distances and bearings."""
        out = vec.copy()
        real = out[0::2] < self._placeholder
        noise = self.rng.normal(0.0, self.sensor_noise_std, size=out.shape)
        out[0::2] = np.where(real, np.maximum(out[0::2] + noise[0::2], 0.0), out[0::2])
        out[1::2] = np.where(real, out[1::2] + noise[1::2], out[1::2])
        out[1::2] = (out[1::2] + math.pi) % (2 * math.pi) - math.pi
        return out.astype(np.float32)

    def scan(self) -> np.ndarray:
        """Rangefinder ring in cells from the base centre, counter-clockwise from east.

        robot.xml numbers the ring clockwise from 11.25° east of north; ray j of the scan
        (angle 11.25° + j·22.5° from east, `scan_angles`) is rangefinder (3 − j) mod 16.
        """
        if self._scan is None:
            self._sense()
            scan = (self._sensordata[self._scan_adr] + RANGE_SITE_RADIUS) / self.config.cell_size
            if self.sensor_noise_std > 0:
                scan = np.maximum(scan + self.rng.normal(0.0, self.sensor_noise_std, NUM_RAYS), 0)
            scan = scan.astype(np.float32)
            scan.flags.writeable = False
            self._scan = scan
        return self._scan

    @property
    def optimal_primitives(self) -> int:
        from tdrl_mj.world.paths import optimal_primitives

        return optimal_primitives(self.layout)
