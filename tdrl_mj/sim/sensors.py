"""Subgoal sensors from the physics state: line of sight by `mj_multiRay`, walls occluding.

From the robot's ``sensor`` site, one ray goes to every subgoal instance's point (its cell
centre at the site's height). Only the wall geom group is cast against, so the robot, the
gold and the floor never occlude. A ray that hits a wall box is followed through it: when
its chord inside the box is at most `GRAZE_TOLERANCE` cells (a corner grazed) the ray goes
on from the far side, exactly the rule of `tdrl_mj.world.geometry` — which is what makes the
physics and the grid agree on the visible set for a robot settled a hair off centre.

Traps handled here (see DESIGN.md): a zero-length ray (the robot on the subgoal's cell) is
never cast — `mj_ray` would kill the process — the instance is simply visible at distance 0;
`mj_multiRay` distances are in units of each vector's length, so 0 ≤ dist < 1 means a wall
before the target.

Two paths, kept side by side (the project rule for fast paths):

- `SubgoalSensor.visible` is the reference: one `mj_multiRay` over the line-of-sight rays,
  the vectorised `_chords` over every hit, then `_clear_past` (one `mj_ray` per wall
  followed) for the grazes. The MJCF rangefinders are read separately (`Physics.sensordata`).
- `SubgoalSensor.observe` is the per-primitive path: *one* `mj_multiRay` casts the
  line-of-sight rays and the rangefinder ring together (after `mj_kinematics`, not a full
  `mj_forward`). A hit ray can be a graze only if its hit point is within the graze tolerance
  of a corner of the box it hit (`_near_corner`, proof there); every other hit is blocked with
  no chord computed. The few near-corner rays get their chord in every wall box at once
  (`_clear_of_all_walls`), which is what `_clear_past` computes wall by wall.
  `tests/test_sim_sensors.py` checks both paths agree, exactly for the visible set.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco
import numpy as np

from tdrl_mj.sim.mjcf import WALL_GROUP, cell_of_xy
from tdrl_mj.world.geometry import GRAZE_TOLERANCE
from tdrl_mj.world.subgoals import Subgoal

_MIN_RAY = 1e-9
_MAX_PASSES = 64
_NEAR_SLACK = 1e-9
"""Extra margin (m) on the near-corner test, far above the rounding of a hit point."""


@dataclass(frozen=True)
class RangeRing:
    """The rangefinder ring as rays from the sensor site: world directions and the common
    distance of the ring sites from the sensor site. Built once per model by `range_ring`."""

    directions: np.ndarray
    """(k, 3) unit directions, in the order the readings are wanted."""
    radius: float


def range_ring(model: mujoco.MjModel, data: mujoco.MjData, sites: tuple[int, ...]
               ) -> RangeRing:
    """The ring of rangefinder `sites` as rays from the ``sensor`` site, checked, not assumed:

    - every ring site sits on the sensor site's body, on its own ray from the sensor site
      (robot.xml places each one 8 cm out along its axis), so a ray cast from the sensor
      site along a ring direction reads that rangefinder plus `radius`;
    - the body and its ancestors move on slide joints only, so the directions never turn
      and are read once here (`data` needs current kinematics).
    """
    sensor = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, "sensor")
    idx = np.asarray(sites, dtype=np.int64)
    body = int(model.site_bodyid[sensor])
    if sensor < 0 or (model.site_bodyid[idx] != body).any():
        raise ValueError("the rangefinder sites must be on the sensor site's body")
    while body > 0:
        joints = range(model.body_jntadr[body], model.body_jntadr[body] + model.body_jntnum[body])
        if any(model.jnt_type[j] != mujoco.mjtJoint.mjJNT_SLIDE for j in joints):
            raise ValueError("the sensor body must only translate for a fixed ring")
        body = int(model.body_parentid[body])
    directions = np.array(data.site_xmat[idx][:, 2::3])
    offset = data.site_xpos[idx] - data.site_xpos[sensor]
    radius = np.linalg.norm(offset, axis=1)
    if np.abs(offset - radius[:, None] * directions).max() > 1e-6 or np.ptp(radius) > 1e-6:
        raise ValueError("every rangefinder site must sit on its own ray from the sensor "
                         "site, all at one radius")
    return RangeRing(directions=directions, radius=float(radius.mean()))


class SubgoalSensor:
    """Visibility of a fixed list of subgoal instances from the robot's sensor site."""

    def __init__(self, model: mujoco.MjModel, subgoals: tuple[Subgoal, ...], rows: int,
                 cell_size: float, ring: RangeRing | None = None) -> None:
        self.model = model
        self.cell_size = cell_size
        self.site_id = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, "sensor")
        if self.site_id < 0:
            raise ValueError("the model has no 'sensor' site on the robot")
        self.subgoals = subgoals
        self.points_xy = np.array([((s.cell[1] + 0.5) * cell_size,
                                    (rows - s.cell[0] - 0.5) * cell_size) for s in subgoals],
                                  dtype=np.float64).reshape(-1, 2)
        self.geomgroup = np.zeros(mujoco.mjNGROUP, dtype=np.uint8)
        self.geomgroup[WALL_GROUP] = 1
        walls = np.flatnonzero(model.geom_group == WALL_GROUP)
        self._wall_lo = np.full((model.ngeom, 2), np.nan)
        self._wall_hi = np.full((model.ngeom, 2), np.nan)
        self._wall_lo[walls] = model.geom_pos[walls, :2] - model.geom_size[walls, :2]
        self._wall_hi[walls] = model.geom_pos[walls, :2] + model.geom_size[walls, :2]
        n = len(subgoals)
        self._vec = np.zeros((n, 3))
        self._dist = np.zeros(n)
        self._geomid = np.zeros(n, dtype=np.int32)
        self._init_fast_path(walls, ring, rows)

    def __getstate__(self) -> dict:
        """Pickle/deepcopy: `_flat_vec` is a view of `_all_vec` (observe writes one, casts
        the other); a copy would split them, so it is made again by `__setstate__`."""
        state = self.__dict__.copy()
        del state["_flat_vec"]
        return state

    def __setstate__(self, state: dict) -> None:
        self.__dict__.update(state)
        self._flat_vec = self._all_vec.reshape(-1)

    def _init_fast_path(self, walls: np.ndarray, ring: RangeRing | None, rows: int) -> None:
        """Tables and buffers of `observe`, built once per task: the hot path allocates as
        little as it can. The ring's directions are written into the ray buffer here, once
        (they are constant, see `RangeRing`); each observation rewrites only the rest."""
        n = len(self.subgoals)
        self.ring = ring
        k = 0 if ring is None else len(ring.directions)
        self._all_vec = np.zeros((n + k, 3))
        if ring is not None:
            self._all_vec[n:] = ring.directions
        self._flat_vec = self._all_vec.reshape(-1)
        self._all_dist = np.zeros(n + k)
        self._all_geomid = np.zeros(n + k, dtype=np.int32)
        self._rows = rows
        self._tol = GRAZE_TOLERANCE * self.cell_size
        self.min_ray = _MIN_RAY * self.cell_size
        """Rays shorter than this (m) are never cast: the instance is visible at distance 0."""
        near = self._tol * (1.0 + 1e-6) + _NEAR_SLACK
        # Python tuples, not arrays: `observe` handles one ray at a time in plain floats,
        # which for a few dozen rays beats numpy's per-call overhead several times over.
        centre = 0.5 * (self._wall_lo + self._wall_hi)
        band = 0.5 * (self._wall_hi - self._wall_lo) - near
        self._corner_band: list[tuple[float, float, float, float] | None] = (
            [None] * self.model.ngeom)
        for g in walls.tolist():  # per wall geom: centre and half size less the near band
            self._corner_band[g] = (*centre[g].tolist(), *band[g].tolist())
        self._wall_boxes = [(*self._wall_lo[g].tolist(), *self._wall_hi[g].tolist())
                            for g in walls.tolist()]
        self._points = [tuple(p) for p in self.points_xy.tolist()]
        self._at_cell: dict[tuple[int, int], list[int]] = {}
        for i, subgoal in enumerate(self.subgoals):
            self._at_cell.setdefault(tuple(subgoal.cell), []).append(i)

    def origin(self, data: mujoco.MjData) -> np.ndarray:
        """World position of the sensor site (a copy)."""
        return data.site_xpos[self.site_id].copy()

    def visible(self, data: mujoco.MjData) -> np.ndarray:
        """Boolean mask over `subgoals`: in line of sight from the sensor site."""
        origin = self.origin(data)
        n = len(self.subgoals)
        out = np.ones(n, dtype=bool)
        if n == 0:
            return out
        self._vec[:, :2] = self.points_xy - origin[:2]
        self._vec[:, 2] = 0.0
        cast = np.hypot(self._vec[:, 0], self._vec[:, 1]) > self.min_ray
        idx = np.flatnonzero(cast)
        if len(idx) == 0:
            return out
        vec = np.ascontiguousarray(self._vec[idx]).reshape(-1)
        dist = self._dist[:len(idx)]
        geomid = self._geomid[:len(idx)]
        mujoco.mj_multiRay(self.model, data, origin, vec, self.geomgroup, 1, -1, geomid, dist,
                           None, len(idx), mujoco.mjMAXVAL)
        hit = (dist >= 0.0) & (dist < 1.0)
        if not hit.any():
            return out
        rays, geoms = idx[hit], geomid[hit]
        chords = self._chords(origin, self._vec[rays], geoms)
        out[rays] = False
        # Only grazed corners (chord within tolerance, rare) need the ray followed further.
        for i, geom in zip(rays[chords <= self._tol], geoms[chords <= self._tol], strict=True):
            out[i] = self._clear_past(data, origin, self._vec[i], int(geom))
        return out

    def observe(self, data: mujoco.MjData) -> tuple[np.ndarray, np.ndarray]:
        """The visible mask (as `visible`) and the ring's readings (as the MJCF rangefinders:
        metres from each ring site, -1 for no hit), from one `mj_multiRay`.

        Needs the kinematics of the current state (`mj_kinematics`) and nothing else: the
        rays read the sensor site's position, and the walls are static. The ring rays start
        at the sensor site and see walls only; nothing else can cross them past the ring
        radius (the gold and the fingers hang inside the ring), which
        `tests/test_sim_sensors.py` checks against the rangefinders themselves.

        The line-of-sight results are read ray by ray in plain floats: each hit is blocked
        unless `_near_corner`, and only those few go to `_clear_of_all_walls`.
        """
        n = len(self.subgoals)
        origin = data.site_xpos[self.site_id]
        vec = self._all_vec
        np.subtract(self.points_xy, origin[:2], out=vec[:n, :2])
        ox, oy = origin.item(0), origin.item(1)
        short = self._short_rays(ox, oy)
        for i in short:  # never cast a zero-length ray: aim it anywhere, it is visible anyway
            vec[i, 0] = 1.0  # (and its result is not read)
        dist, geomid = self._all_dist, self._all_geomid
        mujoco.mj_multiRay(self.model, data, origin, self._flat_vec, self.geomgroup, 1, -1,
                           geomid, dist, None, len(dist), mujoco.mjMAXVAL)
        ranges = self._ring_readings(dist[n:])
        visible = [True] * n
        points, band = self._points, self._corner_band
        for i, t in enumerate(dist[:n].tolist()):
            # a wall before the target (distances in vector lengths)
            if 0.0 <= t < 1.0 and i not in short:
                px, py = points[i]
                vx, vy = px - ox, py - oy
                visible[i] = (_near_corner(ox, oy, vx, vy, t, band[geomid.item(i)])
                              and self._clear_of_all_walls(data, origin, vx, vy))
        return np.array(visible, dtype=bool), ranges

    def _short_rays(self, x: float, y: float) -> list[int]:
        """Instances whose ray from (x, y) would be (near) zero length. Only an instance of
        the cell the sensor is in can be within `_MIN_RAY` cells of it, so only those are
        measured."""
        here = self._at_cell.get(cell_of_xy(x, y, self._rows, self.cell_size))
        if not here:
            return []
        points = self._points
        return [i for i in here
                if math.hypot(points[i][0] - x, points[i][1] - y) <= self.min_ray]

    def _ring_readings(self, dist: np.ndarray) -> np.ndarray:
        """Distances cast from the sensor site → rangefinder readings from the ring sites."""
        if self.ring is None:
            return dist[:0].copy()
        return np.where(dist < 0.0, -1.0, dist - self.ring.radius)  # a miss: -1, as the sensor

    def _clear_of_all_walls(self, data: mujoco.MjData, origin: np.ndarray, vx: float,
                            vy: float) -> bool:
        """For the segment from `origin` along (vx, vy): no wall box holds a chord over the
        tolerance.

        The whole-path form of `_clear_past`'s rule (which follows the ray wall by wall with
        `mj_ray`): a segment is clear iff every box it enters is only grazed. Boxes it misses
        have chord 0. A segment exactly along a face line (0/0 in the slab test) falls back
        to `_clear_ray_reference`.
        """
        sx, sy = origin.item(0), origin.item(1)
        length, tol = math.hypot(vx, vy), self._tol
        for lox, loy, hix, hiy in self._wall_boxes:
            x_in, x_out = _slab_1d(lox - sx, hix - sx, vx)
            y_in, y_out = _slab_1d(loy - sy, hiy - sy, vy)
            if x_in is None or y_in is None:  # along a face line: let the reference decide
                vec = np.array([vx, vy, 0.0])
                return self._clear_ray_reference(data, origin, vec)
            t_in = max(x_in, y_in, 0.0)
            t_out = min(x_out, y_out, 1.0)
            if (t_out - t_in) * length > tol:
                return False
        return True

    def _clear_ray_reference(self, data: mujoco.MjData, origin: np.ndarray,
                             vec: np.ndarray) -> bool:
        """One ray through the reference rule: first wall by `mj_ray`, then `_clear_past`."""
        hit = np.zeros(1, dtype=np.int32)
        d = mujoco.mj_ray(self.model, data, origin, vec, self.geomgroup, 1, -1, hit)
        if not 0.0 <= d < 1.0:
            return True
        return self._clear_past(data, origin, vec, int(hit[0]))

    def _chords(self, origin: np.ndarray, vecs: np.ndarray, geoms: np.ndarray) -> np.ndarray:
        """Chord length (m) of each segment origin→origin+vec inside its hit wall box."""
        lo, hi = self._wall_lo[geoms], self._wall_hi[geoms]
        delta = vecs[:, :2]
        start = origin[:2]
        with np.errstate(divide="ignore", invalid="ignore"):
            a = (lo - start) / delta
            b = (hi - start) / delta
        flat = np.abs(delta) < 1e-15
        inside = (lo <= start) & (start <= hi)
        t_lo = np.where(flat, np.where(inside, -np.inf, np.inf), np.minimum(a, b))
        t_hi = np.where(flat, np.where(inside, np.inf, -np.inf), np.maximum(a, b))
        t_in = np.maximum(t_lo.max(axis=1), 0.0)
        t_out = np.minimum(t_hi.min(axis=1), 1.0)
        return np.clip(t_out - t_in, 0.0, None) * np.hypot(delta[:, 0], delta[:, 1])

    def _clear_past(self, data: mujoco.MjData, origin: np.ndarray, vec: np.ndarray,
                    geom: int) -> bool:
        """Follow a ray that hit `geom`: clear iff every wall it enters is only grazed."""
        start = origin.copy()
        target = origin + vec
        for _ in range(_MAX_PASSES):
            t_in, t_out = self._slab(start, target - start, geom)
            chord = max(0.0, t_out - t_in) * math.hypot(*(target - start)[:2])
            if chord > GRAZE_TOLERANCE * self.cell_size:
                return False
            start = start + (target - start) * t_out
            rest = target - start
            if math.hypot(rest[0], rest[1]) <= _MIN_RAY * self.cell_size:
                return True
            hit = np.zeros(1, dtype=np.int32)
            # Nudge past the exit face so the ray does not re-hit the box it leaves.
            nudge = start + rest * (1e-9 / max(math.hypot(rest[0], rest[1]), 1e-12))
            d = mujoco.mj_ray(self.model, data, nudge, target - nudge, self.geomgroup, 1, -1,
                              hit)
            if not 0.0 <= d < 1.0:
                return True
            start, geom = nudge, int(hit[0])
        return False

    def _slab(self, start: np.ndarray, delta: np.ndarray, geom: int) -> tuple[float, float]:
        """Entry and exit parameters of the segment start + t·delta in the wall box (2-D)."""
        lo, hi = self._wall_lo[geom], self._wall_hi[geom]
        t_in, t_out = 0.0, 1.0
        for axis in (0, 1):
            if abs(delta[axis]) < 1e-15:
                if not lo[axis] <= start[axis] <= hi[axis]:
                    return 0.0, 0.0
                continue
            a = (lo[axis] - start[axis]) / delta[axis]
            b = (hi[axis] - start[axis]) / delta[axis]
            t_in, t_out = max(t_in, min(a, b)), min(t_out, max(a, b))
        return t_in, max(t_in, t_out)


