"""The physics wrapper: one MjModel/MjData per layout, ids looked up once, named queries.

`Physics` owns the MuJoCo objects of one layout. A new task (start, gold) in the same layout
is a pure state write (`set_task`), so an episode reset costs microseconds, not a compile.
Every id the hot loop needs is resolved in `PhysicsIds` at construction; the primitives read
`physics.data` through those ids and never look a name up while stepping.

Determinism: `set_task` starts from `mj_resetData` (which also zeroes the solver warm-start
and the sleep state), so the same task and the same primitives give bitwise-equal states on
the same machine; `state_hash` fingerprints that. `capture_state`/`restore_state` copy the
whole `MjData` (`mj_copyData`), the only save/restore that keeps warm-start *and* the sleep
state, so a restored run continues bitwise like the original.
"""

from __future__ import annotations

import hashlib
import math
from dataclasses import dataclass

import mujoco
import numpy as np

from tdrl_mj.sim import native as compiled
from tdrl_mj.sim.errors import SimulationError
from tdrl_mj.sim.health import StateBounds
from tdrl_mj.sim.ids import PhysicsIds
from tdrl_mj.sim.mjcf import SimConfig, build_model, cell_center_xy, cell_of_xy
from tdrl_mj.world.layout import Cell, Layout

ROBOT_ACTUATORS = ("base_x", "base_y", "lift", "finger_left", "finger_right")


@dataclass(frozen=True)
class PhysicsState:
    """A full copy of the simulation state (see `Physics.capture_state`)."""

    data: mujoco.MjData
    start: Cell
    gold: Cell
    warnings: tuple[int, ...]


