"""tdrl_mj: a MuJoCo continuous-physics foraging testbed for TDRL (Djurdjevic 2008).

Importing the package registers the Gymnasium ids ``tdrl_mj/Foraging-v0`` (physics) and
``tdrl_mj/ForagingGrid-v0`` (grid model). MuJoCo reads ``MUJOCO_GL`` when it is imported;
importing this package first makes it ``egl`` (headless) when it is unset and there is no
display (`tdrl_mj.render.gl.ensure_headless_default`, the one place that rule lives).
"""

from __future__ import annotations

from tdrl_mj.render.gl import ensure_headless_default

ensure_headless_default()

__version__ = "0.1.0"

try:
    from tdrl_mj.envs import register_envs

    register_envs()
except ImportError:  # gymnasium missing: the world layer still works
    pass
