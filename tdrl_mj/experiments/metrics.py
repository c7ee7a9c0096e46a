"""Per-run scores and the aggregate statistics of the comparison (rliable's recipe).

Per run (lower is better for all of them):

- **first-episode ratio**: primitives of episode 1 ÷ the optimum (BFS + grab) — thesis
  Figure 16, "steps to reach the goal the first time";
- **episodes / primitives to near-optimal**: the first window of `window` (5) consecutive
  successful episodes with ratio ≤ `threshold` (1.1) starts at episode k (1-based); the
  episode count is k and the primitive count is the total spent in episodes 1..k, i.e. the
  cost of learning including the first near-optimal episode. `None` (∞ in statistics) when
  the run never gets there within its episodes.

Across runs (Agarwal et al. 2021, "Deep RL at the edge of the statistical precipice"):

- **IQM**, the interquartile mean (`scipy.stats.trim_mean(x, 0.25)`): robust to the long
  right tail of first-episode costs yet uses half of the runs, unlike the median;
- **stratified bootstrap CI**: resample runs with replacement *within* each stratum (the map
  family), keep the strata sizes, take the percentile interval of the statistic;
- **probability of improvement** P(X < Y) with ties counted ½, averaged over strata, with the
  same stratified bootstrap (X and Y resampled independently).

Every random draw comes from a `numpy.random.Generator` the caller seeds.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from tdrl_mj.experiments.runner import RunRecord

NEAR_OPTIMAL_RATIO = 1.1
NEAR_OPTIMAL_WINDOW = 5
DEFAULT_REPS = 2_000
DEFAULT_CONFIDENCE = 0.95

Statistic = Callable[..., np.ndarray]
"""statistic(x, axis=-1): a reduction over the last axis (vectorised over resamples)."""


# --------------------------------------------------------------------------- per run
RunLike = Mapping[str, Any] | RunRecord
"""A `RunRecord` or its JSON dict (both carry the episodes)."""


def _episodes(run: RunLike) -> list[Mapping[str, Any]]:
    """Episode dicts of a `RunRecord` or of its JSON dict."""
    if isinstance(run, Mapping):
        return list(run["episodes"])
    return [e.to_dict() for e in run.episodes]


def first_episode_ratio(run: RunLike) -> float:
    """Primitives of the first episode ÷ the optimal primitive count."""
    return float(_episodes(run)[0]["ratio"])


def near_optimal_index(ratios: Sequence[float], successes: Sequence[bool], *,
                       threshold: float = NEAR_OPTIMAL_RATIO,
                       window: int = NEAR_OPTIMAL_WINDOW) -> int | None:
    """0-based index of the first episode that starts `window` consecutive successful
    episodes with ratio ≤ `threshold`; None if no such window fits in the run."""
    streak = 0
    for i, (ratio, ok) in enumerate(zip(ratios, successes, strict=True)):
        streak = streak + 1 if ok and ratio <= threshold else 0
        if streak == window:
            return i - window + 1
    return None


def episodes_to_near_optimal(run: RunLike, *, threshold: float = NEAR_OPTIMAL_RATIO,
                             window: int = NEAR_OPTIMAL_WINDOW) -> int | None:
    """1-based episode at which the near-optimal streak begins (None: never)."""
    eps = _episodes(run)
    k = near_optimal_index([e["ratio"] for e in eps], [e["success"] for e in eps],
                           threshold=threshold, window=window)
    return None if k is None else k + 1


def primitives_to_near_optimal(run: RunLike, *, threshold: float = NEAR_OPTIMAL_RATIO,
                               window: int = NEAR_OPTIMAL_WINDOW) -> int | None:
    """Primitives spent in episodes 1..k, k = `episodes_to_near_optimal` (None: never)."""
    eps = _episodes(run)
    k = near_optimal_index([e["ratio"] for e in eps], [e["success"] for e in eps],
                           threshold=threshold, window=window)
    return None if k is None else int(sum(e["primitives"] for e in eps[:k + 1]))


def thesis_lengths(run: Any) -> list[int]:
    """The thesis's score of every episode (§4.3.1), in primitives: "the best executed path
    so far" for flat RL, and for TDRL "the DP derived concatenation of the best executed
    paths between subgoals" (the ``dp_path`` its agents log, `SubPaths`). Until a method has
    a path (a capped first episode), the episode's own primitives stand in. Both only fall
    as a run goes on; the thesis notes that the DP "provides some bias towards TDRL"."""
    out: list[int] = []
    best: int | None = None
    for e in _episodes(run):
        log = e.get("log") or {}
        if "dp_path" in log:
            best = log["dp_path"] if log["dp_path"] is not None else best
        elif e["success"] and (best is None or e["primitives"] < best):
            best = int(e["primitives"])
        out.append(int(e["primitives"]) if best is None else int(best))
    return out


def thesis_ratios(run: Any) -> list[float]:
    """`thesis_lengths` ÷ the optimum: the curve the thesis's Figures 14 and 15 plot."""
    eps = _episodes(run)
    return [length / e["optimal"] for length, e in zip(thesis_lengths(run), eps, strict=True)]


