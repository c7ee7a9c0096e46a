"""`tdrl-mj video`: train an agent on a task, then film one episode as an mp4.

    tdrl-mj video --method tdrl --task M9-s0001-T --out episode.mp4 \\
                  [--backend physics|grid] [--episodes-before N] [--camera top|robot] \\
                  [--preset fast|pretty] [--size 320x240] [--seconds-max S] [--codec auto]
    tdrl-mj video --map my_map.txt [--task my_map-3fa9c1-s0002-N] ...

With ``--map FILE`` the world is that map file (`world.mapfiles`); ``--task`` then names one
of its tasks, as ``run --maps`` wrote them (default: its seed 0, not transposed).

The agent learns for ``--episodes-before`` episodes without filming (on ``--train-backend``,
by default the filmed backend: training on the exact grid and filming the physics is a quick
way to see a trained agent on real physics), then the next episode is recorded as states
and rendered headless (EGL when there is no display). Bad input is one line on stderr and
exit status 2, like every `tdrl-mj` command.
"""

from __future__ import annotations

import argparse
import contextlib
import signal
import sys
from collections.abc import Iterator
from pathlib import Path
from types import FrameType
from typing import Any

from tdrl_mj.cli import validate
from tdrl_mj.cli.errors import CliError, reported
from tdrl_mj.experiments.tasks import Task
from tdrl_mj.experiments.video import record_task_video_result
from tdrl_mj.render.gl import RenderError, loaded_backend
from tdrl_mj.render.renderer import PRESETS
from tdrl_mj.render.video import (
    CAMERAS,
    CODECS,
    TRAINING_SECONDS_MAX,
    VideoOptions,
    resolve_codec,
    temporary_path,
)
from tdrl_mj.world.generate import DEFAULT_SIZE

