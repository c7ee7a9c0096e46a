"""The numbers of the thesis reproduction, computed from the stored run records only.

Everything `tdrl-mj reproduce` reports is a function of the JSON records under
``<out>/sweep/runs`` (and the seeds below), so anyone can recompute it: the report's test
does. Three per-run scores, all in units of the task's optimum (BFS moves + grab), so that
maps of different sizes weigh alike and the paired runs of two methods share the divisor:

- ``first``: primitives of the first episode ÷ optimal (thesis Fig. 16: "until the goal was
  encountered for the first time");
- ``near``: primitives spent until the near-optimal streak begins (5 successive successful
  episodes at ≤ 1.1 × optimal, `metrics.primitives_to_near_optimal`) ÷ optimal. A run that
  never gets there counts as the *whole budget's* primitives (all E episodes) — a lower
  bound on its true cost, which flatters a method that fails to converge. The probability
  of improvement on this score treats "never" as worse than any finite value instead;
- ``total``: primitives over all E episodes ÷ optimal: the area under the Fig. 14 curve,
  the learning cost the mechanism claims (§4.3.1) are read from.

Comparisons are paired (run i of every method shares task and seed): the ratio of the IQMs
IQM(A)/IQM(B) gets a stratified bootstrap interval that resamples run *indices* within each
map family and applies them to both methods; P(A < B) uses `metrics`' stratified bootstrap.
Each comparison draws from its own generator, seeded from (seed, A, B, metric), so a number
does not depend on which other comparisons were computed before it.
"""

from __future__ import annotations

import math
import zlib
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from tdrl_mj.agents.tdrl import DEPARTURES, plus_ablation
from tdrl_mj.experiments.metrics import (
    Interval,
    as_scores,
    iqm,
    near_optimal_index,
    probability_of_improvement_ci,
    stratified_bootstrap_ci,
    stratified_resamples,
    thesis_ratios,
)

FAITHFUL: tuple[str, ...] = ("ql", "tdrl", "tdrl_no_decomposition", "tdrl_no_shaping",
                             "tdrl_split_corners")
"""The thesis's methods (§4.3), in the order the figures and tables list them."""
PLUS_METHODS: tuple[str, ...] = ("tdrl_plus", "tdrl_plus_no_decomposition",
                                 "tdrl_plus_no_shaping", "tdrl_plus_split_corners")
"""`tdrl_plus` (our departures on) and the thesis's three ablations of it."""
METHODS: tuple[str, ...] = FAITHFUL + PLUS_METHODS
LABELS: dict[str, str] = {"ql": "Q(λ) (flat)", "tdrl": "TDRL",
                          "tdrl_no_decomposition": "TDRL without decomposition (∇)",
                          "tdrl_no_shaping": "TDRL without shaping (Δ)",
                          "tdrl_split_corners": "TDRL, split corners",
                          "tdrl_plus": "TDRL+ (our departures)",
                          "tdrl_plus_no_decomposition": "TDRL+ without decomposition (∇+)",
                          "tdrl_plus_no_shaping": "TDRL+ without shaping (Δ+)",
                          "tdrl_plus_split_corners": "TDRL+, split corners",
                          **{plus_ablation(d): f"TDRL+ without {d}" for d in DEPARTURES}}
METRICS: dict[str, str] = {
    "first": "first-episode primitives ÷ optimal",
    "near": "primitives to near-optimal ÷ optimal (never: the budget's total)",
    "total": "primitives over all episodes ÷ optimal",
    "first_t": "thesis's score of the first episode ÷ optimal",
    "near_t": "primitives until the thesis's score is near-optimal ÷ optimal (never: total)",
    "total_t": "area under the thesis's curve (Σ best path so far ÷ optimal)",
}
"""Executed primitives (``first``, ``near``, ``total``) and the thesis's own score (``_t``:
best path so far for flat RL, the DP over the best executed sub-paths for TDRL, §4.3.1)."""
SCORINGS: dict[str, str] = {"executed": "", "thesis": "_t"}
"""The two ways to score a run; a claim is judged under each (metric name + suffix)."""
REPS = 2_000
CONFIDENCE = 0.95
LAST_EPISODES = 10
"""Window at the end of a run for "where does the learning curve settle"."""


