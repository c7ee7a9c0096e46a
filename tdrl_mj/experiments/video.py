"""The `tdrl-mj video` job: train a fresh agent on a task, film the next episode, write it.

Orchestration (an agent on a world through the runner), so it sits above `tdrl_mj.render`,
which only turns a `Recording` into frames and an mp4.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from tdrl_mj.experiments.runner import DEFAULT_MAX_PRIMITIVES, start_run
from tdrl_mj.experiments.tasks import Task
from tdrl_mj.render.recorder import Recorder
from tdrl_mj.render.video import VideoOptions, VideoResult, render_recording
from tdrl_mj.sim.mjcf import SimConfig
from tdrl_mj.world.generate import DEFAULT_SIZE


def record_task_video(task: Task, method: str, path: Path | str, *, backend: str = "physics",
                      episodes_before: int = 0, seed: int = 0,
                      options: VideoOptions | None = None,
                      agent_kwargs: dict[str, Any] | None = None, size: int | None = None,
                      train_backend: str | None = None,
                      max_primitives: int | None = None) -> Path:
    """Train a fresh `method` agent for `episodes_before` episodes on `task`, film the next
    one and write it to `path` (the `tdrl-mj video` job; `record_task_video_result` also
    returns the numbers). `train_backend` may differ from the filmed `backend`: agents see
    the same observations on both, so training on the fast grid then filming physics works.
    """
    return record_task_video_result(
        task, method, path, backend=backend, episodes_before=episodes_before, seed=seed,
        options=options, agent_kwargs=agent_kwargs, size=size, train_backend=train_backend,
        max_primitives=max_primitives).path


def record_task_video_result(task: Task, method: str, path: Path | str, *,
                             backend: str = "physics", episodes_before: int = 0,
                             seed: int = 0, options: VideoOptions | None = None,
                             agent_kwargs: dict[str, Any] | None = None,
                             size: int | None = None, train_backend: str | None = None,
                             max_primitives: int | None = None) -> VideoResult:
    """`record_task_video`, returning the `VideoResult`."""
    if episodes_before < 0:
        raise ValueError(f"episodes_before must be >= 0, got {episodes_before}")
    options = options or VideoOptions()
    buffer = SimConfig()
    if options.width > buffer.offwidth or options.height > buffer.offheight:
        raise ValueError(f"video size {options.width}x{options.height} exceeds the offscreen "
                         f"buffer {buffer.offwidth}x{buffer.offheight}")
    cap = max_primitives or DEFAULT_MAX_PRIMITIVES
    run = start_run(task.layout(size=size or DEFAULT_SIZE), method, rng=seed, backend=backend,
                    agent_kwargs=agent_kwargs)
    trainer = (run.world if train_backend in (None, backend)
               else run.world_for(train_backend))
    for _ in range(episodes_before):
        run.episode(max_primitives=cap, world=trainer)
    recorder = Recorder(episodes_before, fps=options.fps, seconds_max=options.seconds_max,
                        stop_when_full=True, frames_per_move=options.frames_per_move)
    run.episode(max_primitives=cap, recorder=recorder)
    if trainer is not run.world:
        trainer.close()
    run.close()
    return render_recording(recorder.recording, path, options)
