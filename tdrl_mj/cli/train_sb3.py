"""`tdrl-mj train-sb3`: pretrain the stable-baselines3 DQN baseline on training tasks.

    tdrl-mj train-sb3 --out DIR [--families M1-M8 --tasks 40 --seed 0 --size 17]
                      [--primitives N | --priors DIR]

The budget is the number of primitives TDRL's prior training spent (the `primitives` of a
prior set's manifest, `--priors DIR`, default the shipped set), or `--primitives N`. DIR
receives `manifest.json` (the spec and its hash) and `weights.npz`; a DIR that already holds
a model of the same spec is reused (not retrained), one of another spec is refused.
`tdrl-mj run --method sb3_dqn --sb3-model DIR` runs with it.
"""

from __future__ import annotations

import argparse
import json
import shlex
import sys

from tqdm import tqdm

from tdrl_mj.cli import validate
from tdrl_mj.cli.errors import CliError, reported
from tdrl_mj.experiments.tasks import PRIOR_TASKS
from tdrl_mj.world.generate import DEFAULT_SIZE


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the `train-sb3` subcommand (called by `tdrl_mj.cli`)."""
    p = subparsers.add_parser("train-sb3", help="pretrain the SB3 DQN baseline",
                              description=__doc__.split("\n\n")[0])
    p.add_argument("--out", required=True, help="model directory")
    p.add_argument("--families", default="M1-M8", help="training families (default: M1-M8)")
    p.add_argument("--tasks", default=str(PRIOR_TASKS),
                   help=f"training tasks in all (default: {PRIOR_TASKS})")
    p.add_argument("--seed", default="0", help="seed of tasks, net and learning (default 0)")
    p.add_argument("--size", default=str(DEFAULT_SIZE),
                   help=f"map side in cells (default: {DEFAULT_SIZE})")
    p.add_argument("--primitives", default=None,
                   help="budget in primitives (default: what --priors DIR's training spent)")
    p.add_argument("--priors", default=None,
                   help="prior set whose training budget to match (default: the shipped set)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=train_command)


def budget_of(args: argparse.Namespace) -> int:
    """--primitives N, or the `primitives` recorded by the prior training of --priors."""
    if args.primitives is not None:
        if args.priors is not None:
            raise CliError("give --primitives or --priors, not both")
        return validate.count(args.primitives, "--primitives", maximum=100_000_000,
                              reason="pretraining would run for days")
    from tdrl_mj.agents.tdrl.priors import PriorsError, resolve_priors

    with reported(PriorsError):
        priors = resolve_priors(args.priors, False)
    spent = priors.meta.get("primitives")
    if not isinstance(spent, int) or spent <= 0:
        raise CliError(f"{priors.source}: its manifest records no primitive count (retrain it "
                       "with tdrl-mj train-priors, or pass --primitives N)")
    return spent


def train_command(args: argparse.Namespace) -> int:
    """Pretrain (or reuse) the model in --out and print what it spent."""
    families = validate.families(args.families)
    tasks = validate.runs(args.tasks, "--tasks")
    seed = validate.seed(args.seed)
    size = validate.map_size(args.size)
    validate.sb3_methods(("sb3_dqn",))
    budget = budget_of(args)
    out = validate.out_dir(args.out)
    from tdrl_mj.experiments.pretrain_sb3 import prepare_pretrained, pretrain_spec

    spec = pretrain_spec(tasks=tasks, seed=seed, budget=budget, size=size, families=families)
    bar = tqdm(total=budget, unit="prim", unit_scale=True, desc="pretrain sb3_dqn",
               file=sys.stderr, disable=True if args.no_progress else None,
               dynamic_ncols=True)
    try:
        with validate.no_debris(out):
            model, status = prepare_pretrained(out, spec, progress=bar.update,
                                               command=command_line(args))
    finally:
        bar.close()
    print(f"{out}: {status}; spec {model.hash}")
    print(json.dumps(model.meta, sort_keys=True))
    return 0


def command_line(args: argparse.Namespace) -> str:
    """The command in canonical form (every option spelled out), kept in the manifest."""
    words = ["tdrl-mj", "train-sb3", "--out", args.out, "--families", args.families,
             "--tasks", args.tasks, "--seed", args.seed, "--size", args.size]
    for flag, value in (("--primitives", args.primitives), ("--priors", args.priors)):
        if value is not None:
            words += [flag, value]
    return " ".join(shlex.quote(str(w)) for w in words)