# --------------------------------------------------------------------------- per run
@dataclass(frozen=True)
class RunScore:
    """One run's scores (see the module doc) and what the report says about censoring."""

    run_index: int
    family: str
    task_id: str
    first: float
    near: float
    near_reached: bool
    total: float
    episodes_to_near: int | None
    capped_episodes: int
    late_ratio: float
    """Median relative path length over the run's last `LAST_EPISODES` episodes."""
    first_t: float
    """The same three scores under the thesis's score (`metrics.thesis_lengths`): its
    first episode, the primitives executed until its curve is near-optimal, its area."""
    near_t: float
    near_t_reached: bool
    total_t: float
    episodes_to_near_t: int | None
    late_ratio_t: float


def score_run(record: Mapping[str, Any]) -> RunScore:
    """The scores of one stored run record."""
    eps = record["episodes"]
    optimal = float(record["optimal"])
    prims = [int(e["primitives"]) for e in eps]
    k = near_optimal_index([e["ratio"] for e in eps], [bool(e["success"]) for e in eps])
    near_prims = sum(prims) if k is None else sum(prims[:k + 1])
    late = [e["ratio"] for e in eps[-LAST_EPISODES:]]
    curve = thesis_ratios(record)
    found = np.cumsum([bool(e["success"]) for e in eps]) > 0
    kt = near_optimal_index(curve, found.tolist())
    return RunScore(run_index=int(record["run_index"]), family=str(record["task"]["family"]),
                    task_id=str(record["task_id"]), first=prims[0] / optimal,
                    near=near_prims / optimal, near_reached=k is not None,
                    total=sum(prims) / optimal, episodes_to_near=None if k is None else k + 1,
                    capped_episodes=sum(not e["success"] for e in eps),
                    late_ratio=float(np.median(late)), first_t=curve[0],
                    near_t=(sum(prims) if kt is None else sum(prims[:kt + 1])) / optimal,
                    near_t_reached=kt is not None, total_t=float(sum(curve)),
                    episodes_to_near_t=None if kt is None else kt + 1,
                    late_ratio_t=float(np.median(curve[-LAST_EPISODES:])))


def score_runs(records: Mapping[str, Sequence[Mapping[str, Any]]]
               ) -> dict[str, list[RunScore]]:
    """Per method, its runs' scores in run-index order (the order `compare` pairs by);
    methods without records are left out."""
    return {m: [score_run(r) for r in sorted(rs, key=lambda r: r["run_index"])]
            for m, rs in records.items() if rs}


@dataclass(frozen=True)
class Unconverged:
    """How the runs of one method that never became near-optimal (by executed primitives)
    end: what the report's lock-in finding reads."""

    runs: int
    missed: int
    steady: int
    """Of the missed, runs whose last `LAST_EPISODES` episodes all executed the same number
    of primitives: one route, repeated."""
    near_by_thesis: int
    """Of the missed, runs near-optimal under the thesis's score: the DP over their best
    executed sub-paths is near-optimal, so such a route is among what they executed."""
    worst_late: float | None
    """The highest late median among the missed (None when every run converged)."""


def unconverged(records: Sequence[Mapping[str, Any]], scores: Sequence[RunScore]
                ) -> Unconverged:
    """`Unconverged` of one method from its records and their scores (the same order)."""
    missed = [(r, s) for r, s in zip(records, scores, strict=True) if not s.near_reached]
    steady = sum(len({int(e["primitives"]) for e in r["episodes"][-LAST_EPISODES:]}) == 1
                 for r, _ in missed)
    return Unconverged(runs=len(scores), missed=len(missed), steady=steady,
                       near_by_thesis=sum(s.near_t_reached for _, s in missed),
                       worst_late=max((s.late_ratio for _, s in missed), default=None))


FAR_FACTOR = 5.0
"""An episode still far from the optimum costs more than this many times the optimal path:
well above the 1.1 of near-optimal and the 1.75 × at which the runs that lock in end, well
below the first episodes' 20–100 ×, so it separates a search or a long detour from a route
walked with a few extra steps."""


@dataclass(frozen=True)
class LaterEpisodes:
    """Where one method's cost after the first episode lies, summed over a set of runs: in
    the episodes still far from the optimum, or in the routine ones."""

    runs: int
    primitives: int
    far_primitives: int
    """Of `primitives`, those of episodes costing more than `FAR_FACTOR` × optimal."""
    far_episodes: int


