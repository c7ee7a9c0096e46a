"""`tdrl-mj video`: train an agent on a task, then film one episode as an mp4.

    tdrl-mj video --method tdrl --task M9-s0001-T --out episode.mp4 \\
                  [--backend physics|grid] [--episodes-before N] [--camera top|robot] \\
                  [--preset fast|pretty] [--size 320x240] [--seconds-max S] [--codec auto]

The agent learns for ``--episodes-before`` episodes without filming (on ``--train-backend``,
by default the filmed backend: training on the exact grid and filming the physics is a quick
way to see a trained agent on real physics), then the next episode is recorded as states
and rendered headless (EGL when there is no display). Bad input is one line on stderr and
exit status 2, like every `tdrl-mj` command.
"""

from __future__ import annotations

import argparse
import re
import sys
from pathlib import Path

from tdrl_mj.render.gl import RenderError, loaded_backend

try:  # the top-level CLI's error type, so its handler prints us in one line
    from tdrl_mj.cli import CliError
except ImportError:  # pragma: no cover - a build without the top-level CLI

    class CliError(Exception):  # type: ignore[no-redef]
        """An expected, user-facing failure: one line on stderr, exit status 2."""


DEFAULT_SECONDS_MAX = 60.0


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the `video` subcommand (called by `tdrl_mj.cli`)."""
    p = subparsers.add_parser("video", help="train, then film one episode as an mp4",
                              description=__doc__.split("\n\n")[0])
    p.add_argument("--method", default="tdrl", help="agent (default: tdrl)")
    p.add_argument("--task", default="M9-s0001-T",
                   help="task id FAMILY-sSEED-T|N, e.g. M9-s0001-T (default)")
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
    p.add_argument("--map-size", default="17", help="map side in cells (default: 17)")
    p.add_argument("--priors", default=None, help="TDRL prior directory (default: shipped)")
    p.add_argument("--no-overlays", action="store_true", help="no subgoals, rays or target")
    p.add_argument("--no-text", action="store_true", help="no text strip")
    p.set_defaults(func=video_command)


# --------------------------------------------------------------------------- parsing
def parse_size(text: str) -> tuple[int, int]:
    """'320x240' → (320, 240); CliError for anything else."""
    match = re.fullmatch(r"\s*(\d+)\s*[xX]\s*(\d+)\s*", text)
    if match is None:
        raise CliError(f"--size must be WIDTHxHEIGHT (e.g. 320x240), got {text!r}")
    return int(match[1]), int(match[2])


def _int(text: str, flag: str, minimum: int) -> int:
    try:
        value = int(text)
    except ValueError:
        raise CliError(f"{flag} must be an integer, got {text!r}") from None
    if value < minimum:
        raise CliError(f"{flag} must be at least {minimum}, got {value}")
    return value


def _seconds(text: str) -> float | None:
    try:
        value = float(text)
    except ValueError:
        raise CliError(f"--seconds-max must be a number, got {text!r}") from None
    if value < 0:
        raise CliError(f"--seconds-max must be >= 0, got {value:g}")
    return value or None


def _choice(value: str, flag: str, choices: tuple[str, ...]) -> str:
    if value not in choices:
        raise CliError(f"unknown {flag} {value!r} (use one of {', '.join(choices)})")
    return value


def build_options(args: argparse.Namespace):
    """A validated `VideoOptions` from the parsed arguments."""
    from tdrl_mj.render.renderer import PRESETS
    from tdrl_mj.render.video import CAMERAS, CODECS, VideoOptions

    width, height = parse_size(args.size)
    try:
        return VideoOptions(camera=_choice(args.camera, "--camera", CAMERAS),
                            preset=_choice(args.preset, "--preset", tuple(PRESETS)),
                            width=width, height=height,
                            codec=_choice(args.codec, "--codec", CODECS),
                            seconds_max=_seconds(args.seconds_max),
                            overlays=not args.no_overlays, text=not args.no_text)
    except ValueError as exc:
        raise CliError(str(exc)) from None


def _task(text: str):
    from tdrl_mj.experiments.tasks import Task

    try:
        return Task.parse(text)
    except ValueError as exc:
        raise CliError(str(exc)) from None


def _method(name: str) -> str:
    from tdrl_mj.agents.registry import method_spec

    try:
        method_spec(name)
    except ValueError as exc:
        raise CliError(str(exc)) from None
    return name


def _backend(name: str, flag: str) -> str:
    from tdrl_mj.envs.backends import BACKENDS

    return _choice(name, flag, BACKENDS)


def _agent_kwargs(method: str, priors: str | None) -> dict:
    if priors is None:
        return {}
    if not method.startswith("tdrl"):
        raise CliError("--priors only applies to TDRL methods (e.g. --method tdrl)")
    return {"priors": str(Path(priors).resolve())}


# --------------------------------------------------------------------------- command
def video_command(args: argparse.Namespace) -> int:
    from tdrl_mj.render.video import record_task_video_result, resolve_codec

    options = build_options(args)
    task = _task(args.task)
    method = _method(args.method)
    backend = _backend(args.backend, "--backend")
    train = _backend(args.train_backend, "--train-backend") if args.train_backend else None
    episodes = _int(args.episodes_before, "--episodes-before", 0)
    seed = _int(args.seed, "--seed", 0)
    size = _int(args.map_size, "--map-size", 5)
    try:
        resolve_codec(options.codec)
        task.layout(size=size)  # a bad family or seed fails here, in one line
        result = record_task_video_result(
            task, method, args.out, backend=backend, episodes_before=episodes, seed=seed,
            options=options, agent_kwargs=_agent_kwargs(method, args.priors), size=size,
            train_backend=train)
    except (RenderError, ValueError) as exc:
        raise CliError(str(exc).splitlines()[0]) from None
    print(f"{result.path}: {result.frames} frames, {result.seconds:.1f} s at "
          f"{options.fps:g} fps, {options.width}x{options.height} {result.codec}, "
          f"{method} episode {episodes} on {task.id} ({backend}); "
          f"rendered at {result.render_fps:.0f} frames/s with {loaded_backend()}",
          file=sys.stdout)
    return 0
