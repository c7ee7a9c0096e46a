"""`tdrl-mj train-priors`: learn TDRL's prior nets and achievability from training tasks.

    tdrl-mj train-priors --families M1,M2,M3,M4,M5,M6,M7,M8 --tasks 40 --out DIR --seed 0

Writes one prior set per variant under DIR (``DIR/unsplit`` for the thesis's corner type,
``DIR/split`` for convex/concave corners; `--variant` picks one or both) and DIR/COMMAND.txt
with the command line, then prints the fit quality of every net: MSE and R² on the training
tasks, on validation tasks of the same families, and on tasks of families never trained on
(`--heldout-families`, default M9,M10: the transfer the priors are for; Q⁻ nets also get the
share of states whose best primitive they pick). `tdrl-mj run --priors DIR` uses such a
directory.

DIR must be new or empty: a directory that holds a prior set already is refused unless
`--replace` is given, and then the whole old set goes (both variants and its COMMAND.txt), so
a retrained `unsplit/` never sits beside an older `split/`. The set is built in a hidden
sibling and moved into place when complete: an interrupted training leaves DIR as it was.
"""

from __future__ import annotations

import argparse
import shlex
import sys
from collections.abc import Iterable
from dataclasses import replace
from pathlib import Path
from typing import Any

from tqdm import tqdm

from tdrl_mj.cli import validate
from tdrl_mj.cli.errors import CliError, reported
from tdrl_mj.experiments.executor import LocalExecutor
from tdrl_mj.experiments.store import atomic_directory
from tdrl_mj.experiments.tasks import HELD_OUT_FAMILIES, PRIOR_TASKS, make_tasks
from tdrl_mj.experiments.training import (
    GOLD_SAMPLES,
    TrainConfig,
    format_fit,
    subgoal_kinds,
    train_priors,
)
from tdrl_mj.world.generate import DEFAULT_SIZE
from tdrl_mj.world.layout import Layout
from tdrl_mj.world.subgoals import extract_subgoals

