"""tdrl_mj: a MuJoCo continuous-physics foraging testbed for TDRL (Djurdjevic 2008).

Importing the package registers the Gymnasium ids ``tdrl_mj/Foraging-v0`` (physics) and
``tdrl_mj/ForagingGrid-v0`` (grid model). Set ``MUJOCO_GL`` before importing mujoco; the
package defaults it to ``egl`` (headless) when it is unset.
"""

from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "egl")

__version__ = "0.1.0"

try:
    from tdrl_mj.envs import register_envs

    register_envs()
except ImportError:  # gymnasium missing: the world layer still works
    pass
