"""`PhysicsWorld`: the `World` protocol on MuJoCo — every primitive is real physics.

It owns one `Physics` per layout (a new start or gold is a state write), runs primitives
through `tdrl_mj.sim.primitives.execute`, and computes the sensors from the physics state:
the robot's position from the base joints, the visible subgoal set and the rangefinder ring
from rays (`SubgoalSensor.observe`: one `mj_kinematics` and one `mj_multiRay` per observed
primitive), and the feature vector assembled in plain floats (`_FeatureTables`).
Observations are computed lazily once per primitive.

`reference_observation` keeps the slow, obvious path beside it — `mj_forward` with the MJCF
rangefinders, `SubgoalSensor.visible` and the shared `feature_vector` — and
`tests/test_sim_sensors.py` checks that both agree.

Nothing here consults the grid model; `tests/test_agreement.py` checks that the two agree.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np

from tdrl_mj.sim.errors import SimulationError, mujoco_failure
from tdrl_mj.sim.mjcf import SimConfig
from tdrl_mj.sim.native import NativeSensor
from tdrl_mj.sim.physics import Physics
from tdrl_mj.sim.primitives import PrimitiveOutcome, StepRecorder, execute
from tdrl_mj.sim.sensors import SubgoalSensor, range_ring
from tdrl_mj.world.actions import NUM_ACTIONS, Action
from tdrl_mj.world.features import PLACEHOLDER_ANGLE, FeatureLayout, feature_vector, max_distance
from tdrl_mj.world.geometry import NUM_SCAN_RAYS as NUM_RAYS
from tdrl_mj.world.geometry import bearing
from tdrl_mj.world.layout import Cell, Layout
from tdrl_mj.world.paths import optimal_primitives
from tdrl_mj.world.subgoals import Subgoal, extract_subgoals

_ACTIONS = tuple(Action)
"""Primitives by index, so a step does not build an enum member from an int."""


class PhysicsWorld:
    """Foraging on real physics for one layout; see the module docstring."""

    def __init__(self, layout: Layout, *, split_corners: bool = False,
                 config: SimConfig | None = None, rng: np.random.Generator | None = None,
                 sensor_noise_std: float = 0.0,
                 feature_layout: FeatureLayout | None = None, native: bool | None = None
                 ) -> None:
        if sensor_noise_std < 0:
            raise ValueError(f"sensor_noise_std must be >= 0, got {sensor_noise_std}")
        if (sensor_noise_std > 0 or (config and config.actuator_noise_std > 0)) and rng is None:
            raise ValueError("sensor or actuator noise needs an explicit numpy Generator (rng=)")
        self.split_corners = split_corners
        self.feature_layout = feature_layout or (
            FeatureLayout.for_corners(split_corners))
        self.physics = Physics(layout, config, native=native)
        self.config = self.physics.config
        self.rng = rng
        self.sensor_noise_std = sensor_noise_std
        model = self.physics.model
        range_ids = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SENSOR, f"range_{k:02d}")
                     for k in range(NUM_RAYS)]
        scan_order = [range_ids[(3 - j) % NUM_RAYS] for j in range(NUM_RAYS)]  # see `scan`
        # sensordata addresses (reference path) and rangefinder sites (fast path), scan order.
        self._scan_adr = np.array([model.sensor_adr[i] for i in scan_order])
        self._ring = range_ring(model, self.physics.data,
                                tuple(int(model.sensor_objid[i]) for i in scan_order))
        self.layout = layout
        self.set_task(layout)
        self.last_outcome: PrimitiveOutcome | None = None
        self.recorder: StepRecorder | None = None
        """Sees every physics step of the next primitives (videos); None: batched stepping."""

    # ----------------------------------------------------------------- pickling
    def __getstate__(self) -> dict:
        """Pickle/deepcopy: the compiled sensor points into this process's arrays; it is
        rebuilt on the copy's own (`Physics.__getstate__` does the same for the
        controller). A recorder (videos) is not copied."""
        state = self.__dict__.copy()
        state["_native_sensor"] = None
        state["recorder"] = None
        return state

    def __setstate__(self, state: dict) -> None:
        self.__dict__.update(state)
        if self.physics.native is not None:
            self._native_sensor = NativeSensor(self.physics.native.lib, self._sensor,
                                               self.physics)

    # ----------------------------------------------------------------- task
    def set_task(self, layout: Layout) -> None:
        """Another start/gold on the same map: a state write, no recompile."""
        if layout.rows != self.physics.layout.rows:
            raise ValueError(f"set_task: {layout.label} is another map; build a new world")
        self.layout = layout
        self.subgoals: tuple[Subgoal, ...] = extract_subgoals(
            layout, split_corners=self.split_corners)
        self._sensor = SubgoalSensor(self.physics.model, self.subgoals, layout.shape[0],
                                     self.config.cell_size, self._ring)
        self._native_sensor = (None if self.physics.native is None else
                               NativeSensor(self.physics.native.lib, self._sensor,
                                            self.physics))
        self._placeholder = max_distance(layout.shape)
        self._tables = _FeatureTables(self.subgoals, self.feature_layout,
                                      self.subgoal_points(), self._placeholder)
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

    def _invalidate(self, cell: Cell | None = None) -> None:
        self._visible_mask: np.ndarray | None = None
        self._features: np.ndarray | None = None
        self._ranges: np.ndarray | None = None
        self._scan: np.ndarray | None = None
        self._cell = cell if cell is not None else self.physics.base_cell()

    # ----------------------------------------------------------------- dynamics
    @property
    def cell(self) -> Cell:
        return self._cell

    def step(self, action: int) -> PrimitiveOutcome:
        index = int(action)
        if not 0 <= index < NUM_ACTIONS:
            raise ValueError(f"action {action!r} outside Discrete({NUM_ACTIONS})")
        primitive = _ACTIONS[index]
        try:
            outcome = execute(self.physics, primitive, self.rng, self.recorder,
                              last_cell=self._cell)
        except SimulationError as exc:
            raise SimulationError(f"{self.layout.label} task start={self.physics.start} "
                                  f"gold={self.layout.gold} primitive {primitive.name}"
                                  f": {exc}") from exc
        self.last_outcome = outcome
        self._invalidate(outcome.cell)  # execute read the settled base's cell already
        return outcome

    # ----------------------------------------------------------------- sensing
    def position(self) -> tuple[float, float]:
        """Base centre in cell units (x east, y north), as the grid frame has it."""
        q, qpos, size = self.physics.ids.base_q, self.physics.data.qpos, self.config.cell_size
        return qpos.item(q) / size, qpos.item(q + 1) / size

    def _sense(self) -> None:
        """Once per primitive: `mj_kinematics` (`mj_step` leaves the site poses one step
        stale; the rays need nothing else, so no full `mj_forward`) and one `mj_multiRay`
        for the line of sight and the rangefinder ring together. Writes derived quantities
        only, so the physics goes on bitwise as without it."""
        if self._visible_mask is None:
            if self._native_sensor is not None:  # the same, compiled (tdrl_mj.sim.native)
                self._visible_mask, self._ranges = self._native_sensor.observe()
                return
            physics = self.physics
            try:
                mujoco.mj_kinematics(physics.model, physics.data)
                self._visible_mask, self._ranges = self._sensor.observe(physics.data)
            except mujoco.FatalError as exc:  # the compiled path raises the same
                raise mujoco_failure(str(exc)) from exc

    def visible_mask(self) -> np.ndarray:
        if self._visible_mask is None:
            self._sense()
        return self._visible_mask

    def visible_subgoals(self) -> tuple[Subgoal, ...]:
        mask = self.visible_mask()
        return tuple(s for s, v in zip(self.subgoals, mask, strict=True) if v)

    def subgoal_points(self) -> np.ndarray:
        """Each instance's point (its cell centre) in cell units."""
        return self._sensor.points_xy / self.config.cell_size

    def features(self) -> np.ndarray:
        if self._features is None:
            vec = self._tables.vector(self.position(), self.visible_mask())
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

    def close(self) -> None:
        """Nothing to release: the model and data are freed with the object (the renderer
        that draws a world is its caller's and closed there); the `World` protocol's hook."""

    def scan(self) -> np.ndarray:
        """Rangefinder ring in cells from the base centre, counter-clockwise from east.

        robot.xml numbers the ring clockwise from 11.25° east of north; ray j of the scan
        (angle 11.25° + j·22.5° from east, `scan_angles`) is rangefinder (3 − j) mod 16.
        """
        if self._scan is None:
            self._sense()
            scan = self._scan_from_ranges(self._ranges)
            if self.sensor_noise_std > 0:
                scan = np.maximum(scan + self.rng.normal(0.0, self.sensor_noise_std, NUM_RAYS), 0)
            scan = scan.astype(np.float32)
            scan.flags.writeable = False
            self._scan = scan
        return self._scan

    def _scan_from_ranges(self, ranges: np.ndarray) -> np.ndarray:
        """Rangefinder readings (m from the ring sites, scan order) → cells from the centre
        (the ring's radius as `range_ring` measured it in the model)."""
        return (ranges + self._ring.radius) / self.config.cell_size

    def reference_observation(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(visible mask, features, scan) of the current state by the slow, obvious path:
        one `mj_forward` with the MJCF rangefinders on, `SubgoalSensor.visible` and the
        shared `feature_vector` (tdrl_mj.world.features). Noise-free; the tests compare the
        fast path (`visible_mask`, `features`, `scan`) with it. Leaves the physics state
        unchanged."""
        sensordata = self.physics.sensordata()
        mask = self._sensor.visible(self.physics.data)
        points = self.subgoal_points()
        visible = [(s, (float(points[i, 0]), float(points[i, 1])))
                   for i, s in enumerate(self.subgoals) if mask[i]]
        features = feature_vector(self.position(), visible, self.feature_layout,
                                  self._placeholder)
        scan = self._scan_from_ranges(sensordata[self._scan_adr]).astype(np.float32)
        return mask, features, scan

    @property
    def optimal_primitives(self) -> int:

        return optimal_primitives(self.layout)


class _FeatureTables:
    """`feature_vector` (tdrl_mj.world.features, the shared reference) for one task's
    instances, in plain Python floats.

    Per-task tables — each slotted instance's index, slot group, id and point — make one
    observation a loop over the visible instances: (distance, id) sorted per group (the
    reference's order, ties by instance id) and each group's nearest `count` written into a
    copy of the placeholder list. With a few dozen instances, plain floats beat a numpy
    assembly (lexsort and fancy indexing) about threefold; `tests/test_sim_sensors.py`
    checks it equals `feature_vector` bitwise.
    """

    def __init__(self, subgoals: tuple[Subgoal, ...], layout: FeatureLayout,
                 points: np.ndarray, placeholder: float) -> None:
        group = {kind: k for k, kind in enumerate(layout.types)}
        counts = [count for _, count in layout.slots]
        points = np.asarray(points, dtype=np.float64).reshape(-1, 2).tolist()
        self.instances = [(i, group[s.kind], s.id, points[i][0], points[i][1])
                          for i, s in enumerate(subgoals) if s.kind in group]
        self.slots = [(2 * first, count) for first, count in
                      zip(np.cumsum([0, *counts[:-1]]).tolist(), counts, strict=True)]
        self.placeholders = [placeholder, PLACEHOLDER_ANGLE] * sum(counts)

    def vector(self, position: tuple[float, float], visible: np.ndarray) -> np.ndarray:
        """f(s) for the robot at `position` (cells) seeing the instances where `visible`."""
        x, y = position
        seen = visible.tolist()
        by_group: list[list[tuple[float, int, float, float]]] = [[] for _ in self.slots]
        for i, group, ident, px, py in self.instances:
            if seen[i]:
                dx, dy = px - x, py - y
                by_group[group].append((math.hypot(dx, dy), ident, dx, dy))
        out = self.placeholders.copy()
        for (first, count), seen_of_type in zip(self.slots, by_group, strict=True):
            seen_of_type.sort()
            for slot, (dist, _, dx, dy) in enumerate(seen_of_type[:count]):
                out[first + 2 * slot] = dist
                out[first + 2 * slot + 1] = bearing(dx, dy)
        return np.array(out, dtype=np.float32)
