"""`tdrl-mj bench render`: record one TDRL episode on physics, then time its video.

The recording needs an agent on a world (the runner), so it is made here; the measurement
itself (`tdrl_mj.render.bench`) only reads the recorded states.
"""

from __future__ import annotations

from tdrl_mj.experiments.runner import DEFAULT_MAX_PRIMITIVES, start_run
from tdrl_mj.experiments.tasks import Task
from tdrl_mj.render.bench import print_table
from tdrl_mj.render.recorder import Recorder, Recording

TASK = "M9-s0001-T"


def bench_recording(seconds: float) -> Recording:
    """`seconds` of a TDRL episode on physics (the episode stops when the video is full)."""
    run = start_run(Task.parse(TASK).layout(), "tdrl", rng=0, backend="physics")
    recorder = Recorder(0, seconds_max=seconds, stop_when_full=True)
    run.episode(max_primitives=DEFAULT_MAX_PRIMITIVES, recorder=recorder)
    run.close()
    return recorder.recording


def print_bench_render(quick: bool = False) -> None:
    """Print one row per size x preset x codec: bare fps, end-to-end fps, their ratio."""
    seconds, repeats = (2.0, 1) if quick else (6.0, 5)
    print_table(bench_recording(seconds), f"{TASK} (physics, tdrl)", repeats)
