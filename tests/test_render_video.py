"""Headless rendering and episode videos (EGL on the CPU renderer; no display needed).

What is checked: an exported video decodes with OpenCV to fps x duration frames (± 1) of
the right size, not black and changing over time; the command works with ``DISPLAY``
unset, in a fresh process; the same recorded states render to identical frames; and
recording changes neither the physics (state hashes after every primitive) nor the records
of a run (``--video-every``).
"""

from __future__ import annotations

import itertools
import math
import os
import subprocess
import sys
from pathlib import Path

import cv2
import numpy as np
import pytest

from tdrl_mj.render.gl import RenderError, make_renderer
from tdrl_mj.render.recorder import GridPose, Recorder
from tdrl_mj.render.video import (
    EpisodeVideos,
    RecordingRenderer,
    SweepVideos,
    VideoOptions,
    VideoWriter,
    bottom_up_rgba,
    has_h264,
    render_recording,
)

ROOT = Path(__file__).resolve().parents[1]
TASK_ID = "M9-s0001-T"
SMALL = {"width": 160, "height": 120}
CODECS = ["mp4v", pytest.param("h264", marks=pytest.mark.skipif(
    not has_h264(), reason="imageio-ffmpeg not installed"))]


# --------------------------------------------------------------------------- helpers
def _layout():
    from tdrl_mj.experiments.tasks import Task

    return Task.parse(TASK_ID).layout()


def _world(backend: str = "physics"):
    from tdrl_mj.envs.backends import make_world

    return make_world(_layout(), backend)


def _agent(world, method: str = "tdrl"):
    from tdrl_mj.agents.registry import make_agent
    from tdrl_mj.experiments.runner import task_info

    agent = make_agent(method)
    agent.begin_task(task_info(world), np.random.default_rng(0))
    return agent


def _film(world, agent, recorder: Recorder, max_primitives: int = 20_000):
    from tdrl_mj.experiments.runner import run_episode

    return run_episode(world, agent, max_primitives=max_primitives, recorder=recorder)


def decode(path: Path) -> tuple[list[np.ndarray], float]:
    """Every frame of a video (BGR) and its frame rate, as OpenCV reads them."""
    capture = cv2.VideoCapture(str(path))
    assert capture.isOpened(), f"OpenCV cannot open {path}"
    fps = capture.get(cv2.CAP_PROP_FPS)
    frames = []
    while True:
        ok, frame = capture.read()
        if not ok:
            break
        frames.append(frame)
    capture.release()
    return frames, fps


@pytest.fixture(scope="module")
def three_seconds():
    """A 3 s recording of a TDRL episode on physics (the episode stops when it is full)."""
    world = _world()
    recorder = Recorder(0, seconds_max=3.0, stop_when_full=True)
    _film(world, _agent(world), recorder)
    return recorder.recording


# --------------------------------------------------------------------------- export
@pytest.mark.parametrize("codec", CODECS)
def test_three_second_video_decodes(three_seconds, tmp_path, codec):
    path = tmp_path / "episode.mp4"
    result = render_recording(three_seconds, path, VideoOptions(codec=codec))
    frames, fps = decode(path)
    assert fps == pytest.approx(30.0)
    assert abs(len(frames) - 30 * 3.0) <= 1 and result.frames == len(frames)
    assert all(f.shape == (240, 320, 3) for f in frames)
    means = [float(f.mean()) for f in frames]
    assert min(means) > 30, "black frames"
    changed = [float(np.abs(a.astype(int) - b).mean()) for a, b in itertools.pairwise(frames)]
    assert sum(c > 0.05 for c in changed) > len(changed) // 4, "frames do not change"
    assert not list(tmp_path.glob(".*tmp*")), "the temporary file was left behind"


def test_frames_follow_sim_time():
    """Uncapped: one frame per 1/30 s of simulated time, from the start state on."""
    world = _world()
    recorder = Recorder(0)
    _film(world, _agent(world, "ql"), recorder, max_primitives=6)
    sim_time = world.physics.time
    assert len(recorder.recording.frames) == math.floor(sim_time * 30 + 1e-6) + 1
    assert world.recorder is None, "the hook must be detached after the episode"


