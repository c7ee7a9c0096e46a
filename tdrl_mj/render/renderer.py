"""Rendering a world's state with MuJoCo: top-down or robot camera, fast or pretty preset.

Both backends render the same scene: a `PhysicsWorld` is drawn from its own `MjData`; a
`GridWorld` from a kinematic copy of the physics model with the base written onto its cell
(no stepping). Frames are rendered from states, so a recorder can store qpos per frame and
render later without slowing learning.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from tdrl_mj.render.gl import ensure_headless_default, make_renderer

ensure_headless_default()

import mujoco  # noqa: E402  (MUJOCO_GL must be set first)


@dataclass(frozen=True)
class RenderPreset:
    """How much the CPU renderer spends per frame."""

    shadows: bool
    offsamples: int


PRESETS = {
    "fast": RenderPreset(shadows=False, offsamples=0),    # ~480 fps at 320x240 on llvmpipe
    "pretty": RenderPreset(shadows=True, offsamples=4),   # ~30 fps at 320x240 on llvmpipe
}


class SceneRenderer:
    """Renders frames of one layout's scene at a fixed size."""

    def __init__(self, layout, *, width: int = 320, height: int = 240, camera: str = "top",
                 preset: str = "fast", config=None, physics=None) -> None:
        if preset not in PRESETS:
            raise ValueError(f"unknown render preset {preset!r} (use {', '.join(PRESETS)})")
        from tdrl_mj.sim.physics import Physics

        self.layout = layout
        self.physics = physics if physics is not None else Physics(layout, config)
        model = self.physics.model
        if width > model.vis.global_.offwidth or height > model.vis.global_.offheight:
            raise ValueError(f"render size {width}x{height} exceeds the offscreen buffer "
                             f"{model.vis.global_.offwidth}x{model.vis.global_.offheight} "
                             "(raise SimConfig.offwidth/offheight)")
        self.preset = PRESETS[preset]
        model.vis.quality.offsamples = self.preset.offsamples
        self.camera = camera
        self._renderer = make_renderer(model, height, width)
        self._renderer.scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = int(self.preset.shadows)
        self._scratch = mujoco.MjData(model)

    def render_qpos(self, qpos: np.ndarray) -> np.ndarray:
        """A frame of the scene with the given generalized positions (kinematics only)."""
        self._scratch.qpos[:] = qpos
        mujoco.mj_forward(self.physics.model, self._scratch)
        return self.render_data(self._scratch)

    def render_data(self, data) -> np.ndarray:
        self._renderer.update_scene(data, camera=self.camera)
        self._renderer.scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = int(self.preset.shadows)
        return self._renderer.render().copy()

    def render_world(self, world) -> np.ndarray:
        """A frame of a `World`'s current state, whichever backend it is."""
        physics = getattr(world, "physics", None)
        if physics is not None and physics.model is self.physics.model:
            return self.render_data(physics.data)
        return self.render_qpos(self.grid_qpos(world.cell, world.layout.gold))

    def grid_qpos(self, cell, gold) -> np.ndarray:
        """qpos that puts the base on `cell` and the gold on `gold` (the grid's state)."""
        self.physics.set_task(cell, gold)
        return self.physics.data.qpos.copy()

    def close(self) -> None:
        self._renderer.close()
