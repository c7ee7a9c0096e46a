"""What the agent perceives, drawn into the MuJoCo scene: subgoals, target, sensor rays.

Overlays are extra geoms appended to `MjvScene` after `mjv_updateScene` (decorations, never
part of the model, so they cannot touch the physics), computed from the frame's own state:

* every subgoal instance in line of sight from the cell the robot is in is a disc on the
  floor coloured by its type, with a line of sight ray from the ``sensor`` site to it
  (instances out of sight are not drawn: every geom is one more draw call, and 30 dim dots
  would cost a sixth of a frame). A disc is a flat ellipsoid: on llvmpipe ~5 µs, where a
  cylinder (side and two caps) costs ~11 µs. The visible set is the agent's observation:
  the grid's exact cell-centre visibility, which the physics sensor matches at every
  settled state (tests/test_agreement.py). Tabulated once per layout, it costs a lookup
  per frame where casting rays from the moving sensor would cost ~80 µs, and it does not
  flicker while the robot passes a corner;
* the current target subgoal gets a white tile under its cell (drawn even when out of
  sight: the agent remembers it);
* the 16 rangefinder rays, from their sites to the wall they hit. Opposite rangefinders of
  the ring lie on one line through the sensor site, so each such pair is drawn as one line
  from one hit point to the other: its middle runs between the two sites, under the robot's
  top plate (hidden from both cameras), and it is one draw call instead of two.

Lines are ``mjGEOM_LINE`` (their width is in pixels, so they stay visible at 320x240 where
a 1 cm capsule would be under a pixel); no overlay casts a shadow, so the pretty preset's
shadow pass does not pay for them. Cost: on llvmpipe each extra geom is one more draw call
(a line ~6 µs, a disc ~5 µs, the tile ~13 µs), so the overlays draw only what carries
information — 8 + 2 x (instances in sight) geoms a frame, and the tile when there is a
target.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from tdrl_mj.sim.mjcf import cell_center_xy, cell_of_xy
from tdrl_mj.sim.sensors import SubgoalSensor
from tdrl_mj.world.geometry import cell_visibility
from tdrl_mj.world.layout import Cell, Layout
from tdrl_mj.world.subgoals import Subgoal, SubgoalType

TYPE_COLOURS: dict[SubgoalType, tuple[float, float, float]] = {
    SubgoalType.GOLD: (1.0, 0.78, 0.05),
    SubgoalType.DOOR: (0.15, 0.55, 1.0),
    SubgoalType.CORNER: (0.1, 0.8, 0.45),
    SubgoalType.CONVEX_CORNER: (0.6, 0.85, 0.1),
    SubgoalType.CONCAVE_CORNER: (0.85, 0.3, 0.9),
}
"""Marker colour per subgoal type (gold / door / corner, or convex and concave when split)."""


@dataclass(frozen=True)
class OverlayStyle:
    """Sizes and colours of the overlays (lines in pixels, the rest in cell units)."""

    disc_radius: float = 0.3
    """Radius of a visible instance's disc."""
    ray_width: float = 1.5
    range_width: float = 1.0
    target_half: float = 0.42
    """Half edge of the white tile under the target's cell."""
    ray_rgba: tuple[float, float, float, float] = (0.75, 0.95, 1.0, 1.0)
    range_rgba: tuple[float, float, float, float] = (0.9, 0.3, 0.0, 1.0)
    target_rgba: tuple[float, float, float, float] = (1.0, 1.0, 1.0, 1.0)


_LINE = int(mujoco.mjtGeom.mjGEOM_LINE)
_DSBL_SENSOR = int(mujoco.mjtDisableBit.mjDSBL_SENSOR)


