"""The five primitives as closed-loop controllers over real physics.

A move writes the neighbouring cell's centre as the base servos' target. The servos are
MuJoCo ``pid`` actuators with a slew-rate limit (robot.xml), so the setpoint ramps inside
MuJoCo and Python only checks progress between batches of ``mj_step(nstep=batch_steps)``.
Nothing here looks at the layout: if a wall is in the way, the base frame hits it and stops,
the controller sees the base pressed against a contact without progress, and drives back to
its own cell centre. GRAB lowers the lift, closes the fingers and lifts; it succeeds only when
both fingers touch the gold and the gold is clear of the floor.

Every primitive ends settled (or out of budget) and with `Physics.check_health` passed, so the
next one starts from a valid world.

The controllers here are the reference. Without a recorder and without actuator noise,
`execute` runs their C port (`tdrl_mj.sim.native`, bound as `Physics.native`): the same
`mj_step` batches, ctrl writes and comparisons in one call, bitwise-equal states
(tests/test_native.py).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple, Protocol

import mujoco
import numpy as np

from tdrl_mj.sim.errors import SimulationError, mujoco_failure
from tdrl_mj.sim.native import NativeController
from tdrl_mj.sim.physics import Physics
from tdrl_mj.world.actions import MOVES, Action
from tdrl_mj.world.layout import Cell


@dataclass(frozen=True)
class PrimitiveOutcome:
    """What one primitive did, as the physics decided it."""

    cell: Cell
    """The cell the base ended in."""
    blocked: bool
    """A move that did not reach its neighbour (stopped by contact); False for GRAB."""
    grabbed: bool
    """GRAB only: the gold is held between both fingers, clear of the floor."""
    physics_steps: int
    """Number of `mj_step` steps the primitive took."""
    peak_contact_force: float
    """Largest contact normal force seen (N), sampled at the end of every batch of steps."""
    sim_time: float
    """Simulated duration of the primitive, seconds (``physics_steps * timestep``)."""


_mj_step = mujoco.mj_step
"""The step function `_Run` calls between batches, looked up as a module global on every
batch: `tdrl-mj bench sim` swaps it for a recording one (`bench._replayed_step_rate`)."""


class StepRecorder(Protocol):
    """Watches the physics step by step (videos); it reads the data and never writes it."""

    next_time: float
    """Sim time at which `capture` wants to be called next (inf: never again)."""

    def capture(self, data: mujoco.MjData) -> None:
        """Called after the first step whose time reaches `next_time`."""
        ...


class _Run:
    """Steps the physics in C batches within a step budget, tracking steps and peak force.

    With a `recorder`, each batch is stepped one `mj_step` at a time so that frames land on
    their sim times. The controller acts only between batches, so the states are bitwise
    those of the batched run (``mj_step(nstep=n)`` is n single steps in C).

    `step` runs once per batch, ~5 times a primitive, so it is kept lean: the model, data
    and batch size are looked up once, and the contact scan only runs when MuJoCo reports
    contacts.
    """

    def __init__(self, physics: Physics, budget: int,
                 recorder: StepRecorder | None = None) -> None:
        self.model, self.data = physics.model, physics.data
        self.batch = physics.config.batch_steps
        self.elliptic = physics.elliptic_cone
        self.remaining = budget
        self.steps = 0
        self.peak_force = 0.0
        self.recorder = recorder

    def step(self) -> bool:
        """One batch; False (and no step) once the budget is spent."""
        n = self.batch if self.remaining > self.batch else self.remaining
        if n <= 0:
            return False
        if self.recorder is None:
            _mj_step(self.model, self.data, n)
        else:
            _step_recorded(self.model, self.data, n, self.recorder)
        self.steps += n
        self.remaining -= n
        if self.data.ncon:
            force = self._max_normal_force()
            if force > self.peak_force:
                self.peak_force = force
        return True

    def _max_normal_force(self) -> float:
        d = self.data
        if self.elliptic:  # the first constraint row of an elliptic contact is its normal force
            adr = d.contact.efc_address
            adr = adr[adr >= 0]
            return float(d.efc_force[adr].max()) if adr.size else 0.0
        wrench = np.zeros(6)
        peak = 0.0
        for i in range(d.ncon):  # pyramidal cones: let MuJoCo decode the pyramid
            mujoco.mj_contactForce(self.model, d, i, wrench)
            peak = max(peak, float(wrench[0]))
        return peak


def _step_recorded(model: mujoco.MjModel, data: mujoco.MjData, n: int,
                   recorder: StepRecorder) -> None:
    """`n` single steps, calling the recorder whenever sim time reaches its next frame."""
    for _ in range(n):
        mujoco.mj_step(model, data)
        if data.time >= recorder.next_time:
            recorder.capture(data)


def execute(physics: Physics, action: Action | int,
            rng: np.random.Generator | None = None,
            recorder: StepRecorder | None = None, *,
            last_cell: Cell | None = None) -> PrimitiveOutcome:
    """Run one primitive to completion and report its outcome.

    `rng` drives the optional actuator noise (`SimConfig.actuator_noise_std`); it is never
    drawn from when the noise is 0, and a positive noise without an `rng` is an error (no
    hidden global RNG). `recorder` (videos) sees the state after every step; the outcome
    and the final state are the same with or without it.

    A fault raises `SimulationError` naming the primitive and the cell it started from:
    the base's cell before it, checked possible (`start_cell`), and after it the whole of
    `Physics.check_health` — on either path, so the compiled one needs no copy of it.
    `last_cell` (the caller's last settled cell) is named when the base position is
    already non-finite at the start.
    """
    action = action if type(action) is Action else Action(action)
    cfg = physics.config
    if cfg.actuator_noise_std > 0 and rng is None:
        raise ValueError("actuator_noise_std > 0 needs an explicit numpy Generator (rng=...)")
    noise = rng if cfg.actuator_noise_std > 0 else None
    compiled = physics.native if recorder is None and noise is None else None
    here = start_cell(physics, action, last_cell)
    there: Cell | None = None
    try:
        if action is Action.GRAB:
            grabbed, steps, peak = _execute_grab(physics, compiled, recorder)
        else:
            grabbed = False
            there, steps, peak = _execute_move(physics, action, here, compiled, recorder,
                                               noise)
    except mujoco.FatalError as exc:  # the compiled path raises the same
        raise mujoco_failure(str(exc)) from exc
    if not physics.is_healthy():  # the message is only built for a fault
        physics.check_health(f"{action.name} from {here}")
    cell = physics.base_cell()
    return PrimitiveOutcome(cell=cell, blocked=there is not None and cell != there,
                            grabbed=grabbed, physics_steps=steps, peak_contact_force=peak,
                            sim_time=steps * physics.timestep)


def start_cell(physics: Physics, action: Action, last_cell: Cell | None = None) -> Cell:
    """The base's cell before `action`; `SimulationError` if the base is not finite or not
    in a free cell of the map (a state written from outside: a primitive always ends in
    one), since no primitive can start from there."""
    q, qpos = physics.ids.base_q, physics.data.qpos
    x, y = qpos.item(q), qpos.item(q + 1)
    if not (math.isfinite(x) and math.isfinite(y)):
        where = f"{last_cell} (last settled)" if last_cell is not None else "an unknown cell"
        raise SimulationError(f"{action.name} from {where}: non-finite base position "
                              f"({x}, {y}) at t={physics.time:.3f} s")
    here = physics.bounds.base_cell(x, y)
    if here is None:
        where = physics.nearest_cell(x, y) if abs(x) + abs(y) < 1e9 else "outside the map"
        raise SimulationError(f"{action.name} from {where}: impossible state, the base "
                              f"centre ({x:.3g}, {y:.3g}) m is not in a free cell of the map "
                              f"at t={physics.time:.3f} s")
    return here


def _execute_grab(physics: Physics, compiled: NativeController | None,
                  recorder: StepRecorder | None) -> tuple[bool, int, float]:
    """(held, physics steps, peak force) of a grab, compiled or by the reference."""
    budget = physics.config.grab_budget_steps
    if compiled is not None:
        return compiled.grab(budget)
    run = _Run(physics, budget, recorder)
    return _grab(physics, run), run.steps, run.peak_force


def _execute_move(physics: Physics, action: Action, here: Cell,
                  compiled: NativeController | None,
                  recorder: StepRecorder | None, noise: np.random.Generator | None
                  ) -> tuple[Cell, int, float]:
    """(the neighbour aimed at, physics steps, peak force) of a move, compiled or by the
    reference."""
    there, travel = _move_targets(here, action)
    budget = physics.config.move_budget_steps
    if compiled is not None:
        steps, peak = compiled.move(physics.cell_center(here), physics.cell_center(there),
                                    travel, budget)
        return there, steps, peak
    run = _Run(physics, budget, recorder)
    _move(physics, run, here, there, travel, noise)
    return there, run.steps, run.peak_force


# --------------------------------------------------------------------------- moves
def _move_targets(here: Cell, action: Action) -> tuple[Cell, tuple[float, float]]:
    """(neighbour, world travel direction) of a move from cell `here`."""
    dr, dc = MOVES[action]
    travel = (float(dc), float(-dr))  # world direction: +x east, +y north (row 0 is north)
    return (here[0] + dr, here[1] + dc), travel


def _move(physics: Physics, run: _Run, here: Cell, there: Cell, travel: tuple[float, float],
          noise: np.random.Generator | None) -> None:
    """Drive to the neighbour's centre; if stopped by contact, drive back. (The reference of
    `tdrl_mj.sim.native`'s ``tdrl_move``; the caller reads the cell the base settled in.)"""
    if not _drive(physics, run, physics.cell_center(there), noise, travel):
        _drive(physics, run, physics.cell_center(here), None, None)


def _drive(physics: Physics, run: _Run, target: tuple[float, float],
           noise: np.random.Generator | None, travel: tuple[float, float] | None) -> bool:
    """Servo the base to `target` until settled (True), out of budget (False) or, when a
    `travel` direction is given, pressed against a contact ahead without progress (False).

    The loop body runs once per batch; it reads the base state as Python floats
    (``ndarray.item``) from views taken once, which is what keeps the controller's share of a
    primitive small. The settle test is `_settled`."""
    cfg, d, ids = physics.config, physics.data, physics.ids
    q, v, u, a = ids.base_q, ids.base_v, ids.base_u, ids.base_a
    tx, ty = target
    pos_tol, vel_tol, std = cfg.settle_pos_tol, cfg.settle_vel_tol, cfg.actuator_noise_std
    qpos, qvel, ctrl = d.qpos, d.qvel, d.ctrl
    ctrl[u], ctrl[u + 1] = tx, ty
    while True:
        if noise is not None:  # perturb the targets while the setpoint ramps, then exact
            ramping = abs(d.act[a] - tx) + abs(d.act[a + 1] - ty) > _NOISE_UNTIL
            ctrl[u] = tx + noise.normal(0.0, std) if ramping else tx
            ctrl[u + 1] = ty + noise.normal(0.0, std) if ramping else ty
        if not run.step():
            return False
        ex, ey = tx - qpos.item(q), ty - qpos.item(q + 1)
        vx, vy = qvel.item(v), qvel.item(v + 1)
        if _settled(ex, ey, vx, vy, pos_tol, vel_tol):
            return True
        if travel is not None and d.ncon and _stopped_short(physics, travel, ex, ey, vx, vy):
            return False


def _settled(ex: float, ey: float, vx: float, vy: float, pos_tol: float,
             vel_tol: float) -> bool:
    """The settle criterion: within `pos_tol` of the target and slower than `vel_tol`, per
    axis."""
    return abs(ex) < pos_tol and abs(ey) < pos_tol and abs(vx) < vel_tol and abs(vy) < vel_tol


def _stopped_short(physics: Physics, travel: tuple[float, float], ex: float, ey: float,
                   vx: float, vy: float) -> bool:
    """Short of the target along the travel axis, not advancing, and touching a wall ahead.
    (A base that overshot its target and touched the far wall has arrived, not stalled.)"""
    remaining = ex * travel[0] + ey * travel[1]
    advancing = vx * travel[0] + vy * travel[1]
    return (remaining > physics.config.settle_pos_tol
            and advancing < physics.config.stall_speed and _wall_ahead(physics, travel))


def _wall_ahead(physics: Physics, travel: tuple[float, float]) -> bool:
    """The base touches a wall whose contact normal lies along the travel direction. A wall
    brushed sideways (normal across the travel, e.g. with actuator noise in a corridor) does
    not block a move."""
    lo, hi = physics.ids.wall_geoms
    contact = physics.data.contact
    geoms = contact.geom
    on_wall = ((geoms >= lo) & (geoms < hi)).any(axis=1)
    if not on_wall.any():
        return False
    normals = contact.frame[on_wall, :2]  # the first frame row is the contact normal
    return bool((np.abs(normals @ travel) > _FACING_COS).any())


_NOISE_UNTIL = 0.05
"""Actuator noise stops once the setpoint is this close (m, L1) to the target."""
_FACING_COS = 0.5
"""A wall contact blocks a move when its normal is within 60 degrees of the travel axis."""


# --------------------------------------------------------------------------- grab
class _Servo(NamedTuple):
    """Addresses of one servoed joint: qpos, qvel, ctrl and act (its slewed setpoint)."""

    q: int
    v: int
    u: int
    a: int


def _grab(physics: Physics, run: _Run) -> bool:
    """Lower, close, lift; succeed if the gold is held clear of the floor. On failure open
    the fingers again (the lift is already back up), so the robot can move on."""
    cfg, ids = physics.config, physics.ids
    lift = (_Servo(ids.lift_q, ids.lift_v, ids.lift_u, ids.lift_a),)
    fingers = tuple(_Servo(*addr) for addr in zip(ids.finger_q, ids.finger_v, ids.finger_u,
                                                    ids.finger_a, strict=True))
    _servo_phase(physics, run, lift, cfg.lift_down)
    _servo_phase(physics, run, fingers, cfg.finger_closed)
    _servo_phase(physics, run, lift, 0.0)
    if _holding_gold(physics):
        return True
    _servo_phase(physics, run, fingers, 0.0)
    return False


def _servo_phase(physics: Physics, run: _Run, servos: tuple[_Servo, ...],
                 target: float) -> None:
    """Command `target` to the servos and step until each joint is at its target, or has
    stopped against something with its setpoint fully ramped (fingers on the gold)."""
    for servo in servos:
        physics.data.ctrl[servo.u] = target
    while not _servos_done(physics, servos, target) and run.step():
        pass


def _servos_done(physics: Physics, servos: tuple[_Servo, ...], target: float) -> bool:
    d, tol = physics.data, physics.config.joint_settle_tol
    qpos, qvel, act = d.qpos, d.qvel, d.act
    for servo in servos:
        if abs(qvel.item(servo.v)) > 10 * tol:
            return False
        at_target = abs(qpos.item(servo.q) - target) < tol
        ramped = abs(act.item(servo.a) - target) < 1e-9  # setpoint arrived, joint has stopped
        if not (at_target or ramped):
            return False
    return True


def _holding_gold(physics: Physics) -> bool:
    """Both fingers touch the gold and its bottom is `grab_clearance` above the floor."""
    d, ids, cfg = physics.data, physics.ids, physics.config
    if d.qpos[ids.gold_q + 2] - cfg.gold_half_size < cfg.grab_clearance or not d.ncon:
        return False
    touching = set()
    for g1, g2 in d.contact.geom:
        if g1 == ids.gold_geom:
            touching.add(int(g2))
        elif g2 == ids.gold_geom:
            touching.add(int(g1))
    return all(f in touching for f in ids.finger_geoms)
