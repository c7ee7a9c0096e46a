"""`tdrl-mj train-priors`: learn TDRL's prior nets and achievability from training tasks.

    tdrl-mj train-priors --families M1,M2,M3,M4,M5,M6,M7,M8 --tasks 40 --out DIR --seed 0

Writes one prior set per variant under DIR (``DIR/unsplit`` for the thesis's corner type,
``DIR/split`` for convex/concave corners; `--variant` picks one or both) and DIR/COMMAND.txt
with the command line, then prints the fit quality of every net (MSE and R² on the training
tasks and on held-out validation tasks). `tdrl-mj run --priors DIR` uses such a directory.
"""

from __future__ import annotations

import argparse
import shlex
import sys
from pathlib import Path

try:
    from tdrl_mj.cli import CliError
except ImportError:  # pragma: no cover - a build without the top-level CLI

    class CliError(Exception):  # type: ignore[no-redef]
        """An expected, user-facing failure: one line on stderr, exit status 2."""


VARIANT_CHOICES = ("both", "unsplit", "split")


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the `train-priors` subcommand (called by `tdrl_mj.cli`)."""
    p = subparsers.add_parser("train-priors", help="learn TDRL priors from training tasks",
                              description=__doc__.split("\n\n")[0])
    p.add_argument("--families", default="M1-M8",
                   help="training map families (default: M1-M8)")
    p.add_argument("--tasks", default="40", help="training tasks in all (default: 40)")
    p.add_argument("--out", required=True, help="output directory")
    p.add_argument("--seed", default="0", help="seed of tasks, learning and nets (default 0)")
    p.add_argument("--variant", default="both", help="both | unsplit | split (default: both)")
    p.add_argument("--hidden", default=None, help="hidden units per net, 1-18")
    p.add_argument("--epochs", default=None, help="training passes per net")
    p.add_argument("--size", default="17", help="map side in cells (default: 17)")
    p.add_argument("--no-progress", action="store_true", help="no progress bars")
    p.set_defaults(func=train_command)


def _int(text: str | None, flag: str, minimum: int, maximum: int | None = None) -> int:
    try:
        value = int(str(text))
    except ValueError:
        raise CliError(f"{flag} must be an integer, got {text!r}") from None
    if value < minimum or (maximum is not None and value > maximum):
        span = f"in {minimum}..{maximum}" if maximum is not None else f">= {minimum}"
        raise CliError(f"{flag} must be {span}, got {value}")
    return value


def train_command(args: argparse.Namespace) -> int:
    from dataclasses import replace

    from tqdm import tqdm

    from tdrl_mj.agents.tdrl.training import TrainConfig, format_fit, train_priors
    from tdrl_mj.experiments.tasks import make_tasks, parse_families

    if args.variant not in VARIANT_CHOICES:
        raise CliError(f"--variant must be one of {', '.join(VARIANT_CHOICES)}, "
                       f"got {args.variant!r}")
    try:
        families = parse_families(args.families)
    except ValueError as exc:
        raise CliError(str(exc)) from None
    tasks = _int(args.tasks, "--tasks", 1)
    seed = _int(args.seed, "--seed", 0)
    size = _int(args.size, "--size", 5)
    cfg = TrainConfig()
    if args.hidden is not None:
        cfg = replace(cfg, hidden=_int(args.hidden, "--hidden", 1, 18))
    if args.epochs is not None:
        cfg = replace(cfg, epochs=_int(args.epochs, "--epochs", 1))
    variants = ("unsplit", "split") if args.variant == "both" else (args.variant,)
    slots = make_tasks(families, tasks, seed)
    try:
        layouts = [slot.task.layout(size=size) for slot in slots]
    except ValueError as exc:
        raise CliError(str(exc).splitlines()[0]) from None

    def bar(items, **kwargs):
        return tqdm(items, file=sys.stderr, disable=True if args.no_progress else None,
                    dynamic_ncols=True, **kwargs)

    command = command_line(args)
    result = train_priors(layouts, seed=seed, cfg=cfg, variants=variants, progress=bar,
                          meta={"command": command, "families": list(families),
                                "task_ids": [s.task.id for s in slots], "size": size})
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "COMMAND.txt").write_text(command + "\n")
    learned = result.learned
    near = sum(t.final_ratio <= cfg.near_optimal_ratio for t in learned)
    print(f"{len(learned)} training tasks learned by flat Q(λ) "
          f"({near} near-optimal, mean {sum(t.episodes for t in learned) / len(learned):.0f}"
          f" episodes) in {result.seconds:.0f} s")
    for variant, priors in result.priors.items():
        where = priors.save(out / variant)
        print(f"\n{variant}: {where}")
        print(format_fit(priors))
    return 0


def command_line(args: argparse.Namespace) -> str:
    """The command in canonical form (every option spelled out), for COMMAND.txt: rerunning
    it reproduces the prior set, whatever defaults change later."""
    words = ["tdrl-mj", "train-priors", "--families", args.families, "--tasks", args.tasks,
             "--out", args.out, "--seed", args.seed, "--variant", args.variant,
             "--size", args.size]
    for flag, value in (("--hidden", args.hidden), ("--epochs", args.epochs)):
        if value is not None:
            words += [flag, value]
    return " ".join(shlex.quote(str(w)) for w in words)
