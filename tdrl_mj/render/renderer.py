"""Rendering a world's state with MuJoCo: top-down or robot camera, fast or pretty preset.

Both backends render the same scene: a `PhysicsWorld` is drawn from its own `MjData`; a
`GridWorld` from a kinematic copy of the physics model with the base written onto its cell
(no stepping). Frames are rendered from states, so a recorder can store qpos per frame and
render later without slowing learning.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import mujoco
import numpy as np

from tdrl_mj.render.gl import make_renderer
from tdrl_mj.render.recorder import GridPose
from tdrl_mj.sim.physics import Physics

OVERLAY_STACKS = 2
"""`vis.quality.numstacks` of a renderer's own model (see `SceneRenderer`)."""
OVERLAY_SLICES = 8
"""`vis.quality.numslices` of a renderer's own model: the overlay discs are octagons."""
# (numstacks/numslices only shape the built-in round meshes; every model geom here is a box
# or the floor plane, so only the overlay discs change.)
GL_RGBA = 0x1908
"""OpenGL's RGBA pixel format (`mjrContext.readPixelFormat`; MuJoCo's default is RGB)."""
HELD_FINGERS = 0.026
"""Finger qpos, m, where the 4 cm gold stops them (`SimConfig.finger_closed`)."""

Overlay = Callable[[mujoco.MjvScene, mujoco.MjData], None]
"""Appends decoration geoms for a state to the scene (see `tdrl_mj.render.overlay`)."""


@dataclass(frozen=True)
class RenderPreset:
    """How much the CPU renderer spends per frame."""

    shadows: bool
    offsamples: int


PRESETS = {
    # 320x240 on 2-core llvmpipe (`tdrl-mj bench render`): fast ~400-650 fps, pretty ~150-250.
    "fast": RenderPreset(shadows=False, offsamples=0),
    # 4x multisampling, and shadow maps for lights that cast them (the arena's sun does not:
    # its shadow maps showed acne, see `tdrl_mj.sim.mjcf`).
    "pretty": RenderPreset(shadows=True, offsamples=4),
}


