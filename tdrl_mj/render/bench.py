"""`tdrl-mj bench render`: video frames per second end to end beside the bare render.

One recorded physics episode (TDRL on a held-out map, so the overlays have a target and a
full set of rays) is rendered at 320x240 and 640x480 with both presets. For each, in the
same process and on the same frames:

* **bare**: `SceneRenderer.render_qpos` of the frame's state — kinematics, scene update,
  render, read-back; no overlays, no text, no encoding;
* **end to end**: what a video costs per frame — `RecordingRenderer.frame` (the same render
  with the overlays and the text strip), then encoded into an mp4 (each codec available
  here). The two read the same framebuffer differently: the bare render goes through
  `mujoco.Renderer.render` (RGB read-back, then a flipping copy), a video frame through
  `SceneRenderer.video_frame` (RGBA read-back, flipped by a view, converted once on the
  encoder thread) — pixel for pixel the same frame (tests/test_render_video.py).

Targets (CPU llvmpipe): end to end >= 150 frames/s at 320x240 with the fast preset, and
>= 70 % of the bare render with either preset.
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path

from tdrl_mj.render.recorder import Recorder, Recording
from tdrl_mj.render.video import RecordingRenderer, VideoOptions, VideoWriter, has_h264

TASK = "M9-s0001-T"
SIZES = ((320, 240), (640, 480))
PRESETS = ("fast", "pretty")
TARGET_FPS = 150.0
TARGET_RATIO = 0.70


def bench_recording(seconds: float) -> Recording:
    """`seconds` of a TDRL episode on physics (the episode stops when the video is full)."""
    import numpy as np

    from tdrl_mj.agents.registry import make_agent
    from tdrl_mj.envs.backends import make_world
    from tdrl_mj.experiments.runner import run_episode, task_info
    from tdrl_mj.experiments.tasks import Task

    world = make_world(Task.parse(TASK).layout(), "physics")
    agent = make_agent("tdrl")
    agent.begin_task(task_info(world), np.random.default_rng(0))
    recorder = Recorder(0, seconds_max=seconds, stop_when_full=True)
    run_episode(world, agent, max_primitives=20_000, recorder=recorder)
    return recorder.recording


BLOCK = 10
"""Frames per timed block. Bare and end-to-end blocks alternate, so both see the same
machine load (a shared CI runner's load changes within seconds)."""


def measure(recording: Recording, options: VideoOptions, codec: str,
            repeats: int) -> tuple[float, float, float]:
    """(bare fps, end-to-end fps, ratio): medians over `repeats` passes over every frame,
    each pass in alternating blocks, the ratio taken within each pass.

    An end-to-end block ends only when the encoder thread has written its frames, so its
    time is the whole cost of those frames and none of it spills into a bare block. The
    ratio is the median of the passes' own ratios, so a burst of load on a shared machine
    that falls into one pass does not pair one pass's bare time with another's.
    """
    import numpy as np

    with RecordingRenderer(recording, options) as renderer, \
            tempfile.TemporaryDirectory() as tmp:
        n = len(renderer)
        for i in range(min(n, 5)):  # warm up the GL context and caches
            renderer.frame(i)
        passes = []
        for _ in range(repeats):
            bare = e2e = 0.0
            with VideoWriter(Path(tmp) / "bench.mp4", options.width, options.height,
                             recording.fps, codec) as writer:
                for lo in range(0, n, BLOCK):
                    frames = range(lo, min(n, lo + BLOCK))
                    began = time.perf_counter()
                    for i in frames:
                        renderer.bare(i)
                    bare += time.perf_counter() - began
                    began = time.perf_counter()
                    for i in frames:
                        writer.write(renderer.frame(i))
                    writer.flush()
                    e2e += time.perf_counter() - began
            passes.append((n / bare, n / e2e, bare / e2e))
    bare_fps, e2e_fps, ratio = (float(np.median(column)) for column in zip(*passes, strict=True))
    return bare_fps, e2e_fps, ratio


def print_bench_render(quick: bool = False) -> None:
    """Print one row per size x preset x codec: bare fps, end-to-end fps, their ratio."""
    seconds, repeats = (2.0, 1) if quick else (6.0, 3)
    recording = bench_recording(seconds)
    codecs = ("mp4v", "h264") if has_h264() else ("mp4v",)
    print(f"render bench: {len(recording.frames)} frames of {TASK} (physics, tdrl), "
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