@dataclass(frozen=True)
class RunScores:
    """The per-run numbers the summary and the figures aggregate."""

    first_ratio: float
    episodes_to_near_optimal: int | None
    primitives_to_near_optimal: int | None
    success_rate: float
    """Fraction of the run's episodes that reached the gold before the cap."""
    total_primitives: int


def run_scores(run: RunLike, *, threshold: float = NEAR_OPTIMAL_RATIO,
               window: int = NEAR_OPTIMAL_WINDOW) -> RunScores:
    eps = _episodes(run)
    return RunScores(
        first_ratio=first_episode_ratio(run),
        episodes_to_near_optimal=episodes_to_near_optimal(run, threshold=threshold,
                                                          window=window),
        primitives_to_near_optimal=primitives_to_near_optimal(run, threshold=threshold,
                                                              window=window),
        success_rate=sum(bool(e["success"]) for e in eps) / len(eps),
        total_primitives=int(sum(e["primitives"] for e in eps)))


def as_scores(values: Iterable[float | int | None]) -> np.ndarray:
    """Float array with None ("never") as +inf, so order statistics treat it as worst."""
    return np.array([math.inf if v is None else float(v) for v in values], dtype=np.float64)


# --------------------------------------------------------------------------- statistics
def iqm(x: np.ndarray | Sequence[float], axis: int = -1) -> np.ndarray:
    """Interquartile mean: the mean of the middle 50 % (25 % trimmed from each end).

    scipy is imported here, not at the top: every sweep worker imports this module (through
    `sweep`) and never summarises, and `scipy.stats` costs each of them ~1.3 s of a core."""
    from scipy import stats

    return stats.trim_mean(np.asarray(x, dtype=np.float64), 0.25, axis=axis)


def mean(x: np.ndarray | Sequence[float], axis: int = -1) -> np.ndarray:
    return np.mean(np.asarray(x, dtype=np.float64), axis=axis)


@dataclass(frozen=True)
class Interval:
    """A point estimate with its confidence interval."""

    point: float
    low: float
    high: float

    def format(self, digits: int = 2) -> str:
        return f"{self.point:.{digits}f} [{self.low:.{digits}f}, {self.high:.{digits}f}]"


def _strata_groups(values: np.ndarray, strata: Sequence[Any] | None) -> list[np.ndarray]:
    """The values split by stratum (sorted stratum order, so draws are reproducible)."""
    if strata is None:
        return [values]
    labels = np.asarray([str(s) for s in strata])
    if len(labels) != len(values):
        raise ValueError(f"{len(values)} scores but {len(labels)} strata labels")
    return [values[labels == key] for key in sorted(set(labels.tolist()))]


def stratified_resamples(groups: Sequence[np.ndarray], reps: int,
                         rng: np.random.Generator) -> np.ndarray:
    """(reps, N) matrix: each row resamples every group with replacement at its own size."""
    parts = [g[rng.integers(0, len(g), size=(reps, len(g)))] for g in groups]
    return np.concatenate(parts, axis=1)


def stratified_bootstrap_ci(scores: Sequence[float] | np.ndarray,
                            strata: Sequence[Any] | None = None, *,
                            statistic: Statistic = iqm, reps: int = DEFAULT_REPS,
                            confidence: float = DEFAULT_CONFIDENCE,
                            rng: np.random.Generator) -> Interval:
    """Percentile bootstrap CI of `statistic` with runs resampled within each stratum."""
    values = np.asarray(scores, dtype=np.float64)
    if values.size == 0:
        raise ValueError("no scores to bootstrap")
    groups = _strata_groups(values, strata)
    boot = statistic(stratified_resamples(groups, reps, rng), axis=-1)
    alpha = (1.0 - confidence) / 2.0
    low, high = np.percentile(boot, [100 * alpha, 100 * (1 - alpha)])
    return Interval(float(statistic(np.concatenate(groups), axis=-1)), float(low), float(high))


