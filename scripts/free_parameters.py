"""The faithful TDRL's free parameters: what each one does, on the training families only.

The thesis gives the form of every rule of `tdrl` but no value for most of their constants:
InvFreq's f1 and f2 (eq. 3), the confidence momentum β and window W (eq. 4), the subgoal
temperature T0 (§5.2), the commitment margin k (eq. 5), the abandonment threshold θ (§3.7)
and the action bias weight w_a (§3.5); nor whether InvFreq counts the instances the agent
walks over as visits ("success and visitation frequency based", §3.6; `invfreq_visits`).
`TDRLConfig` sets each plainly. This script moves them one at a time (and a few together)
from the values `tdrl` had before it chose InvFreq's rates and reading by this measurement,
and measures the method on M1–M8, grid:

- first episodes at sides 17, 25 and 33 (the size sweep's shape, on the training
  families): IQM ratio of primitives ÷ optimal to flat Q(λ)'s on the same paired slots;
- 16 runs × 40 episodes at side 17: total primitives ÷ Q(λ)'s, and the runs that became
  near-optimal (≤ 1.1 × optimal in 5 successive episodes; Q(λ)'s count beside it);

each for two base seeds. Writes ``free_parameters.json`` and the run records into
``--out`` and the table ``free_parameters.md`` into ``--report`` (default: ``--out``); a
rerun reuses every finished run.

    python scripts/free_parameters.py --out runs/free_parameters --report docs   # (~13 min)
    python scripts/free_parameters.py --quick --out /tmp/fp                       # CI (< 1 min)

docs/ALGORITHM.md ("The free parameters") reads its table. The `__main__` guard matters:
local workers are spawned processes, which re-import this file.
"""

from __future__ import annotations

import sys
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # a checkout without install

from scripts.common import (
    experiment_parser,
    measure_on_pool,
    parse_experiment_args,
    publish,
    recorded_command,
)
from tdrl_mj.agents.registry import make_agent
from tdrl_mj.agents.tdrl.config import TDRLConfig
from tdrl_mj.experiments.executor import Executor
from tdrl_mj.experiments.metrics import Interval
from tdrl_mj.experiments.repro_sizes import size_config
from tdrl_mj.experiments.repro_stats import compare, score_runs
from tdrl_mj.experiments.store import SweepConfig
from tdrl_mj.experiments.sweep import run_sweep
from tdrl_mj.experiments.tasks import TRAIN_FAMILIES

NAME = "free_parameters"
COMMAND = f"python scripts/{NAME}.py"
METHOD = "tdrl"
CONVERGENCE_CAP = 6_000
"""The per-episode cap of the 16 × 40 runs (the reproduction's)."""

Variant = tuple[str, dict[str, Any]]
EARLIER: dict[str, Any] = {"f1": 0.5, "f2": 0.05, "invfreq_visits": "none"}
"""InvFreq as it was before this measurement chose today's rates (f1 0.25, f2 0.02) and
reading (visits count, `invfreq_visits`): every constant's variant is one change from it,
so the table is the record of those choices."""
EARLIER_NAME = "f1 0.5, f2 0.05, on choice only (the defaults before)"
FIRST_CHOICE = {"f1": 0.25, "f2": 0.02, "invfreq_visits": "none"}
"""The rates chosen first (2026-12-18), with InvFreq still decayed on choice alone."""
CHOSEN_NAME = "f1 0.25, f2 0.02, visits passing (`tdrl` now)"


def _from_earlier(change: dict[str, Any]) -> dict[str, Any]:
    return {**EARLIER, **change}


VARIANTS: tuple[Variant, ...] = (
    (EARLIER_NAME, dict(EARLIER)),
    *((f"T0 {v}", _from_earlier({"subgoal_temperature0": v})) for v in (0.1, 0.2, 0.5, 1.0)),
    *((f"f1 {v}", _from_earlier({"f1": v})) for v in (0.25, 0.75)),
    *((f"f2 {v}", _from_earlier({"f2": v})) for v in (0.02, 0.1)),
    *((f"k {v}", _from_earlier({"k_std": v})) for v in (1.0, 2.0)),
    *((f"θ {v}", _from_earlier({"theta": v})) for v in (0.02, 0.1)),
    *((f"w_a {v}", _from_earlier({"w_a": v})) for v in (0.0, 0.3)),
    *((f"W {v:g} × best", _from_earlier({"window_factor": v})) for v in (2.0, 8.0)),
    ("β 0.5", _from_earlier({"beta": 0.5})),
    ("visits passing", _from_earlier({"invfreq_visits": "passing"})),
    ("f1 0.25, f2 0.02, on choice only (chosen first)", dict(FIRST_CHOICE)),
    ("f1 0.25, f2 0.02, k 2.0, on choice only", {**FIRST_CHOICE, "k_std": 2.0}),
    ("f1 0.1, f2 0.02, on choice only", {**FIRST_CHOICE, "f1": 0.1}),
    ("f1 0.25, f2 0.01, on choice only", {**FIRST_CHOICE, "f2": 0.01}),
    (CHOSEN_NAME, {"f1": 0.25, "f2": 0.02}),
    ("f1 0.25, f2 0.02, visits all", {"f1": 0.25, "f2": 0.02, "invfreq_visits": "all"}),
    ("f1 0.5, f2 0.02, visits passing", {"f1": 0.5, "f2": 0.02}),
)
"""Name and `TDRLConfig` overrides of every variant; `CHOSEN_NAME`'s are `tdrl`'s own
defaults, so that row is the method itself."""


