"""Episode videos: a `Recording` rendered with overlays and a text strip, written as mp4.

Codecs: ``mp4v`` through OpenCV (always there: it is a dependency), ``h264`` through
imageio-ffmpeg's ffmpeg binary (``pip install 'tdrl_mj[video]'``) — smaller files that every
browser plays. ``auto`` takes H.264 when imageio-ffmpeg is installed, else mp4v. Frames are
our own renders (Gymnasium's RecordVideo needs moviepy and has recorded black MuJoCo frames).

Files are written to a temporary name beside the target and moved into place when complete,
so a killed sweep never leaves half a video under the final name.

Training hook (`tdrl-mj run --video-every N`): the sweep sends each worker a small picklable
`SweepVideos`; per run it becomes an `EpisodeVideos`, the recorder factory `run_task` calls
per episode, which renders the filmed episodes once the run's record is made. The
`tdrl-mj video` job (train N episodes, film the next) drives an agent, so it lives above
this library, in `tdrl_mj.experiments.video`.

Cost: the writer encodes on a thread (H.264: in an ffmpeg process at a lower priority);
the overlays add 8 + 2 x (instances in sight) draw calls, and one for a target.
`tdrl-mj bench render` prints frames/s end to end beside the bare render.
"""

from __future__ import annotations

import contextlib
import importlib.util
import os
import queue
import threading
import time
from dataclasses import dataclass, field
from functools import partial
from pathlib import Path
from typing import Any

import numpy as np

from tdrl_mj.render.gl import RenderError
from tdrl_mj.render.overlay import OverlayPainter
from tdrl_mj.render.recorder import DEFAULT_FPS, FRAMES_PER_MOVE, FrameInfo, Recorder, Recording
from tdrl_mj.render.renderer import PRESETS, SceneRenderer

CODECS = ("auto", "mp4v", "h264")
CAMERAS = ("top", "robot")
TRAINING_SECONDS_MAX = 60.0
"""Default cap of a training-time video, seconds (a first episode can last an hour of sim
time; its first minute shows the exploration)."""
H264_FIX = "pip install imageio-ffmpeg (or 'tdrl_mj[video]'), or use --codec mp4v"


@dataclass(frozen=True)
class VideoOptions:
    """How an episode is filmed and encoded."""

    camera: str = "top"
    """'top' (the whole map from above, north up) or 'robot' (follows the base)."""
    preset: str = "fast"
    """Renderer preset: 'fast' (no shadows or multisampling) or 'pretty'."""
    width: int = 320
    height: int = 240
    fps: float = DEFAULT_FPS
    """Frames per second of simulated time, and of the video."""
    codec: str = "auto"
    """'auto', 'mp4v' (OpenCV) or 'h264' (imageio-ffmpeg)."""
    seconds_max: float | None = TRAINING_SECONDS_MAX
    """Cap on the video's length, seconds (None: the whole episode)."""
    overlays: bool = True
    """Subgoals, target, line-of-sight and rangefinder rays."""
    text: bool = True
    """The text strip (episode, primitive, target and H*, return, time)."""
    frames_per_move: int = FRAMES_PER_MOVE
    """Grid backend only: frames per primitive (a grab takes twice as many)."""

    def __post_init__(self) -> None:
        if self.preset not in PRESETS:
            raise ValueError(f"unknown render preset {self.preset!r} (use {', '.join(PRESETS)})")
        if self.camera not in CAMERAS:
            raise ValueError(f"unknown camera {self.camera!r} (use {', '.join(CAMERAS)})")
        if self.codec not in CODECS:
            raise ValueError(f"unknown codec {self.codec!r} (use {', '.join(CODECS)})")
        if self.width < 16 or self.height < 16 or self.width % 2 or self.height % 2:
            raise ValueError(f"video size {self.width}x{self.height}: width and height must "
                             "be even (4:2:0 chroma) and at least 16")
        if self.fps <= 0:
            raise ValueError(f"fps must be positive, got {self.fps}")
        if self.seconds_max is not None and self.seconds_max <= 0:
            raise ValueError(f"seconds_max must be positive, got {self.seconds_max}")


# --------------------------------------------------------------------------- encoding
ENCODER_NICENESS = 10
"""How much lower the ffmpeg encoder runs than the renderer (Unix nice increment)."""