def test_same_states_render_identical_frames(three_seconds):
    options = VideoOptions(**SMALL)
    order = [0, 45, 89, 45, 0, 60]
    with RecordingRenderer(three_seconds, options) as first:
        a = [first.frame(i) for i in order]
    with RecordingRenderer(three_seconds, options) as second:
        b = [second.frame(i) for i in reversed(order)][::-1]
    for x, y in zip(a, b, strict=True):
        np.testing.assert_array_equal(x, y)
    np.testing.assert_array_equal(a[0], a[4])  # revisited with other frames in between
    np.testing.assert_array_equal(a[1], a[3])


def test_overlays_and_text_are_drawn(three_seconds):
    with RecordingRenderer(three_seconds, VideoOptions(**SMALL)) as renderer:
        bare, full = renderer.bare(45), renderer.frame(45)
    info = three_seconds.info(45)
    assert info.target is not None and info.h_star is not None
    band_rows = renderer.strip.band
    below = np.abs(bare[band_rows:].astype(int) - full[band_rows:]).sum(axis=2) > 60
    assert below.mean() > 0.005, "no overlays below the text strip"
    band = full[:band_rows]
    assert (band.max(axis=2) > 200).any(), "no text in the strip"


def test_grid_recording_interpolates_between_cells(tmp_path):
    world = _world("grid")
    recorder = Recorder(0, seconds_max=2.0, stop_when_full=True, frames_per_move=4)
    _film(world, _agent(world, "ql"), recorder)
    rec = recorder.recording
    assert rec.backend == "grid" and len(rec.frames) == 60
    assert all(isinstance(f, GridPose) for f in rec.frames)
    fractional = [f for f in rec.frames if f.row % 1 or f.col % 1]
    assert fractional, "no frame between cell centres"
    result = render_recording(rec, tmp_path / "grid.mp4", VideoOptions(codec="mp4v", **SMALL))
    frames, _ = decode(result.path)
    assert len(frames) == 60 and frames[0].shape == (120, 160, 3)


# --------------------------------------------------------------------------- headless
def test_video_command_without_display(tmp_path):
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "MUJOCO_GL")}
    env["PYTHONPATH"] = os.pathsep.join(p for p in (str(ROOT), env.get("PYTHONPATH")) if p)
    out = tmp_path / "nodisplay.mp4"
    done = subprocess.run(
        [sys.executable, "-m", "tdrl_mj.cli", "video", "--method", "ql", "--task", TASK_ID,
         "--out", str(out), "--seconds-max", "1", "--size", "160x120", "--codec", "mp4v"],
        env=env, capture_output=True, text=True, timeout=120, check=False)
    assert done.returncode == 0, done.stderr
    assert "egl" in done.stdout
    frames, _ = decode(out)
    assert len(frames) == 30 and frames[0].shape == (120, 160, 3)


def test_missing_gl_names_the_fix(monkeypatch):
    import mujoco

    def broken(*args, **kwargs):
        raise RuntimeError("no EGL here")

    monkeypatch.setattr(mujoco, "Renderer", broken)
    with pytest.raises(RenderError, match="apt-get install libegl1"):
        make_renderer(None, 240, 320)


