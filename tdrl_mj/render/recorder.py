"""Recording an episode as states, rendered after it ends, so filming never slows learning.

Frames are sampled by simulated time at `fps` (the env's ``render_fps``, 30):

* **physics**: the recorder hooks the primitive loop (`PhysicsWorld.recorder`, a
  `tdrl_mj.sim.primitives.StepRecorder`); the loop then steps one `mj_step` at a time and
  hands the recorder the data whenever sim time reaches the next frame time. The recorder
  only copies qpos (a few dozen floats), and the physics is bitwise that of the unrecorded
  run, because the controller only acts between batches;
* **grid**: there is no sim time, so each primitive becomes a few `GridPose` frames, the
  base interpolated between cell centres (a blocked move bumps towards the wall and back, a
  grab lowers the lift), turned into qpos only when rendering.

Every frame carries the index of a `FrameInfo`: what the text strip and the target overlay
show (episode, primitive, the agent's target subgoal and its H*, the return so far).

The recorder implements `tdrl_mj.experiments.runner.EpisodeRecorder`; nothing here imports
MuJoCo, so a grid run that films pays for MuJoCo only when the video is rendered.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from tdrl_mj.world.actions import MOVES, Action
from tdrl_mj.world.layout import Cell, Layout
from tdrl_mj.world.subgoals import Subgoal

DEFAULT_FPS = 30
"""Frames per second of simulated time (`ForagingEnv.metadata['render_fps']`)."""
FRAMES_PER_MOVE = 4
"""Grid backend: frames per move (a grab takes twice as many)."""
BUMP = 0.2
"""Grid backend: how far (cells) a blocked move goes towards the wall before coming back."""
_TIME_EPS = 1e-9
"""Sim time is a sum of timesteps; a frame due at t is taken at the step that reaches t
within this, not one step later because of rounding."""


@dataclass(frozen=True)
class FrameInfo:
    """What the text strip and the target overlay say about a frame."""

    episode: int
    primitive: int
    """1-based index of the primitive being executed (0: before the first)."""
    return_: float
    """Return earned before this primitive."""
    target: str | None = None
    """The agent's current subgoal ('door:5', 'search:corner', 'gold'); None for flat
    agents."""
    target_cell: Cell | None = None
    h_star: float | None = None


@dataclass(frozen=True)
class GridPose:
    """A grid-backend frame: the base centre in fractional (row, col) and the gripper."""

    row: float
    col: float
    lift: float = 0.0
    """Fraction of the lift's travel down (0: up, 1: at the gold)."""
    grip: float = 0.0
    """Fraction of the fingers' closing travel."""
    holding: bool = False
    """The gold is held and rides with the lift."""


Frame = np.ndarray | GridPose
"""A recorded frame: qpos (physics) or a pose (grid)."""


@dataclass
class Recording:
    """One episode's frames and labels: everything a renderer needs, nothing it renders."""

    layout: Layout
    subgoals: tuple[Subgoal, ...]
    backend: str
    fps: float
    config: Any = None
    """The physics `SimConfig` of the recorded world (None: the default, grid recordings)."""
    frames: list[Frame] = field(default_factory=list)
    labels: list[int] = field(default_factory=list)
    """Index into `infos` of each frame."""
    infos: list[FrameInfo] = field(default_factory=list)

    @property
    def duration(self) -> float:
        """Seconds of video (frames / fps)."""
        return len(self.frames) / self.fps

    def info(self, index: int) -> FrameInfo:
        return self.infos[self.labels[index]]


def _target_of(agent: Any) -> tuple[str | None, Cell | None, float | None]:
    """The agent's current target, if it has the notion (`TDRLAgent.current_target`)."""
    target = getattr(agent, "current_target", None)
    if target is None:
        return None, None, None
    return target.key, target.cell, float(target.h_star)


