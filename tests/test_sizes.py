"""The size sweep and the baseline read from the main sweeps what those hold: a sweep's
records cut to their first episodes are the smaller sweep's own runs (run both here, on the
physics, and compare), and the full profile's plan serves exactly the sides and methods
whose tasks, seeds, cap and settings match."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import pytest

from tdrl_mj.experiments import repro_baseline, repro_sizes
from tdrl_mj.experiments.reproduce import (
    GRID_SWEEP,
    PROFILES,
    Settings,
    baseline_sources,
    compact_record,
    size_sources,
    sweeps_for,
)
from tdrl_mj.experiments.runner import strip_timing
from tdrl_mj.experiments.store import SweepConfig, SweepStore
from tdrl_mj.experiments.sweep import first_episodes, holds_runs, run_sweep


def _records(config: SweepConfig, out: Path) -> dict[str, list[dict]]:
    store = SweepStore(out, config)
    return {m: sorted((compact_record(r) for r in store.records(m)),
                      key=lambda r: r["run_index"]) for m in config.methods}


def test_a_sweeps_first_episodes_are_the_size_sweeps_runs_on_the_physics(tmp_path: Path
                                                                          ) -> None:
    size = repro_sizes.size_config(17, "physics", 2, 3, {})
    size = replace(size, methods=("ql", "tdrl"), max_primitives=400)
    sweep = replace(size, runs=3, episodes=2)
    assert holds_runs(sweep, size)
    run_sweep(size, tmp_path / "size", transform=compact_record)
    run_sweep(sweep, tmp_path / "sweep", transform=compact_record)
    own, main = _records(size, tmp_path / "size"), _records(sweep, tmp_path / "sweep")
    for method in size.methods:
        cut = [first_episodes(r, 1) for r in main[method][:size.runs]]
        assert [strip_timing(r) for r in cut] == [strip_timing(r) for r in own[method]]
        assert all(len(r["episodes"]) == 1 for r in cut)
        assert cut[0]["wall_time"] == main[method][0]["episodes"][0]["wall_time"]


def test_holds_runs_asks_for_the_same_runs() -> None:
    size = repro_sizes.size_config(17, "grid", 4, 0, {"tdrl": {"priors": "p"}})
    sweep = replace(size, methods=("ql", "tdrl", "tdrl_plus", "tdrl_no_shaping"), runs=30,
                    episodes=40)
    assert holds_runs(sweep, size)
    for other in (replace(sweep, runs=3), replace(sweep, max_primitives=5_000),
                  replace(sweep, seed=1), replace(sweep, backend="physics"),
                  replace(sweep, families=("M9",)), replace(sweep, size=25),
                  replace(sweep, methods=("ql", "tdrl")),
                  replace(sweep, agent_kwargs={"tdrl": {"priors": "q"}})):
        assert not holds_runs(other, size), other


@pytest.mark.parametrize("backend", ["physics", "grid"])
def test_the_full_profile_reads_side_17_from_its_sweeps(tmp_path: Path, backend: str) -> None:
    settings = Settings(profile=PROFILES["full"], out=tmp_path, backend=backend, runs=30,
                        episodes=40, workers=1, executor="local", ray_address=None,
                        priors=None, seed=0, command="test")
    sweeps = sweeps_for(settings, tmp_path)
    sources = size_sources(settings, sweeps, tmp_path)
    served = {key: s.sweep[1] for key, s in sources.items() if s.sweep is not None}
    if backend == "physics":
        assert served == {(17, "grid"): GRID_SWEEP, (17, "physics"): "sweep"}
        assert sorted(sources) == [(17, "grid"), (17, "physics"), (25, "grid"),
                                   (25, "physics"), (33, "grid")]
        assert sources[25, "physics"].config.runs == repro_sizes.PHYSICS_RUNS
    else:
        assert served == {(17, "grid"): "sweep"}
        assert sorted(sources) == [(17, "grid"), (25, "grid"), (33, "grid")]
    assert all(sources[key].to_run is None for key in served)   # every method read
    fewer = replace(settings, runs=10)
    assert (17, "grid") not in {k for k, s in size_sources(fewer, sweeps_for(fewer, tmp_path),
                                                         tmp_path).items() if s.sweep}


def test_the_size_section_names_the_physics_runs_and_what_was_read() -> None:
    from tdrl_mj.experiments.metrics import Interval

    def row(size: int, backend: str, runs: int) -> repro_sizes.SizeRow:
        return repro_sizes.SizeRow(size, backend, "tdrl", runs, Interval(0.5, 0.4, 0.6),
                                   10.0, 20.0, 0)

    rows = [row(17, "grid", 30), row(17, "physics", 30), row(25, "grid", 30),
            row(25, "physics", 8), row(33, "grid", 30)]
    text = "\n".join(repro_sizes.size_section(rows, served=[(17, "physics", "sweep")]))
    assert "On the physics, paired runs per side: 17: 30, 25: 8; side 33 is not run" in text
    assert "side 17 on the physics from `sweep/`" in text
    assert text.count("| 25 | physics | TDRL | 8 |") == 1
    grid_only = "\n".join(repro_sizes.size_section([row(17, "grid", 30)]))
    assert "On the physics" not in grid_only and "Read from the main sweeps" not in grid_only


def test_the_baseline_reads_ql_and_tdrl_from_the_sweeps_and_runs_sb3_alone(tmp_path: Path
                                                                          ) -> None:
    settings = Settings(profile=PROFILES["full"], out=tmp_path, backend="physics", runs=30,
                        episodes=40, workers=1, executor="local", ray_address=None,
                        priors=None, seed=0, command="test")
    sources = baseline_sources(settings, sweeps_for(settings, tmp_path), tmp_path,
                               tmp_path / "sb3")
    assert {b: (s.served, s.sweep[1], s.to_run.methods) for b, s in sources.items()} == {
        "grid": (("ql", "tdrl", "tdrl_plus"), GRID_SWEEP, ("sb3_dqn",)),
        "physics": (("ql", "tdrl", "tdrl_plus"), "sweep", ("sb3_dqn",))}
    assert all(s.config.episodes < 40 and s.config.runs < 30 for s in sources.values())
    text = "\n".join(repro_baseline.baseline_section(
        [repro_baseline.BaselineRow("grid", "ql", 4, 10, 1.0, None, 1.0, None, 4, 1.0)],
        [("grid", ("ql", "tdrl"), GRID_SWEEP)]))
    assert f"On the grid, Q(λ) (flat), TDRL are read from `{GRID_SWEEP}/`" in text


def test_search_rows_are_means_per_run_in_optimal_units_and_skip_records_without_counters(
        ) -> None:
    """`repro_sizes.search_rows` on hand-made first episodes: per-run means ÷ optimal, the
    shares pooled over runs, a run that never saw the gold counted whole before it; Q(λ)
    and records without the counters (written before they existed) give no row."""
    def episode(primitives, optimal, seen_at, blind, new, unmoved):
        return {"episodes": [{"primitives": primitives, "optimal": optimal, "log": {
            "gold_seen_at": seen_at, "blind_goal_primitives": blind,
            "blind_goal_new_cells": new, "unmoved_primitives": unmoved}}]}

    records = {(25, "grid"): {"ql": [{"episodes": [{"primitives": 90, "optimal": 10}]}],
                              "tdrl": [episode(100, 10, 40, 20, 5, 10),
                                       episode(300, 20, None, 60, 15, 30)]},
               (33, "grid"): {"tdrl_plus": [{"episodes": [{"primitives": 5, "optimal": 5,
                                                           "log": {}}]}]}}
    (row,) = repro_sizes.search_rows(records)
    assert (row.size, row.method, row.runs, row.never_seen) == (25, "tdrl", 2, 1)
    assert row.first == pytest.approx((10 + 15) / 2)
    assert row.before_seen == pytest.approx((4 + 15) / 2)
    assert row.blind_search == pytest.approx((2 + 3) / 2)
    assert row.blind_new_share == pytest.approx(20 / 80)
    assert row.unmoved_share == pytest.approx(40 / 400)
    text = "\n".join(repro_sizes.search_section([row]))
    assert "| 25 | grid | TDRL | 2 | 12.5 | 9.5 | 2.5 | 25% | 10% | 1 |" in text
    assert repro_sizes.search_section([]) == []
