"""`scripts/departures.py --quick` end to end: what each departure buys is the ratio its twin
runs' records give (IQMs recomputed here), each method's records run with its own departures,
the seeds pool without pairing across seeds, and a rerun runs nothing again."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from tdrl_mj.agents.tdrl.config import DEPARTURES, TDRLConfig


@pytest.fixture(scope="module")
def quick(run_quick_script) -> tuple[Path, object]:
    return run_quick_script("departures")


def test_what_a_departure_buys_is_its_twins_records(quick, sweep_records, iqm_ratio,
                                                    run_costs) -> None:
    out, script = quick
    report = json.loads((out / "departures.json").read_text())
    (seed,) = script.QUICK.seeds
    assert [b["departure"] for b in report["departures"]] == ["self_loops"]
    found = report["departures"][0]
    plus = out / script.slug("tdrl_plus") / f"s{seed}"
    twin = out / script.slug("tdrl_plus_without_self_loops") / f"s{seed}"
    for side in script.QUICK.sides:
        mine = sweep_records(plus / f"first-{side}", "tdrl_plus")
        theirs = sweep_records(twin / f"first-{side}", "tdrl_plus_without_self_loops")
        assert found["first"][str(side)]["point"] == pytest.approx(
            iqm_ratio(run_costs.first(mine), run_costs.first(theirs)), rel=1e-12)
    mine = sweep_records(plus / "convergence", "tdrl_plus")
    theirs = sweep_records(twin / "convergence", "tdrl_plus_without_self_loops")
    assert found["total"]["point"] == pytest.approx(
        iqm_ratio(run_costs.total(mine), run_costs.total(theirs)), rel=1e-12)
    assert found["runs"] == len(mine) == script.QUICK.convergence_runs
    text = (out / "departures.md").read_text()
    assert f"`python scripts/departures.py --out {out} --quick`" in text
    assert "| self_loops |" in text and "| tdrl_plus_without_self_loops |" in text


def test_each_method_runs_with_its_own_departures(quick, sweep_records) -> None:
    out, script = quick
    (seed,) = script.QUICK.seeds
    for method, off in (("tdrl_plus", None), ("tdrl_plus_without_self_loops", "self_loops")):
        records = sweep_records(out / script.slug(method) / f"s{seed}" / "first-17", method)
        assert records
        for record in records.values():
            for name, values in DEPARTURES.items():
                defaults = {k: getattr(TDRLConfig(), k) for k in values}
                want = defaults if name == off else values
                assert {k: record["agent_config"][k] for k in values} == want, (method, name)


def test_pooled_seeds_pair_only_within_a_seed(load_script) -> None:
    script = load_script("departures")
    from tdrl_mj.experiments.repro_stats import RunScore
    fields = {f: 1.0 for f in RunScore.__dataclass_fields__}
    fields.update(run_index=0, family="M1", task_id="t", near_reached=True,
                  episodes_to_near=None, capped_episodes=0, near_t_reached=True,
                  episodes_to_near_t=None)
    runs = [[RunScore(**{**fields, "run_index": i}) for i in range(3)] for _ in range(2)]
    indices = [s.run_index for s in script.pooled(runs)]
    assert indices == [0, 1, 2, script.SEED_STRIDE, script.SEED_STRIDE + 1,
                       script.SEED_STRIDE + 2]


def test_rerun_runs_nothing_again(quick, rerun_is_idle) -> None:
    rerun_is_idle(*quick, "departures")
