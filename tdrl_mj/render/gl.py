"""Choosing the OpenGL backend before MuJoCo is imported, and a clear error when it fails.

MuJoCo reads ``MUJOCO_GL`` once, at import. With no display the only sensible default is EGL
(Mesa's llvmpipe renders on the CPU); with a display, keep whatever the user chose.
"""

from __future__ import annotations

import os

FIX_HINT = ("install Mesa's EGL (Debian/Ubuntu: apt-get install libegl1 libgl1-mesa-dri) or "
            "set MUJOCO_GL=osmesa with libosmesa6 installed")


class RenderError(RuntimeError):
    """Rendering is unavailable here; the message names the fix."""


def ensure_headless_default() -> str:
    """Set MUJOCO_GL=egl when unset and there is no display; return the backend in force."""
    if "MUJOCO_GL" not in os.environ and not os.environ.get("DISPLAY"):
        os.environ["MUJOCO_GL"] = "egl"
    return os.environ.get("MUJOCO_GL", "glfw")


def make_renderer(model, height: int, width: int):
    """A `mujoco.Renderer`, or a `RenderError` that says how to get one."""
    backend = ensure_headless_default()
    import mujoco

    try:
        return mujoco.Renderer(model, height=height, width=width)
    except Exception as exc:
        raise RenderError(f"cannot create a {backend!r} OpenGL context for MuJoCo ({exc}); "
                          f"{FIX_HINT}") from exc
