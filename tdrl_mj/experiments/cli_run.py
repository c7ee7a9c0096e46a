"""`tdrl-mj run`: a sweep of methods over paired tasks, stored run by run, then summarised.

    tdrl-mj run --method ql --families M9,M10 --runs 30 --episodes 50 --out runs/ql \\
                --workers 8 [--executor ray --ray-address auto]

With ``--video-every N`` episodes 0, N, 2N, ... of every run are also filmed (fast preset,
top camera) into ``OUT/videos/<method>/<task_id>_ep<k>.mp4``; filming only reads the
simulation, so the records are bitwise those of the same sweep without videos.

Re-running the same command resumes: finished runs are skipped. Bad input (an unknown
method, family, backend or executor, a count that is not a positive integer, an output
directory holding another sweep) is one line on stderr and exit status 2. Numbers are parsed
here rather than by argparse so that they fail the same one-line way.
"""

from __future__ import annotations

import argparse
import importlib.util
import sys
from pathlib import Path
from typing import Any

try:  # the top-level CLI's error type, so its handler prints us in one line
    from tdrl_mj.cli import CliError
except ImportError:  # pragma: no cover - a build without the top-level CLI

    class CliError(Exception):  # type: ignore[no-redef]
        """An expected, user-facing failure: one line on stderr, exit status 2."""