class _Slots:
    """The scene's geom slots after the model's own, reused from frame to frame.

    `mjv_updateScene` rewrites only the model's geoms, so the overlay geoms written last
    frame are still in the slots above them: when the visible set and the target have not
    changed (most frames), only the rays move, and only their pose is rewritten. The
    wrappers of the slots are cached too (each ``scene.geoms[i]`` builds a new one).
    """

    _EYE = np.eye(3).reshape(-1)
    _ZERO = np.zeros(3)

    def __init__(self, scene: mujoco.MjvScene) -> None:
        self.scene = scene
        self._wrappers: dict[int, mujoco.MjvGeom] = {}
        self._runs: dict[tuple[int, int], list[mujoco.MjvGeom]] = {}

    def __getitem__(self, index: int) -> mujoco.MjvGeom:
        geom = self._wrappers.get(index)
        if geom is None:
            geom = self._wrappers[index] = self.scene.geoms[index]
        return geom

    def init(self, index: int, kind: int, size: np.ndarray, pos: np.ndarray,
             rgba: np.ndarray, emission: float = 0.0) -> None:
        geom = self[index]
        mujoco.mjv_initGeom(geom, kind, size, pos, self._EYE, rgba)
        geom.category = mujoco.mjtCatBit.mjCAT_DECOR
        geom.castshadow = 0
        geom.emission = emission

    def init_line(self, index: int, rgba: np.ndarray) -> None:
        self.init(index, mujoco.mjtGeom.mjGEOM_LINE, self._ZERO, self._ZERO, rgba)

    def pose_lines(self, first: int, width: float, starts: np.ndarray,
                   ends: np.ndarray) -> None:
        """`mjv_connector` of the lines in slots ``first, first + 1, ...``.

        ~22 rays a frame: the loop is kept bare (cached wrappers, no enum lookups). A
        vectorised version (`mjv_connector`'s arithmetic in numpy, written through a
        strided view of the scene's geom array) was measured slower at this count: in
        the render loop ~30 small-array operations cost 0.29 ms, these calls 0.14 ms.
        """
        run = self._runs.get((first, len(starts)))
        if run is None:
            run = self._runs[first, len(starts)] = [self[first + k] for k in range(len(starts))]
        connect, line = mujoco.mjv_connector, _LINE
        for geom, start, end in zip(run, starts, ends, strict=True):
            connect(geom, line, width, start, end)


class OverlayPainter:
    """Draws one layout's overlays for any state of its model (see the module docstring).

    `model` must be the renderer's own model: rangefinder rays need the sensors evaluated
    by the renderer's `mj_forward` (SceneRenderer enables them on the model it owns).
    """

    def __init__(self, model: mujoco.MjModel, layout: Layout, subgoals: tuple[Subgoal, ...],
                 cell_size: float, style: OverlayStyle | None = None) -> None:
        self.model = model
        self.style = style or OverlayStyle()
        self.cell_size = cell_size
        self.rows, self.cols = layout.shape
        self.subgoals = subgoals
        self.sensor = SubgoalSensor(model, subgoals, self.rows, cell_size)
        self._visible = self._visibility(layout, subgoals)
        self._colours = [np.array([*TYPE_COLOURS[s.kind], 1.0], dtype=np.float32)
                         for s in subgoals]
        self._ray_rgba = np.array(self.style.ray_rgba, dtype=np.float32)
        self._range_rgba = np.array(self.style.range_rgba, dtype=np.float32)
        self._target_rgba = np.array(self.style.target_rgba, dtype=np.float32)
        self._range_sites, self._range_adr = self._rangefinders(model)
        self._range_lines = _opposite_pairs(model, self._range_sites)
        self._ends = np.zeros((len(subgoals), 3))
        self._ends[:, :2] = self.sensor.points_xy
        self._slots: _Slots | None = None
        self._key: tuple | None = None
        self._origin: np.ndarray | None = None

    @staticmethod
    def _visibility(layout: Layout, subgoals: tuple[Subgoal, ...]) -> np.ndarray:
        """(rows, cols, instances) visibility from every cell (wall cells: nothing)."""
        rows, cols = layout.shape
        cells = layout.free_cells
        table = np.zeros((rows, cols, len(subgoals)), dtype=bool)
        if cells and subgoals:
            seen = cell_visibility(layout.walls, cells, [s.cell for s in subgoals])
            index = np.array(cells)
            table[index[:, 0], index[:, 1]] = seen
        return table

    def visible(self, data: mujoco.MjData) -> np.ndarray:
        """Mask over `subgoals`: in sight from the cell holding the sensor site."""
        x, y = data.site_xpos[self.sensor.site_id, :2].tolist()  # Python floats: per frame,
        row, col = cell_of_xy(x, y, self.rows, self.cell_size)  # numpy scalars cost more
        return self._visible[min(max(row, 0), self.rows - 1), min(max(col, 0), self.cols - 1)]

    @staticmethod
    def _rangefinders(model: mujoco.MjModel) -> tuple[np.ndarray, np.ndarray]:
        """Site ids and sensordata addresses of the rangefinders, looked up once."""
        ids = [i for i in range(model.nsensor)
               if model.sensor_type[i] == mujoco.mjtSensor.mjSENS_RANGEFINDER]
        return (np.array([model.sensor_objid[i] for i in ids], dtype=np.int64),
                np.array([model.sensor_adr[i] for i in ids], dtype=np.int64))

    def _ranges_on(self) -> bool:
        return bool(len(self._range_sites)) and not self.model.opt.disableflags & _DSBL_SENSOR

    def paint(self, scene: mujoco.MjvScene, data: mujoco.MjData,
              target_cell: Cell | None = None) -> None:
        """Append the overlays of `data`'s state (kinematics already computed) to `scene`."""
        if self._slots is None or self._slots.scene is not scene:
            self._slots, self._key = _Slots(scene), None
        slots, base = self._slots, scene.ngeom
        visible = self.visible(data)
        seen = np.flatnonzero(visible)
        n_range = len(self._range_lines[0]) if self._ranges_on() else 0
        solids = (target_cell is not None) + len(seen)
        total = solids + len(seen) + n_range
        if base + total > scene.maxgeom:
            return  # no room: the frame goes out without overlays rather than failing
        key = (base, visible.tobytes(), target_cell, n_range)
        origin = self.sensor.origin(data)
        if key != self._key:
            self._init(slots, base, seen, target_cell, n_range)
            self._key, self._origin = key, None
        if self._origin is None or origin.tobytes() != self._origin.tobytes():
            # the rays move with the robot (walls and instances do not)
            self._pose_sight(slots, base + solids, origin, seen)
            if n_range:
                self._pose_range(slots, base + solids + len(seen), data)
            self._origin = origin
        scene.ngeom = base + total

    def _init(self, slots: _Slots, base: int, seen: np.ndarray, target_cell: Cell | None,
              n_range: int) -> None:
        """(Re)write every overlay geom: the visible set or the target changed.

        Order: solids first, then lines — MuJoCo draws in scene order, and grouping the
        geoms that switch lighting off saves GL state changes (llvmpipe pays for each).
        """
        k = base
        if target_cell is not None:
            x, y = cell_center_xy(target_cell, self.rows, self.cell_size)
            h = self.style.target_half * self.cell_size
            slots.init(k, mujoco.mjtGeom.mjGEOM_BOX, np.array([h, h, 0.001]),
                       np.array([x, y, 0.001]), self._target_rgba, emission=0.6)
            k += 1
        radius = self.style.disc_radius * self.cell_size
        for i in seen:  # a disc: a flat ellipsoid, one mesh (a cylinder is side and two caps)
            x, y = self.sensor.points_xy[i]
            slots.init(k, mujoco.mjtGeom.mjGEOM_ELLIPSOID, np.array([radius, radius, 0.002]),
                       np.array([x, y, 0.003]), self._colours[i], emission=0.7)
            k += 1
        for _ in seen:
            slots.init_line(k, self._ray_rgba)
            k += 1
        for _ in range(n_range):
            slots.init_line(k, self._range_rgba)
            k += 1

    def _pose_sight(self, slots: _Slots, first: int, origin: np.ndarray,
                    seen: np.ndarray) -> None:
        ends = self._ends[seen]
        ends[:, 2] = origin[2]
        slots.pose_lines(first, self.style.ray_width, [origin] * len(ends), ends)

    def _pose_range(self, slots: _Slots, first: int, data: mujoco.MjData) -> None:
        """Each rangefinder's ray from its site to the wall it hit (none: zero length); a
        pair of opposite rangefinders as one line between their two hit points."""
        starts = data.site_xpos[self._range_sites]
        axes = data.site_xmat[self._range_sites][:, 2::3]  # the sites' z axes
        dist = np.maximum(data.sensordata[self._range_adr], 0.0)
        ends = starts + axes * dist[:, None]
        one, other = self._range_lines
        slots.pose_lines(first, self.style.range_width,
                         np.where(other[:, None] >= 0, ends[np.maximum(other, 0)], starts[one]),
                         ends[one])