class SceneRenderer:
    """Renders frames of one layout's scene at a fixed size."""

    def __init__(self, layout, *, width: int = 320, height: int = 240, camera: str = "top",
                 preset: str = "fast", config=None, physics=None) -> None:
        if preset not in PRESETS:
            raise ValueError(f"unknown render preset {preset!r} (use {', '.join(PRESETS)})")
        self.layout = layout
        owned = physics is None
        self.physics = physics if physics is not None else Physics(layout, config)
        model = self.physics.model
        if owned:  # nothing steps this model: let mj_forward evaluate the rangefinders too
            model.opt.disableflags &= ~int(mujoco.mjtDisableBit.mjDSBL_SENSOR)
            # The scene has no round geoms; the overlay discs are flat ellipsoids, whose
            # default 16 stacks x 28 slices make hundreds of lit triangles for a disc 5-10
            # pixels across (~100 µs a disc on llvmpipe at 16 stacks). 2 x 8 is an octagon,
            # which looks the same at that size, for ~5 µs.
            model.vis.quality.numstacks = OVERLAY_STACKS
            model.vis.quality.numslices = OVERLAY_SLICES
        if width > model.vis.global_.offwidth or height > model.vis.global_.offheight:
            raise ValueError(f"render size {width}x{height} exceeds the offscreen buffer "
                             f"{model.vis.global_.offwidth}x{model.vis.global_.offheight} "
                             "(raise SimConfig.offwidth/offheight)")
        self.preset = PRESETS[preset]
        model.vis.quality.offsamples = self.preset.offsamples
        self.camera = camera
        self._renderer = make_renderer(model, height, width)
        self._renderer.scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = int(self.preset.shadows)
        # MuJoCo's own rangefinder lines would appear whenever the sensors are on; the
        # overlays draw the rays when asked, so a bare frame stays bare.
        self._option = mujoco.MjvOption()
        self._option.flags[mujoco.mjtVisFlag.mjVIS_RANGEFINDER] = 0
        self._scratch = mujoco.MjData(model)
        self._pose_base: dict[tuple, np.ndarray] = {}

    @property
    def width(self) -> int:
        return self._renderer.width

    @property
    def height(self) -> int:
        return self._renderer.height

    def render_qpos(self, qpos: np.ndarray, overlay: Overlay | None = None) -> np.ndarray:
        """A frame of the scene with the given generalized positions (kinematics only)."""
        self._scratch.qpos[:] = qpos
        mujoco.mj_forward(self.physics.model, self._scratch)
        return self.render_data(self._scratch, overlay)

    def render_data(self, data, overlay: Overlay | None = None) -> np.ndarray:
        """A frame of `data` as it is (its kinematics must be current), overlays on top."""
        self._update(data, overlay)
        return self._renderer.render()

    def video_frame(self, qpos: np.ndarray, overlay: Overlay | None = None) -> np.ndarray:
        """`render_qpos`'s frame, read back the cheap way (what videos are made of).

        The same scene and render; only the read-back differs. llvmpipe keeps pixels as
        RGBA, so reading them as RGB (`mujoco.Renderer.render`) converts every pixel and
        then flips the rows with a second copy; here the RGBA rows are copied as they are
        and the frame is a view of them: RGB channels, rows flipped by a negative stride.
        `VideoWriter` flips and converts such a frame into its codec's layout on its own
        thread, from the RGBA rows. Pixel for pixel equal to `render_qpos` (tested).
        """
        self._scratch.qpos[:] = qpos
        mujoco.mj_forward(self.physics.model, self._scratch)
        self._update(self._scratch, overlay)
        return self._read_rgba()[::-1, :, :3]

    def _update(self, data, overlay: Overlay | None) -> None:
        self._renderer.update_scene(data, camera=self.camera, scene_option=self._option)
        if overlay is not None:
            overlay(self._renderer.scene, data)

    def _read_rgba(self) -> np.ndarray:
        """Render the scene; its pixels bottom-up as a new (height, width, 4) array.

        `mjr_readPixels` reads in the context's `readPixelFormat`, switched to RGBA for
        this read only (the bare `render_data` path keeps MuJoCo's RGB).
        """
        renderer = self._renderer
        context, rect = renderer._mjr_context, renderer._rect
        if context is None:
            raise RuntimeError("render after close")
        if renderer._gl_context is not None:
            renderer._gl_context.make_current()
        rgba = np.empty((self.height, self.width, 4), np.uint8)
        mujoco.mjr_render(rect, renderer.scene, context)
        rgb_format = context.readPixelFormat
        context.readPixelFormat = GL_RGBA
        try:
            mujoco.mjr_readPixels(rgba, None, rect, context)
        finally:
            context.readPixelFormat = rgb_format
        return rgba

    @property
    def scratch(self) -> mujoco.MjData:
        """The data `render_qpos` draws (its state is the last frame's)."""
        return self._scratch

    def render_world(self, world) -> np.ndarray:
        """A frame of a `World`'s current state, whichever backend it is."""
        physics = getattr(world, "physics", None)
        if physics is None:
            return self.render_qpos(self.grid_qpos(world.cell, world.layout.gold))
        if physics.model is self.physics.model:
            return self.render_data(physics.data)
        return self.render_qpos(physics.data.qpos)  # its state, in this renderer's own model

    def grid_qpos(self, cell, gold) -> np.ndarray:
        """qpos that puts the base on `cell` and the gold on `gold` (the grid's state)."""
        self.physics.set_task(cell, gold)
        return self.physics.data.qpos.copy()

    def pose_qpos(self, pose: GridPose, gold, start) -> np.ndarray:
        """qpos of a grid-recording pose: the base between cell centres, lift and fingers
        at their fraction of travel, the gold carried by the lift when held."""
        key = (tuple(gold), tuple(start))
        base = self._pose_base.get(key)
        if base is None:
            base = self._pose_base[key] = self.grid_qpos(start, gold)
        ids, cfg, s = self.physics.ids, self.physics.config, self.physics.cell_size
        qpos = base.copy()
        qpos[ids.base_q] = (pose.col + 0.5) * s
        qpos[ids.base_q + 1] = (self.physics.rows - pose.row - 0.5) * s
        lift = pose.lift * cfg.lift_down
        qpos[ids.lift_q] = lift
        fingers = pose.grip * (HELD_FINGERS if pose.holding else cfg.finger_closed)
        qpos[list(ids.finger_q)] = fingers
        if pose.holding:
            qpos[ids.gold_q:ids.gold_q + 2] = qpos[ids.base_q:ids.base_q + 2]
            qpos[ids.gold_q + 2] = cfg.gold_half_size + lift - cfg.lift_down
        return qpos

    def close(self) -> None:
        self._renderer.close()
