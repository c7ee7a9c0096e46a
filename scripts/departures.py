"""What each of `tdrl_plus`'s departures buys, on the training families only.

A departure earns its place in `config.DEPARTURES` by what it does on M1–M8; the
reproduction measures each again on the held-out M9/M10 (REPORT, "What each departure
buys"). This script is the training-family side of that, for every departure as the code
has it now: `tdrl_plus` against `tdrl_plus_without_<d>` (the same agent with that one
departure off), on the protocol of `scripts/free_parameters.py`:

- first episodes at sides 17, 25 and 33, 30 paired slots per side and base seed;
- 16 runs × 40 episodes at side 17: total primitives and near-optimal runs;

at three base seeds. It writes two tables: TDRL+ ÷ TDRL+ less the departure, each slot
paired with its twin (IQM ratio with its paired bootstrap interval, the three seeds pooled:
90 first episodes per side, 48 runs of 40), and every method's ratios to flat Q(λ)'s, seed
by seed, as `free_parameters.py` prints them. ``departures.json`` and the run records go
into ``--out``, the table ``departures.md`` into ``--report`` (default: ``--out``); a rerun
reuses every finished run.

    python scripts/departures.py --out runs/departures --report docs   # (~7 min)
    python scripts/departures.py --quick --out /tmp/dep                # CI (< 1 min)

docs/ALGORITHM.md (`tdrl_plus`: our departures) reads its tables. The `__main__` guard
matters: local workers are spawned processes, which re-import this file.
"""

from __future__ import annotations

import sys
from dataclasses import asdict, dataclass, replace
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # a checkout without install

from scripts.common import (
    experiment_parser,
    measure_on_pool,
    parse_experiment_args,
    publish,
    recorded_command,
)
from scripts.free_parameters import (
    Plan,
    Row,
    Scores,
    baseline_scores,
    paired_ratio,
    protocol,
    ratio_table,
    row_of,
    slug,
    variant_scores,
)
from tdrl_mj.agents.tdrl import DEPARTURES, PLUS, plus_ablation
from tdrl_mj.experiments.executor import Executor
from tdrl_mj.experiments.metrics import Interval
from tdrl_mj.experiments.repro_stats import RunScore

NAME = "departures"
COMMAND = f"python scripts/{NAME}.py"

FULL_METHODS = (PLUS, *(plus_ablation(d) for d in DEPARTURES))
FULL = Plan(tuple((m, {}) for m in FULL_METHODS), seeds=(7, 8, 9), sides=(17, 25, 33),
            first_runs=30, convergence_runs=16, convergence_episodes=40)
QUICK = Plan(((PLUS, {}), (plus_ablation("self_loops"), {})), seeds=(7,), sides=(17,),
             first_runs=2, convergence_runs=2, convergence_episodes=3)
"""A plan's variants are methods here (no overrides): a row's name is the method's."""

SEED_STRIDE = 1_000_000
"""Run indices of base seed number k are shifted by k × this when the seeds are pooled, so
that each slot pairs with its twin of the same seed only."""


@dataclass(frozen=True)
class Buys:
    """One departure: TDRL+ against TDRL+ less it, over the pooled paired slots."""

    departure: str
    first: dict[str, Interval]
    """side (as text, for JSON) → IQM ratio of first-episode primitives ÷ optimal."""
    total: Interval
    near: int
    near_without: int
    runs: int


def pooled(per_seed: list[list[RunScore]]) -> list[RunScore]:
    """One list of runs from the seeds' lists, their run indices kept apart by seed."""
    return [replace(s, run_index=k * SEED_STRIDE + s.run_index)
            for k, runs in enumerate(per_seed) for s in runs]


def buys(departure: str, scores: dict[str, list[Scores]], sides: tuple[int, ...]) -> Buys:
    """What `departure` buys: `tdrl_plus`'s runs ÷ its twin's without the departure."""
    without = plus_ablation(departure)
    plus, other = scores[PLUS], scores[without]
    first = {str(side): paired_ratio(pooled([s[0][side] for s in plus]),
                                     pooled([s[0][side] for s in other]), PLUS, without,
                                     "first") for side in sides}
    mine, theirs = pooled([s[1] for s in plus]), pooled([s[1] for s in other])
    return Buys(departure, first, paired_ratio(mine, theirs, PLUS, without, "total"),
                near=sum(s.near_reached for s in mine),
                near_without=sum(s.near_reached for s in theirs), runs=len(mine))


def measure(out: Path, plan: Plan, executor: Executor
            ) -> tuple[list[Row], dict[str, list[Scores]]]:
    """Every method's rows (ratios to Q(λ)) and its scores per seed, in `plan`'s order."""
    rows: list[Row] = []
    scores: dict[str, list[Scores]] = {m: [] for m, _ in plan.variants}
    for seed in plan.seeds:
        ql = baseline_scores(out, plan, seed, executor)
        for method, _ in plan.variants:
            mine = variant_scores(out / slug(method) / f"s{seed}", plan, seed, method, {},
                                  executor, None)
            scores[method].append(mine)
            rows.append(row_of(method, {}, seed, mine, ql, method))
    return rows, scores


def departures_of(plan: Plan) -> list[str]:
    """The departures whose twin `plan` runs beside `tdrl_plus`."""
    methods = {m for m, _ in plan.variants}
    return [d for d in DEPARTURES if plus_ablation(d) in methods]


def markdown(found: list[Buys], rows: list[Row], plan: Plan, command: str) -> str:
    sides = " / ".join(map(str, plan.sides))
    seeds = (f"base seed {plan.seeds[0]}" if len(plan.seeds) == 1 else
             f"base seeds {', '.join(map(str, plan.seeds))} pooled")
    lines = ["# What each departure of `tdrl_plus` buys (training families M1–M8, grid)", "",
             f"Command: `{command}`", "",
             f"TDRL+ ÷ TDRL+ less one departure, each run paired with its twin, {seeds}: "
             f"{plan.first_runs * len(plan.seeds)} first episodes per "
             f"side, {plan.convergence_runs * len(plan.seeds)} runs × "
             f"{plan.convergence_episodes} episodes at side 17; IQM ratio [95 % paired "
             "bootstrap interval]; below 1, the departure makes TDRL+ cheaper.", "",
             f"| departure | first episode, sides {sides} | total primitives | near-optimal "
             "runs, with / without |", "|---|---|---|---|"]
    for b in found:
        lines.append(f"| {b.departure} | " + " / ".join(i.format() for i in b.first.values())
                     + f" | {b.total.format()} | {b.near} / {b.near_without} of {b.runs} |")
    lines += ["", "Each method against flat Q(λ) on the same slots, seed by seed. "
              + protocol(plan), "", *ratio_table(rows, plan)]
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    parser = experiment_parser(__doc__.splitlines()[0], NAME)
    args = parse_experiment_args(parser, argv)
    plan = QUICK if args.quick else FULL
    out = Path(args.out)
    measured = measure_on_pool(NAME, args.workers, lambda executor: measure(out, plan, executor))
    if measured is None:
        return 2
    rows, scores = measured
    found = [buys(d, scores, plan.sides) for d in departures_of(plan)]
    command = recorded_command(COMMAND, args)
    publish(args, NAME, {"command": command, "plan": asdict(plan),
                         "departures": [asdict(b) for b in found],
                         "rows": [asdict(r) for r in rows]},
            markdown(found, rows, plan, command))
    return 0


if __name__ == "__main__":
    sys.exit(main())
