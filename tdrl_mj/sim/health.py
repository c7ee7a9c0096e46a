"""Physically possible states: the bounds `Physics.check_health` holds after every primitive.

Why: a finite state can still be impossible — a base driven through a wall by a bad state
write, a gold flung kilometres by a solver blow-up — and every later observation would then
be nonsense (a cell outside ``observation_space``, a wall cell the grid model calls
unreachable) without any error. A healthy run never comes near these bounds, so checking
them changes nothing but turns such a run into a `SimulationError`.

The bounds, all read from the model and the layout (none is a tuned number):

- the base centre lies inside the map and in a free cell. Walls are whole cells and the
  base frame (0.34 m) cannot pass between them, so a centre in a wall cell means the frame
  is inside the wall;
- the gold's centre lies over the map (x, y) and between the floor and the top of the walls
  (z); nothing in the model can lift it higher: only the fingers touch it;
- no actuated joint is faster than `SPEED_MARGIN` times its servo's slew limit (the rate at
  which its setpoint may move, ``actuator_dynprm[1]`` of the ``pid`` actuator): a critically
  damped servo tracking a ramp overshoots the ramp's speed by at most e⁻² ≈ 13.5 %, and a
  rebound from a wall returns at most the speed it came with, so the margin of 2 is wide;
- the gold is no faster than `SPEED_MARGIN` times what carrying it can give (the base's
  two axes, the lift and a finger at their slew limits, added) plus a fall from the top of
  the walls (√(2 g h)), and spins no faster than that speed at its half edge (contacts
  on its faces are all that can turn it).

`StateBounds.holds` is the per-primitive fast path (plain floats); `StateBounds.violation`
is its obvious reference, which names the fault; a test checks they agree.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco
import numpy as np

from tdrl_mj.sim.ids import PhysicsIds
from tdrl_mj.sim.mjcf import SimConfig, cell_of_xy
from tdrl_mj.world.layout import Layout

SPEED_MARGIN = 2.0
"""Factor on the actuators' slew limits that no healthy joint speed reaches (see above)."""


