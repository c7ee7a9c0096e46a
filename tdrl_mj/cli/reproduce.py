"""`tdrl-mj reproduce`: the options of the reproduction (`tdrl_mj.experiments.reproduce`),
validated into `Settings` and run.

    tdrl-mj reproduce                       # full profile: physics, 30 paired runs, E = 40
    tdrl-mj reproduce --backend grid        # the same on the exact grid model
    tdrl-mj reproduce --quick --out /tmp/r  # grid, 2 runs, 6 episodes, tiny priors (< 60 s)

Re-running the same command does no finished run again; it redraws the outputs.
"""

from __future__ import annotations

import argparse
import os
import shlex
from pathlib import Path

from tdrl_mj.cli import validate
from tdrl_mj.cli.errors import CliError
from tdrl_mj.experiments import repro_gold
from tdrl_mj.experiments.reproduce import (
    BASELINE_DIR,
    DEFAULT_OUT,
    GRID_SWEEP,
    PROFILES,
    Settings,
    reproduce,
)
from tdrl_mj.experiments.training import GOLD_SAMPLES


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the `reproduce` subcommand (called by `tdrl_mj.cli`)."""
    p = subparsers.add_parser("reproduce", help="the thesis's experiments end to end: priors, "
                              "sweep, value maps, figures, REPORT.md",
                              description="`tdrl-mj reproduce`: the thesis's experiments "
                              "(§4.2–4.3) end to end, into one directory.")
    p.add_argument("--quick", action="store_true",
                   help="grid, 2 runs, 6 episodes, tiny priors (CI smoke profile, < 60 s)")
    p.add_argument("--out", default=DEFAULT_OUT, help=f"output directory (default: "
                   f"{DEFAULT_OUT}/)")
    p.add_argument("--workers", default=None,
                   help="parallel workers (default: all CPUs; 1 with --quick)")
    p.add_argument("--executor", default="local", help="local | ray (default: local)")
    p.add_argument("--ray-address", default=None, help="join this Ray cluster (with --executor"
                   " ray; default: a private local instance)")
    p.add_argument("--runs", default=None, help="paired runs per method (default: 30; "
                   "2 with --quick)")
    p.add_argument("--episodes", default=None, help="episodes per run E (default: 40; "
                   "6 with --quick)")
    p.add_argument("--backend", default=None, help="physics | grid (default: physics; grid "
                   "with --quick)")
    p.add_argument("--priors", default="train", help="DIR of a prior set to reuse, or "
                   "'train' (default): train into <out>/priors")
    p.add_argument("--seed", default="0", help="base seed of tasks, agents and priors")
    p.add_argument("--no-progress", action="store_true", help="no progress bars")
    p.set_defaults(func=reproduce_command)


def _cpus() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not Linux
        return os.cpu_count() or 1


def settings_from_args(args: argparse.Namespace) -> Settings:
    """Validate the options (CliError, one line) and resolve the profile's defaults."""
    profile = PROFILES["quick" if args.quick else "full"]
    backend = validate.backend(args.backend or profile.backend)
    runs = validate.runs(args.runs or profile.runs)
    episodes = validate.episodes(args.episodes or profile.episodes)
    workers = validate.workers(args.workers or (1 if args.quick else _cpus()))
    validate.executor(args.executor)
    if args.ray_address and args.executor != "ray":
        raise CliError("--ray-address needs --executor ray")
    validate.ray_address(args.ray_address)
    priors = (None if args.priors in (None, "train") else
              validate.prior_dir(args.priors, methods=("tdrl", "tdrl_split_corners")))
    seed = validate.seed(args.seed)
    reproduction_dir(args.out)
    words = ["tdrl-mj", "reproduce", *(["--quick"] if args.quick else []), "--out", args.out,
             "--backend", backend, "--runs", runs, "--episodes", episodes,
             "--priors", args.priors or "train", "--seed", seed, "--workers", workers,
             "--executor", args.executor]
    if args.ray_address:
        words += ["--ray-address", args.ray_address]
    return Settings(profile=profile, out=Path(args.out), backend=backend, runs=runs,
                    episodes=episodes, workers=workers, executor=args.executor,
                    ray_address=args.ray_address, priors=priors, seed=seed,
                    command=" ".join(shlex.quote(str(w)) for w in words),
                    progress=not args.no_progress)


REPRODUCTION_ENTRIES = frozenset({"REPORT.md", "claims.json", "figures", "maps", "priors",
                                  "sweep", GRID_SWEEP, "sizes", "baseline", BASELINE_DIR,
                                  "table1", "table2.md", "timing.json", "gold",
                                  *(repro_gold.priors_dir(g) for g in GOLD_SAMPLES)})
"""What `reproduce` writes at the top of --out: a folder holding only these (and hidden
temporaries) is an earlier reproduction, which a rerun resumes and redraws."""


def reproduction_dir(path: str) -> Path:
    """`--out`: a directory that can be made, empty, or an earlier reproduction; any other
    non-empty folder is refused, since the tree would overwrite same-named files in it."""
    out = validate.out_dir(path)
    if out.is_dir():
        strangers = sorted(e.name for e in out.iterdir()
                           if e.name not in REPRODUCTION_ENTRIES and not e.name.startswith("."))
        if strangers:
            raise CliError(f"--out {path} holds other files ({', '.join(strangers[:3])}"
                           f"{', ...' if len(strangers) > 3 else ''}), not a reproduction; "
                           "give an empty or new directory")
    return out


def reproduce_command(args: argparse.Namespace) -> int:
    """Run the reproduction (library errors are printed by `tdrl_mj.cli.main`)."""
    settings = settings_from_args(args)
    with validate.no_debris(settings.out):
        reproduce(settings)
    return 0