def _opposite_pairs(model: mujoco.MjModel, sites: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The lines that draw the rangefinder rays: (ray, opposite ray or -1) per line.

    Two rangefinders pair when their sites are on one body, point in opposite directions
    and lie on one line (robot.xml's ring: every site 8 cm out along its own axis), so the
    line from one hit point to the other covers both rays. Any other ray is a line of its
    own, from its site (-1).
    """
    axes = np.zeros((len(sites), 3))
    for k, site in enumerate(sites.tolist()):
        mat = np.zeros(9)
        mujoco.mju_quat2Mat(mat, model.site_quat[site])
        axes[k] = mat[2::3]
    pos, body = model.site_pos[sites], model.site_bodyid[sites]
    partner = np.full(len(sites), -1)
    for i in range(len(sites)):
        for j in range(i + 1, len(sites)):
            gap = pos[j] - pos[i]
            if (partner[i] < 0 and partner[j] < 0 and body[i] == body[j]
                    and axes[i] @ axes[j] < -1 + 1e-9
                    and np.linalg.norm(np.cross(gap, axes[i])) < 1e-6 and gap @ axes[i] < 0):
                partner[i], partner[j] = j, i
    one = np.array([i for i in range(len(sites)) if partner[i] < 0 or i < partner[i]],
                   dtype=np.int64)
    return one, np.array([partner[i] if partner[i] > i else -1 for i in one], dtype=np.int64)