def later_episodes(records: Sequence[Mapping[str, Any]], factor: float = FAR_FACTOR
                   ) -> LaterEpisodes:
    """`LaterEpisodes` of `records`: every episode after each run's first."""
    later = [e for r in records for e in r["episodes"][1:]]
    far = [e for e in later if float(e["ratio"]) > factor]
    return LaterEpisodes(runs=len(records), primitives=sum(int(e["primitives"]) for e in later),
                         far_primitives=sum(int(e["primitives"]) for e in far),
                         far_episodes=len(far))


def paired_later_episodes(records_a: Sequence[Mapping[str, Any]],
                          records_b: Sequence[Mapping[str, Any]]
                          ) -> tuple[LaterEpisodes, LaterEpisodes]:
    """`later_episodes` of A and of B over the runs both finished (matched by run index,
    as `compare` pairs them)."""
    index_b = {r["run_index"] for r in records_b}
    common = {r["run_index"] for r in records_a} & index_b
    return (later_episodes([r for r in records_a if r["run_index"] in common]),
            later_episodes([r for r in records_b if r["run_index"] in common]))


def ratio_matrix(records: Sequence[Mapping[str, Any]]) -> np.ndarray:
    """(runs, episodes) relative path lengths; runs of unequal length are cut to the
    shortest (a sweep in progress never has them: all runs share E)."""
    return curve_matrix(records)


def curve_matrix(records: Sequence[Mapping[str, Any]], *, thesis: bool = False) -> np.ndarray:
    """(runs, episodes) relative path lengths, or with `thesis` the thesis's score
    (`metrics.thesis_ratios`); cut to the shortest run."""
    if not records:
        return np.zeros((0, 0))
    n = min(len(r["episodes"]) for r in records)
    rows = [thesis_ratios(r)[:n] if thesis else [e["ratio"] for e in r["episodes"][:n]]
            for r in records]
    return np.array(rows, dtype=float)


# --------------------------------------------------------------------------- comparisons
@dataclass(frozen=True)
class Comparison:
    """Method A against method B on one score, over their paired runs."""

    a: str
    b: str
    metric: str
    runs: int
    iqm_a: float
    iqm_b: float
    ratio: Interval
    """IQM(A) / IQM(B) with its paired stratified-bootstrap interval (< 1: A is cheaper)."""
    poi: Interval
    """P(A < B), ties ½: the chance that A's run costs less than B's."""


def comparison_rng(seed: int, a: str, b: str, metric: str) -> np.random.Generator:
    """The generator of one comparison's bootstrap (documented so it can be recomputed)."""
    return np.random.default_rng([seed, zlib.crc32(f"{a}|{b}|{metric}".encode())])


def metric_values(scores: Sequence[RunScore], metric: str, *, for_poi: bool = False
                  ) -> np.ndarray:
    """The score column; for P(A < B) on `near`, runs that never got there are +inf."""
    if metric == "near" and for_poi:
        return as_scores(s.near if s.near_reached else None for s in scores)
    if metric == "near_t" and for_poi:
        return as_scores(s.near_t if s.near_t_reached else None for s in scores)
    return np.array([getattr(s, metric) for s in scores], dtype=float)


def paired_ratio_ci(x: np.ndarray, y: np.ndarray, strata: Sequence[str], *,
                    rng: np.random.Generator, reps: int = REPS,
                    confidence: float = CONFIDENCE) -> Interval:
    """IQM(x)/IQM(y) for paired runs; run indices resampled within strata, used for both."""
    labels = np.asarray(strata)
    groups = [np.flatnonzero(labels == key) for key in sorted(set(labels.tolist()))]
    idx = stratified_resamples(groups, reps, rng)
    boot = iqm(x[idx], axis=-1) / iqm(y[idx], axis=-1)
    alpha = (1.0 - confidence) / 2.0
    low, high = np.percentile(boot, [100 * alpha, 100 * (1 - alpha)])
    return Interval(float(iqm(x) / iqm(y)), float(low), float(high))


def paired(scores_a: Sequence[RunScore], scores_b: Sequence[RunScore]
           ) -> tuple[list[RunScore], list[RunScore]]:
    """The runs both methods finished, matched by run index."""
    by_b = {s.run_index: s for s in scores_b}
    common = [s for s in scores_a if s.run_index in by_b]
    return common, [by_b[s.run_index] for s in common]