def _poi(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """P(X < Y) + ½ P(X = Y) over all pairs, for (..., n) and (..., m) arrays."""
    a, b = x[..., :, None], y[..., None, :]
    return np.mean((a < b) + 0.5 * (a == b), axis=(-2, -1))


def probability_of_improvement(x: Sequence[float] | np.ndarray, y: Sequence[float] | np.ndarray,
                               strata_x: Sequence[Any] | None = None,
                               strata_y: Sequence[Any] | None = None) -> float:
    """P(X < Y), ties ½ (X improves on Y when it needs fewer steps), averaged over strata."""
    gx, gy = _paired_groups(x, y, strata_x, strata_y)
    return float(np.mean([_poi(a, b) for a, b in zip(gx, gy, strict=True)]))


def probability_of_improvement_ci(x: Sequence[float] | np.ndarray,
                                  y: Sequence[float] | np.ndarray,
                                  strata_x: Sequence[Any] | None = None,
                                  strata_y: Sequence[Any] | None = None, *,
                                  reps: int = DEFAULT_REPS,
                                  confidence: float = DEFAULT_CONFIDENCE,
                                  rng: np.random.Generator) -> Interval:
    """`probability_of_improvement` with a stratified percentile-bootstrap interval."""
    gx, gy = _paired_groups(x, y, strata_x, strata_y)
    per_stratum = []
    for a, b in zip(gx, gy, strict=True):
        ra = a[rng.integers(0, len(a), size=(reps, len(a)))]
        rb = b[rng.integers(0, len(b), size=(reps, len(b)))]
        per_stratum.append(_poi(ra, rb))
    boot = np.mean(per_stratum, axis=0)
    alpha = (1.0 - confidence) / 2.0
    low, high = np.percentile(boot, [100 * alpha, 100 * (1 - alpha)])
    point = float(np.mean([_poi(a, b) for a, b in zip(gx, gy, strict=True)]))
    return Interval(point, float(low), float(high))


def _paired_groups(x: Sequence[float] | np.ndarray, y: Sequence[float] | np.ndarray,
                   strata_x: Sequence[Any] | None, strata_y: Sequence[Any] | None
                   ) -> tuple[list[np.ndarray], list[np.ndarray]]:
    xa, ya = np.asarray(x, dtype=np.float64), np.asarray(y, dtype=np.float64)
    if xa.size == 0 or ya.size == 0:
        raise ValueError("probability of improvement needs scores for both methods")
    if (strata_x is None) != (strata_y is None):
        raise ValueError("give strata for both methods or for neither")
    if strata_x is not None and sorted(set(map(str, strata_x))) != sorted(
            set(map(str, strata_y))):
        raise ValueError("the two methods were run on different strata")
    return _strata_groups(xa, strata_x), _strata_groups(ya, strata_y)


# --------------------------------------------------------------------------- summary
@dataclass(frozen=True)
class MethodSummary:
    """The CLI's one-line summary of a method over its runs."""

    method: str
    runs: int
    first_ratio_iqm: Interval
    median_primitives_to_near_optimal: float
    """+inf when at least half of the runs never became near-optimal."""
    near_optimal_fraction: float
    success_rate: float


def summarize(runs: Sequence[RunLike], *, method: str, strata: Sequence[Any] | None = None,
              reps: int = DEFAULT_REPS, rng: np.random.Generator) -> MethodSummary:
    """IQM first-episode ratio with its stratified CI, median primitives to near-optimal,
    the fraction of runs that got there, and the episode success rate."""
    scores = [run_scores(r) for r in runs]
    first = stratified_bootstrap_ci([s.first_ratio for s in scores], strata, reps=reps,
                                    rng=rng)
    to_near = as_scores(s.primitives_to_near_optimal for s in scores)
    return MethodSummary(method=method, runs=len(scores), first_ratio_iqm=first,
                         median_primitives_to_near_optimal=float(np.median(to_near)),
                         near_optimal_fraction=float(np.mean(np.isfinite(to_near))),
                         success_rate=float(np.mean([s.success_rate for s in scores])))
