"""The MuJoCo backend: layout → model (`mjcf`), a physics wrapper (`physics`) and the five
primitives as closed-loop controllers (`primitives`).

Names are imported lazily, so ``tdrl_mj.sim.covering`` (pure numpy) can be used without
importing MuJoCo; anything else imports it, so set ``MUJOCO_GL`` first when rendering.
"""

from __future__ import annotations

import importlib
from typing import Any

_EXPORTS = {
    "Box": "tdrl_mj.sim.covering",
    "make_wall_boxes": "tdrl_mj.sim.covering",
    "WALL_GROUP": "tdrl_mj.sim.mjcf",
    "SimConfig": "tdrl_mj.sim.mjcf",
    "build_model": "tdrl_mj.sim.mjcf",
    "Physics": "tdrl_mj.sim.physics",
    "PhysicsState": "tdrl_mj.sim.physics",
    "SimulationError": "tdrl_mj.sim.physics",
    "PrimitiveOutcome": "tdrl_mj.sim.primitives",
    "execute": "tdrl_mj.sim.primitives",
}

__all__ = sorted(_EXPORTS)


def __getattr__(name: str) -> Any:
    if name not in _EXPORTS:
        raise AttributeError(f"module 'tdrl_mj.sim' has no attribute {name!r}")
    return getattr(importlib.import_module(_EXPORTS[name]), name)
