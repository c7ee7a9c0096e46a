"""The action level's Boltzmann schedule: flat Q(λ)'s T0, chosen for Q(λ) itself.

Flat Q(λ) is the thesis's baseline, and TDRL's action level runs its schedule ("both using
the same exploration strategy for action selection", §4.3.1), so T0 decides both methods.
It is chosen for the baseline alone, by the baseline's own scores, on the training families
M1–M8 (grid), with the reproduction's E = 40 episodes and cap: the comparison is only fair
when Q(λ) is as good as its schedule lets it be. For each T0 and two base seeds:

- first episodes at sides 17, 25 and 33 (30 paired slots each, the size sweep's shape):
  IQM of primitives ÷ optimal;
- 64 runs × 40 episodes at side 17: IQM of the total primitives ÷ optimal, and the runs that
  became near-optimal (≤ 1.1 × optimal in 5 successive episodes).

Beside each row, what the same T0 does to the faithful `tdrl` (16 runs × 40 for its
counts; its ratios are to Q(λ) at the same T0): shown, never used to choose.

    python scripts/action_schedule.py --out runs/action_schedule --report docs   # (~10 min)
    python scripts/action_schedule.py --quick --out /tmp/as                       # CI (< 1 min)

The `__main__` guard matters: local workers are spawned processes, which re-import this file.
"""

from __future__ import annotations

import sys
from dataclasses import asdict, dataclass, replace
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
from scripts.free_parameters import Plan, ratio, slug, variant_scores
from tdrl_mj.agents.qlearning import QLambdaConfig
from tdrl_mj.experiments.executor import Executor
from tdrl_mj.experiments.metrics import iqm

NAME = "action_schedule"
COMMAND = f"python scripts/{NAME}.py"
TEMPERATURES = (0.01, 0.003, 0.001, 0.0003, 0.0)
"""T0 of episode 0 (0: greedy, ties at random). 0.01 was the default until 2026-12-18."""


@dataclass(frozen=True)
class SchedulePlan:
    """What one invocation measures: `base` for the first episodes and tdrl's runs, and
    the Q(λ) convergence run count."""

    base: Plan
    temperatures: tuple[float, ...]
    ql_convergence_runs: int


FULL = SchedulePlan(Plan((), seeds=(7, 8), sides=(17, 25, 33), first_runs=30,
                         convergence_runs=16, convergence_episodes=40),
                    TEMPERATURES, ql_convergence_runs=64)
QUICK = SchedulePlan(Plan((), seeds=(7,), sides=(17,), first_runs=2, convergence_runs=2,
                          convergence_episodes=3), (0.01, 0.0003), ql_convergence_runs=2)


@dataclass(frozen=True)
class Row:
    """One T0 at one base seed."""

    temperature0: float
    seed: int
    ql_first: dict[str, float]
    """side (as text, for JSON) → Q(λ)'s IQM first-episode primitives ÷ optimal."""
    ql_total: float
    ql_near: int
    ql_runs: int
    tdrl_first_ratio: dict[str, float]
    """side → IQM(tdrl first) ÷ IQM(Q(λ) first), both at this T0, same slots."""
    tdrl_total_ratio: float
    tdrl_near: int
    tdrl_runs: int


def options(temperature0: float) -> dict[str, Any]:
    """The agent option that sets T0 (none for the default, so its records are the
    method's own)."""
    return {} if temperature0 == QLambdaConfig().temperature0 else {"temperature0": temperature0}


def _iqm(values: list[float]) -> float:
    return float(iqm(values))