class Recorder:
    """Films one episode of either backend (see the module docstring).

    `seconds_max` caps the video (frames beyond it are not taken); with `stop_when_full`
    the recorder then asks the runner to end the episode (the `video` command: nothing
    learns from it afterwards). `on_finish(recording)` runs when the episode ends — the
    training hook keeps the recording there, to render it once the run is over.
    """

    def __init__(self, episode: int = 0, *, fps: float = DEFAULT_FPS,
                 seconds_max: float | None = None, stop_when_full: bool = False,
                 frames_per_move: int = FRAMES_PER_MOVE,
                 on_finish: Callable[[Recording], None] | None = None) -> None:
        if fps <= 0 or frames_per_move < 1:
            raise ValueError("fps must be > 0 and frames_per_move >= 1")
        self.episode, self.fps = episode, float(fps)
        self.max_frames = (math.inf if seconds_max is None
                           else max(1, math.floor(seconds_max * fps + _TIME_EPS)))
        self.stop_when_full = stop_when_full
        self.frames_per_move = frames_per_move
        self.on_finish = on_finish
        self.recording: Recording | None = None
        self.next_time = math.inf
        self._world: Any = None
        self._physics: Any = None
        self._t0 = 0.0
        self._from: Cell | None = None

    # ----------------------------------------------------------------- state
    @property
    def full(self) -> bool:
        return self.recording is not None and len(self.recording.frames) >= self.max_frames

    def _append(self, frame: Frame) -> None:
        rec = self.recording
        rec.frames.append(frame)
        rec.labels.append(len(rec.infos) - 1)

    # ----------------------------------------------------------------- runner hooks
    def begin_episode(self, world: Any) -> None:
        physics = getattr(world, "physics", None)
        backend = "physics" if physics is not None and hasattr(world, "recorder") else "grid"
        self.recording = Recording(layout=world.layout, subgoals=tuple(world.subgoals),
                                   backend=backend, fps=self.fps,
                                   config=getattr(world, "config", None)
                                   if backend == "physics" else None)
        self.recording.infos.append(FrameInfo(self.episode, 0, 0.0))
        self._world = world
        self._physics = physics if backend == "physics" else None

    def before_primitive(self, agent: Any, primitives: int, return_: float) -> None:
        rec = self.recording
        if primitives and self.full:  # no more frames: nothing left to label
            return
        key, cell, h = _target_of(agent)
        if primitives == 0:  # the first decision: label the start frame with it
            rec.infos[0] = FrameInfo(self.episode, 0, return_, key, cell, h)
            self._start()
        rec.infos.append(FrameInfo(self.episode, primitives + 1, return_, key, cell, h))
        self._from = self._world.cell

    def after_primitive(self, action: int, outcome: Any) -> bool:
        if self._physics is None and not self.full:
            self._grid_frames(int(action), outcome)
        return self.stop_when_full and self.full

    def end_episode(self, record: Any) -> None:
        if self._physics is not None:
            self._world.recorder = None
        self.next_time = math.inf
        self._world = self._physics = None
        if self.on_finish is not None and self.recording is not None:
            self.on_finish(self.recording)

    # ----------------------------------------------------------------- physics
    def _start(self) -> None:
        """The start frame; from here on, physics frames come from the step hook."""
        if self._physics is None:
            cell = self._world.cell
            self._append(GridPose(float(cell[0]), float(cell[1])))
            return
        data = self._physics.data
        self._t0 = float(data.time)
        self.next_time = self._t0
        self._world.recorder = self
        self.capture(data)

    def capture(self, data: Any) -> None:
        """`StepRecorder.capture`: the frames due by now all show this state."""
        qpos = data.qpos.copy()
        while data.time >= self.next_time:
            self._append(qpos)
            if self.full:  # the video is long enough: back to batched stepping
                self.next_time = math.inf
                self._world.recorder = None
                return
            k = len(self.recording.frames)
            self.next_time = self._t0 + k / self.fps - _TIME_EPS

    # ----------------------------------------------------------------- grid
    def _grid_frames(self, action: int, outcome: Any) -> None:
        """A few poses per grid primitive (see `GridPose`)."""
        r0, c0 = self._from
        r1, c1 = outcome.cell
        n = self.frames_per_move
        if action == Action.GRAB:
            poses = [_grab_pose(r1, c1, (i + 1) / (2 * n), bool(outcome.grabbed))
                     for i in range(2 * n)]
        elif (r0, c0) == (r1, c1):  # blocked: a bump towards the wall and back
            dr, dc = MOVES[Action(action)]
            poses = [GridPose(r0 + dr * BUMP * math.sin(math.pi * (i + 1) / n),
                              c0 + dc * BUMP * math.sin(math.pi * (i + 1) / n))
                     for i in range(n)]
        else:
            poses = [GridPose(r0 + (r1 - r0) * (i + 1) / n, c0 + (c1 - c0) * (i + 1) / n)
                     for i in range(n)]
        for pose in poses:
            if self.full:
                return
            self._append(pose)


def _grab_pose(row: int, col: int, phase: float, grabbed: bool) -> GridPose:
    """Lift down in the first half, up in the second; fingers closed at the bottom."""
    lift = math.sin(math.pi * phase)
    closing = phase >= 0.5
    grip = 1.0 if closing and grabbed else (lift if closing else 0.0)
    return GridPose(float(row), float(col), lift=lift, grip=grip,
                    holding=grabbed and closing)
