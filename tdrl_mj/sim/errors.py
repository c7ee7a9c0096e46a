"""The simulation's error type, below both paths that raise it.

`physics` (the Python path) and `native` (the compiled one) report a MuJoCo failure the same
way; the type lives here so that neither has to import the other for it.
"""

from __future__ import annotations


class SimulationError(RuntimeError):
    """The simulation became invalid (non-finite state, a MuJoCo warning such as
    mjWARN_BADQACC, after which MuJoCo silently resets the data, or a finite but impossible
    state: `tdrl_mj.sim.health`), or MuJoCo raised an error inside a step or a sensor
    (`mujoco_failure`)."""


def mujoco_failure(message: str) -> SimulationError:
    """The `SimulationError` for an error MuJoCo raised (its message on one line): the same
    on the Python path (`mujoco.FatalError`) and the compiled one."""
    return SimulationError(f"MuJoCo error: {' '.join(str(message).split())} (the data is no "
                           "longer valid: reset the task or build a new world)")