def row_of(plan: SchedulePlan, out: Path, t0: float, seed: int, executor: Executor) -> Row:
    where = {m: out / m / slug(f"T0 {t0:g}") / f"s{seed}" for m in ("ql", "tdrl")}
    ql_plan = replace(plan.base, convergence_runs=plan.ql_convergence_runs)
    ql_first, ql_conv = variant_scores(where["ql"], ql_plan, seed, "ql", options(t0),
                                       executor, None)
    td_first, td_conv = variant_scores(where["tdrl"], plan.base, seed, "tdrl", options(t0),
                                       executor, None)
    # `ratio` pairs by run index: tdrl's total with Q(λ)'s first `convergence_runs` slots.
    row = Row(t0, seed,
              ql_first={str(k): _iqm([s.first for s in v]) for k, v in ql_first.items()},
              ql_total=_iqm([s.total for s in ql_conv]),
              ql_near=sum(s.near_reached for s in ql_conv), ql_runs=len(ql_conv),
              tdrl_first_ratio={str(k): ratio(v, ql_first[k], "first")
                                for k, v in td_first.items()},
              tdrl_total_ratio=ratio(td_conv, ql_conv, "total"),
              tdrl_near=sum(s.near_reached for s in td_conv), tdrl_runs=len(td_conv))
    print(f"T0 {t0:g} (seed {seed}): Q(λ) first "
          + " / ".join(f"{v:.1f}" for v in row.ql_first.values())
          + f", total {row.ql_total:.1f}, near-optimal {row.ql_near}/{row.ql_runs}; tdrl ÷ Q(λ) "
          + " / ".join(f"{v:.3f}" for v in row.tdrl_first_ratio.values()), flush=True)
    return row


def measure(out: Path, plan: SchedulePlan, executor: Executor) -> list[Row]:
    return [row_of(plan, out, t0, seed, executor)
            for seed in plan.base.seeds for t0 in plan.temperatures]


def markdown(rows: list[Row], plan: SchedulePlan, command: str) -> str:
    sides = " / ".join(map(str, plan.base.sides))
    default = QLambdaConfig().temperature0
    lines = ["# The action schedule's T0, chosen for flat Q(λ) (training families M1–M8, "
             "grid)", "", f"Command: `{command}`", "",
             f"Q(λ): first episodes on {plan.base.first_runs} slots per side (IQM of "
             f"primitives ÷ optimal), and {plan.ql_convergence_runs} runs × "
             f"{plan.base.convergence_episodes} episodes at side 17 (IQM of the total ÷ "
             "optimal; runs near-optimal, ≤ 1.1 × optimal in 5 successive episodes). "
             f"`tdrl` at the same T0, shown and not used to choose: IQM ratio to Q(λ)'s "
             f"first episodes on the same slots, and {plan.base.convergence_runs} runs × "
             f"{plan.base.convergence_episodes} (total ratio to Q(λ)'s same runs). The "
             f"default is T0 = {default:g}, decaying × 0.8 per episode.", "",
             f"| T0 | seed | Q(λ) first, sides {sides} | Q(λ) total | Q(λ) near-optimal | "
             f"`tdrl` first ÷ Q(λ), sides {sides} | `tdrl` total ÷ Q(λ) | `tdrl` "
             "near-optimal |", "|---|---|---|---|---|---|---|---|"]
    for r in sorted(rows, key=lambda r: (r.seed, -r.temperature0)):
        mark = " (default)" if r.temperature0 == default else ""
        lines.append(
            f"| {r.temperature0:g}{mark} | {r.seed} | "
            + " / ".join(f"{v:.1f}" for v in r.ql_first.values())
            + f" | {r.ql_total:.1f} | {r.ql_near} of {r.ql_runs} | "
            + " / ".join(f"{v:.3f}" for v in r.tdrl_first_ratio.values())
            + f" | {r.tdrl_total_ratio:.3f} | {r.tdrl_near} of {r.tdrl_runs} |")
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    parser = experiment_parser(__doc__.splitlines()[0], NAME)
    args = parse_experiment_args(parser, argv)
    plan = QUICK if args.quick else FULL
    out = Path(args.out)
    rows = measure_on_pool(NAME, args.workers, lambda executor: measure(out, plan, executor))
    if rows is None:
        return 2
    command = recorded_command(COMMAND, args)
    publish(args, NAME, {"command": command, "plan": asdict(plan),
                         "rows": [asdict(r) for r in rows]}, markdown(rows, plan, command))
    return 0


if __name__ == "__main__":
    sys.exit(main())
