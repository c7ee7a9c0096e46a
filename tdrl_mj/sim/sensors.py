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
"""

from __future__ import annotations

import math

import mujoco
import numpy as np

from tdrl_mj.sim.mjcf import WALL_GROUP
from tdrl_mj.world.geometry import GRAZE_TOLERANCE
from tdrl_mj.world.subgoals import Subgoal

_MIN_RAY = 1e-9
_MAX_PASSES = 64


class SubgoalSensor:
    """Visibility of a fixed list of subgoal instances from the robot's sensor site."""

    def __init__(self, model: mujoco.MjModel, subgoals: tuple[Subgoal, ...], rows: int,
                 cell_size: float) -> None:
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
        cast = np.hypot(self._vec[:, 0], self._vec[:, 1]) > _MIN_RAY * self.cell_size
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
        for i, geom in zip(rays[chords <= GRAZE_TOLERANCE * self.cell_size],
                           geoms[chords <= GRAZE_TOLERANCE * self.cell_size], strict=True):
            out[i] = self._clear_past(data, origin, self._vec[i], int(geom))
        return out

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