def compare(scores: Mapping[str, Sequence[RunScore]], a: str, b: str, metric: str, *,
            seed: int = 0, reps: int = REPS) -> Comparison | None:
    """A against B on `metric`; None when they share no finished run."""
    sa, sb = paired(scores.get(a, ()), scores.get(b, ()))
    if not sa:
        return None
    rng = comparison_rng(seed, a, b, metric)
    strata = [s.family for s in sa]
    x, y = metric_values(sa, metric), metric_values(sb, metric)
    ratio = paired_ratio_ci(x, y, strata, rng=rng, reps=reps)
    poi = probability_of_improvement_ci(metric_values(sa, metric, for_poi=True),
                                        metric_values(sb, metric, for_poi=True), strata,
                                        strata, reps=reps, rng=rng)
    return Comparison(a, b, metric, len(sa), float(iqm(x)), float(iqm(y)), ratio, poi)


# --------------------------------------------------------------------------- claims
VERDICT_ORDER = ("held", "weaker", "not shown", "did not hold", "reversed")
VERDICT_TEXT = {
    "held": "held",
    "weaker": "A is cheaper, but by less than the target factor",
    "not shown": "A is cheaper on this sample, but the interval includes no difference",
    "did not hold": "A is not cheaper",
    "reversed": "A costs more (the interval excludes no difference)",
}


@dataclass(frozen=True)
class ClaimSpec:
    """A thesis claim as paired comparisons "A cheaper than B on metric" (all must hold)."""

    id: str
    text: str
    """The thesis's own words."""
    source: str
    parts: tuple[tuple[str, str, str], ...]
    bar: float | None = None
    """Our own stricter bar on the ratio (the thesis gives no factor): met when the whole
    interval lies below it. Shown beside the verdict, never part of it."""


CLAIMS: tuple[ClaimSpec, ...] = (
    ClaimSpec("C1", "\"the number of steps to achieve the task for the first time\" is "
              "\"significantly lower\" with TDRL than with Q-learning", "§4.3.1, Figs. 14, 16",
              (("tdrl", "ql", "first"),), 0.5),
    ClaimSpec("C2", "\"the number of steps needed to learn a close to optimal policy\" is "
              "\"significantly lower\" with TDRL", "§4.3.1, Fig. 14",
              (("tdrl", "ql", "near"),), 0.5),
    ClaimSpec("C3", "\"the benefit of each of the individual techniques\": shaping alone (∇) "
              "and decomposition alone (Δ) each beat Q-learning", "§4.3.1, Figs. 14, 15",
              (("tdrl_no_decomposition", "ql", "total"), ("tdrl_no_shaping", "ql", "total"))),
    ClaimSpec("C4", "\"task decomposition exhibits a stronger performance increase than "
              "exploration shaping\" (Δ beats ∇)", "§4.3.1, Fig. 14",
              (("tdrl_no_shaping", "tdrl_no_decomposition", "total"),)),
    ClaimSpec("C5", "\"the synergy of the two techniques, achieving significantly better "
              "performance when used together than when only one of the two mechanisms is "
              "used\"", "§4.3.1, Fig. 15",
              (("tdrl", "tdrl_no_decomposition", "total"), ("tdrl", "tdrl_no_shaping", "total"))),
    ClaimSpec("C6", "splitting corners into convex and concave \"leads to a slight performance "
              "improvement and lower STD\"", "§4.3.2, Fig. 17",
              (("tdrl_split_corners", "tdrl", "total"), ("tdrl_split_corners", "tdrl", "std"))),
)
METHOD_FAMILIES: dict[str, dict[str, str]] = {
    "faithful": {},
    "plus": {"tdrl": "tdrl_plus", "tdrl_no_decomposition": "tdrl_plus_no_decomposition",
             "tdrl_no_shaping": "tdrl_plus_no_shaping",
             "tdrl_split_corners": "tdrl_plus_split_corners"},
}
"""The claims are judged for the thesis's methods and again with `tdrl_plus` in the place
of `tdrl` (and its ablations in the place of theirs); Q(λ) is the same baseline for both."""


def family_claim(spec: ClaimSpec, family: str, scoring: str) -> ClaimSpec:
    """`spec` for a method family (`METHOD_FAMILIES`) under a scoring (`SCORINGS`)."""
    rename, suffix = METHOD_FAMILIES[family], SCORINGS[scoring]
    parts = tuple((rename.get(a, a), rename.get(b, b), m + suffix) for a, b, m in spec.parts)
    return replace(spec, parts=parts)


