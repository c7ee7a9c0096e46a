"""`PhysicsIds`: the model addresses the hot loop needs, resolved once per model.

A module of its own so that `physics` and `health` (which `physics` uses) can both name it.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from tdrl_mj.sim.mjcf import WALL_GROUP


@dataclass(frozen=True)
class PhysicsIds:
    """Addresses resolved once per model. ``*_q`` index qpos, ``*_v`` qvel/qacc, ``*_u`` ctrl,
    ``*_a`` act. The base x and y entries are consecutive in every array."""

    base_q: int
    base_v: int
    base_u: int
    base_a: int
    lift_q: int
    lift_v: int
    lift_u: int
    lift_a: int
    finger_q: tuple[int, int]
    finger_v: tuple[int, int]
    finger_u: tuple[int, int]
    finger_a: tuple[int, int]
    gold_q: int
    gold_v: int
    gold_geom: int
    finger_geoms: tuple[int, int]
    wall_geoms: tuple[int, int]
    """Half-open range [lo, hi) of wall geom ids (the builder emits them consecutively)."""

    @classmethod
    def lookup(cls, model: mujoco.MjModel) -> PhysicsIds:
        def joint(name: str) -> tuple[int, int]:
            j = model.joint(name)
            return int(j.qposadr[0]), int(j.dofadr[0])

        def actuator(name: str) -> tuple[int, int]:
            a = model.actuator(name)
            return a.id, int(model.actuator_actadr[a.id])

        (bq, bv), (byq, byv) = joint("base_x"), joint("base_y")
        (bu, ba), (byu, bya) = actuator("base_x"), actuator("base_y")
        if (byq, byv, byu, bya) != (bq + 1, bv + 1, bu + 1, ba + 1):
            raise ValueError("robot.xml must declare base_x then base_y (joints and actuators)")
        lq, lv = joint("lift")
        lu, la = actuator("lift")
        fl, fr = joint("finger_left"), joint("finger_right")
        ful, fur = actuator("finger_left"), actuator("finger_right")
        gq, gv = joint("gold")
        walls = np.flatnonzero(model.geom_group == WALL_GROUP)
        if walls.size and walls[-1] - walls[0] + 1 != walls.size:
            raise ValueError("wall geoms must be consecutive")
        return cls(
            base_q=bq, base_v=bv, base_u=bu, base_a=ba,
            lift_q=lq, lift_v=lv, lift_u=lu, lift_a=la,
            finger_q=(fl[0], fr[0]), finger_v=(fl[1], fr[1]),
            finger_u=(ful[0], fur[0]), finger_a=(ful[1], fur[1]),
            gold_q=gq, gold_v=gv, gold_geom=model.geom("gold").id,
            finger_geoms=(model.geom("finger_left").id, model.geom("finger_right").id),
            wall_geoms=(int(walls[0]), int(walls[-1]) + 1) if walls.size else (0, 0),
        )
