"""`tdrl-mj run`: a sweep of methods over paired tasks, stored run by run, then summarised.

    tdrl-mj run --method ql --families M9,M10 --runs 30 --episodes 50 --out runs/ql \\
                --workers 8 [--executor ray --ray-address auto]
    tdrl-mj run --method ql,tdrl --maps my_maps/ other.txt [--families M9] ...

``--maps`` takes map files and folders (a folder: its ``*.txt`` and ``*.map`` files); the
runs go round-robin over the families, then the maps (``docs/MAPS.md``). A map's task ids
start with the file's stem and a hash of its content, so an edited map is a new map.

With ``--video-every N`` episodes 0, N, 2N, ... of every run are also filmed (fast preset,
top camera) into ``OUT/videos/<method>/<task_id>_ep<k>.mp4``; filming only reads the
simulation, so the records are bitwise those of the same sweep without videos.

Re-running the same command resumes: finished runs are skipped. Bad input (an unknown
method, family, backend or executor, a count that is not a positive integer, an output
directory holding another sweep) is one line on stderr and exit status 2 (`cli.validate`).
"""

from __future__ import annotations

import argparse
import hashlib
import importlib.util
import sys
from pathlib import Path

from tqdm import tqdm

from tdrl_mj.agents.sb3 import SB3_METHODS
from tdrl_mj.cli import validate
from tdrl_mj.cli.errors import CliError
from tdrl_mj.experiments.executor import (
    Executor,
    ExecutorError,
    ExecutorStartError,
    make_executor,
)
from tdrl_mj.experiments.filming import FilmingExecutor
from tdrl_mj.experiments.metrics import MethodSummary
from tdrl_mj.experiments.runner import DEFAULT_MAX_PRIMITIVES
from tdrl_mj.experiments.store import SweepConfig
from tdrl_mj.experiments.sweep import check_tasks, run_sweep, summaries
from tdrl_mj.render.video import SweepVideos
from tdrl_mj.world.generate import DEFAULT_SIZE

DEFAULTS = {"method": "ql", "families": "M9,M10", "runs": "30", "episodes": "50",
            "backend": "grid", "workers": "1", "executor": "local", "seed": "0",
            "size": str(DEFAULT_SIZE)}


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the `run` subcommand (called by `tdrl_mj.cli`)."""
    p = subparsers.add_parser("run", help="run methods on paired tasks; one JSON per run",
                              description=__doc__.split("\n\n")[0])
    p.add_argument("--method", default=DEFAULTS["method"],
                   help="method or comma-separated methods (default: ql)")
    p.add_argument("--families", default=None,
                   help="map families: M9,M10 | M1-M8 | train | heldout | thesis_table1 "
                        "(default: M9,M10 without --maps, none with it)")
    p.add_argument("--maps", nargs="+", default=None, metavar="PATH",
                   help="map files or folders of them (*.txt, *.map); see docs/MAPS.md")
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
    p.add_argument("--sb3-model", default=None,
                   help="pretrained model of the SB3 baselines (from train-sb3); "
                        "default: the shipped one")
    p.add_argument("--video-every", default=None,
                   help="film episodes 0, N, 2N, ... of every run into OUT/videos/ "
                        "(default: no videos)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=run_command)


# --------------------------------------------------------------------------- validation
def build_config(args: argparse.Namespace) -> SweepConfig:
    """A validated `SweepConfig` from the parsed arguments (CliError on bad input)."""
    methods = validate.methods(args.method)
    validate.sb3_methods(methods)
    maps = validate.map_sources(args.maps) if getattr(args, "maps", None) else ()
    given = args.families
    families = (() if maps and given is None
                else validate.families(DEFAULTS["families"] if given is None else given))
    priors = getattr(args, "priors", None)
    path = None if priors is None else validate.prior_dir(priors, methods=methods)
    agent_kwargs = ({} if path is None else
                    {m: {"priors": path} for m in methods if m.startswith("tdrl")})
    sb3_model = getattr(args, "sb3_model", None)
    if sb3_model is not None:
        model = validate.sb3_model(sb3_model, methods=methods)
        agent_kwargs.update({m: {"model": model} for m in methods if m in SB3_METHODS})
    return SweepConfig(methods=methods, families=families,
                       runs=validate.runs(args.runs), agent_kwargs=agent_kwargs,
                       episodes=validate.episodes(args.episodes),
                       backend=validate.backend(args.backend),
                       max_primitives=validate.count(
                           args.max_primitives, "--max-primitives",
                           maximum=validate.MAX_PRIMITIVES, reason="one episode would run "
                           "for hours"),
                       seed=validate.seed(args.seed), size=validate.map_size(args.size),
                       maps=maps)


def executor_from(kind: str, ray_address: str | None, workers: int) -> Executor:
    """The executor `--executor`/`--ray-address` ask for (shared with `reproduce`)."""
    validate.executor(kind)
    if ray_address and kind != "ray":
        raise CliError("--ray-address needs --executor ray")
    if kind == "ray" and importlib.util.find_spec("ray") is None:
        raise CliError("--executor ray needs Ray: pip install 'tdrl_mj[ray]'")
    validate.ray_address(ray_address)
    return make_executor(kind, workers=workers, address=ray_address)


def _videos(args: argparse.Namespace, out: Path) -> SweepVideos | None:
    """`SweepVideos` for ``--video-every`` (None without it)."""
    if getattr(args, "video_every", None) is None:
        return None
    return SweepVideos(str(out / "videos"), validate.episodes(args.video_every, "--video-every"))


def default_out(config: SweepConfig) -> Path:
    """runs/<methods>_<families>_s<seed> (git-ignored), when --out is not given."""
    fams = "-".join([*config.families, *(m.name for m in config.maps)])
    if len(fams) > 80:  # many maps: a shorter name, still unique to these worlds
        digest = hashlib.sha256(fams.encode()).hexdigest()[:6]
        fams = f"{len(config.families) + len(config.maps)}worlds-{digest}"
    return Path("runs") / f"{'-'.join(config.methods)}_{fams}_{config.backend}_s{config.seed}"


# --------------------------------------------------------------------------- command
def run_command(args: argparse.Namespace) -> int:
    """Run (or resume) the sweep, then print its summary table."""
    config = build_config(args)
    workers = validate.workers(args.workers)
    out = validate.out_dir(args.out or default_out(config))
    videos = _videos(args, out)
    executor = executor_from(args.executor, args.ray_address, workers)
    if videos is not None:
        executor = FilmingExecutor(executor, videos)
    check_tasks(config)
    bar: list[tqdm] = []

    def on_plan(todo: int, done: int) -> None:
        bar.append(tqdm(total=todo + done, initial=done, unit="run", desc="runs",
                        file=sys.stderr, disable=True if args.no_progress else None,
                        dynamic_ncols=True))
        if done:
            print(f"resuming {out}: {done} finished runs kept, {todo} to do", file=sys.stderr)

    try:
        with validate.no_debris(out):
            result = run_sweep(config, out, executor=executor, on_plan=on_plan,
                               on_record=lambda _record: bar[0].update(1))
    except ExecutorStartError:
        raise  # the user's --ray-address: one line, exit 2 (`tdrl_mj.cli.main`)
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


def format_summary(rows: list[MethodSummary]) -> str:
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
