"""`scripts/prior_tasks.py --quick` end to end: its ratios are the ones its records give
(IQMs recomputed here), its priors are what their spec says, and a rerun trains and runs
nothing again."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from scipy import stats

from tdrl_mj.agents.tdrl.priors import Priors, PriorsError
from tdrl_mj.experiments import repro_maps
from tdrl_mj.experiments.reproduce import PRIORS_SPEC


@pytest.fixture(scope="module")
def quick(run_quick_script) -> tuple[Path, object]:
    return run_quick_script("prior_tasks")


def _first_ratios(path: Path, method: str) -> dict[int, float]:
    runs = {}
    for record in sorted((path / "runs" / method).glob("*.json")):
        data = json.loads(record.read_text())
        runs[data["run_index"]] = data["episodes"][0]["primitives"] / data["optimal"]
    return runs


def test_ratios_are_the_iqm_ratios_of_the_records(quick) -> None:
    out, script = quick
    report = json.loads((out / "prior_tasks.json").read_text())
    plan = script.QUICK
    assert [(r["tasks"], r["seed"]) for r in report["rows"]] == [
        (t, s) for t in plan.tasks for s in plan.seeds]
    for row in report["rows"]:
        for side in plan.sides:
            ql = _first_ratios(out / "sizes" / f"ql-{side}", "ql")
            assert sorted(ql) == list(range(plan.runs))
            tag = f"t{row['tasks']}-s{row['seed']}-{side}"
            for method in script.METHODS:
                mine = _first_ratios(out / "sizes" / tag, method)
                assert sorted(mine) == sorted(ql)
                want = (stats.trim_mean([mine[i] for i in sorted(mine)], 0.25)
                        / stats.trim_mean([ql[i] for i in sorted(ql)], 0.25))
                assert row["ratios"][method][str(side)] == pytest.approx(want, rel=1e-12)
    text = (out / "prior_tasks.md").read_text()
    assert f"`python scripts/prior_tasks.py --out {out} --quick`" in text


def test_priors_follow_their_spec_and_table2_is_theirs(quick) -> None:
    out, script = quick
    report = json.loads((out / "prior_tasks.json").read_text())
    for row in report["rows"]:
        root = out / "priors" / f"t{row['tasks']}-s{row['seed']}"
        spec = json.loads((root / PRIORS_SPEC).read_text())
        assert spec == script.prior_spec(script.QUICK, row["tasks"], row["seed"])
        assert spec["variants"] == ["unsplit"] and spec["tasks"] == row["tasks"]
        priors = Priors.load(root / "unsplit")
        assert priors.meta["tasks"] == row["tasks"] and priors.meta["seed"] == row["seed"]
        table2 = repro_maps.table2_report(priors, repro_maps.map_layout(0)).priors
        assert row["table2"] == table2.agree


def test_rerun_trains_and_runs_nothing_again(quick, capsys: pytest.CaptureFixture) -> None:
    out, script = quick
    before = {p: p.stat().st_mtime_ns for p in out.rglob("*") if p.is_file()
              and not p.name.startswith("prior_tasks.")}
    old = json.loads((out / "prior_tasks.json").read_text())
    assert script.main(["--quick", "--out", str(out), "--workers", "1"]) == 0
    after = {p: p.stat().st_mtime_ns for p in out.rglob("*") if p.is_file()
             and not p.name.startswith("prior_tasks.")}
    assert set(after) - set(before) == set()
    changed = [p for p in before if after.get(p) != before[p] and p.suffix == ".json"
               and "runs" in p.parts]
    assert changed == []
    assert json.loads((out / "prior_tasks.json").read_text()) == old


def test_priors_trained_with_other_settings_are_refused(tmp_path: Path, load_script
                                                         ) -> None:
    script = load_script("prior_tasks")
    root = tmp_path / "priors"
    root.mkdir()
    (root / PRIORS_SPEC).write_text(json.dumps({"tasks": 1}))
    with pytest.raises(PriorsError, match="trained with other settings"):
        script.prepare_priors(script.QUICK, 5, 0, root)