@dataclass(frozen=True)
class StateBounds:
    """The limits of a possible state for one model and layout (see the module docstring)."""

    rows: int
    cols: int
    cell_size: float
    free: tuple[tuple[bool, ...], ...]
    """free[r][c]: cell (r, c) is not a wall."""
    base_q: int
    base_v: int
    gold_q: int
    gold_v: int
    joint_speeds: tuple[tuple[int, float], ...]
    """(qvel address, largest speed) of every actuated joint: base x, base y, lift, fingers."""
    gold_z: tuple[float, float]
    gold_speed: float
    gold_spin: float
    """Largest angular speed of the gold, rad/s."""

    @classmethod
    def derive(cls, model: mujoco.MjModel, layout: Layout, ids: PhysicsIds,
               config: SimConfig) -> StateBounds:
        """The bounds for `model` built from `layout` with `config` (`ids`: its addresses)."""
        cell_size, wall_height = config.cell_size, config.wall_height
        slew = {name: float(model.actuator_dynprm[model.actuator(name).id, 1])
                for name in ("base_x", "base_y", "lift", "finger_left", "finger_right")}
        addresses = {"base_x": ids.base_v, "base_y": ids.base_v + 1, "lift": ids.lift_v,
                     "finger_left": ids.finger_v[0], "finger_right": ids.finger_v[1]}
        gravity = float(np.linalg.norm(model.opt.gravity))
        carried = (math.hypot(slew["base_x"], slew["base_y"]) + slew["lift"]
                   + max(slew["finger_left"], slew["finger_right"]))
        rows, cols = layout.shape
        gold_speed = SPEED_MARGIN * (carried + math.sqrt(2.0 * gravity * wall_height))
        return cls(
            rows=rows, cols=cols, cell_size=cell_size,
            free=tuple(tuple(layout.is_free((r, c)) for c in range(cols)) for r in range(rows)),
            base_q=ids.base_q, base_v=ids.base_v, gold_q=ids.gold_q, gold_v=ids.gold_v,
            joint_speeds=tuple((addresses[n], SPEED_MARGIN * slew[n]) for n in addresses),
            gold_z=(0.0, wall_height),
            gold_speed=gold_speed, gold_spin=gold_speed / config.gold_half_size)

    def free_cell(self, cell: tuple[int, int]) -> bool:
        """`cell` lies in the map and is not a wall."""
        r, c = cell
        return 0 <= r < self.rows and 0 <= c < self.cols and self.free[r][c]

    def base_cell(self, x: float, y: float) -> tuple[int, int] | None:
        """The cell of a base centre at (x, y) when it is a free cell of the map, else None
        (the range is tested first, so a huge finite coordinate cannot overflow `floor`)."""
        s = self.cell_size
        if not (0.0 <= x < self.cols * s and 0.0 <= y < self.rows * s):
            return None
        cell = cell_of_xy(x, y, self.rows, s)
        return cell if self.free_cell(cell) else None

    def holds(self, qpos: list[float], qvel: list[float]) -> bool:
        """True when the (finite) state is within every bound; runs after every primitive,
        so on Python floats (a dozen comparisons; numpy's per-call cost would dominate)."""
        s, b, g = self.cell_size, self.base_q, self.gold_q
        if self.base_cell(qpos[b], qpos[b + 1]) is None:
            return False
        gx, gy, gz = qpos[g], qpos[g + 1], qpos[g + 2]
        if not (0.0 <= gx <= self.cols * s and 0.0 <= gy <= self.rows * s
                and self.gold_z[0] <= gz <= self.gold_z[1]):
            return False
        for adr, limit in self.joint_speeds:
            if abs(qvel[adr]) > limit:
                return False
        v = self.gold_v
        return (qvel[v] ** 2 + qvel[v + 1] ** 2 + qvel[v + 2] ** 2 <= self.gold_speed ** 2
                and qvel[v + 3] ** 2 + qvel[v + 4] ** 2 + qvel[v + 5] ** 2 <= self.gold_spin ** 2)

    def violation(self, qpos: np.ndarray, qvel: np.ndarray) -> str | None:
        """The obvious check: what is impossible about the (finite) state, or None."""
        s, b, g = self.cell_size, self.base_q, self.gold_q
        x, y = float(qpos[b]), float(qpos[b + 1])
        if not (0.0 <= x < self.cols * s and 0.0 <= y < self.rows * s):
            return f"base centre ({x:.3g}, {y:.3g}) m outside the map"
        cell = cell_of_xy(x, y, self.rows, s)
        if not self.free_cell(cell):
            return f"base centre ({x:.3f}, {y:.3f}) m inside wall cell {cell}"
        gold = np.asarray(qpos[g:g + 3], dtype=np.float64)
        extent = np.array([self.cols * s, self.rows * s, self.gold_z[1]])
        if (gold < [0.0, 0.0, self.gold_z[0]]).any() or (gold > extent).any():
            return f"gold at ({gold[0]:.3g}, {gold[1]:.3g}, {gold[2]:.3g}) m outside the arena"
        for adr, limit in self.joint_speeds:
            if abs(float(qvel[adr])) > limit:
                return (f"joint speed {float(qvel[adr]):.3g} m/s (dof {adr}) above what its "
                        f"actuator can produce ({limit:.3g} m/s)")
        speed = float(np.linalg.norm(qvel[self.gold_v:self.gold_v + 3]))
        if speed > self.gold_speed:
            return f"gold speed {speed:.3g} m/s above what the robot can give it"
        spin = float(np.linalg.norm(qvel[self.gold_v + 3:self.gold_v + 6]))
        if spin > self.gold_spin:
            return f"gold spin {spin:.3g} rad/s above what the robot can give it"
        return None