VARIANT_CHOICES = ("both", "unsplit", "split")
DEFAULT_GOLD_SAMPLES = TrainConfig.gold_samples
DEFAULT_HELDOUT_TASKS = 8


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the `train-priors` subcommand (called by `tdrl_mj.cli`)."""
    p = subparsers.add_parser("train-priors", help="learn TDRL priors from training tasks",
                              description=__doc__.split("\n\n")[0])
    p.add_argument("--families", default="M1-M8",
                   help="training map families (default: M1-M8)")
    p.add_argument("--tasks", default=str(PRIOR_TASKS),
                   help=f"training tasks in all (default: {PRIOR_TASKS})")
    p.add_argument("--out", required=True, help="output directory")
    p.add_argument("--seed", default="0", help="seed of tasks, learning and nets (default 0)")
    p.add_argument("--variant", default="both", help="both | unsplit | split (default: both)")
    p.add_argument("--hidden", default=None, help="hidden units per net, 1-18")
    p.add_argument("--epochs", default=None, help="training passes per net")
    p.add_argument("--size", default=str(DEFAULT_SIZE),
                   help=f"map side in cells (default: {DEFAULT_SIZE})")
    p.add_argument("--gold-samples", default=DEFAULT_GOLD_SAMPLES,
                   help="states that teach the gold's priors Q⁻_G and H⁻_a: everywhere | "
                        "in_sight (none with the gold out of sight; docs/ALGORITHM.md) "
                        f"(default: {DEFAULT_GOLD_SAMPLES})")
    p.add_argument("--heldout-families", default=",".join(HELD_OUT_FAMILIES),
                   help="families never trained on, whose tasks score the finished nets "
                        f"(default: {','.join(HELD_OUT_FAMILIES)})")
    p.add_argument("--heldout-tasks", default=str(DEFAULT_HELDOUT_TASKS),
                   help=f"tasks of those families (default: {DEFAULT_HELDOUT_TASKS}; 0: none)")
    p.add_argument("--workers", default="1",
                   help="local processes that learn the tasks and train the variants "
                        "(default: 1); the prior set is bitwise the same for any number")
    p.add_argument("--replace", action="store_true",
                   help="replace the prior set --out holds (default: refuse to touch it)")
    p.add_argument("--no-progress", action="store_true", help="no progress bars")
    p.set_defaults(func=train_command)


def train_command(args: argparse.Namespace) -> int:
    """Train the prior set(s), save them under --out and print their fit quality."""
    validate.choice(args.variant, "--variant", VARIANT_CHOICES)
    families = validate.families(args.families)
    tasks = validate.runs(args.tasks, "--tasks")
    seed = validate.seed(args.seed)
    size = validate.map_size(args.size)
    validate.choice(args.gold_samples, "--gold-samples", GOLD_SAMPLES)
    cfg = replace(TrainConfig(), gold_samples=args.gold_samples)
    if args.hidden is not None:
        cfg = replace(cfg, hidden=validate.count(args.hidden, "--hidden", maximum=18))
    if args.epochs is not None:
        cfg = replace(cfg, epochs=validate.count(args.epochs, "--epochs", maximum=100_000,
                                                 reason="more would train for days"))
    workers = validate.workers(args.workers)
    heldout_families, heldout_slots = heldout_tasks(args, families, seed)
    out = validate.out_dir(args.out)
    check_out(out, replace_set=args.replace)
    slots = make_tasks(families, tasks, seed)
    with reported(ValueError):
        layouts = [slot.task.layout(size=size) for slot in slots]
        heldout = [slot.task.layout(size=size) for slot in heldout_slots]
    variants = trainable_variants(args.variant, layouts, families)

    def bar(items: Iterable[Any], **kwargs: Any) -> tqdm:
        return tqdm(items, file=sys.stderr, disable=True if args.no_progress else None,
                    dynamic_ncols=True, **kwargs)

    command = command_line(args)
    executor = LocalExecutor(workers, keep_pool=True) if workers > 1 else None  # both phases
    try:
        result = train_priors(layouts, seed=seed, cfg=cfg, variants=variants, progress=bar,
                              heldout=heldout, executor=executor,
                              meta={"command": command, "families": list(families),
                                    "task_ids": [s.task.id for s in slots], "size": size,
                                    "heldout_families": list(heldout_families),
                                    "heldout_task_ids": [s.task.id for s in heldout_slots]})
    finally:
        if executor is not None:
            executor.close()
    with atomic_directory(out, replace_existing=True) as staging:
        for variant, priors in result.priors.items():
            priors.save(staging / variant)
        (staging / "COMMAND.txt").write_text(command + "\n")
    learned = result.learned
    near = sum(t.final_ratio <= cfg.near_optimal_ratio for t in learned)
    print(f"{len(learned)} training tasks learned by flat Q(λ) "
          f"({near} near-optimal, mean {sum(t.episodes for t in learned) / len(learned):.0f}"
          f" episodes) in {result.seconds:.0f} s; "
          f"{next(iter(result.priors.values())).meta['primitives']:,} primitives executed")
    for variant, priors in result.priors.items():
        print(f"\n{variant}: {out / variant}")
        print(format_fit(priors))
    return 0


PRIOR_SET_FILES = ("manifest.json", "unsplit/manifest.json", "split/manifest.json",
                   "COMMAND.txt")
"""What marks a directory as holding a prior set (one variant saved alone, or a set)."""


def holds_prior_set(out: Path) -> bool:
    return any((out / name).is_file() for name in PRIOR_SET_FILES)


def check_out(out: Path, *, replace_set: bool) -> None:
    """Refuse, before any training, an --out that would lose or mix something: a prior set
    without --replace (its command named, so the user sees what would go), and any other
    non-empty directory whatever the flag (--replace removes prior sets only)."""
    if not out.is_dir() or not any(p for p in out.iterdir() if not p.name.startswith(".")):
        return
    if not holds_prior_set(out):
        raise CliError(f"--out {out} is not empty and holds no prior set (choose a new or "
                       "empty directory)")
    if not replace_set:
        made_by = out / "COMMAND.txt"
        by = (f" (made by: {made_by.read_text(encoding='utf-8').strip()})"
              if made_by.is_file() else "")
        raise CliError(f"--out {out} holds a prior set already{by}; choose another --out, "
                       "or pass --replace to train a new set in its place")


def heldout_tasks(args: argparse.Namespace, families: tuple[str, ...], seed: int
                  ) -> tuple[tuple[str, ...], list[Any]]:
    """`--heldout-families` and `--heldout-tasks` as (families, run slots); a family that is
    also trained on is refused (it would not be held out)."""
    count = validate.count(args.heldout_tasks, "--heldout-tasks", minimum=0,
                           maximum=validate.MAX_RUNS, reason="every task is generated up front")
    if count == 0:
        return (), []
    chosen = validate.families(args.heldout_families)
    shared = [f for f in chosen if f in families]
    if shared:
        raise CliError(f"--heldout-families {','.join(shared)} is also in --families: a "
                       "held-out family must not be trained on (pick others, or "
                       "--heldout-tasks 0)")
    return chosen, make_tasks(chosen, count, seed)


def trainable_variants(variant: str, layouts: list[Layout], families: tuple[str, ...]
                       ) -> tuple[str, ...]:
    """The variants `--variant` asks for that these training maps can train: a variant needs
    an instance of each of its subgoal types (else its net of that type has no samples).
    With 'both' a variant that cannot be trained is skipped with a note on stderr; a
    variant asked for by name that cannot be trained is refused before any training."""
    asked = ("unsplit", "split") if variant == "both" else (variant,)
    ok: list[str] = []
    for name in asked:
        missing = missing_types(layouts, split=name == "split")
        if not missing:
            ok.append(name)
            continue
        why = (f"the {name} variant needs {', '.join(missing)} subgoals and no training map "
               f"of {','.join(families)} has one")
        if variant != "both":
            raise CliError(f"{why}; add families that have them (e.g. --families M1-M8)")
        print(f"tdrl-mj: note: {why}; training only the other variant", file=sys.stderr)
    if not ok:
        raise CliError(f"no variant can be trained on {','.join(families)}: "
                       "add families (e.g. --families M1-M8)")
    return tuple(ok)


def missing_types(layouts: list[Layout], *, split: bool) -> list[str]:
    """The non-gold subgoal types of a variant that no layout has an instance of."""
    seen = {sg.kind.value for layout in layouts
            for sg in extract_subgoals(layout, split_corners=split)}
    return [kind for kind in subgoal_kinds(split) if kind not in seen]


def command_line(args: argparse.Namespace) -> str:
    """The command in canonical form (every option that decides the set spelled out; not
    `--workers`, which does not), for COMMAND.txt: rerunning it reproduces the prior set,
    whatever defaults change later."""
    words = ["tdrl-mj", "train-priors", "--families", args.families, "--tasks", args.tasks,
             "--out", args.out, "--seed", args.seed, "--variant", args.variant,
             "--size", args.size, "--gold-samples", args.gold_samples,
             "--heldout-families", args.heldout_families, "--heldout-tasks", args.heldout_tasks]
    for flag, value in (("--hidden", args.hidden), ("--epochs", args.epochs)):
        if value is not None:
            words += [flag, value]
    return " ".join(shlex.quote(str(w)) for w in words)