class Physics:
    """MuJoCo model and data of one layout, with the task placed by `set_task`.

    `model` may be passed to reuse a model already compiled by ``build_model(layout, config)``
    (with the same config); otherwise one is built. The task starts as the layout's own
    (its start, or the first free cell other than the gold).
    """

    def __init__(self, layout: Layout, config: SimConfig | None = None,
                 model: mujoco.MjModel | None = None, native: bool | None = None) -> None:
        self.layout = layout
        self.config = config or SimConfig()
        self.model = model if model is not None else build_model(layout, self.config)
        self.data = mujoco.MjData(self.model)
        self.ids = PhysicsIds.lookup(self.model)
        self.rows, self.cols = layout.shape
        self.cell_size = self.config.cell_size
        self.timestep = float(self.model.opt.timestep)
        self.elliptic_cone = self.model.opt.cone == mujoco.mjtCone.mjCONE_ELLIPTIC
        self.bounds = StateBounds.derive(self.model, layout, self.ids, self.config)
        """What a possible state is (`tdrl_mj.sim.health`), checked by `check_health`."""
        """Friction cone type, read once (`model.opt` builds a wrapper on every access)."""
        self._warning_number = self.data.warning.number
        """A view of MuJoCo's warning counters (the same memory: it follows every step)."""
        self.native = _bind_native(self, native)
        """The compiled controller (`tdrl_mj.sim.native`), or None for the Python one.
        `native=None` follows ``$TDRL_MJ_NATIVE`` (default: compiled when a C compiler is
        there); False forces the Python reference; True requires the compiled path."""
        self.start: Cell
        self.gold: Cell
        start = layout.start if layout.start is not None else _first_other(layout, layout.gold)
        self.set_task(start, layout.gold)

    # ----------------------------------------------------------------- task
    def set_task(self, start: Cell, gold: Cell) -> None:
        """Place the robot on `start` and the gold on `gold`: a state write, no recompile.

        Resets the data first (time 0, zero velocities, warm-start and sleep state cleared) so
        the result depends only on (layout, start, gold). `start` may equal `gold`: the gantry
        stands over the gold without touching it (renderers use this to draw any grid state).
        """
        for what, cell in (("start", start), ("gold", gold)):
            if not self.layout.is_free(cell):
                raise ValueError(f"{self.layout.label}: {what} {cell} is not a free cell")
        m, d, ids = self.model, self.data, self.ids
        mujoco.mj_resetData(m, d)
        sx, sy = self.cell_center(start)
        gx, gy = self.cell_center(gold)
        d.qpos[ids.base_q:ids.base_q + 2] = (sx, sy)
        d.act[ids.base_a:ids.base_a + 2] = (sx, sy)  # servo setpoints start where the base is
        d.ctrl[ids.base_u:ids.base_u + 2] = (sx, sy)
        d.qpos[ids.gold_q:ids.gold_q + 7] = (gx, gy, self.config.gold_half_size, 1, 0, 0, 0)
        mujoco.mj_forward(m, d)
        self.start, self.gold = start, gold
        self._set_warning_baseline(self._warning_counts())

    # ----------------------------------------------------------------- queries
    def cell_center(self, cell: Cell) -> tuple[float, float]:
        """World (x, y) of a cell's centre."""
        return cell_center_xy(cell, self.rows, self.cell_size)

    def nearest_cell(self, x: float, y: float) -> Cell:
        """The cell containing world point (x, y), i.e. the one whose centre is nearest."""
        return cell_of_xy(x, y, self.rows, self.cell_size)

    def base_xy(self) -> np.ndarray:
        """World (x, y) of the base centre (a copy)."""
        q = self.ids.base_q
        return self.data.qpos[q:q + 2].copy()

    def base_cell(self) -> Cell:
        """The cell the base centre is in."""
        q, qpos = self.ids.base_q, self.data.qpos
        return self.nearest_cell(qpos.item(q), qpos.item(q + 1))

    def gold_pos(self) -> np.ndarray:
        """World (x, y, z) of the gold's centre (a copy)."""
        q = self.ids.gold_q
        return self.data.qpos[q:q + 3].copy()

    def sensordata(self) -> np.ndarray:
        """All sensor values (16 rangefinders first) for the current state, as a copy.

        Sensors are normally skipped inside `mj_step` (`SimConfig.sensors_in_step`); this
        evaluates them with one `mj_forward`, which recomputes derived quantities only and
        leaves the state (and so every later step) bitwise unchanged.
        """
        m, d = self.model, self.data
        flags = m.opt.disableflags
        m.opt.disableflags = flags & ~int(mujoco.mjtDisableBit.mjDSBL_SENSOR)
        try:
            mujoco.mj_forward(m, d)
        finally:
            m.opt.disableflags = flags
        return d.sensordata.copy()

    @property
    def time(self) -> float:
        return float(self.data.time)

    def state_hash(self) -> str:
        """sha256 of qpos, qvel, act, qacc_warmstart and time: equal hashes mean equal futures
        (on the same machine and build)."""
        d = self.data
        h = hashlib.sha256()
        for array in (d.qpos, d.qvel, d.act, d.qacc_warmstart):
            h.update(np.ascontiguousarray(array).tobytes())
        h.update(np.float64(d.time).tobytes())
        return h.hexdigest()

    # ----------------------------------------------------------------- health
    def _warning_counts(self) -> np.ndarray:
        return np.array(self._warning_number, dtype=np.int64)

    def _set_warning_baseline(self, counts: np.ndarray) -> None:
        """The counters a healthy state may show (`check_health` raises above them)."""
        self._warnings = counts
        self._warning_total = int(counts.sum())

    def check_health(self, context: str) -> None:
        """Raise `SimulationError` naming `context` if the state is non-finite, MuJoCo has
        issued a warning since `set_task` (bad qpos/qvel/qacc, full contact or constraint
        buffers, ...), or the state is finite but impossible (`self.bounds`: the base outside
        the map or in a wall, the gold outside the arena, a joint faster than its actuator
        can drive it). MuJoCo auto-resets after a bad qacc, so the warning counter is what
        reveals it.

        Runs after every primitive, so a healthy state is recognised with three sums and
        `StateBounds.holds`: a sum is finite whenever every entry is (a NaN or an inf anywhere
        makes it NaN or inf), and the counters only grow between `set_task`/`restore_state`,
        so an unchanged total means no new warning. Anything else — or a finite state whose
        sum overflows — goes to `_check_health_reference`, which decides and names the
        fault."""
        if not self.is_healthy():
            self._check_health_reference(context)

    def is_healthy(self) -> bool:
        """The fast half of `check_health`: True means healthy for certain; False means
        `check_health` must look (and will raise, unless a finite sum overflowed)."""
        d = self.data  # sums of short arrays: builtin sum over tolist beats numpy's reductions
        qpos, qvel = d.qpos.tolist(), d.qvel.tolist()
        return (math.isfinite(sum(qpos) + sum(qvel) + sum(d.act.tolist()))
                and sum(self._warning_number.tolist()) == self._warning_total
                and self.bounds.holds(qpos, qvel))

    def _check_health_reference(self, context: str) -> None:
        """The obvious check: every qpos, qvel and act finite; no counter above its value at
        `set_task`; then `StateBounds.violation`. (In this order: after a MuJoCo reset the
        base stands at the origin, and the warning is the fault to name.)"""
        d = self.data
        for name in ("qpos", "qvel", "act"):
            if not np.isfinite(getattr(d, name)).all():
                raise SimulationError(f"{context}: non-finite {name} at t={d.time:.3f} s")
        counts = self._warning_counts()
        raised = np.flatnonzero(counts > self._warnings)
        if raised.size:
            names = ", ".join(f"{mujoco.mjtWarning(int(i)).name} (x{counts[i]})" for i in raised)
            raise SimulationError(f"{context}: MuJoCo warning {names} at t={d.time:.3f} s")
        fault = self.bounds.violation(d.qpos, d.qvel)
        if fault is not None:
            raise SimulationError(f"{context}: impossible state, {fault} at t={d.time:.3f} s")

    # ----------------------------------------------------------------- save / restore
    def __getstate__(self) -> dict:
        """Pickle/deepcopy support: the compiled binding holds raw pointers into this
        process's model and data, so it is left out and rebuilt by `__setstate__`, and so is
        the view of the warning counters."""
        state = self.__dict__.copy()
        state["native"] = self.native is not None
        state["_awake"] = {name: getattr(self.data, name) for name in _AWAKE_COUNTERS}
        del state["_warning_number"]
        return state

    def __setstate__(self, state: dict) -> None:
        """The copy's data is a fresh `MjData` of its own model, filled by `mj_copyData`
        (warm-start and sleep state included, as `restore_state` does), so it steps
        bitwise like the original; then the compiled path is bound again when the original
        had it (and this process can build it)."""
        bound, awake = state.pop("native"), state.pop("_awake")
        self.__dict__.update(state)
        data = mujoco.MjData(self.model)
        mujoco.mj_copyData(data, self.model, state["data"])
        for name, value in awake.items():  # MjData's own pickle loses these (mujoco 4.1)
            setattr(data, name, value)
        self.data = data
        self._warning_number = data.warning.number
        self.native = _bind_native(self, None if bound else False)

    def capture_state(self) -> PhysicsState:
        """A full copy of the data (warm-start and sleep state included) and the task."""
        copy = mujoco.MjData(self.model)
        mujoco.mj_copyData(copy, self.model, self.data)
        return PhysicsState(copy, self.start, self.gold, tuple(int(n) for n in self._warnings))

    def restore_state(self, state: PhysicsState) -> None:
        """Return to a captured state; the run then continues bitwise as it did after it."""
        mujoco.mj_copyData(self.data, self.model, state.data)
        self.start, self.gold = state.start, state.gold
        self._set_warning_baseline(np.array(state.warnings, dtype=np.int64))


_AWAKE_COUNTERS = ("nbody_awake", "ntree_awake", "nv_awake", "nparent_awake")
"""Sleep counters of `MjData` that its pickle does not keep (it restores every array, and
these as if all awake): copied by hand, or the next `mj_step` fails ("found sleeping tree")
or steps differently."""


def _bind_native(physics: Physics, native: bool | None) -> compiled.NativeController | None:
    return None if native is False else compiled.bind(physics, required=native is True)


def _first_other(layout: Layout, gold: Cell) -> Cell:
    return next(c for c in layout.free_cells if c != gold)
