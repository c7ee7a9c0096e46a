"""`tdrl-mj reproduce --quick` end to end: every output file appears, the report's numbers
are the ones the records give (point estimates and IQMs recomputed here independently; the
confidence bounds by `paired_ratio_ci` itself), and a second invocation
resumes (no run is done twice, the priors are not retrained)."""

from __future__ import annotations

import copy
import json
from pathlib import Path

import numpy as np
import pytest
from scipy import stats

from tdrl_mj.agents.tdrl.config import DEPARTURES
from tdrl_mj.agents.tdrl.priors import DEFAULT_DIR, resolve_priors
from tdrl_mj.cli import main
from tdrl_mj.experiments import repro_maps
from tdrl_mj.experiments.repro_figures import FIGURES
from tdrl_mj.experiments.repro_gold import GOLD_METHODS
from tdrl_mj.experiments.repro_report import comparison_row
from tdrl_mj.experiments.repro_sizes import cap_for
from tdrl_mj.experiments.repro_stats import (
    CLAIMS,
    Comparison,
    Interval,
    RunScore,
    comparison_rng,
    evaluate_claim,
    family_claim,
    paired_ratio_ci,
    part_verdict,
)
from tdrl_mj.experiments.reproduce import (
    GRID_SWEEP,
    PHYSICS_METHODS,
    PROFILES,
    SIZES_AND_BASELINE,
    SWEEP_METHODS,
    TABLE1_METHODS,
    Settings,
    compact_record,
    priors_spec,
    spec_changes,
    sweeps_for,
)
from tdrl_mj.experiments.runner import strip_timing
from tdrl_mj.experiments.tasks import PRIOR_TASKS, make_tasks


def _args(out: Path, *extra: str) -> list[str]:
    return ["reproduce", "--quick", "--out", str(out), "--no-progress", *extra]


