"""How many training tasks the priors need, over several prior seeds.

For every task count and prior seed (the seed of the training tasks and of the nets): train
the unsplit half of the prior set that `tdrl-mj reproduce --seed S` would train (its
settings, its held-out scoring tasks), score its fit (R² on validation tasks of M1–M8 and on
tasks of M9/M10) and Table 2, and run the size sweep's first episodes with it (TDRL and
TDRL+ against Q(λ), held-out M9/M10, paired runs per side). Writes
``prior_tasks.json`` beside the prior sets and run records in ``--out`` and the table
``prior_tasks.md`` into ``--report`` (default: ``--out``); a rerun reuses every trained prior
set and every finished run.

    python scripts/prior_tasks.py --out runs/prior_tasks --report docs   # (~10 min)
    python scripts/prior_tasks.py --quick --out /tmp/pt                     # CI (< 1 min)

docs/ALGORITHM.md ("How many training tasks") reads its table. The `__main__` guard matters:
local workers are spawned processes, which re-import this file.
"""

from __future__ import annotations

import sys
from dataclasses import asdict, dataclass, replace
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # a checkout without install

import numpy as np

from scripts.common import (
    experiment_parser,
    measure_on_pool,
    parse_experiment_args,
    publish,
    recorded_command,
)
from tdrl_mj.agents.tdrl.priors import Priors, PriorsError
from tdrl_mj.experiments import repro_maps
from tdrl_mj.experiments.executor import Executor
from tdrl_mj.experiments.repro_sizes import EPISODES, size_config
from tdrl_mj.experiments.repro_stats import compare, score_runs
from tdrl_mj.experiments.reproduce import PROFILES, Settings, prepare_trained, priors_spec
from tdrl_mj.experiments.store import StoreError, SweepConfig
from tdrl_mj.experiments.sweep import run_sweep

NAME = "prior_tasks"
COMMAND = f"python scripts/{NAME}.py"
METHODS = ("tdrl", "tdrl_plus")
FIT_NETS = ("h.corner", "h.door")


@dataclass(frozen=True)
class Plan:
    """What one invocation measures; `profile` (a `reproduce.PROFILES` name) gives the
    training settings and the held-out scoring tasks."""

    profile: str
    tasks: tuple[int, ...]
    seeds: tuple[int, ...]
    sides: tuple[int, ...]
    runs: int


FULL = Plan(profile="full", tasks=(24, 40, 48, 96), seeds=(0, 1, 2), sides=(17, 25, 33),
            runs=30)
QUICK = Plan(profile="quick", tasks=(5, 10), seeds=(0,), sides=(17, 21), runs=2)


@dataclass(frozen=True)
class Row:
    """One prior set: its fit, its Table 2 and its size-sweep ratios."""

    tasks: int
    seed: int
    val_r2: dict[str, float]
    heldout_r2: dict[str, float]
    table2: int
    table2_cells: int
    ratios: dict[str, dict[str, float]]
    """method → side (as text, for JSON) → IQM first-episode ratio to Q(λ)."""


# --------------------------------------------------------------------------- priors
def prior_settings(plan: Plan, tasks: int, seed: int, out: Path) -> Settings:
    """The reproduction's settings of `plan`'s profile with `tasks` training tasks and
    prior seed `seed`: what decides the prior set (`reproduce.priors_spec`)."""
    profile = replace(PROFILES[plan.profile], prior_tasks=tasks)
    return Settings(profile=profile, out=out, backend="grid", runs=plan.runs,
                    episodes=EPISODES, workers=1, executor="local", ray_address=None,
                    priors=None, seed=seed, command=COMMAND)


def prior_spec(plan: Plan, tasks: int, seed: int) -> dict[str, Any]:
    """The reproduction's prior spec of that seed and task count, unsplit only: a prior
    set here is what ``tdrl-mj reproduce --seed S`` would train (its unsplit half)."""
    spec = priors_spec(prior_settings(plan, tasks, seed, Path(".")))
    spec["variants"] = ["unsplit"]
    return spec


def prepare_priors(plan: Plan, tasks: int, seed: int, root: Path,
                   executor: Executor | None = None) -> Priors:
    """The unsplit prior set in `root`: reused when its spec matches, refused when it was
    trained otherwise, trained otherwise (`reproduce.prepare_trained`, atomically, its
    tasks learned on `executor`'s workers)."""
    settings = prior_settings(plan, tasks, seed, root.parent)
    prepare_trained(root, prior_spec(plan, tasks, seed), settings, executor=executor)
    return Priors.load(root / "unsplit")


# --------------------------------------------------------------------------- sweeps
def side_config(plan: Plan, side: int, methods: tuple[str, ...],
                priors: Path | None = None) -> SweepConfig:
    """The size sweep's first episodes at `side`, `methods` only."""
    kwargs = {m: {"priors": str(priors)} for m in methods} if priors is not None else {}
    return size_config(side, "grid", plan.runs, 0, kwargs, methods=methods)


