"""`scripts/action_schedule.py --quick` end to end: its Q(λ) scores and TDRL ratios are the
ones its records give (recomputed here), the default T0's rows are the methods' own records,
and a rerun runs nothing again."""

from __future__ import annotations

import json
from dataclasses import asdict
from pathlib import Path

import pytest
from scipy import stats

from tdrl_mj.agents.qlearning import QLambdaConfig
from tdrl_mj.experiments.metrics import near_optimal_index


@pytest.fixture(scope="module")
def quick(run_quick_script) -> tuple[Path, object]:
    return run_quick_script("action_schedule")


def iqm(costs: dict[int, float]) -> float:
    """The interquartile mean as scipy computes it (the script uses the project's own)."""
    return float(stats.trim_mean(list(costs.values()), 0.25))


def _near(records: dict) -> int:
    return sum(near_optimal_index([e["ratio"] for e in r["episodes"]],
                                  [e["success"] for e in r["episodes"]]) is not None
               for r in records.values())


def test_scores_are_the_records(quick, sweep_records, run_costs) -> None:
    out, script = quick
    report = json.loads((out / "action_schedule.json").read_text())
    plan = script.QUICK
    assert [(r["temperature0"], r["seed"]) for r in report["rows"]] == [
        (t, s) for s in plan.base.seeds for t in plan.temperatures]
    for row in report["rows"]:
        t0, seed = row["temperature0"], row["seed"]
        where = {m: out / m / script.slug(f"T0 {t0:g}") / f"s{seed}" for m in ("ql", "tdrl")}
        for side in plan.base.sides:
            ql = sweep_records(where["ql"] / f"first-{side}", "ql")
            td = sweep_records(where["tdrl"] / f"first-{side}", "tdrl")
            ql_first = iqm(run_costs.first(ql))
            assert row["ql_first"][str(side)] == pytest.approx(ql_first, rel=1e-12)
            assert row["tdrl_first_ratio"][str(side)] == pytest.approx(
                iqm(run_costs.first(td)) / ql_first, rel=1e-12)
            assert all(r["agent_config"]["q"]["temperature0"] == t0 for r in td.values())
            assert all(r["agent_config"]["temperature0"] == t0 for r in ql.values())
        ql = sweep_records(where["ql"] / "convergence", "ql")
        td = sweep_records(where["tdrl"] / "convergence", "tdrl")
        assert row["ql_total"] == pytest.approx(iqm(run_costs.total(ql)), rel=1e-12)
        paired = {i: c for i, c in run_costs.total(ql).items() if i in td}
        assert row["tdrl_total_ratio"] == pytest.approx(
            iqm(run_costs.total(td)) / iqm(paired), rel=1e-12)
        assert (row["ql_near"], row["ql_runs"]) == (_near(ql), len(ql))
        assert (row["tdrl_near"], row["tdrl_runs"]) == (_near(td), len(td))
    text = (out / "action_schedule.md").read_text()
    assert f"`python scripts/action_schedule.py --out {out} --quick`" in text
    assert f"| {QLambdaConfig().temperature0:g} (default) |" in text


def test_the_default_rows_are_the_methods_themselves(quick, sweep_records) -> None:
    out, script = quick
    where = out / "ql" / script.slug(f"T0 {QLambdaConfig().temperature0:g}") / "s7"
    records = sweep_records(where / "convergence", "ql")
    assert records and all(r["agent_config"] == asdict(QLambdaConfig())
                           for r in records.values())


def test_rerun_runs_nothing_again(quick, rerun_is_idle) -> None:
    rerun_is_idle(*quick, "action_schedule")
