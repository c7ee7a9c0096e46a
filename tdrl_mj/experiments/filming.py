"""`tdrl-mj run --video-every N`: a sweep whose runs also film some episodes.

Kept apart from `sweep` so that a plain sweep (and every worker it spawns) does not import
the video stack (OpenCV, the renderer).
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Iterator
from typing import Any

from tdrl_mj.experiments.executor import Executor
from tdrl_mj.experiments.runner import run_task
from tdrl_mj.experiments.sweep import RunSpec, execute_run
from tdrl_mj.render.video import SweepVideos


def execute_run_filmed(item: tuple[SweepVideos, RunSpec]) -> dict[str, Any]:
    """`execute_run` with the run's episodes filmed: ``item`` is (SweepVideos, RunSpec).
    Same arguments to `run_task`, plus the recorders, so the same record."""
    videos, spec = item
    record = run_task(spec.task, spec.method, episodes=spec.episodes, backend=spec.backend,
                      seed=spec.agent_seed, max_primitives=spec.max_primitives,
                      agent_kwargs=spec.agent_kwargs, size=spec.size,
                      run_index=spec.run_index,
                      recorders=videos.for_run(spec.method, spec.task.id))
    return record.to_dict()


class FilmingExecutor:
    """An executor that runs the sweep's `execute_run` as `execute_run_filmed`.

    The sweep (and its store) stay as they are: videos are not part of a sweep's config,
    since they do not change a single record. Each item sent to a worker carries the small,
    picklable `SweepVideos`, so this works with local processes and Ray alike.
    """

    def __init__(self, inner: Executor, videos: SweepVideos) -> None:
        self.inner, self.videos = inner, videos

    def imap(self, fn: Callable[[Any], Any], items: Iterable[Any]) -> Iterator[Any]:
        if fn is not execute_run:
            yield from self.inner.imap(fn, items)
            return
        for (_, spec), record in self.inner.imap(execute_run_filmed,
                                                 [(self.videos, s) for s in items]):
            yield spec, record

    def close(self) -> None:
        self.inner.close()