@dataclass(frozen=True)
class ClaimResult:
    spec: ClaimSpec
    parts: tuple[Comparison, ...]
    part_verdicts: tuple[str, ...]
    verdict: str
    """One of `VERDICT_ORDER`, the worst of the parts; 'no data' without paired runs."""
    bar_met: bool | None = None
    """Every part's interval below `spec.bar` (None: the claim has no bar of ours)."""


def ratio_verdict(ratio: Interval) -> str:
    """Classify a ratio interval IQM(A)/IQM(B) (see `VERDICT_TEXT`): "significantly lower"
    when the whole interval lies below 1."""
    if ratio.high < 1.0:
        return "held"
    if ratio.point < 1.0:
        return "not shown"
    return "reversed" if ratio.low > 1.0 else "did not hold"


def poi_verdict(poi: Interval) -> str:
    """Classify a P(A < B) interval against ½ (no difference)."""
    if poi.low > 0.5:
        return "held"
    if poi.point > 0.5:
        return "not shown"
    return "reversed" if poi.high < 0.5 else "did not hold"


def part_verdict(comp: Comparison) -> str:
    """The verdict of one comparison: the ratio's, and on the censored near-optimal scores
    the worse of it and P(A < B)'s — there the ratio alone would credit a method that never
    converges with its budget's total, while P(A < B) ranks "never" last."""
    verdict = ratio_verdict(comp.ratio)
    if not comp.metric.startswith("near"):
        return verdict
    return max(verdict, poi_verdict(comp.poi), key=VERDICT_ORDER.index)


def evaluate_claim(spec: ClaimSpec, records: Mapping[str, Sequence[Mapping[str, Any]]],
                   scores: Mapping[str, Sequence[RunScore]], *, seed: int = 0,
                   reps: int = REPS,
                   computed: dict[tuple[str, str, str], Comparison | None] | None = None
                   ) -> ClaimResult:
    """The claim's verdict from its parts; `computed` caches comparisons (the bootstrap of
    each (a, b, metric) is seeded by that key, so a cached one is the same one)."""
    computed = {} if computed is None else computed
    comps = []
    for a, b, m in spec.parts:
        if (a, b, m) not in computed:
            computed[a, b, m] = (compare_std(records, scores, a, b, m, seed=seed, reps=reps)
                                 if m.startswith("std") else
                                 compare(scores, a, b, m, seed=seed, reps=reps))
        comps.append(computed[a, b, m])
    if any(c is None for c in comps):
        return ClaimResult(spec, (), (), "no data")
    found = tuple(c for c in comps if c is not None)
    verdicts = tuple(part_verdict(c) for c in found)
    worst = max(verdicts, key=VERDICT_ORDER.index)
    bar = None if spec.bar is None else all(c.ratio.high < spec.bar for c in found)
    return ClaimResult(spec, found, verdicts, worst, bar)


def compare_std(records: Mapping[str, Sequence[Mapping[str, Any]]],
                scores: Mapping[str, Sequence[RunScore]], a: str, b: str, metric: str, *,
                seed: int = 0, reps: int = REPS, confidence: float = CONFIDENCE
                ) -> Comparison | None:
    """A against B on the across-run STD of the learning curve (Fig. 17's band), averaged
    over episodes: ``std`` on relative path lengths, ``std_t`` on the thesis's score. The
    paired run indices are resampled within strata for both methods; `poi` is the share of
    resamples in which A's band is narrower."""
    sa, sb = paired(scores.get(a, ()), scores.get(b, ()))
    if len(sa) < 2:
        return None
    by_a = {int(r["run_index"]): r for r in records[a]}
    by_b = {int(r["run_index"]): r for r in records[b]}
    thesis = metric.endswith("_t")
    ma = curve_matrix([by_a[s.run_index] for s in sa], thesis=thesis)
    mb = curve_matrix([by_b[s.run_index] for s in sb], thesis=thesis)
    labels = np.asarray([s.family for s in sa])
    groups = [np.flatnonzero(labels == key) for key in sorted(set(labels.tolist()))]
    idx = stratified_resamples(groups, reps, comparison_rng(seed, a, b, metric))
    band_a = ma[idx].std(axis=1).mean(axis=-1)
    band_b = mb[idx].std(axis=1).mean(axis=-1)
    boot = band_a / band_b
    alpha = (1.0 - confidence) / 2.0
    low, high = np.percentile(boot, [100 * alpha, 100 * (1 - alpha)])
    point_a, point_b = float(ma.std(axis=0).mean()), float(mb.std(axis=0).mean())
    share = float(np.mean(band_a < band_b))
    return Comparison(a, b, metric, len(sa), point_a, point_b,
                      Interval(point_a / point_b, float(low), float(high)),
                      Interval(share, share, share))


