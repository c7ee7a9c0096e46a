"""Choosing the OpenGL backend before MuJoCo is imported, and a clear error when it fails.

MuJoCo reads ``MUJOCO_GL`` once, at import (``mujoco/__init__`` imports its GL context
module). With no display the only sensible default is EGL (Mesa's llvmpipe renders on the
CPU); with a display, keep whatever the user chose. Setting the variable after MuJoCo was
imported changes nothing, so `make_renderer` checks the backend actually loaded and names
the fix instead of failing later with a cryptic GLFW or EGL message.
"""

from __future__ import annotations

import os
import sys

EGL_FIX = ("install Mesa's EGL (Debian/Ubuntu: apt-get install libegl1 libgl1-mesa-dri) or "
           "set MUJOCO_GL=osmesa with libosmesa6 installed")
HEADLESS_FIX = ("set MUJOCO_GL=egl in the environment before Python starts (or import "
                "tdrl_mj.render before anything imports mujoco)")


class RenderError(RuntimeError):
    """Rendering is unavailable here; the message names the fix."""


def ensure_headless_default() -> str:
    """Set MUJOCO_GL=egl when unset and there is no display; return the backend in force."""
    if "MUJOCO_GL" not in os.environ and not os.environ.get("DISPLAY"):
        os.environ["MUJOCO_GL"] = "egl"
    return loaded_backend() or os.environ.get("MUJOCO_GL", "glfw")


def loaded_backend() -> str | None:
    """The backend MuJoCo picked when it was imported, or None before that import."""
    if "mujoco" not in sys.modules:
        return None
    module = sys.modules.get("mujoco.rendering.classic.gl_context")
    chosen = getattr(module, "_MUJOCO_GL", None)
    return (chosen or "glfw") if module is not None else os.environ.get("MUJOCO_GL", "glfw")


def _hint(backend: str) -> str:
    """The fix for a context that could not be made with `backend`."""
    if backend in ("glfw", "glx", "") and not os.environ.get("DISPLAY"):
        return f"there is no display for {backend or 'glfw'}: {HEADLESS_FIX}; then {EGL_FIX}"
    return EGL_FIX


def make_renderer(model, height: int, width: int):
    """A `mujoco.Renderer`, or a `RenderError` that says how to get one."""
    backend = ensure_headless_default()
    import mujoco

    try:
        return mujoco.Renderer(model, height=height, width=width)
    except Exception as exc:
        raise RenderError(f"cannot create a {backend!r} OpenGL context for MuJoCo ({exc}); "
                          f"{_hint(backend)}") from exc
