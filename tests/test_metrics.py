"""Per-run scores, IQM, the stratified bootstrap (against scipy and by coverage) and the
probability of improvement."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import stats

from tdrl_mj.experiments.metrics import (
    as_scores,
    episodes_to_near_optimal,
    first_episode_ratio,
    iqm,
    mean,
    near_optimal_index,
    primitives_to_near_optimal,
    probability_of_improvement,
    probability_of_improvement_ci,
    run_scores,
    stratified_bootstrap_ci,
    summarize,
)


def _run(ratios: list[float], optimal: int = 10, fail: tuple[int, ...] = ()) -> dict:
    return {"episodes": [{"ratio": r, "primitives": round(r * optimal), "success": i not in fail,
                          "optimal": optimal} for i, r in enumerate(ratios)]}


def test_near_optimal_needs_five_in_a_row() -> None:
    ratios = [9.0, 1.0, 1.1, 1.0, 1.0, 1.3, 1.1, 1.0, 1.0, 1.0, 1.0, 2.0]
    assert near_optimal_index(ratios, [True] * len(ratios)) == 6
    run = _run(ratios)
    assert episodes_to_near_optimal(run) == 7
    assert primitives_to_near_optimal(run) == sum(round(r * 10) for r in ratios[:7])
    assert first_episode_ratio(run) == 9.0
    # a failed episode breaks the streak even with a small ratio
    assert episodes_to_near_optimal(_run(ratios, fail=(8,))) is None
    assert primitives_to_near_optimal(_run([5.0, 1.0, 1.0, 1.0])) is None
    scores = run_scores(_run(ratios, fail=(0,)))
    assert scores.success_rate == pytest.approx(11 / 12)
    assert as_scores([1, None, 2.5]).tolist() == [1.0, math.inf, 2.5]


def test_iqm_is_the_quarter_trimmed_mean() -> None:
    assert iqm(np.arange(1, 9)) == pytest.approx(4.5)  # mean of 3, 4, 5, 6
    x = np.random.default_rng(0).exponential(size=(7, 41))
    np.testing.assert_allclose(iqm(x, axis=-1), stats.trim_mean(x, 0.25, axis=-1))


def test_a_sweep_worker_does_not_import_scipy(modules_loaded) -> None:
    """Every spawned worker imports `sweep` (and through it this module) to run runs it never
    summarises: scipy.stats, ~1.3 s of a core, is imported only when an IQM is taken."""
    assert modules_loaded("import tdrl_mj.experiments.sweep", ("scipy",)) == [False]
    assert modules_loaded("import tdrl_mj.experiments.metrics as m; m.iqm([1.0, 2.0])",
                          ("scipy",)) == [True]


def test_bootstrap_agrees_with_scipy() -> None:
    sample = np.random.default_rng(5).normal(3.0, 2.0, size=40)
    ours = stratified_bootstrap_ci(sample, statistic=mean, reps=20_000,
                                   rng=np.random.default_rng(11))
    ref = stats.bootstrap((sample,), np.mean, n_resamples=20_000, method="percentile",
                          confidence_level=0.95, rng=np.random.default_rng(12))
    se = sample.std(ddof=1) / math.sqrt(len(sample))
    assert ours.point == pytest.approx(sample.mean())
    assert ours.low == pytest.approx(ref.confidence_interval.low, abs=0.05 * se)
    assert ours.high == pytest.approx(ref.confidence_interval.high, abs=0.05 * se)


def test_bootstrap_interval_covers_the_true_mean_at_95_percent() -> None:
    rng = np.random.default_rng(2024)
    covered = 0
    trials = 400
    for _ in range(trials):
        sample = rng.normal(2.0, 1.5, size=30)
        ci = stratified_bootstrap_ci(sample, statistic=mean, reps=2_000, rng=rng)
        covered += ci.low <= 2.0 <= ci.high
    assert 0.91 <= covered / trials <= 0.99


def test_stratified_bootstrap_covers_and_keeps_strata_sizes() -> None:
    rng = np.random.default_rng(7)
    covered = 0
    trials = 400
    strata = ["M9"] * 15 + ["M10"] * 15
    for _ in range(trials):
        sample = np.concatenate([rng.normal(0.0, 1.0, 15), rng.normal(4.0, 1.0, 15)])
        ci = stratified_bootstrap_ci(sample, strata, statistic=mean, reps=2_000, rng=rng)
        covered += ci.low <= 2.0 <= ci.high
    assert 0.91 <= covered / trials <= 0.99
    # two constant strata: every stratified resample has the same mean; a plain one varies
    values = [0.0] * 10 + [10.0] * 10
    labels = ["a"] * 10 + ["b"] * 10
    flat = stratified_bootstrap_ci(values, statistic=mean, rng=np.random.default_rng(0))
    strat = stratified_bootstrap_ci(values, labels, statistic=mean, rng=np.random.default_rng(0))
    assert strat.low == strat.high == 5.0 and flat.low < 5.0 < flat.high


def test_bootstrap_is_reproducible_from_its_generator() -> None:
    x = np.random.default_rng(1).exponential(size=25)
    a = stratified_bootstrap_ci(x, rng=np.random.default_rng(3))
    b = stratified_bootstrap_ci(x, rng=np.random.default_rng(3))
    assert a == b and a.low <= a.point <= a.high


def test_probability_of_improvement() -> None:
    x, y = [1.0, 2.0, 3.0], [2.0, 3.0, 4.0]
    assert probability_of_improvement(x, y) == pytest.approx(7 / 9)  # 6 wins, 2 ties
    assert probability_of_improvement(x, y) + probability_of_improvement(y, x) == 1.0
    assert probability_of_improvement([5.0] * 4, [5.0] * 3) == 0.5
    # per-stratum average: stratum a gives 1, stratum b gives 0
    p = probability_of_improvement([1, 1, 9, 9], [2, 2, 3, 3], ["a", "a", "b", "b"],
                                   ["a", "a", "b", "b"])
    assert p == 0.5
    rng = np.random.default_rng(0)
    better, worse = rng.normal(0, 1, 30), rng.normal(1.5, 1, 30)
    ci = probability_of_improvement_ci(better, worse, rng=np.random.default_rng(1))
    assert 0.75 < ci.low <= ci.point <= ci.high <= 1.0
    with pytest.raises(ValueError, match="different strata"):
        probability_of_improvement([1], [2], ["a"], ["b"])


def test_summary_of_runs() -> None:
    runs = [_run([30.0, 2.0] + [1.0] * 6), _run([50.0] + [1.5] * 7), _run([10.0] + [1.0] * 7)]
    s = summarize(runs, method="ql", strata=["M9", "M10", "M9"], reps=500,
                  rng=np.random.default_rng(0))
    assert s.runs == 3 and s.near_optimal_fraction == pytest.approx(2 / 3)
    assert s.median_primitives_to_near_optimal == 330.0  # runs: 300+20+10, never, 110
    assert s.first_ratio_iqm.low <= s.first_ratio_iqm.point <= s.first_ratio_iqm.high
    assert s.success_rate == 1.0