DEFAULTS = {"method": "ql", "families": "M9,M10", "runs": "30", "episodes": "50",
            "backend": "grid", "workers": "1", "executor": "local", "seed": "0", "size": "17"}


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the `run` subcommand (called by `tdrl_mj.cli`)."""
    from tdrl_mj.experiments.runner import DEFAULT_MAX_PRIMITIVES

    p = subparsers.add_parser("run", help="run methods on paired tasks; one JSON per run",
                              description=__doc__.split("\n\n")[0])
    p.add_argument("--method", default=DEFAULTS["method"],
                   help="method or comma-separated methods (default: ql)")
    p.add_argument("--families", default=DEFAULTS["families"],
                   help="map families: M9,M10 | M1-M8 | train | heldout | thesis_table1")
    p.add_argument("--runs", default=DEFAULTS["runs"], help="runs per method (default: 30)")
    p.add_argument("--episodes", default=DEFAULTS["episodes"],
                   help="episodes per run (default: 50)")
    p.add_argument("--backend", default=DEFAULTS["backend"], help="grid | physics")
    p.add_argument("--out", default=None,
                   help="results directory (default: runs/<methods>_<families>_s<seed>)")
    p.add_argument("--workers", default=DEFAULTS["workers"],
                   help="parallel workers (local processes or Ray CPUs; default: 1)")
    p.add_argument("--executor", default=DEFAULTS["executor"], help="local | ray")
    p.add_argument("--ray-address", default=None,
                   help="join this Ray cluster ('auto', 'ray://host:10001'); "
                        "default: a private local instance")
    p.add_argument("--max-primitives", default=str(DEFAULT_MAX_PRIMITIVES),
                   help=f"cap per episode (default: {DEFAULT_MAX_PRIMITIVES})")
    p.add_argument("--seed", default=DEFAULTS["seed"], help="base seed (default: 0)")
    p.add_argument("--size", default=DEFAULTS["size"], help="map side in cells (default: 17)")
    p.add_argument("--priors", default=None,
                   help="TDRL prior directory (from train-priors); default: the shipped set")
    p.add_argument("--video-every", default=None,
                   help="film episodes 0, N, 2N, ... of every run into OUT/videos/ "
                        "(default: no videos)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=run_command)


# --------------------------------------------------------------------------- validation
def _count(args: argparse.Namespace, name: str, *, minimum: int = 1) -> int:
    text = getattr(args, name)
    flag = "--" + name.replace("_", "-")
    try:
        value = int(str(text))
    except ValueError:
        raise CliError(f"{flag} must be an integer, got {text!r}") from None
    if value < minimum:
        what = "positive" if minimum == 1 else f"at least {minimum}"
        raise CliError(f"{flag} must be {what}, got {value}")
    return value


def _methods(text: str) -> tuple[str, ...]:
    from tdrl_mj.agents.registry import method_spec

    names = tuple(dict.fromkeys(m.strip() for m in text.split(",") if m.strip()))
    if not names:
        raise CliError("--method is empty (e.g. --method ql)")
    for name in names:
        try:
            method_spec(name)
        except ValueError as exc:
            raise CliError(str(exc)) from None
    return names


def _backend(name: str) -> str:
    from tdrl_mj.envs.backends import BACKENDS

    if name not in BACKENDS:
        raise CliError(f"unknown backend {name!r} (use one of {', '.join(BACKENDS)})")
    if name == "physics" and (importlib.util.find_spec("mujoco") is None
                              or importlib.util.find_spec("tdrl_mj.sim.world") is None):
        raise CliError("the physics backend is not available in this build "
                       "(needs mujoco and tdrl_mj.sim.world; use --backend grid)")
    return name


def build_config(args: argparse.Namespace) -> Any:
    """A validated `SweepConfig` from the parsed arguments (CliError on bad input)."""
    from tdrl_mj.experiments.store import SweepConfig
    from tdrl_mj.experiments.tasks import parse_families

    methods = _methods(args.method)
    try:
        families = parse_families(args.families)
    except ValueError as exc:
        raise CliError(str(exc)) from None
    return SweepConfig(methods=methods, families=families, runs=_count(args, "runs"),
                       agent_kwargs=_prior_kwargs(methods, getattr(args, "priors", None)),
                       episodes=_count(args, "episodes"), backend=_backend(args.backend),
                       max_primitives=_count(args, "max_primitives"),
                       seed=_count(args, "seed", minimum=0), size=_count(args, "size",
                                                                         minimum=5))


def _prior_kwargs(methods: tuple[str, ...], priors: str | None) -> dict[str, dict[str, Any]]:
    """`--priors DIR` as the `priors` option of every TDRL method (checked here, so a bad
    directory fails in one line before any run starts)."""
    if priors is None:
        return {}
    from tdrl_mj.agents.tdrl.priors import PriorsError, resolve_priors

    path = str(Path(priors).resolve())
    tdrl = [m for m in methods if m.startswith("tdrl")]
    if not tdrl:
        raise CliError("--priors only applies to TDRL methods (e.g. --method tdrl)")
    try:
        for split in sorted({m == "tdrl_split_corners" for m in tdrl}):
            resolve_priors(path, split)
    except PriorsError as exc:
        raise CliError(str(exc)) from None
    return {m: {"priors": path} for m in tdrl}


def _executor(args: argparse.Namespace, workers: int) -> Any:
    from tdrl_mj.experiments.executor import EXECUTORS, make_executor

    if args.executor not in EXECUTORS:
        raise CliError(f"unknown executor {args.executor!r} (use one of {', '.join(EXECUTORS)})")
    if args.ray_address and args.executor != "ray":
        raise CliError("--ray-address needs --executor ray")
    if args.executor == "ray" and importlib.util.find_spec("ray") is None:
        raise CliError("--executor ray needs Ray: pip install 'tdrl_mj[ray]'")
    return make_executor(args.executor, workers=workers, address=args.ray_address)


def execute_run_filmed(item: tuple[Any, Any]) -> dict[str, Any]:
    """`sweep.execute_run` with the run's episodes filmed: ``item`` is (SweepVideos,
    RunSpec). Same arguments to `run_task`, plus the recorders, so the same record."""
    from tdrl_mj.experiments.runner import run_task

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

    def __init__(self, inner: Any, videos: Any) -> None:
        self.inner, self.videos = inner, videos

    def imap(self, fn: Any, items: Any) -> Any:
        from tdrl_mj.experiments.sweep import execute_run

        if fn is not execute_run:
            yield from self.inner.imap(fn, items)
            return
        for (_, spec), record in self.inner.imap(execute_run_filmed,
                                                 [(self.videos, s) for s in items]):
            yield spec, record

    def close(self) -> None:
        self.inner.close()


def _videos(args: argparse.Namespace, out: Path) -> Any:
    """`SweepVideos` for ``--video-every`` (None without it)."""
    if getattr(args, "video_every", None) is None:
        return None
    every = _count(args, "video_every")
    from tdrl_mj.render.video import SweepVideos

    return SweepVideos(str(out / "videos"), every)


def default_out(config: Any) -> Path:
    """runs/<methods>_<families>_s<seed> (git-ignored), when --out is not given."""
    fams = "-".join(config.families)
    return Path("runs") / f"{'-'.join(config.methods)}_{fams}_{config.backend}_s{config.seed}"


def check_tasks(config: Any) -> None:
    """Generate every map once up front, so a bad family/seed fails here in one line
    (`CliError`) instead of inside a worker halfway through the sweep."""
    try:
        for slot in config.slots():
            slot.task.layout(size=config.size)
    except ValueError as exc:  # LayoutError and generation errors are ValueErrors
        raise CliError(str(exc).splitlines()[0]) from None


# --------------------------------------------------------------------------- command
def run_command(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    from tdrl_mj.experiments.executor import ExecutorError
    from tdrl_mj.experiments.store import SweepConfigError
    from tdrl_mj.experiments.sweep import run_sweep, summaries

    config = build_config(args)
    workers = _count(args, "workers")
    out = Path(args.out) if args.out else default_out(config)
    videos = _videos(args, out)
    executor = _executor(args, workers)
    if videos is not None:
        executor = FilmingExecutor(executor, videos)
    check_tasks(config)
    bar: list[Any] = []

    def on_plan(todo: int, done: int) -> None:
        bar.append(tqdm(total=todo + done, initial=done, unit="run", desc="runs",
                        file=sys.stderr, disable=True if args.no_progress else None,
                        dynamic_ncols=True))
        if done:
            print(f"resuming {out}: {done} finished runs kept, {todo} to do", file=sys.stderr)

    try:
        result = run_sweep(config, out, executor=executor, on_plan=on_plan,
                           on_record=lambda _record: bar[0].update(1))
    except SweepConfigError as exc:
        raise CliError(str(exc)) from None
    except ExecutorError as exc:
        print(f"tdrl-mj: error: {exc}", file=sys.stderr)
        return 1
    finally:
        for b in bar:
            b.close()
        executor.close()
    print(f"{out}: {result.completed} runs done now, {result.skipped} were already done")
    print(format_summary(summaries(config, result.store)))
    return 0


def format_summary(rows: list[Any]) -> str:
    """The end-of-sweep table: one line per method."""
    head = ("method", "runs", "IQM first-episode ratio [95% CI]", "median prims to near-opt",
            "near-opt runs", "success")
    lines = [head]
    for s in rows:
        median = ("never" if s.median_primitives_to_near_optimal == float("inf")
                  else f"{s.median_primitives_to_near_optimal:,.0f}")
        lines.append((s.method, str(s.runs), s.first_ratio_iqm.format(1), median,
                      f"{100 * s.near_optimal_fraction:.0f}%", f"{100 * s.success_rate:.1f}%"))
    widths = [max(len(row[i]) for row in lines) for i in range(len(head))]
    return "\n".join("  ".join(cell.ljust(w) for cell, w in zip(row, widths, strict=True))
                     .rstrip() for row in lines)
