"""The report's lock-in finding: how the runs that never became near-optimal end, counted
from their records, and the sentence printed only when the records say they lock in."""

from __future__ import annotations

from dataclasses import replace
from types import SimpleNamespace

from tdrl_mj.experiments.repro_report import lock_in_findings
from tdrl_mj.experiments.repro_stats import LAST_EPISODES, RunScore, unconverged


def _score(index: int, *, near: bool, near_t: bool, late: float) -> RunScore:
    return RunScore(run_index=index, family="M9", task_id=str(index), first=10.0, near=5.0,
                    near_reached=near, total=20.0, episodes_to_near=3 if near else None,
                    capped_episodes=0, late_ratio=late, first_t=5.0, near_t=4.0,
                    near_t_reached=near_t, total_t=10.0,
                    episodes_to_near_t=2 if near_t else None, late_ratio_t=1.0)


def _record(last: list[int]) -> dict:
    return {"episodes": [{"primitives": 100}] * 5 + [{"primitives": p} for p in last]}


STEADY = [21] * LAST_EPISODES
WOBBLY = [21] * (LAST_EPISODES - 1) + [30]


def test_unconverged_counts_the_missed_runs_and_how_they_end() -> None:
    records = [_record(STEADY), _record(WOBBLY), _record(STEADY), _record(WOBBLY)]
    scores = [_score(0, near=False, near_t=True, late=1.2),
              _score(1, near=False, near_t=False, late=1.3),
              _score(2, near=True, near_t=True, late=1.0),     # converged: not counted
              _score(3, near=True, near_t=True, late=1.0)]
    u = unconverged(records, scores)
    assert (u.runs, u.missed, u.steady, u.near_by_thesis) == (4, 2, 1, 1)
    assert u.worst_late == 1.3
    none = unconverged(records[2:], scores[2:])
    assert none.missed == 0 and none.worst_late is None


def test_the_finding_needs_a_missed_run_that_the_thesis_calls_near_optimal() -> None:
    records = [_record(STEADY), _record(STEADY)]
    locked = [_score(0, near=False, near_t=True, late=1.19), _score(1, near=True, near_t=True,
                                                                     late=1.0)]
    flat = [_score(0, near=False, near_t=False, late=1.11), _score(1, near=True, near_t=True,
                                                                    late=1.0)]
    analysis = SimpleNamespace(records={"tdrl": records, "ql": records},
                               scores={"tdrl": locked, "ql": flat})
    (line,) = lock_in_findings(analysis)
    assert line.startswith("- 1 of TDRL's 2 runs never became near-optimal")
    assert "within 1.19 × optimal" in line and "misses in 1 of 2 runs (1 on one" in line
    analysis.scores["tdrl"] = [replace(locked[0], near_t_reached=False), locked[1]]
    assert lock_in_findings(analysis) == []
    assert lock_in_findings(SimpleNamespace(records={}, scores={})) == []


def test_c2s_observation_counts_the_locked_runs() -> None:
    """The *near* comparison's observations say how many of TDRL's unconverged runs executed
    a near-optimal route, and only when the lock-in finding holds."""
    from tdrl_mj.experiments.repro_report import _conditions
    from tdrl_mj.experiments.repro_stats import Comparison, Interval

    records = [_record(STEADY), _record(STEADY)]
    scores = [_score(0, near=False, near_t=True, late=1.19),
              _score(1, near=True, near_t=True, late=1.0)]
    analysis = SimpleNamespace(records={"tdrl": records}, scores={"tdrl": scores},
                               supporting=[])
    comp = Comparison("tdrl", "ql", "near", 2, 5.0, 6.0, Interval(0.8, 0.6, 1.1),
                      Interval(0.5, 0.4, 0.6))
    a = SimpleNamespace(method="tdrl", near_fraction=0.5, capped_episodes=0, episodes=15)
    b = SimpleNamespace(method="ql", near_fraction=1.0, capped_episodes=0, episodes=15)
    lines = _conditions(comp, "not shown", a, b, analysis)
    assert any(ln.startswith("1 of those 1 runs executed a near-optimal route") for ln in lines)
    analysis.scores["tdrl"] = [replace(scores[0], near_t_reached=False), scores[1]]
    assert not any("executed a near-optimal route" in ln
                   for ln in _conditions(comp, "not shown", a, b, analysis))