@dataclass(frozen=True)
class Plan:
    """What one invocation measures."""

    variants: tuple[Variant, ...]
    seeds: tuple[int, ...]
    sides: tuple[int, ...]
    first_runs: int
    convergence_runs: int
    convergence_episodes: int


FULL = Plan(VARIANTS, seeds=(7, 8), sides=(17, 25, 33), first_runs=30, convergence_runs=16,
            convergence_episodes=40)
QUICK = Plan((VARIANTS[0], next(v for v in VARIANTS if v[0] == CHOSEN_NAME)), seeds=(7,),
             sides=(17,), first_runs=2, convergence_runs=2, convergence_episodes=3)


@dataclass(frozen=True)
class Row:
    """One variant at one base seed."""

    variant: str
    overrides: dict[str, Any]
    seed: int
    first: dict[str, float]
    """side (as text, for JSON) → IQM first-episode ratio to Q(λ)."""
    total: float
    """IQM total-primitives ratio to Q(λ) over the convergence runs."""
    near: int
    near_ql: int
    runs: int


def slug(name: str) -> str:
    """A directory name for a variant name."""
    keep = "".join(c if c.isalnum() or c == "." else "-" for c in name)
    return "-".join(part for part in keep.split("-") if part)


def first_config(plan: Plan, side: int, seed: int, method: str,
                 overrides: dict[str, Any], priors: str | None) -> SweepConfig:
    """The size sweep's first episodes at `side`, on the training families."""
    return size_config(side, "grid", plan.first_runs, seed,
                       agent_kwargs(method, overrides, priors), methods=(method,),
                       families=TRAIN_FAMILIES)


def convergence_config(plan: Plan, seed: int, method: str, overrides: dict[str, Any],
                       priors: str | None) -> SweepConfig:
    return SweepConfig(methods=(method,), families=TRAIN_FAMILIES, runs=plan.convergence_runs,
                       episodes=plan.convergence_episodes, backend="grid",
                       max_primitives=CONVERGENCE_CAP, seed=seed,
                       agent_kwargs=agent_kwargs(method, overrides, priors))


def agent_kwargs(method: str, overrides: dict[str, Any], priors: str | None
                 ) -> dict[str, dict[str, Any]]:
    """The sweep's `agent_kwargs` for `method` with `overrides` (and, for TDRL, `priors`);
    a misspelt override fails here, not in a worker."""
    if method == "ql":
        make_agent("ql", **overrides)
        return {"ql": dict(overrides)} if overrides else {}
    kwargs: dict[str, Any] = dict(overrides)
    if priors is not None:
        kwargs["priors"] = priors
    TDRLConfig.from_kwargs(**dict(kwargs))
    return {method: kwargs}


def scores_of(config: SweepConfig, out: Path, executor: Executor) -> list:
    store = run_sweep(config, out, executor=executor).store
    return score_runs({config.methods[0]: store.records(config.methods[0])})[config.methods[0]]


def paired_ratio(mine: list, theirs: list, a: str, b: str, metric: str) -> Interval:
    """IQM(A) ÷ IQM(B) on `metric` over the paired runs, with its bootstrap interval."""
    comp = compare({a: mine, b: theirs}, a, b, metric)
    if comp is None:
        raise SystemExit(f"no paired runs of {a} and {b} for {metric}")
    return comp.ratio


def ratio(mine: list, ql: list, metric: str, method: str = METHOD) -> float:
    return paired_ratio(mine, ql, method, "ql", metric).point


Scores = tuple[dict[int, list], list]
"""One method's scores at one base seed: side → its first-episode runs, and its 16 × 40
convergence runs."""


