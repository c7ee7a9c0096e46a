"""`scripts/free_parameters.py --quick` end to end: its ratios and counts are the ones its
records give (recomputed here), each variant's records carry its overrides, and a rerun runs
nothing again."""

from __future__ import annotations

import json
from dataclasses import asdict
from pathlib import Path

import pytest

from tdrl_mj.agents.tdrl.config import TDRLConfig
from tdrl_mj.experiments.metrics import near_optimal_index


@pytest.fixture(scope="module")
def quick(run_quick_script) -> tuple[Path, object]:
    return run_quick_script("free_parameters")


def test_ratios_and_counts_are_the_records(quick, sweep_records, iqm_ratio, run_costs
                                           ) -> None:
    out, script = quick
    report = json.loads((out / "free_parameters.json").read_text())
    plan = script.QUICK
    assert [(r["variant"], r["seed"]) for r in report["rows"]] == [
        (name, seed) for seed in plan.seeds for name, _ in plan.variants]
    for row in report["rows"]:
        seed, where = row["seed"], out / script.slug(row["variant"]) / f"s{row['seed']}"
        for side in plan.sides:
            ql = sweep_records(out / "ql" / f"s{seed}" / f"first-{side}", "ql")
            mine = sweep_records(where / f"first-{side}", "tdrl")
            assert row["first"][str(side)] == pytest.approx(
                iqm_ratio(run_costs.first(mine), run_costs.first(ql)), rel=1e-12)
            assert all(r["agent_config"][k] == v for r in mine.values()
                       for k, v in row["overrides"].items())
        ql = sweep_records(out / "ql" / f"s{seed}" / "convergence", "ql")
        mine = sweep_records(where / "convergence", "tdrl")
        assert row["total"] == pytest.approx(
            iqm_ratio(run_costs.total(mine), run_costs.total(ql)), rel=1e-12)
        near = lambda rs: sum(near_optimal_index(  # noqa: E731
            [e["ratio"] for e in r["episodes"]], [e["success"] for e in r["episodes"]])
            is not None for r in rs.values())
        assert (row["near"], row["near_ql"], row["runs"]) == (near(mine), near(ql), len(mine))
    text = (out / "free_parameters.md").read_text()
    assert f"`python scripts/free_parameters.py --out {out} --quick`" in text
    assert all(f"| {name} |" in text for name, _ in plan.variants)


def test_the_chosen_row_is_the_method_itself(quick, sweep_records) -> None:
    out, script = quick
    records = sweep_records(out / script.slug(script.CHOSEN_NAME) / "s7" / "first-17", "tdrl")
    defaults = json.loads(json.dumps(asdict(TDRLConfig())))
    assert records and all(r["agent_config"] == defaults for r in records.values())


def test_rerun_runs_nothing_again(quick, rerun_is_idle) -> None:
    rerun_is_idle(*quick, "free_parameters")


def test_a_misspelt_override_fails_before_any_run(load_script) -> None:
    script = load_script("free_parameters")
    with pytest.raises(ValueError, match="unknown tdrl option"):
        script.agent_kwargs("tdrl", {"f3": 0.1}, None)


def test_a_missing_prior_directory_is_one_line(tmp_path: Path, load_script,
                                                capsys: pytest.CaptureFixture) -> None:
    script = load_script("free_parameters")
    with pytest.raises(SystemExit) as exc:
        script.main(["--quick", "--out", str(tmp_path), "--priors", str(tmp_path / "none")])
    assert exc.value.code == 2
    assert "no such directory" in capsys.readouterr().err
