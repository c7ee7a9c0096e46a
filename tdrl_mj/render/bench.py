"""`tdrl-mj bench render`'s measurement: video frames per second end to end beside the bare
render (the episode itself is recorded by `tdrl_mj.experiments.bench_render`).

One recorded physics episode (TDRL on a held-out map, so the overlays have a target and a
full set of rays) is rendered at 320x240 and 640x480 with both presets. For each, in the
same process and on the same frames:

* **bare**: `SceneRenderer.render_qpos` of the frame's state — kinematics, scene update,
  render, read-back; no overlays, no text, no encoding;
* **end to end**: what a video costs per frame — `RecordingRenderer.frame` (the same render
  with the overlays and the text strip), then encoded into an mp4 (each codec available
  here). The two read the same framebuffer differently: the bare render goes through
  `mujoco.Renderer.render` (RGB read-back, then a flipping copy), a video frame through
  `SceneRenderer.video_frame` (RGBA read-back, flipped by a view, flipped and converted on
  the encoder thread) — pixel for pixel the same frame (tests/test_render_video.py). Its time
  runs until the video file is closed, so every frame's encoding is in it.

Targets (CPU llvmpipe): end to end >= 150 frames/s at 320x240 with the fast preset, and
>= 70 % of the bare render with either preset.
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path

import numpy as np

from tdrl_mj.render.recorder import Recording
from tdrl_mj.render.video import RecordingRenderer, VideoOptions, VideoWriter, has_h264

SIZES = ((320, 240), (640, 480))
PRESETS = ("fast", "pretty")
TARGET_FPS = 150.0
TARGET_RATIO = 0.70


def measure(recording: Recording, options: VideoOptions, codec: str,
            repeats: int) -> tuple[float, float, float]:
    """(bare fps, end-to-end fps, ratio): medians over `repeats` passes; each pass renders
    every frame bare and makes the whole video end to end, in alternating order, and the
    ratio is taken within each pass.

    The end-to-end time runs from the first frame to `VideoWriter.close` returning, so it
    holds every frame's encoding (ffmpeg reads a few frames ahead of its encoder, so a
    video cut into timed blocks would leave some of its encoding to whatever is timed
    next); only opening the writer is left out. Alternating the order and taking the
    median of the passes' own ratios keeps a burst of load on a shared machine from
    falling on one side only.
    """
    with RecordingRenderer(recording, options) as renderer, \
            tempfile.TemporaryDirectory() as tmp:
        n = len(renderer)
        for i in range(min(n, 5)):  # warm up the GL context and caches
            renderer.frame(i)

        def bare() -> float:
            began = time.perf_counter()
            for i in range(n):
                renderer.bare(i)
            return time.perf_counter() - began

        def end_to_end() -> float:
            writer = VideoWriter(Path(tmp) / "bench.mp4", options.width, options.height,
                                 recording.fps, codec)
            began = time.perf_counter()
            with writer:
                for i in range(n):
                    writer.write(renderer.frame(i))
            return time.perf_counter() - began

        passes = []
        for k in range(repeats):
            if k % 2:
                e2e_s = end_to_end()
                bare_s = bare()
            else:
                bare_s = bare()
                e2e_s = end_to_end()
            passes.append((n / bare_s, n / e2e_s, bare_s / e2e_s))
    bare_fps, e2e_fps, ratio = (float(np.median(column)) for column in zip(*passes, strict=True))
    return bare_fps, e2e_fps, ratio


def print_table(recording: Recording, title: str, repeats: int) -> None:
    """Print one row per size x preset x codec: bare fps, end-to-end fps, their ratio."""
    codecs = ("mp4v", "h264") if has_h264() else ("mp4v",)
    print(f"render bench: {len(recording.frames)} frames of {title}, "
          f"median of {repeats} passes; targets: fast 320x240 end to end >= "
          f"{TARGET_FPS:.0f} fps, end to end >= {TARGET_RATIO:.0%} of bare")
    print(f"{'size':>8} {'preset':>7} {'codec':>5} {'bare fps':>9} {'e2e fps':>8} "
          f"{'e2e/bare':>8}  targets")
    for width, height in SIZES:
        for preset in PRESETS:
            options = VideoOptions(width=width, height=height, preset=preset)
            for codec in codecs:
                bare, e2e, ratio = measure(recording, options, codec, repeats)
                print(f"{width}x{height:<4} {preset:>7} {codec:>5} {bare:9.0f} {e2e:8.0f} "
                      f"{ratio:8.2f}  {_verdict(width, preset, e2e, ratio)}")


def _verdict(width: int, preset: str, e2e: float, ratio: float) -> str:
    ok = ratio >= TARGET_RATIO
    if width == SIZES[0][0] and preset == "fast":
        ok = ok and e2e >= TARGET_FPS
    return "met" if ok else "MISSED"