def baseline_scores(out: Path, plan: Plan, seed: int, executor: Executor) -> Scores:
    """Flat Q(λ)'s runs at `seed`, in ``out/ql/s<seed>``: what every ratio divides by."""
    return variant_scores(out / "ql" / f"s{seed}", plan, seed, "ql", {}, executor, None)


def variant_scores(where: Path, plan: Plan, seed: int, method: str,
                   overrides: dict[str, Any], executor: Executor, priors: str | None
                   ) -> Scores:
    """`method` with `overrides` at `seed`, its runs in `where`."""
    first = {side: scores_of(first_config(plan, side, seed, method, overrides, priors),
                             where / f"first-{side}", executor) for side in plan.sides}
    return first, scores_of(convergence_config(plan, seed, method, overrides, priors),
                            where / "convergence", executor)


def row_of(name: str, overrides: dict[str, Any], seed: int, mine: Scores, ql: Scores,
           method: str = METHOD) -> Row:
    """One table row: `mine`'s ratios to Q(λ)'s and both near-optimal counts."""
    first = {str(side): ratio(runs, ql[0][side], "first", method)
             for side, runs in mine[0].items()}
    conv, ql_conv = mine[1], ql[1]
    row = Row(name, dict(overrides), seed, first, ratio(conv, ql_conv, "total", method),
              near=sum(s.near_reached for s in conv),
              near_ql=sum(s.near_reached for s in ql_conv), runs=len(conv))
    print(f"{name} (seed {seed}): first " + " / ".join(f"{v:.3f}" for v in first.values())
          + f", total {row.total:.3f}, near-optimal {row.near}/{row.runs}", flush=True)
    return row


def measure(out: Path, plan: Plan, executor: Executor, priors: str | None) -> list[Row]:
    rows = []
    for seed in plan.seeds:
        ql = baseline_scores(out, plan, seed, executor)
        for name, overrides in plan.variants:
            mine = variant_scores(out / slug(name) / f"s{seed}", plan, seed, METHOD,
                                  overrides, executor, priors)
            rows.append(row_of(name, overrides, seed, mine, ql, METHOD))
    return rows


def protocol(plan: Plan) -> str:
    """What the ratio table's columns measured, in one sentence pair."""
    return (f"First episodes: {plan.first_runs} paired slots per side, IQM ratio of primitives "
            f"÷ optimal to Q(λ)'s. Total and near-optimal: {plan.convergence_runs} runs × "
            f"{plan.convergence_episodes} episodes at side 17 (Q(λ)'s near-optimal count in "
            "parentheses).")


def ratio_table(rows: list[Row], plan: Plan) -> list[str]:
    """One line per variant of `plan`, its ratios to Q(λ) at every seed side by side."""
    sides = " / ".join(map(str, plan.sides))
    head = "| variant | " + " | ".join(
        f"seed {s}: first ÷ Q(λ), sides {sides} | seed {s}: total ÷ Q(λ) | seed {s}: "
        "near-optimal" for s in plan.seeds) + " |"
    lines = [head, "|---|" + "---|---|---|" * len(plan.seeds)]
    for name, _ in plan.variants:
        cells = [name]
        for seed in plan.seeds:
            row = next(r for r in rows if r.variant == name and r.seed == seed)
            cells += [" / ".join(f"{v:.2f}" for v in row.first.values()), f"{row.total:.2f}",
                      f"{row.near} of {row.runs} ({row.near_ql})"]
        lines.append("| " + " | ".join(cells) + " |")
    return lines


def markdown(rows: list[Row], plan: Plan, command: str) -> str:
    lines = ["# The faithful TDRL's free parameters (training families M1–M8, grid)", "",
             f"Command: `{command}`", "", protocol(plan), "", *ratio_table(rows, plan)]
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    parser = experiment_parser(__doc__.splitlines()[0], NAME)
    parser.add_argument("--priors", default=None,
                        help="TDRL prior directory (default: the shipped set, which is the "
                             "reproduction's)")
    args = parse_experiment_args(parser, argv)
    if args.priors is not None and not Path(args.priors).is_dir():
        parser.error(f"--priors {args.priors}: no such directory (train one with "
                     "`tdrl-mj train-priors`)")
    plan = QUICK if args.quick else FULL
    out = Path(args.out)
    rows = measure_on_pool(NAME, args.workers,
                           lambda executor: measure(out, plan, executor, args.priors))
    if rows is None:
        return 2
    command = recorded_command(COMMAND, args, f"--priors {args.priors}" if args.priors else "")
    publish(args, NAME, {"command": command, "plan": asdict(plan),
                         "rows": [asdict(r) for r in rows]}, markdown(rows, plan, command))
    return 0


if __name__ == "__main__":
    sys.exit(main())