# --------------------------------------------------------------------------- per method
@dataclass(frozen=True)
class MethodStats:
    """What the report's per-method table and its generated observations need."""

    method: str
    runs: int
    first_iqm: Interval
    first_median: float
    first_max: float
    total_iqm: Interval
    near_fraction: float
    median_episodes_to_near: float | None
    """Over the runs that got there; None when none did."""
    late_median: float
    capped_episodes: int
    capped_runs: int
    capped_tasks: tuple[str, ...]
    """Task ids of the runs with a capped episode (where the method got stuck)."""
    episodes: int
    mean_std: float
    """Across-run STD of the relative path length, averaged over episodes (Fig. 17's band)."""
    near_fraction_t: float = math.nan
    """Fraction of runs near-optimal under the thesis's score (`metrics.thesis_lengths`)."""
    late_median_t: float = math.nan
    """Median over runs of the thesis's score over the last `LAST_EPISODES` episodes."""


def method_stats(method: str, records: Sequence[Mapping[str, Any]],
                 scores: Sequence[RunScore], *, seed: int = 0, reps: int = REPS
                 ) -> MethodStats:
    strata = [s.family for s in scores]
    rng = comparison_rng(seed, method, method, "summary")
    first = np.array([s.first for s in scores])
    reached = [s.episodes_to_near for s in scores if s.episodes_to_near is not None]
    mat = ratio_matrix(records)
    return MethodStats(
        method=method, runs=len(scores),
        first_iqm=stratified_bootstrap_ci(first, strata, reps=reps, rng=rng),
        first_median=float(np.median(first)), first_max=float(first.max()),
        total_iqm=stratified_bootstrap_ci([s.total for s in scores], strata, reps=reps,
                                          rng=rng),
        near_fraction=float(np.mean([s.near_reached for s in scores])),
        median_episodes_to_near=float(np.median(reached)) if reached else None,
        late_median=float(np.median([s.late_ratio for s in scores])),
        capped_episodes=sum(s.capped_episodes for s in scores),
        capped_runs=sum(s.capped_episodes > 0 for s in scores),
        capped_tasks=tuple(s.task_id for s in scores if s.capped_episodes),
        episodes=mat.shape[1],
        mean_std=float(np.mean(mat.std(axis=0))) if mat.size else math.nan,
        near_fraction_t=float(np.mean([s.near_t_reached for s in scores])),
        late_median_t=float(np.median([s.late_ratio_t for s in scores])))


# --------------------------------------------------------------------------- everything
DEPARTURE_METRICS: tuple[str, ...] = ("first", "near", "total", "total_t")
"""The scores on which "what each departure buys" compares `tdrl_plus` with itself less one
departure."""


@dataclass
class Analysis:
    """All numbers of one reproduction, from its records."""

    records: dict[str, list[dict[str, Any]]]
    scores: dict[str, list[RunScore]]
    stats: dict[str, MethodStats]
    claims: dict[tuple[str, str], list[ClaimResult]]
    """(family, scoring) → C1–C6 (`METHOD_FAMILIES`, `SCORINGS`)."""
    supporting: list[Comparison] = field(default_factory=list)
    """Every claim pair on every metric (the report's detail table)."""
    departures: list[Comparison] = field(default_factory=list)
    """`tdrl_plus` against `tdrl_plus_without_<d>` for every departure d with records: a
    ratio below 1 is what d buys."""