@pytest.mark.parametrize(("argv", "says"), [
    (["--size", "320by240"], "--size must be"),
    (["--size", "321x240"], "must be even"),
    (["--size", "800x600"], "exceeds the offscreen buffer"),
    (["--camera", "side"], "unknown --camera"),
    (["--task", "M9-1"], "bad task id"),
])
def test_video_command_bad_input_is_one_line(capsys, argv, says):
    from tdrl_mj.cli import main

    assert main(["video", "--out", "/nonexistent/x.mp4", *argv]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("tdrl-mj: error:") and says in err and "\n" not in err


def test_writer_refuses_a_wrong_frame(tmp_path):
    with pytest.raises(ValueError, match="does not match"), \
            VideoWriter(tmp_path / "x.mp4", 160, 120, 30, "mp4v") as writer:
        writer.write(np.zeros((240, 320, 3), np.uint8))
    assert list(tmp_path.iterdir()) == [], "a failed video leaves no file, not even a temporary"


# --------------------------------------------------------------------------- no side effects
def test_recording_keeps_the_physics_bitwise():
    """The recorder steps one mj_step at a time; the states equal the batched run's."""
    from tdrl_mj.world.actions import Action

    actions = [Action.EAST, Action.SOUTH, Action.WEST, Action.NORTH, Action.GRAB,
               Action.SOUTH, Action.SOUTH, Action.EAST]
    plain, filmed = _world(), _world()
    recorder = Recorder(0)
    recorder.begin_episode(filmed)
    for k, action in enumerate(actions):
        recorder.before_primitive(None, k, 0.0)
        a, b = plain.step(int(action)), filmed.step(int(action))
        recorder.after_primitive(int(action), b)
        assert a == b
        assert plain.physics.state_hash() == filmed.physics.state_hash(), f"after {k}"
    recorder.end_episode(None)
    assert len(recorder.recording.frames) > len(actions)


@pytest.mark.parametrize("backend", ["grid", "physics"])
def test_filmed_runs_give_the_same_records(tmp_path, backend):
    from tdrl_mj.experiments.filming import execute_run_filmed
    from tdrl_mj.experiments.runner import strip_timing
    from tdrl_mj.experiments.sweep import RunSpec, execute_run
    from tdrl_mj.experiments.tasks import Task

    spec = RunSpec(method="tdrl", task=Task.parse(TASK_ID), agent_seed=3, run_index=0,
                   episodes=3, backend=backend, max_primitives=40, size=17)
    videos = SweepVideos(str(tmp_path / "videos"), 2,
                         VideoOptions(codec="mp4v", seconds_max=1.0, **SMALL))
    filmed = execute_run_filmed((videos, spec))
    assert strip_timing(filmed) == strip_timing(execute_run(spec))
    written = sorted(p.name for p in (tmp_path / "videos" / "tdrl").iterdir())
    assert written == [f"{TASK_ID}_ep0.mp4", f"{TASK_ID}_ep2.mp4"]


def test_episode_videos_schedule():
    videos = EpisodeVideos("/nowhere", "T", 3)
    assert [k for k in range(8) if videos(k) is not None] == [0, 3, 6]
    with pytest.raises(ValueError):
        EpisodeVideos("/nowhere", "T", 0)


# --------------------------------------------------------------------------- fast paths
def test_video_frame_equals_the_plain_render(three_seconds):
    """`video_frame` (RGBA read-back, rows flipped by stride) is `render_qpos`'s frame."""
    from functools import partial

    for preset in ("fast", "pretty"):
        with RecordingRenderer(three_seconds, VideoOptions(preset=preset, **SMALL)) as r:
            for i in (0, 45, 89):
                qpos = r.qpos(i)
                info = three_seconds.info(i)
                overlay = partial(r.painter.paint, target_cell=info.target_cell)
                fast = r.scene.video_frame(qpos, overlay)
                assert fast.shape == (120, 160, 3) and bottom_up_rgba(fast) is not None
                np.testing.assert_array_equal(fast, r.scene.render_qpos(qpos, overlay))
                np.testing.assert_array_equal(r.scene.video_frame(qpos), r.bare(i))


def test_strip_on_a_view_equals_the_packed_frame(three_seconds):
    with RecordingRenderer(three_seconds, VideoOptions(**SMALL)) as r:
        view = r.scene.video_frame(r.qpos(45))
        packed = np.ascontiguousarray(view)
        assert bottom_up_rgba(packed) is None
        for frame in (view, packed):
            r.strip.draw(frame, three_seconds.info(45), 1.5)
        np.testing.assert_array_equal(view, packed)


@pytest.mark.parametrize("codec", CODECS)
def test_writer_encodes_views_as_packed_frames(three_seconds, tmp_path, codec):
    """A `video_frame` view and its packed copy make the same video."""
    with RecordingRenderer(three_seconds, VideoOptions(**SMALL)) as r:
        frames = [r.frame(i) for i in range(0, 90, 9)]
    videos = []
    for name, convert in (("view", lambda f: f), ("packed", np.ascontiguousarray)):
        with VideoWriter(tmp_path / f"{name}.mp4", 160, 120, 30, codec) as writer:
            for frame in frames:
                writer.write(convert(frame))
        videos.append(decode(tmp_path / f"{name}.mp4")[0])
    assert len(videos[0]) == len(frames)
    for a, b in zip(*videos, strict=True):
        np.testing.assert_array_equal(a, b)


def test_bottom_up_rgba_refuses_other_arrays():
    rgba = np.zeros((4, 6, 4), np.uint8)
    assert bottom_up_rgba(rgba[::-1, :, :3]) is rgba
    assert bottom_up_rgba(rgba[:, :, :3]) is None  # not flipped
    assert bottom_up_rgba(rgba[:0:-1, :, :3]) is None  # not every row
    assert bottom_up_rgba(rgba[::-1, :, 1:]) is None  # not RGB
    assert bottom_up_rgba(np.zeros((4, 6, 3), np.uint8)) is None


@pytest.mark.parametrize("field, value", [("preset", "bogus"), ("camera", "side"),
                                          ("codec", "vp9"), ("width", 17), ("fps", 0)])
def test_bad_video_options_are_refused_when_made(field, value):
    """Every option is checked where `VideoOptions` is built, not when a video is closed."""
    with pytest.raises(ValueError, match=repr(value) if field in ("preset", "camera",
                                                                   "codec") else field):
        VideoOptions(**{field: value})


def test_opposite_rangefinders_are_drawn_as_one_line_each(three_seconds):
    """Each overlay line of the ring covers a pair of opposite rangefinders: it runs from
    one's hit point to the other's, through both sites (so both rays are on it)."""
    from tdrl_mj.render.overlay import _opposite_pairs

    with RecordingRenderer(three_seconds, VideoOptions(**SMALL)) as renderer:
        painter = renderer.painter
        one, other = _opposite_pairs(renderer.scene.physics.model, painter._range_sites)
        assert len(one) == 8 and (other >= 0).all()
        assert sorted([*one.tolist(), *other.tolist()]) == list(range(16))
        renderer.frame(45)
        scene, data = renderer.scene._renderer.scene, renderer.scene.scratch
        lines = [scene.geoms[k] for k in range(scene.ngeom - 8, scene.ngeom)]
        sites = data.site_xpos[painter._range_sites]
        axes = data.site_xmat[painter._range_sites][:, 2::3]
        hits = sites + axes * data.sensordata[painter._range_adr][:, None]
        for line, i, j in zip(lines, one, other, strict=True):
            start = line.pos
            end = start + line.mat.reshape(3, 3)[:, 2] * line.size[2]
            np.testing.assert_allclose(start, hits[j], atol=1e-6)
            np.testing.assert_allclose(end, hits[i], atol=1e-6)
            for site in (sites[i], sites[j]):  # both sites lie on the segment
                offset = site - start
                assert np.linalg.norm(np.cross(offset, end - start)) < 1e-6


def test_render_bench_runs_and_judges_both_targets(three_seconds):
    """`tdrl-mj bench render`'s measurement runs end to end (a smoke run: bare frames, then
    a whole video), and its verdict applies the ratio target everywhere and the frame-rate
    floor only to the fast 320x240 rows."""
    from tdrl_mj.render.bench import _verdict, measure

    bare, e2e, _ = measure(three_seconds, VideoOptions(**SMALL), "mp4v", repeats=1)
    assert bare > 0 and e2e > 0
    assert _verdict(320, "fast", 200.0, 0.71) == "met"
    assert _verdict(320, "fast", 200.0, 0.69) == "MISSED"
    assert _verdict(320, "fast", 140.0, 0.9) == "MISSED"  # the frame-rate floor
    assert _verdict(640, "fast", 140.0, 0.9) == "met"  # no floor there
    assert _verdict(640, "pretty", 50.0, 0.69) == "MISSED"


@pytest.mark.skipif(not has_h264(), reason="imageio-ffmpeg not installed")
@pytest.mark.parametrize("dies", ["at once", "at the end"])
def test_a_failing_ffmpeg_is_a_render_error(tmp_path, monkeypatch, dies):
    """An encoder that fails — exiting at once, or reading every frame, writing its output
    and then exiting non-zero — is a RenderError naming ffmpeg, and nothing is left behind:
    neither the final file nor the temporary one."""
    import imageio_ffmpeg

    from tdrl_mj.render.gl import RenderError

    fake = tmp_path / "bin" / "ffmpeg"
    fake.parent.mkdir()
    body = ("exit 1" if dies == "at once" else
            'for a; do out=$a; done; cat > /dev/null; echo partial > "$out"; '
            'echo "boom" >&2; exit 1')
    fake.write_text(f"#!/bin/sh\n{body}\n")
    fake.chmod(0o755)
    monkeypatch.setattr(imageio_ffmpeg, "get_ffmpeg_exe", lambda: str(fake))
    frame = np.zeros((SMALL["height"], SMALL["width"], 3), np.uint8)
    videos = tmp_path / "videos"
    with (pytest.raises(RenderError, match=r"ffmpeg (stopped|failed writing)"),
          VideoWriter(videos / "dead.mp4", SMALL["width"], SMALL["height"], 30,
                      "h264") as writer):
        for _ in range(200):
            writer.write(frame)
        writer.flush()
    assert list(videos.iterdir()) == []