def ratios(out: Path, plan: Plan, side: int, priors: Path, tag: str, executor: Executor
           ) -> dict[str, float]:
    """IQM first-episode ratio of each method to Q(λ), paired by run (Q(λ)'s runs are the
    same for every prior set, so they are run once per side)."""
    ql = run_sweep(side_config(plan, side, ("ql",)), out / "sizes" / f"ql-{side}",
                   executor=executor).store
    mine = run_sweep(side_config(plan, side, METHODS, priors),
                     out / "sizes" / f"{tag}-{side}", executor=executor).store
    scores = score_runs({"ql": ql.records("ql"), **{m: mine.records(m) for m in METHODS}})
    out_ratios = {}
    for method in METHODS:
        comp = compare(scores, method, "ql", "first")
        if comp is None:
            raise SystemExit(f"no paired runs of {method} at side {side}")
        out_ratios[method] = comp.ratio.point
    return out_ratios


# --------------------------------------------------------------------------- output
def measure(out: Path, plan: Plan, executor: Executor) -> list[Row]:
    rows = []
    layout = repro_maps.map_layout(0)
    for tasks in plan.tasks:
        for seed in plan.seeds:
            tag = f"t{tasks}-s{seed}"
            root = out / "priors" / tag
            priors = prepare_priors(plan, tasks, seed, root, executor)
            table2 = repro_maps.table2_report(priors, layout).priors
            by_side = {side: ratios(out, plan, side, root, tag, executor) for side in plan.sides}
            rows.append(Row(
                tasks, seed,
                val_r2={n: priors.nets[n].fit["val_r2"] for n in FIT_NETS},
                heldout_r2={n: priors.nets[n].fit["heldout_r2"] for n in FIT_NETS},
                table2=table2.agree, table2_cells=table2.total,
                ratios={m: {str(s): by_side[s][m] for s in plan.sides} for m in METHODS}))
            print(f"{tag}: Table 2 {table2.agree}/{table2.total}, "
                  + ", ".join(f"{m} " + " / ".join(f"{by_side[s][m]:.3f}" for s in plan.sides)
                              for m in METHODS), flush=True)
    return rows


def mean_row(rows: list[Row]) -> dict[str, Any]:
    """The means of one task count's seeds (every field but the seed)."""
    first = rows[0]
    return {"val_r2": {n: float(np.mean([r.val_r2[n] for r in rows])) for n in FIT_NETS},
            "heldout_r2": {n: float(np.mean([r.heldout_r2[n] for r in rows]))
                           for n in FIT_NETS},
            "table2": [r.table2 for r in rows],
            "ratios": {m: {s: float(np.mean([r.ratios[m][s] for r in rows]))
                           for s in first.ratios[m]} for m in METHODS}}


def markdown(rows: list[Row], plan: Plan, command: str) -> str:
    sides = " / ".join(map(str, plan.sides))
    head = (f"| training tasks | R² on validation tasks of M1–M8, {' / '.join(FIT_NETS)} "
            f"| R² on M9/M10, same | Table 2 of {rows[0].table2_cells} (each seed) "
            + "".join(f"| {m} first ÷ Q(λ), sides {sides} " for m in METHODS) + "|")
    lines = [f"# How many training tasks: means over prior seeds {list(plan.seeds)}", "",
             f"Command: `{command}`", "",
             f"{plan.runs} paired first episodes per side on the grid (held-out M9/M10); "
             "IQM ratio of first-episode primitives ÷ optimal to Q(λ)'s on the same runs.", "",
             head, "|" + "---|" * (4 + len(METHODS))]
    for tasks in plan.tasks:
        mine = [r for r in rows if r.tasks == tasks]
        m = mean_row(mine)
        cells = [str(tasks),
                 " / ".join(f"{m['val_r2'][n]:.2f}" for n in FIT_NETS),
                 " / ".join(f"{m['heldout_r2'][n]:.2f}" for n in FIT_NETS),
                 f"{np.mean(m['table2']):.0f} ({', '.join(map(str, m['table2']))})",
                 *(" / ".join(f"{v:.2f}" for v in m["ratios"][meth].values())
                   for meth in METHODS)]
        lines.append("| " + " | ".join(cells) + " |")
    lines += ["", "Each prior set:", "",
              "| tasks | seed | Table 2 | " + " | ".join(f"{m}, sides {sides}" for m in METHODS)
              + " |",
              "|---|---|---|" + "---|" * len(METHODS)]
    for r in rows:
        lines.append(f"| {r.tasks} | {r.seed} | {r.table2} | " + " | ".join(
            " / ".join(f"{v:.3f}" for v in r.ratios[m].values()) for m in METHODS) + " |")
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    args = parse_experiment_args(experiment_parser(__doc__.splitlines()[0], NAME), argv)
    plan = QUICK if args.quick else FULL
    out = Path(args.out)
    rows = measure_on_pool(NAME, args.workers, lambda executor: measure(out, plan, executor),
                           errors=(PriorsError, StoreError))   # trained or run otherwise
    if rows is None:
        return 2
    command = recorded_command(COMMAND, args)
    publish(args, NAME, {"command": command, "plan": asdict(plan),
                         "rows": [asdict(r) for r in rows],
                         "means": {str(t): mean_row([r for r in rows if r.tasks == t])
                                   for t in plan.tasks}},
            markdown(rows, plan, command))
    return 0


if __name__ == "__main__":
    sys.exit(main())