def _lower_priority(pid: int) -> None:
    """Raise a child process's nice value by `ENCODER_NICENESS` (where the OS has nice)."""
    if hasattr(os, "setpriority"):
        with contextlib.suppress(OSError):
            os.setpriority(os.PRIO_PROCESS, pid,
                           os.getpriority(os.PRIO_PROCESS, pid) + ENCODER_NICENESS)


def has_h264() -> bool:
    """Whether imageio-ffmpeg (and so an H.264 encoder) is installed."""
    return importlib.util.find_spec("imageio_ffmpeg") is not None


def resolve_codec(codec: str) -> str:
    """'auto' → 'h264' when imageio-ffmpeg is installed, else 'mp4v'; checks 'h264'."""
    if codec not in CODECS:
        raise ValueError(f"unknown codec {codec!r} (use {', '.join(CODECS)})")
    if codec == "auto":
        return "h264" if has_h264() else "mp4v"
    if codec == "h264" and not has_h264():
        raise RenderError(f"H.264 needs imageio-ffmpeg: {H264_FIX}")
    return codec


class VideoWriter:
    """Writes RGB frames to an mp4 (see the module docstring); use as a context manager.

    Encoding runs on a worker thread (OpenCV and the pipe to ffmpeg release the GIL), so it
    overlaps with rendering the next frame; `write` takes ownership of the frame it is given
    (every render reads into a new array, so nothing is copied). A frame that is a flipped
    RGB view of RGBA rows (`SceneRenderer.video_frame`) is converted from those rows.
    """

    QUEUE = 8
    """Frames in flight to the encoder thread (bounds memory if encoding falls behind)."""

    def __init__(self, path: Path | str, width: int, height: int, fps: float,
                 codec: str = "auto") -> None:
        self.path = Path(path)
        self.size = (width, height)
        self.codec = resolve_codec(codec)
        self.frames = 0
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._tmp = temporary_path(self.path)
        self._cv: Any = None
        self._ffmpeg: Any = None
        if self.codec == "h264":
            self._open_ffmpeg(fps)
        else:
            self._open_cv(fps)
        self._error: BaseException | None = None
        self._buffers: dict[str, np.ndarray] = {}
        self._queue: queue.Queue[np.ndarray | None] = queue.Queue(self.QUEUE)
        self._thread = threading.Thread(target=self._drain, name="video-encoder", daemon=True)
        self._thread.start()

    def _open_cv(self, fps: float) -> None:
        import cv2

        self._cv = cv2.VideoWriter(str(self._tmp), cv2.VideoWriter_fourcc(*"mp4v"), fps,
                                   self.size)
        if not self._cv.isOpened():
            raise RenderError(f"OpenCV cannot write mp4v to {self._tmp} (is its FFmpeg "
                              "backend present?); pip install imageio-ffmpeg for H.264")

    def _open_ffmpeg(self, fps: float) -> None:
        """x264 'ultrafast', 'zerolatency' (a 320x240 frame in ~0.3 ms; zerolatency drops
        x264's frame-level machinery, not its choices: the same file) in imageio-ffmpeg's
        ffmpeg binary, fed raw yuv420p frames on a pipe. Frames are converted here by OpenCV
        (BT.601 limited range, what ffmpeg assumes for yuv420p): half the bytes through the
        pipe and no conversion inside ffmpeg. One x264 thread: the renderer keeps the cores
        busy, and x264's frame threads cost ~10 % more CPU per frame for the same stream (one
        thread still encodes 640x480 several times faster than it renders). The encoder is
        background work: its process runs at a lower priority (`ENCODER_NICENESS`), so that
        on a small machine it takes the cycles the renderer leaves idle rather than slowing
        the frame being rendered (measured at 320x240: about 3 % more frames per second)."""
        import subprocess

        import imageio_ffmpeg

        if self.size[0] % 2 or self.size[1] % 2:
            raise ValueError(f"H.264 needs an even video size, got {self.size[0]}x{self.size[1]}")
        command = [imageio_ffmpeg.get_ffmpeg_exe(), "-hide_banner", "-loglevel", "error",
                   "-nostdin", "-y", "-f", "rawvideo", "-pix_fmt", "yuv420p",
                   "-s", f"{self.size[0]}x{self.size[1]}", "-r", f"{fps:.6g}", "-i", "-",
                   "-an", "-c:v", "libx264", "-preset", "ultrafast", "-tune", "zerolatency",
                   "-crf", "23", "-threads", "1", "-pix_fmt", "yuv420p", "-movflags", "+faststart",
                   "-f", "mp4", str(self._tmp)]
        self._ffmpeg = subprocess.Popen(command, stdin=subprocess.PIPE,
                                        stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
        _lower_priority(self._ffmpeg.pid)

    def _send(self, yuv: np.ndarray) -> None:
        """One I420 frame to ffmpeg (the buffer itself, no copy)."""
        try:
            self._ffmpeg.stdin.write(memoryview(yuv).cast("B"))
        except BrokenPipeError:
            raise RenderError(f"ffmpeg stopped: {self._end_ffmpeg()}") from None

    def _end_ffmpeg(self) -> str | None:
        """End the stream, wait for ffmpeg to finish the file: None, or what went wrong."""
        process, self._ffmpeg = self._ffmpeg, None
        if process is None:
            return None
        with contextlib.suppress(BrokenPipeError):
            process.stdin.close()
        process.wait()
        error = process.stderr.read().decode(errors="replace").strip()
        process.stderr.close()
        return None if process.returncode == 0 else error or f"exit code {process.returncode}"

    def _encode(self, rgb: np.ndarray) -> None:
        import cv2

        rgba, h264 = bottom_up_rgba(rgb), self.codec == "h264"
        if rgba is None:
            if h264:
                self._send(cv2.cvtColor(rgb, cv2.COLOR_RGB2YUV_I420))
            else:
                self._cv.write(cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR))
        elif not h264:
            # convert, then flip (the same pixels either way: BGR is per pixel)
            bgr = cv2.cvtColor(rgba, cv2.COLOR_RGBA2BGR, dst=self._scratch("bgr", rgba, 3))
            self._cv.write(cv2.flip(bgr, 0, dst=self._scratch("out", rgba, 3)))
        else:
            # flip, then convert: OpenCV's I420 takes each 2x2 block's chroma from one of
            # its rows, so converting first would give another video
            flipped = cv2.flip(rgba, 0, dst=self._scratch("rgba", rgba, 4))
            self._send(cv2.cvtColor(flipped, cv2.COLOR_RGBA2YUV_I420,
                                           dst=self._scratch("yuv", rgba, 0)))

    def _scratch(self, name: str, like: np.ndarray, channels: int) -> np.ndarray:
        """A conversion buffer of the encoder thread, reused for every frame (both
        encoders copy a frame before `write`/`send` returns; 0 channels: I420)."""
        h, w = like.shape[:2]
        shape = (h * 3 // 2, w) if channels == 0 else (h, w, channels)
        buffer = self._buffers.get(name)
        if buffer is None or buffer.shape != shape:
            buffer = self._buffers[name] = np.empty(shape, np.uint8)
        return buffer

    def _drain(self) -> None:
        """The encoder thread: encode until the end marker; after an error, only drain (so
        `write` never blocks) and let the main thread raise it."""
        while (rgb := self._queue.get()) is not None:
            if self._error is None:
                try:
                    self._encode(rgb)
                except BaseException as exc:
                    self._error = exc
            self._queue.task_done()
        self._queue.task_done()

    def _check(self) -> None:
        if self._error is not None:
            raise RenderError(f"encoding {self.path} failed: {self._error}") from self._error

    def write(self, rgb: np.ndarray) -> None:
        """Append one (height, width, 3) uint8 RGB frame (do not modify it afterwards)."""
        if rgb.shape != (self.size[1], self.size[0], 3) or rgb.dtype != np.uint8:
            raise ValueError(f"frame {rgb.shape} {rgb.dtype} does not match the video "
                             f"{self.size[0]}x{self.size[1]} uint8 RGB")
        self._check()
        self._queue.put(rgb)
        self.frames += 1

    def flush(self) -> None:
        """Wait until every frame written so far has gone to the encoder (and raise the
        encoder's error, if any)."""
        self._queue.join()
        self._check()

    def close(self, *, keep: bool = True) -> None:
        """Finish the file and move it into place (or drop it, `keep=False`)."""
        if self._thread.is_alive():
            self._queue.put(None)
            self._thread.join()
        failed = self._end_ffmpeg()
        if failed is not None and keep and self._error is None:
            self._error = RenderError(f"ffmpeg failed writing {self.path}: {failed}")
        if self._cv is not None:
            self._cv.release()
            self._cv = None
        keep = keep and self._error is None
        if keep and self._tmp.exists():
            os.replace(self._tmp, self.path)
        else:
            with contextlib.suppress(OSError):
                self._tmp.unlink()
        self._check()

    def __enter__(self) -> VideoWriter:
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        self.close(keep=exc_type is None)


def temporary_path(path: Path) -> Path:
    """Where `VideoWriter` encodes `path` before renaming it into place: ``.<stem>.tmp.mp4``
    beside it (a killed writer's leftover is removed by the next `tdrl-mj video`)."""
    return path.with_name(f".{path.stem}.tmp{path.suffix or '.mp4'}")


def bottom_up_rgba(rgb: np.ndarray) -> np.ndarray | None:
    """The contiguous bottom-up RGBA array that `rgb` is a flipped RGB view of, else None.

    `SceneRenderer.video_frame` returns such views (the rows as OpenGL read them); the
    encoder converts from the RGBA rows directly instead of copying the view first.
    """
    base = rgb.base
    if (not isinstance(base, np.ndarray) or base.dtype != np.uint8 or base.ndim != 3
            or base.shape != (*rgb.shape[:2], 4) or not base.flags.c_contiguous
            or rgb.strides != (-base.strides[0], 4, 1)):
        return None
    last_row = base.__array_interface__["data"][0] + (base.shape[0] - 1) * base.strides[0]
    return base if rgb.__array_interface__["data"][0] == last_row else None


# --------------------------------------------------------------------------- text strip
class TextStrip:
    """A darkened band along the top of the frame with one line of text (OpenCV).

    The text changes a few times a second (the time shows tenths), so it is drawn once per
    string onto a black band and laid over each frame with a maximum: white anti-aliased
    text on the darkened band, a fifth of the cost of `cv2.putText` on every frame.
    """

    def __init__(self, width: int, height: int) -> None:
        self.width = width
        self.scale = max(0.3, width / 800)
        self.band = max(12, round(height / 15))
        self.baseline = self.band - max(3, round(self.band / 4))
        self.thickness = 1 if width < 960 else 2
        self._text: str | None = None
        self._glyphs = np.zeros((self.band, width, 3), np.uint8)
        self._flipped: np.ndarray | None = None
        """`_glyphs` as bottom-up RGBA rows (for frames that are views of such rows)."""

    @staticmethod
    def text(info: FrameInfo, seconds: float) -> str:
        parts = [f"ep {info.episode}", f"#{info.primitive}"]
        if info.target is not None:
            h = "" if info.h_star is None else f" H*={info.h_star:.2f}"
            parts.append(f"{info.target}{h}")
        parts += [f"R={info.return_:+.2f}", f"{seconds:.1f}s"]
        return "  ".join(parts)

    def _render(self, text: str) -> np.ndarray:
        import cv2

        if text != self._text:
            self._glyphs[:] = 0
            cv2.putText(self._glyphs, text, (4, self.baseline), cv2.FONT_HERSHEY_SIMPLEX,
                        self.scale, (255, 255, 255), self.thickness, cv2.LINE_AA)
            self._text, self._flipped = text, None
        return self._glyphs

    def _render_flipped(self, text: str) -> np.ndarray:
        glyphs = self._render(text)
        if self._flipped is None:
            self._flipped = np.zeros((self.band, self.width, 4), np.uint8)
            self._flipped[:, :, :3] = glyphs[::-1]
        return self._flipped

    def draw(self, rgb: np.ndarray, info: FrameInfo, seconds: float) -> None:
        """Draw in place (the frame is ours: every render reads into a new array).

        On a `SceneRenderer.video_frame` view the band is drawn on the RGBA rows under it
        (contiguous, alpha included and ignored): numpy on the strided RGB view itself
        costs several times more.
        """
        text = self.text(info, seconds)
        rgba = bottom_up_rgba(rgb)
        if rgba is not None:
            band, glyphs = rgba[len(rgba) - self.band:], self._render_flipped(text)
        else:
            band, glyphs = rgb[:self.band], self._render(text)
        np.right_shift(band, 2, out=band)
        np.maximum(band, glyphs, out=band)


# --------------------------------------------------------------------------- rendering
class RecordingRenderer:
    """Renders the frames of one `Recording` (one renderer, reused for every frame)."""

    def __init__(self, recording: Recording, options: VideoOptions | None = None) -> None:
        options = options or VideoOptions()
        self.recording, self.options = recording, options
        layout = recording.layout
        self.scene = SceneRenderer(layout, width=options.width, height=options.height,
                                   camera=options.camera, preset=options.preset,
                                   config=recording.config)
        physics = self.scene.physics
        self.painter = (OverlayPainter(physics.model, layout, recording.subgoals,
                                       physics.cell_size) if options.overlays else None)
        self.strip = TextStrip(options.width, options.height) if options.text else None
        self._start = layout.start if layout.start is not None else next(
            c for c in layout.free_cells if c != layout.gold)

    def __len__(self) -> int:
        return len(self.recording.frames)

    def qpos(self, index: int) -> np.ndarray:
        frame = self.recording.frames[index]
        if isinstance(frame, np.ndarray):
            return frame
        return self.scene.pose_qpos(frame, self.recording.layout.gold, self._start)

    def bare(self, index: int) -> np.ndarray:
        """The frame without overlays or text (what the benchmark compares against)."""
        return self.scene.render_qpos(self.qpos(index))

    def frame(self, index: int) -> np.ndarray:
        """Frame `index` as (height, width, 3) uint8 RGB, overlays and text included.

        A new array per frame, but a view (`SceneRenderer.video_frame`): rows flipped by
        stride, RGB of RGBA pixels; `np.ascontiguousarray` it where a packed one is needed.
        """
        info = self.recording.info(index)
        overlay = (partial(self.painter.paint, target_cell=info.target_cell)
                   if self.painter is not None else None)
        rgb = self.scene.video_frame(self.qpos(index), overlay)
        if self.strip is not None:
            self.strip.draw(rgb, info, index / self.recording.fps)
        return rgb

    def close(self) -> None:
        self.scene.close()

    def __enter__(self) -> RecordingRenderer:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


@dataclass(frozen=True)
class VideoResult:
    path: Path
    frames: int
    seconds: float
    """Length of the video (frames / fps)."""
    codec: str
    render_fps: float
    """Frames rendered, overlaid and encoded per wall-clock second."""


def render_recording(recording: Recording, path: Path | str,
                     options: VideoOptions | None = None) -> VideoResult:
    """Render every frame of `recording` and write the mp4 at `path`."""
    options = options or VideoOptions()
    if not recording.frames:
        raise ValueError("the recording has no frames (was the episode filmed?)")
    began = time.perf_counter()
    with RecordingRenderer(recording, options) as renderer, VideoWriter(
            path, options.width, options.height, recording.fps, options.codec) as writer:
        for i in range(len(renderer)):
            writer.write(renderer.frame(i))
    elapsed = time.perf_counter() - began
    return VideoResult(Path(path), writer.frames, writer.frames / recording.fps, writer.codec,
                       writer.frames / elapsed if elapsed > 0 else float("inf"))


# --------------------------------------------------------------------------- training hook
@dataclass
class EpisodeVideos:
    """Films episodes 0, N, 2N, ... of one run (Gymnasium's ``episode_trigger`` convention,
    so the first episode is always filmed) into ``<directory>/<stem>_ep<k>.mp4``.

    `run_task` calls it per episode and `close()` once the run's record is made: the
    recordings (a few hundred KB of qpos each) wait until then, so rendering does not count
    in the run's wall time. Filming uses the fast preset by default.
    """

    directory: str
    stem: str
    every: int
    options: VideoOptions = field(default_factory=VideoOptions)
    written: list[Path] = field(default_factory=list, init=False)
    _pending: list[tuple[Path, Recording]] = field(default_factory=list, init=False,
                                                   repr=False)

    def __post_init__(self) -> None:
        if self.every < 1:
            raise ValueError(f"every must be at least 1, got {self.every}")

    def path(self, episode: int) -> Path:
        return Path(self.directory) / f"{self.stem}_ep{episode}.mp4"

    def __call__(self, episode: int) -> Recorder | None:
        if episode % self.every:
            return None
        o = self.options
        return Recorder(episode, fps=o.fps, seconds_max=o.seconds_max,
                        frames_per_move=o.frames_per_move,
                        on_finish=partial(self._finished, self.path(episode)))

    def _finished(self, path: Path, recording: Recording) -> None:
        self._pending.append((path, recording))

    def close(self) -> None:
        """Render and write every filmed episode of the run."""
        while self._pending:
            path, recording = self._pending.pop(0)
            render_recording(recording, path, self.options)
            self.written.append(path)


@dataclass(frozen=True)
class SweepVideos:
    """`--video-every N` of a sweep: every run films into ``<root>/<method>/``."""

    root: str
    every: int
    options: VideoOptions = VideoOptions()

    def for_run(self, method: str, task_id: str) -> EpisodeVideos:
        """The recorder factory of one run: ``<root>/<method>/<task_id>_ep<k>.mp4``."""
        return EpisodeVideos(str(Path(self.root) / method), task_id, self.every, self.options)
