"""Where a claim's later-episode difference lies: the episodes after each run's first, split
into those still far from the optimum and the rest, summed over the paired runs, and the
report's sentence printed only beside "the difference arises in the later episodes"."""

from __future__ import annotations

from types import SimpleNamespace

from tdrl_mj.experiments.repro_stats import (
    FAR_FACTOR,
    Comparison,
    Interval,
    later_episodes,
    paired_later_episodes,
)


def _record(index: int, ratios: list[float], optimal: int = 10) -> dict:
    return {"run_index": index, "optimal": optimal,
            "episodes": [{"ratio": r, "primitives": round(r * optimal)} for r in ratios]}


def test_the_first_episode_is_left_out_and_far_episodes_are_counted() -> None:
    runs = [_record(0, [50.0, 8.0, 1.2, 1.0]), _record(1, [30.0, 1.0, FAR_FACTOR, 6.0])]
    later = later_episodes(runs)
    assert later.runs == 2
    assert later.primitives == 80 + 12 + 10 + 10 + 50 + 60
    assert later.far_primitives == 80 + 60        # exactly FAR_FACTOR is not far
    assert later.far_episodes == 2


def test_only_runs_both_methods_finished_are_summed() -> None:
    a = [_record(0, [9.0, 7.0]), _record(1, [9.0, 1.0]), _record(2, [9.0, 9.0])]
    b = [_record(2, [9.0, 1.0]), _record(0, [9.0, 1.0])]
    la, lb = paired_later_episodes(a, b)
    assert (la.runs, la.primitives, la.far_primitives) == (2, 70 + 90, 70 + 90)
    assert (lb.runs, lb.primitives, lb.far_primitives) == (2, 20, 0)


def _conditions_for(first_high: float) -> list[str]:
    from tdrl_mj.experiments.repro_report import _conditions
    records = {"tdrl": [_record(0, [5.0, 9.0, 1.0]), _record(1, [5.0, 1.1, 1.0])],
               "ql": [_record(0, [20.0, 2.0, 1.0]), _record(1, [20.0, 1.0, 1.0])]}
    first = Comparison("tdrl", "ql", "first", 2, 5.0, 20.0, Interval(0.25, 0.2, first_high),
                       Interval(1.0, 1.0, 1.0))
    total = Comparison("tdrl", "ql", "total", 2, 30.0, 25.0, Interval(1.2, 1.1, 1.3),
                       Interval(0.4, 0.3, 0.5))
    analysis = SimpleNamespace(records=records, scores={}, supporting=[first])
    a = SimpleNamespace(method="tdrl", near_fraction=1.0, capped_episodes=0, episodes=3)
    b = SimpleNamespace(method="ql", near_fraction=1.0, capped_episodes=0, episodes=3)
    return _conditions(total, "reversed", a, b, analysis)


def test_the_sentence_splits_the_later_difference() -> None:
    lines = _conditions_for(first_high=0.3)
    (line,) = [ln for ln in lines if ln.startswith("After the first episode")]
    assert "TDRL executes 121 primitives and Q(λ) (flat) 50" in line
    assert "hold 90 of the first (1 episode) and 0 of the second (0)" in line
    assert "the other episodes differ by -19 primitives" in line


def test_no_sentence_without_a_cheaper_first_episode() -> None:
    assert not any(ln.startswith("After the first episode")
                   for ln in _conditions_for(first_high=1.5))