@pytest.fixture(scope="module")
def quick(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("repro") / "results"
    assert main(_args(out)) == 0
    return out


def _records(out: Path, name: str = "sweep") -> dict[str, list[dict]]:
    found: dict[str, list[dict]] = {}
    for path in sorted((out / name / "runs").glob("*/*.json")):
        record = json.loads(path.read_text())
        found.setdefault(record["method"], []).append(record)
    return {m: sorted(v, key=lambda r: r["run_index"]) for m, v in found.items()}


def _row(report: str, claim: str, pair: str) -> str:
    rows = [ln for ln in report.splitlines() if ln.startswith(f"| {claim} | {pair} |")]
    assert rows, f"no row for {claim} {pair}"
    return rows[0]


def test_quick_profile_writes_every_output(quick: Path) -> None:
    for name in FIGURES:
        assert (quick / "figures" / name).stat().st_size > 5_000, name
    report = (quick / "REPORT.md").read_text()
    assert "tdrl-mj reproduce --quick" in report and "git commit" in report
    assert all(name in report for name in FIGURES)
    assert "## What did not hold" in report and "## Wall time" in report
    table2 = (quick / "table2.md").read_text()
    assert "Agreement:" in table2 and "tdrl-mj reproduce --quick" in table2
    claims = json.loads((quick / "claims.json").read_text())
    assert sorted(claims["claims"]) == ["faithful/executed", "faithful/thesis",
                                        "plus/executed", "plus/thesis"]
    assert all(c[0]["id"] == "C1" and len(c) == 6 for c in claims["claims"].values())
    assert claims["thesis_table1"]["claims"]["faithful/executed"][0]["id"] == "C1"
    assert len(claims["departures"]) == len(DEPARTURES) * 4   # first, near, total, total_t
    records = _records(quick)
    assert sorted(records) == sorted(SWEEP_METHODS)
    assert all(len(v) == 2 for v in records.values())
    table1 = _records(quick, "table1")
    assert sorted(table1) == sorted(TABLE1_METHODS)
    assert {r["task"]["family"] for v in table1.values() for r in v} == {"thesis_table1"}
    assert "## The thesis's own world" in report and "## What each departure buys" in report
    manifest = json.loads((quick / "priors" / "unsplit" / "manifest.json").read_text())
    assert manifest["meta"]["heldout_families"] == ["M9", "M10"]
    assert manifest["meta"]["heldout_tasks"] == 2
    for name, net in manifest["nets"].items():     # every held-out R² is in the report's row
        row = next(ln for ln in report.splitlines() if ln.startswith(f"| {name} |"))
        assert f"{net['fit']['heldout_r2']:.3f}" in row and net["fit"]["n_heldout"] > 0
    for method in ("ql", "tdrl"):
        assert len(list((quick / "maps" / "runs" / method).glob("*.json"))) == 1
    learned = repro_maps.map_records(quick / "maps", "tdrl")
    assert all(repro_maps.TABLE2_KEY in r for r in learned)
    again = repro_maps.table2_report(resolve_priors(quick / "priors", False),
                                     repro_maps.map_layout(0), learned)
    row = next(ln for ln in table2.splitlines() if "learned H*" in ln)
    assert f"**{again.learned.agree} / 178 " in row and "capacity:" in table2


def test_report_numbers_equal_numbers_recomputed_from_records(quick: Path) -> None:
    report = (quick / "REPORT.md").read_text()
    records = _records(quick)

    def score(method: str, kind: str) -> np.ndarray:
        out = []
        for r in records[method]:
            prims = [e["primitives"] for e in r["episodes"]]
            out.append((prims[0] if kind == "first" else sum(prims)) / r["optimal"])
        return np.array(out)

    strata = [r["task"]["family"] for r in records["ql"]]
    cases = (("C1", "TDRL vs Q(λ) (flat)", "tdrl", "ql", "first"),
             ("C6", "TDRL, split corners vs TDRL", "tdrl_split_corners", "tdrl", "total"),
             ("C4", "TDRL without shaping (Δ) vs TDRL without decomposition (∇)",
              "tdrl_no_shaping", "tdrl_no_decomposition", "total"))
    for claim, pair, a, b, kind in cases:
        x, y = score(a, kind), score(b, kind)
        point = stats.trim_mean(x, 0.25) / stats.trim_mean(y, 0.25)
        ci = paired_ratio_ci(x, y, strata, rng=comparison_rng(0, a, b, kind))
        assert ci.point == pytest.approx(point)
        row = _row(report, claim, pair)
        assert f"{point:.3f} [{ci.low:.3f}, {ci.high:.3f}]" in row
        assert f"| {stats.trim_mean(x, 0.25):.2f} | {stats.trim_mean(y, 0.25):.2f} |" in row
    # the thesis's score of the first episode: the DP path for TDRL, the episode for Q(λ)
    x = np.array([(r["episodes"][0]["log"]["dp_path"] or r["episodes"][0]["primitives"])
                  / r["optimal"] for r in records["tdrl"]])
    y = score("ql", "first")
    point = stats.trim_mean(x, 0.25) / stats.trim_mean(y, 0.25)
    rows = [ln for ln in report.splitlines()
            if ln.startswith("| C1 | TDRL vs Q(λ) (flat) | first_t |")]
    assert rows and f"| {point:.3f} [" in rows[0]
    stored = json.loads((quick / "claims.json").read_text())
    c1 = stored["claims"]["faithful/executed"][0]["parts"][0]
    assert c1["ratio"]["point"] == pytest.approx(stats.trim_mean(score("tdrl", "first"), 0.25)
                                                 / stats.trim_mean(score("ql", "first"), 0.25))


def test_rerun_resumes_without_new_runs(quick: Path, capsys: pytest.CaptureFixture) -> None:
    paths = sorted((quick / "sweep" / "runs").glob("*/*.json"))
    paths += sorted((quick / "table1" / "runs").glob("*/*.json"))
    paths += sorted((quick / "maps" / "runs").glob("*/*.json"))
    paths += sorted((quick / "gold").glob("*/runs/*/*.json"))
    before = {p: p.stat().st_mtime_ns for p in paths}
    capsys.readouterr()
    assert main(_args(quick)) == 0
    printed = capsys.readouterr().out
    assert "cached" in printed
    assert f"0 runs done now, {2 * len(SWEEP_METHODS)} kept from before" in printed
    assert f"0 runs on thesis_table1 done now, {2 * len(TABLE1_METHODS)} kept" in printed
    assert "0 value-map runs done now, 2 kept from before" in printed
    assert (f"gold priors on in_sight states cached (same training spec, not retrained); "
            f"0 runs done now, {2 * len(GOLD_METHODS)} kept from before") in printed
    assert {p: p.stat().st_mtime_ns for p in paths} == before


def test_other_settings_in_the_same_directory_are_refused(quick: Path,
                                                          capsys: pytest.CaptureFixture) -> None:
    assert main(_args(quick, "--runs", "3")) == 2
    assert "other settings" in capsys.readouterr().err


def test_a_cached_prior_set_survives_a_tdrl_field_added_since_unless_it_changed_behaviour(
        ) -> None:
    """A prior set's spec names the achievability agent's whole TDRLConfig. A field added
    later whose default is the old behaviour (here `exact_self_loops` and `frontier_search`,
    `tdrl_plus` departures) is missing from an older spec and is no change; one whose
    default changed the behaviour (`invfreq_visits`, `TDRLConfig.BEFORE_FIELDS`) reads as
    what the set was trained with, and refuses it; so does any setting the spec holds
    otherwise."""
    spec = priors_spec(Settings(profile=PROFILES["quick"], out=Path("unused"), backend="grid",
                                runs=2, episodes=6, workers=1, executor="local",
                                ray_address=None, priors=None, seed=0, command="test"))
    assert spec_changes(json.loads(json.dumps(spec)), spec) == []
    older = copy.deepcopy(spec)
    del older["achievability_agent"]["exact_self_loops"]
    del older["achievability_agent"]["frontier_search"]
    assert spec_changes(older, spec) == []
    del older["achievability_agent"]["invfreq_visits"]
    assert spec_changes(older, spec) == [
        "achievability_agent.invfreq_visits 'none' → 'passing'"]
    other = copy.deepcopy(spec)
    other["train_config"]["epochs"] += 1
    assert spec_changes(other, spec) == [
        f"train_config.epochs {spec['train_config']['epochs'] + 1} → "
        f"{spec['train_config']['epochs']}"]


def _comp(metric: str, ratio: Interval, poi: Interval | None = None) -> Comparison:
    return Comparison("a", "b", metric, 10, 1.0, 1.0, ratio, poi or Interval(0.5, 0.4, 0.6))


def test_verdict_rules() -> None:
    """\"significantly lower\": the interval below 1; no factor is part of a verdict."""
    assert part_verdict(_comp("first", Interval(0.4, 0.3, 0.6))) == "held"
    assert part_verdict(_comp("first", Interval(0.7, 0.5, 0.9))) == "held"
    assert part_verdict(_comp("total", Interval(0.9, 0.7, 1.2))) == "not shown"
    assert part_verdict(_comp("total", Interval(1.1, 0.9, 1.3))) == "did not hold"
    assert part_verdict(_comp("total_t", Interval(1.5, 1.2, 1.9))) == "reversed"
    # on the censored near scores P(A < B) must agree: the worse reading counts
    good, bad = Interval(0.9, 0.8, 1.0), Interval(0.03, 0.0, 0.08)
    assert part_verdict(_comp("near", Interval(0.4, 0.3, 0.6), good)) == "held"
    assert part_verdict(_comp("near", Interval(0.9, 0.8, 0.95), bad)) == "reversed"
    assert part_verdict(_comp("near_t", Interval(0.9, 0.8, 0.95), bad)) == "reversed"
    assert part_verdict(_comp("first", Interval(0.9, 0.8, 0.95), bad)) == "held"


def test_an_std_row_prints_its_share_of_resamples_without_an_interval() -> None:
    """On an STD score P(A < B) is the share of resamples with A's band narrower: one
    number, so the report must not dress it as an interval ([0.840, 0.840])."""
    def comp(metric: str, poi: Interval) -> Comparison:
        return Comparison("tdrl_split_corners", "tdrl", metric, 10, 1.0, 1.0,
                          Interval(0.9, 0.6, 1.2), poi)

    std_row = comparison_row("C6", comp("std", Interval(0.84, 0.84, 0.84)), "not shown")
    assert "0.840 (share of resamples)" in std_row and "[0.840" not in std_row
    total_row = comparison_row("C6", comp("total", Interval(0.5, 0.4, 0.6)), "not shown")
    assert "0.500 [0.400, 0.600]" in total_row


def test_our_bar_is_shown_beside_the_verdict_not_in_it() -> None:
    spec = CLAIMS[0]
    assert spec.id == "C1" and spec.bar == 0.5 and "significantly lower" in spec.text
    scores = {m: [_run_score(i, first) for i, first in enumerate(firsts)]
              for m, firsts in (("tdrl", [1.0, 2.0, 2.0, 3.0]), ("ql", [8.0, 9.0, 8.5, 9.5]))}
    result = evaluate_claim(spec, {}, scores, reps=200)
    assert result.verdict == "held" and result.bar_met is True
    scores["tdrl"] = [_run_score(i, 0.8 * f) for i, f in enumerate([8.0, 9.0, 8.5, 9.5])]
    result = evaluate_claim(spec, {}, scores, reps=200)
    assert result.verdict == "held" and result.bar_met is False
    plus = family_claim(spec, "plus", "thesis")
    assert plus.parts == (("tdrl_plus", "ql", "first_t"),)


def _run_score(index: int, first: float) -> RunScore:
    return RunScore(run_index=index, family=f"M{index % 2}", task_id=str(index), first=first,
                    near=first, near_reached=True, total=first, episodes_to_near=1,
                    capped_episodes=0, late_ratio=1.0, first_t=first, near_t=first,
                    near_t_reached=True, total_t=first, episodes_to_near_t=1,
                    late_ratio_t=1.0)


def test_thesis_score_is_best_so_far_for_rl_and_the_dp_for_tdrl() -> None:
    from tdrl_mj.experiments.metrics import thesis_lengths

    def ep(prims: int, success: bool = True, dp: int | None = -1) -> dict:
        return {"primitives": prims, "success": success, "optimal": 10,
                "log": {} if dp == -1 else {"dp_path": dp}}

    flat = {"episodes": [ep(50, False), ep(40), ep(60), ep(20), ep(30)]}
    assert thesis_lengths(flat) == [50, 40, 40, 20, 20]
    tdrl = {"episodes": [ep(50, False, None), ep(40, True, 25), ep(60, True, 25),
                         ep(30, True, 12)]}
    assert thesis_lengths(tdrl) == [50, 25, 25, 12]


def test_compaction_keeps_counts_and_drops_decision_lists() -> None:
    record = {"episodes": [{"primitives": 3, "log": {"subgoals": [[0, "gold", 1.0]],
                                                      "abandonments": [], "decisions": 1,
                                                      "conf": 0.2}}]}
    log = compact_record(record)["episodes"][0]["log"]
    assert log == {"decisions": 1, "conf": 0.2}
    assert "subgoals" in record["episodes"][0]["log"]  # the input is not modified


def _episode(primitives: int, ratio: float, goal: int | None = None,
             decisions: int = 1) -> dict:
    log = {} if goal is None else {"goal_primitives": goal, "decisions": decisions}
    return {"primitives": primitives, "ratio": ratio, "log": log}


def test_pursuit_stats_count_where_the_primitives_go() -> None:
    from tdrl_mj.experiments.repro_stats import pursuit_stats

    runs = [{"episodes": [_episode(100, 10.0, 40, 20), _episode(30, 3.0, 30),
                          _episode(20, 2.0, 10), _episode(10, 1.0, 10)]},
            {"episodes": [_episode(60, 6.0, 60, 2), _episode(10, 1.0, 10),
                          _episode(10, 1.0, 10), _episode(10, 1.0, 10)]}]
    st = pursuit_stats("tdrl", runs)
    assert st.goal_share_first == pytest.approx(100 / 160)
    assert st.goal_share_later == pytest.approx(80 / 90)
    assert st.per_pursuit_first == pytest.approx(np.median([100 / 20, 60 / 2]))
    assert st.early_ratio == pytest.approx(np.mean([3.0, 2.0, 1.0, 1.0, 1.0, 1.0]))
    flat = pursuit_stats("ql", [{"episodes": [_episode(5, 1.0), _episode(5, 1.0)]}])
    assert flat.goal_share_first is None and flat.per_pursuit_first is None
    assert flat.early_ratio == pytest.approx(1.0)


def test_report_has_the_mechanism_table(quick: Path) -> None:
    from tdrl_mj.experiments.repro_stats import LABELS, pursuit_stats

    report = (quick / "REPORT.md").read_text()
    assert "## Mechanisms (measured from the records)" in report
    st = pursuit_stats("tdrl", _records(quick)["tdrl"])
    section = report.split("## Mechanisms")[1].split("\n## ")[0]
    row = next(ln for ln in section.splitlines() if ln.startswith(f"| {LABELS['tdrl']} | "))
    assert f"{100 * st.goal_share_later:.0f} %" in row


def test_physics_runs_three_methods_and_every_method_on_the_grid(tmp_path: Path) -> None:
    """The physics profile: Q(λ), TDRL and TDRL+ on MuJoCo in sweep/, every method on
    the grid model in sweep_grid/ (same tasks, seeds, episodes and cap), where the claims
    are judged; the grid profile has the one complete sweep."""
    def settings(backend: str) -> Settings:
        profile = PROFILES["full"]
        return Settings(profile=profile, out=tmp_path, backend=backend, runs=30, episodes=40,
                        workers=1, executor="local", ray_address=None, priors=None, seed=0,
                        command="test")

    physics = sweeps_for(settings("physics"), tmp_path)
    assert physics.main.methods == PHYSICS_METHODS and physics.main.backend == "physics"
    assert physics.grid is not None and physics.grid.methods == SWEEP_METHODS
    assert physics.complete == (physics.grid, GRID_SWEEP) and physics.physics is physics.main
    assert physics.grid.slots() == physics.main.slots()
    assert (physics.grid.episodes, physics.grid.max_primitives, physics.grid.seed) == (
        physics.main.episodes, physics.main.max_primitives, physics.main.seed)
    grid = sweeps_for(settings("grid"), tmp_path)
    assert grid.grid is None and grid.physics is None
    assert grid.complete == (grid.main, "sweep") and grid.main.methods == SWEEP_METHODS


def test_full_profile_trains_the_shipped_prior_set() -> None:
    """The reproduction's priors are `train-priors`' defaults: the shipped set's tasks and
    training settings, so retraining them gives the shipped nets (docs/ALGORITHM.md)."""
    spec = priors_spec(Settings(profile=PROFILES["full"], out=Path("unused"), backend="physics",
                                runs=30, episodes=40, workers=1, executor="local",
                                ray_address=None, priors=None, seed=0, command="test"))
    shipped = json.loads((DEFAULT_DIR / "unsplit" / "manifest.json").read_text(encoding="utf-8")
                         )["meta"]
    slots = make_tasks(spec["families"], spec["tasks"], spec["seed"])
    assert spec["tasks"] == PRIOR_TASKS == shipped["tasks"]
    assert [s.task.id for s in slots] == shipped["task_ids"]
    assert spec["train_config"] == shipped["train_config"]
    assert spec["heldout_tasks"] == shipped["heldout_tasks"]


def test_size_sweep_rows_are_in_the_report_and_claims(quick: Path) -> None:
    """The size sweep's table comes from its records: every side of the profile, TDRL and
    TDRL+ against Q(λ), and the ratio equals IQM ÷ IQM of the stored first episodes."""
    claims = json.loads((quick / "claims.json").read_text())
    rows = claims["sizes"]
    assert {(r["size"], r["method"]) for r in rows} == {
        (s, m) for s in (17, 21) for m in ("tdrl", "tdrl_plus")}
    report = (quick / "REPORT.md").read_text()
    assert "## Transfer to bigger worlds" in report
    for row in rows:
        recs = _records(quick, f"sizes/grid-{row['size']}")
        first = {m: np.array([r["episodes"][0]["primitives"] / r["optimal"] for r in recs[m]])
                 for m in ("ql", row["method"])}
        assert all(len(r["episodes"]) == 1 for rs in recs.values() for r in rs)
        assert row["ratio"]["point"] == pytest.approx(
            stats.trim_mean(first[row["method"]], 0.25) / stats.trim_mean(first["ql"], 0.25))
    assert cap_for(17) == 6_000 and cap_for(34) == 24_000


def test_gold_step_reruns_the_gold_methods_with_the_other_prior_set(quick: Path) -> None:
    """Step g: a prior set that differs from step a's only in `gold_samples`, the methods
    that use it on the sweep's very run slots, and the report's section from them."""
    from tdrl_mj.agents.tdrl.priors import Priors

    main_set = Priors.load(quick / "priors" / "unsplit")
    other = Priors.load(quick / "priors_gold_in_sight" / "unsplit")
    assert (main_set.gold_samples, other.gold_samples) == ("everywhere", "in_sight")
    spec = json.loads((quick / "priors" / "reproduce_priors.json").read_text())
    gold_spec = json.loads((quick / "priors_gold_in_sight" / "reproduce_priors.json").read_text())
    spec["train_config"]["gold_samples"], spec["variants"] = "in_sight", ["unsplit"]
    assert gold_spec == spec
    for name in ("h.door", "h.corner"):   # the H nets learn from the same samples
        np.testing.assert_array_equal(main_set.nets[name].w1, other.nets[name].w1)
    gold, sweep = _records(quick, "gold/in_sight"), _records(quick)
    assert sorted(gold) == sorted(GOLD_METHODS)
    for method, runs in gold.items():
        assert [(r["task_id"], r["agent_seed"]) for r in runs] == [
            (r["task_id"], r["agent_seed"]) for r in sweep[method]]
        assert all("priors_gold_in_sight" in r["agent_config"]["priors"] for r in runs)
    report = (quick / "REPORT.md").read_text()
    assert "## What the gold's priors know (C4)" in report
    x = np.array([r["episodes"][0]["primitives"] / r["optimal"] for r in gold["tdrl"]])
    y = np.array([r["episodes"][0]["primitives"] / r["optimal"] for r in sweep["ql"]])
    point = stats.trim_mean(x, 0.25) / stats.trim_mean(y, 0.25)
    row = [ln for ln in report.splitlines() if ln.startswith("| TDRL | `in_sight` |")]
    assert row and f"| {point:.3f} [" in row[0]
    claims = json.loads((quick / "claims.json").read_text())["gold"]
    assert (claims["default"], claims["other"]) == ("everywhere", "in_sight")
    assert set(claims["claims"]["in_sight"]["faithful · executed"]) == {"C1", "C2", "C3",
                                                                       "C4", "C5"}


def test_background_jobs_run_elsewhere_raise_their_errors_and_stop_on_close() -> None:
    import os
    import time

    from tdrl_mj.experiments.reproduce import Background

    before = os.environ.get("OPENBLAS_NUM_THREADS")
    background = Background(True)
    assert os.environ.get("OPENBLAS_NUM_THREADS") == before     # ours is left as it was
    background.start("threads", os.getenv, "OPENBLAS_NUM_THREADS")
    assert background.take("threads") == "1"            # the process runs single-threaded
    background.start("pid", os.getpid)
    background.start("bad", int, "not a number")
    assert background.take("pid") != os.getpid()
    with pytest.raises(ValueError, match="not a number"):
        background.take("bad")
    background.start("slow", time.sleep, 60)
    began = time.perf_counter()
    background.close()                       # pending: terminated, not waited for
    assert time.perf_counter() - began < 20
    inline = Background(False)
    inline.start("pid", os.getpid)
    assert inline.take("pid") == os.getpid()
    inline.close()


def test_atomic_directory_is_all_or_nothing(tmp_path: Path) -> None:
    from tdrl_mj.experiments.store import atomic_directory

    target = tmp_path / "set"
    with pytest.raises(RuntimeError), atomic_directory(target) as staging:
        (staging / "half.npz").write_text("x")
        raise RuntimeError("killed mid-write")
    assert not target.exists() and list(tmp_path.iterdir()) == []
    target.mkdir()                                   # an empty directory may be filled
    with atomic_directory(target) as staging:
        (staging / "whole.npz").write_text("y")
    assert [p.name for p in target.iterdir()] == ["whole.npz"]
    assert [p.name for p in tmp_path.iterdir()] == ["set"]
    # replace_existing: the old contents go whole, only after the body succeeded
    with pytest.raises(RuntimeError), atomic_directory(target, replace_existing=True):
        raise RuntimeError("killed mid-write")
    assert [p.name for p in target.iterdir()] == ["whole.npz"]
    with atomic_directory(target, replace_existing=True) as staging:
        (staging / "new.npz").write_text("z")
    assert [p.name for p in target.iterdir()] == ["new.npz"]
    assert [p.name for p in tmp_path.iterdir()] == ["set"]


def test_two_workers_overlap_the_preparations_and_change_no_record(quick: Path,
                                                                   tmp_path: Path) -> None:
    """With two workers step g's prior set (and, in the full profile, the sb3 pretraining)
    is prepared in a background process beside the sweeps: every record, and the gold prior
    set, equal the one-worker run's, and no staging directory is left behind."""
    out = tmp_path / "two"
    assert main(_args(out, "--workers", "2")) == 0
    def text(records: list[dict], root: Path) -> list[str]:   # prior paths name their root
        return [json.dumps(strip_timing(r), sort_keys=True).replace(str(root), "OUT")
                for r in records]

    for name in ("sweep", "gold/in_sight", "table1"):
        one, two = _records(quick, name), _records(out, name)
        assert sorted(one) == sorted(two)
        for method in one:
            assert text(one[method], quick) == text(two[method], out), (name, method)
    for path in sorted((quick / "priors_gold_in_sight").rglob("weights.npz")):
        twin = out / path.relative_to(quick)
        assert twin.read_bytes() == path.read_bytes(), path
    assert not list(out.glob(".*.partial"))


@pytest.mark.slow
def test_smoke_profile_runs_every_step_of_the_full_profile(tmp_path: Path) -> None:
    """The full profile's own branches, which `--quick` (grid, no baseline) never reaches:
    the physics sweep beside the grid's, the physics size set with side 17 read from the
    physics sweep, the baseline with Q(λ), TDRL and TDRL+ read from both sweeps and only
    `sb3_dqn` run — end to end through the outputs, then resumed with no run done twice.
    (The outputs step once failed on exactly this path, unseen by the quick profile.)"""
    from tdrl_mj.experiments.reproduce import reproduce

    out = tmp_path / "results"
    settings = Settings(profile=PROFILES["smoke"], out=out, backend="physics", runs=2,
                        episodes=3, workers=1, executor="local", ray_address=None,
                        priors=None, seed=0, command="smoke")
    first = reproduce(settings)
    assert set(first.seconds) == {"priors", "sweep", GRID_SWEEP, "gold", "table1",
                                  SIZES_AND_BASELINE, "maps", "outputs"}
    claims = json.loads((out / "claims.json").read_text())
    assert {"physics", "sizes", "baseline", "gold", "thesis_table1"} <= set(claims)
    assert {(r["size"], r["backend"]) for r in claims["sizes"]} == {
        (17, "grid"), (21, "grid"), (17, "physics"), (21, "physics")}
    assert {(r["backend"], r["method"], r["runs"], r["episodes"]) for r in claims["baseline"]
            } == {(b, m, 1, e) for b, e in (("grid", 2), ("physics", 1))
                  for m in ("ql", "tdrl", "tdrl_plus", "sb3_dqn")}
    assert sorted(p.parent.name for p in (out / "baseline").glob("*/runs/*/*.json")) == [
        "sb3_dqn", "sb3_dqn"]                  # the other three are the sweeps' own runs
    assert not (out / "sizes" / "physics-17").exists()
    report = (out / "REPORT.md").read_text()
    for section in ("## On the physics (MuJoCo)", "## Transfer to bigger worlds",
                    "## Deep-RL baseline (stable-baselines3 DQN)"):
        assert section in report
    assert "are read from `sweep_grid/`" in report and "are read from `sweep/`" in report

    again = reproduce(settings)
    assert (again.sweep_done, again.maps_done) == (0, 0)
    assert json.loads((out / "claims.json").read_text()) == claims