def analyse(records: Mapping[str, Sequence[Mapping[str, Any]]], *, seed: int = 0,
            reps: int = REPS, departures: Sequence[str] = ()) -> Analysis:
    """Scores, per-method statistics, claims under both scorings for both families, the
    supporting comparisons, and (for the `departures` given) what each departure buys."""
    ablations = {d: plus_ablation(d) for d in departures}
    wanted = (*METHODS, *ablations.values())
    recs = {m: sorted(records.get(m, []), key=lambda r: r["run_index"]) for m in wanted
            if records.get(m)}
    scores = score_runs(recs)
    stats = {m: method_stats(m, recs[m], scores[m], seed=seed, reps=reps) for m in recs}
    computed: dict[tuple[str, str, str], Comparison | None] = {}
    claims = {(family, scoring): [evaluate_claim(family_claim(c, family, scoring), recs,
                                                 scores, seed=seed, reps=reps,
                                                 computed=computed) for c in CLAIMS]
              for family in METHOD_FAMILIES for scoring in SCORINGS}
    pairs = list(dict.fromkeys((a, b) for c in CLAIMS for f in METHOD_FAMILIES
                               for a, b, _ in family_claim(c, f, "executed").parts))
    for a, b in pairs:
        for m in METRICS:
            if (a, b, m) not in computed:
                computed[a, b, m] = compare(scores, a, b, m, seed=seed, reps=reps)
    supporting = [comp for comp in computed.values() if comp is not None]
    bought = [compare(scores, "tdrl_plus", ablation, m, seed=seed, reps=reps)
              for ablation in ablations.values() for m in DEPARTURE_METRICS]
    return Analysis(recs, scores, stats, claims, supporting,
                    [c for c in bought if c is not None])


def curve_bands(records: Sequence[Mapping[str, Any]], *, thesis: bool = False
                ) -> dict[str, np.ndarray]:
    """Per-episode mean, STD, median and quartiles of the relative path length (or with
    `thesis` of the thesis's score)."""
    mat = curve_matrix(records, thesis=thesis)
    q25, med, q75 = np.percentile(mat, [25, 50, 75], axis=0)
    return {"episode": np.arange(1, mat.shape[1] + 1), "mean": mat.mean(axis=0),
            "std": mat.std(axis=0), "median": med, "q25": q25, "q75": q75}


# --------------------------------------------------------------------------- mechanisms
EARLY_EPISODES = (2, 5)
"""Episodes (1-based, inclusive) right after the first success, where decomposition and
shaping part ways; the mechanism table shows their mean cost."""


@dataclass(frozen=True)
class PursuitStats:
    """How a method spends its primitives, from the records (the TDRL agents log, per
    episode, their decision count and the primitives spent pursuing the final goal)."""

    method: str
    early_ratio: float
    """Mean over runs and `EARLY_EPISODES` of the relative path length."""
    goal_share_first: float | None = None
    """Fraction of the first episodes' primitives spent pursuing the final goal itself
    (None: no pursuit logs, as for flat Q(λ))."""
    goal_share_later: float | None = None
    """The same over episodes 2..E."""
    per_pursuit_first: float | None = None
    """Median over runs of first-episode primitives ÷ decisions: the cost of one pursuit."""
    late_decisions: float | None = None
    """Median over runs and the last `LAST_EPISODES` episodes of subgoal decisions per
    episode (1 = the goal pursued straight from the start)."""
    final_conf: float | None = None
    """Median over runs of Conf after the last episode."""


def pursuit_stats(method: str, records: Sequence[Mapping[str, Any]]) -> PursuitStats:
    lo, hi = EARLY_EPISODES
    early = ratio_matrix(records)[:, lo - 1:hi]
    early_ratio = float(early.mean()) if early.size else math.nan
    if not records or "goal_primitives" not in (records[0]["episodes"][0].get("log") or {}):
        return PursuitStats(method, early_ratio)
    goal, spent = [0, 0], [0, 0]          # [first episode, later episodes]
    for run in records:
        for k, episode in enumerate(run["episodes"]):
            goal[k > 0] += episode["log"]["goal_primitives"]
            spent[k > 0] += episode["primitives"]
    per_pursuit = [r["episodes"][0]["primitives"] / max(1, r["episodes"][0]["log"]["decisions"])
                   for r in records]
    late = [e["log"]["decisions"] for r in records for e in r["episodes"][-LAST_EPISODES:]
            if "decisions" in e["log"]]
    confs = [r["episodes"][-1]["log"]["conf"] for r in records
             if "conf" in r["episodes"][-1]["log"]]
    return PursuitStats(method, early_ratio,
                        goal[0] / spent[0] if spent[0] else None,
                        goal[1] / spent[1] if spent[1] else None,
                        float(np.median(per_pursuit)),
                        float(np.median(late)) if late else None,
                        float(np.median(confs)) if confs else None)