def _near_corner(ox: float, oy: float, vx: float, vy: float, t: float,
                 band: tuple[float, float, float, float] | None) -> bool:
    """A ray from (ox, oy) along (vx, vy) that hits its wall box at parameter `t` may only
    graze it: its hit point lies within the graze tolerance of the box's corner lines on
    *both* axes (`band`: the box's centre and its half size less that tolerance).

    Why the others are blocked without a chord: the hit point is where the segment enters
    the box. If it leaves through the opposite face, its chord is at least the box's width
    (a whole cell). If through an adjacent face, the entry point, the shared corner and the
    exit point make a right triangle whose hypotenuse is the chord, so the chord is at least
    the entry point's distance to that corner. A chord within the tolerance therefore puts
    the entry point within the tolerance of a corner, on each axis, i.e. at least half the
    box's size less the tolerance from its centre. (`_NEAR_SLACK` covers the rounding of
    `t`.)
    """
    if band is None:  # not a wall (rays only see the wall group): blocked outright
        return False
    cx, cy, hx, hy = band
    return abs(ox + vx * t - cx) >= hx and abs(oy + vy * t - cy) >= hy


def _slab_1d(lo: float, hi: float, delta: float) -> tuple[float | None, float]:
    """Entry and exit parameters of start + t·delta in the slab [start+lo, start+hi] along
    one axis, as numpy's division would give them: a ray parallel to the slab is inside it
    for every t or for none; (None, 0) when it runs exactly along a face (0/0)."""
    if delta != 0.0:
        a, b = lo / delta, hi / delta
    elif lo == 0.0 or hi == 0.0:
        return None, 0.0
    else:  # x / ±0 is ±inf by the signs of x and of the zero, as IEEE (and numpy) have it
        sign = math.copysign(1.0, delta)
        a, b = math.copysign(math.inf, lo) * sign, math.copysign(math.inf, hi) * sign
    return (a, b) if a <= b else (b, a)