DEFAULT_SECONDS_MAX = TRAINING_SECONDS_MAX
DEFAULT_TASK = "M9-s0001-T"


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the `video` subcommand (called by `tdrl_mj.cli`)."""
    p = subparsers.add_parser("video", help="train, then film one episode as an mp4",
                              description=__doc__.split("\n\n")[0])
    p.add_argument("--method", default="tdrl", help="agent (default: tdrl)")
    p.add_argument("--task", default=None,
                   help=f"task id FAMILY-sSEED-T|N, e.g. {DEFAULT_TASK} (default; with --map: "
                        "the map's seed 0, N)")
    p.add_argument("--map", "--maps", dest="map", default=None, metavar="FILE",
                   help="film on this map file (*.txt/*.map, docs/MAPS.md)")
    p.add_argument("--out", default="episode.mp4", help="mp4 path (default: episode.mp4)")
    p.add_argument("--backend", default="physics", help="physics (default) | grid")
    p.add_argument("--train-backend", default=None,
                   help="backend of the episodes before (default: --backend)")
    p.add_argument("--episodes-before", default="0",
                   help="episodes learned before the filmed one (default: 0)")
    p.add_argument("--camera", default="top", help="top (default) | robot")
    p.add_argument("--preset", default="fast", help="fast (default) | pretty")
    p.add_argument("--size", default="320x240", help="WIDTHxHEIGHT (default: 320x240)")
    p.add_argument("--seconds-max", default=str(DEFAULT_SECONDS_MAX),
                   help=f"longest video, seconds; 0: the whole episode "
                        f"(default: {DEFAULT_SECONDS_MAX:g})")
    p.add_argument("--codec", default="auto",
                   help="auto (H.264 when imageio-ffmpeg is installed, else mp4v) | mp4v | h264")
    p.add_argument("--seed", default="0", help="agent seed (default: 0)")
    p.add_argument("--map-size", default=str(DEFAULT_SIZE),
                   help=f"map side in cells (default: {DEFAULT_SIZE})")
    p.add_argument("--priors", default=None, help="TDRL prior directory (default: shipped)")
    p.add_argument("--no-overlays", action="store_true", help="no subgoals, rays or target")
    p.add_argument("--no-text", action="store_true", help="no text strip")
    p.set_defaults(func=video_command)


# --------------------------------------------------------------------------- parsing
def build_options(args: argparse.Namespace) -> VideoOptions:
    """A validated `VideoOptions` from the parsed arguments."""
    width, height = validate.size(args.size, "--size")
    with reported(ValueError):
        return VideoOptions(camera=validate.choice(args.camera, "--camera", CAMERAS),
                            preset=validate.choice(args.preset, "--preset", tuple(PRESETS)),
                            width=width, height=height,
                            codec=validate.choice(args.codec, "--codec", CODECS),
                            seconds_max=validate.seconds(args.seconds_max, "--seconds-max"),
                            overlays=not args.no_overlays, text=not args.no_text)


def chosen_task(task_id: str | None, map_path: str | None) -> Task:
    """`--task` alone (a family task), or `--map` with an optional `--task` of that map."""
    if map_path is None:
        return validate.task(DEFAULT_TASK if task_id is None else task_id)
    source = validate.map_source(map_path)
    if task_id is None:
        return Task(source.name, 0, False, source)
    parsed = validate.task(task_id)
    if parsed.family != source.name:
        raise CliError(f"--task {task_id} is not a task of --map {map_path} (its tasks are "
                       f"{source.name}-sSEED-T|N, e.g. {source.name}-s0000-N)")
    return Task(source.name, parsed.seed, parsed.transposed, source)


def _agent_kwargs(method: str, priors: str | None) -> dict[str, Any]:
    if priors is None:
        return {}
    return {"priors": validate.prior_dir(priors, methods=(method,))}


def remove_stale_temporary(out: Path) -> None:
    """Drop the ``.<name>.tmp.mp4`` a killed earlier run of this command left beside `out`
    (the writer renders into it and renames it into place only when complete)."""
    with contextlib.suppress(OSError):
        temporary_path(out).unlink()


@contextlib.contextmanager
def terminated_as_interrupt() -> Iterator[None]:
    """SIGTERM raises KeyboardInterrupt inside the block, so the video writer's exit path
    deletes its temporary file (`main` prints 'interrupted'); the old handler comes back."""
    def interrupt(_signum: int, _frame: FrameType | None) -> None:
        raise KeyboardInterrupt

    try:
        previous = signal.signal(signal.SIGTERM, interrupt)
    except ValueError:  # not the main thread: leave signals alone
        yield
        return
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


# --------------------------------------------------------------------------- command
def video_command(args: argparse.Namespace) -> int:
    """Train, film and write the episode; print what was written."""
    options = build_options(args)
    task = chosen_task(args.task, args.map)
    method = validate.method(args.method)
    backend = validate.backend(args.backend)
    train = (validate.backend(args.train_backend, "--train-backend") if args.train_backend
             else None)
    episodes = validate.episodes(args.episodes_before, "--episodes-before", minimum=0)
    seed = validate.seed(args.seed)
    size = validate.map_size(args.map_size, "--map-size")
    agent_kwargs = _agent_kwargs(method, args.priors)
    out = validate.out_file(args.out)
    remove_stale_temporary(out)
    with (validate.no_debris(out.parent), reported(RenderError, ValueError),
          terminated_as_interrupt()):
        resolve_codec(options.codec)
        task.layout(size=size)  # a bad family or seed fails here, in one line
        result = record_task_video_result(
            task, method, args.out, backend=backend, episodes_before=episodes, seed=seed,
            options=options, agent_kwargs=agent_kwargs, size=size, train_backend=train)
    print(f"{result.path}: {result.frames} frames, {result.seconds:.1f} s at "
          f"{options.fps:g} fps, {options.width}x{options.height} {result.codec}, "
          f"{method} episode {episodes} on {task.id} ({backend}); "
          f"rendered at {result.render_fps:.0f} frames/s with {loaded_backend()}",
          file=sys.stdout)
    return 0
