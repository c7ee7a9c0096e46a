"""What the gold's priors may know: the reproduction's step g, the claims again under the
other reading of the thesis (`TrainConfig.gold_samples`).

Q⁻_G and H⁻_a, the priors of the final goal, can be learned from every state of the
training trajectories (``everywhere``, with the gold out of sight the type-level prior of
"search for the gold", which knows where the gold is only as well as the features tell) or
only from states with the gold in sight (``in_sight``: out of sight the agent then has no
gold prior at all). The thesis's words are read in docs/ALGORITHM.md ("What the gold's
priors know"); the default is `TrainConfig.gold_samples`, and this step measures the
other: it trains a prior set that differs only in that setting (the unsplit variant, all
the methods here need), runs the methods that use the gold's priors (`GOLD_METHODS`) on
exactly the tasks, seeds, episodes and cap of the grid sweep, and judges C1–C5 with them
beside Q(λ)'s runs of that sweep. C6 (split corners) is not rerun.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass
from typing import Any

from tdrl_mj.experiments.metrics import Interval
from tdrl_mj.experiments.repro_report import CLAIM_MARK
from tdrl_mj.experiments.repro_stats import (
    CLAIMS,
    LABELS,
    METHOD_FAMILIES,
    SCORINGS,
    ClaimResult,
    compare,
    evaluate_claim,
    family_claim,
    score_runs,
)
from tdrl_mj.experiments.store import SweepConfig
from tdrl_mj.experiments.training import GOLD_SAMPLES, TrainConfig

GOLD_METHODS: tuple[str, ...] = ("tdrl", "tdrl_no_decomposition", "tdrl_no_shaping",
                                 "tdrl_plus", "tdrl_plus_no_decomposition",
                                 "tdrl_plus_no_shaping")
"""The methods of C1–C5 other than Q(λ). Δ and Δ+ use no Q⁻ and no H⁻_a, but their
achievability histograms are collected with the set's nets, so they are rerun too."""
GOLD_CLAIMS: tuple[str, ...] = ("C1", "C2", "C3", "C4", "C5")


def alternative(default: str = TrainConfig.gold_samples) -> str:
    """The setting the step measures: the one that is not the default."""
    others = [g for g in GOLD_SAMPLES if g != default]
    if len(others) != 1:
        raise ValueError(f"unknown gold_samples default {default!r} (use one of "
                         f"{', '.join(GOLD_SAMPLES)})")
    return others[0]


def gold_dir(setting: str) -> str:
    """``gold/<setting>``, relative to the reproduction's directory."""
    return f"gold/{setting}"


def priors_dir(setting: str) -> str:
    """``priors_gold_<setting>``: the other prior set, beside ``priors``."""
    return f"priors_gold_{setting}"


def gold_config(grid_sweep: SweepConfig, agent_kwargs: Mapping[str, dict[str, Any]]
                ) -> SweepConfig:
    """`GOLD_METHODS` on the grid sweep's tasks, seeds, episodes and cap (paired with it)."""
    return SweepConfig(methods=GOLD_METHODS, families=grid_sweep.families,
                       runs=grid_sweep.runs, episodes=grid_sweep.episodes, backend="grid",
                       max_primitives=grid_sweep.max_primitives, seed=grid_sweep.seed,
                       size=grid_sweep.size,
                       agent_kwargs={m: dict(agent_kwargs[m]) for m in GOLD_METHODS})


@dataclass(frozen=True)
class GoldRow:
    """One method under one setting: its ratios to Q(λ) and how often it converged."""

    setting: str
    method: str
    runs: int
    first: Interval
    total: Interval
    total_t: Interval
    near_runs: int
    near_t_runs: int


@dataclass(frozen=True)
class GoldResult:
    default: str
    other: str
    rows: tuple[GoldRow, ...]
    claims: dict[str, dict[str, dict[str, ClaimResult]]]
    """setting → "<family> · <scoring>" → claim id → result."""


def gold_rows(setting: str, records: Mapping[str, Sequence[Mapping[str, Any]]], *,
              seed: int = 0) -> list[GoldRow]:
    scores = score_runs(records)
    if "ql" not in scores:
        return []
    rows = []
    for method in GOLD_METHODS:
        mine = scores.get(method)
        if not mine:
            continue
        ratio = {m: compare(scores, method, "ql", m, seed=seed) for m in
                 ("first", "total", "total_t")}
        if any(c is None for c in ratio.values()):
            continue
        rows.append(GoldRow(setting, method, ratio["first"].runs, ratio["first"].ratio,
                            ratio["total"].ratio, ratio["total_t"].ratio,
                            sum(s.near_reached for s in mine),
                            sum(s.near_t_reached for s in mine)))
    return rows


def gold_claims(records: Mapping[str, Sequence[Mapping[str, Any]]], *, seed: int = 0
                ) -> dict[str, dict[str, ClaimResult]]:
    """C1–C5 for both method families under both scorings, on these records."""
    scores = score_runs(records)
    out: dict[str, dict[str, ClaimResult]] = {}
    for family in METHOD_FAMILIES:
        for scoring in SCORINGS:
            out[f"{family} · {scoring}"] = {
                spec.id: evaluate_claim(family_claim(spec, family, scoring), records, scores,
                                        seed=seed)
                for spec in CLAIMS if spec.id in GOLD_CLAIMS}
    return out


def analyse_gold(default_records: Mapping[str, Sequence[Mapping[str, Any]]],
                 other_records: Mapping[str, Sequence[Mapping[str, Any]]], *,
                 default: str = TrainConfig.gold_samples, seed: int = 0) -> GoldResult | None:
    """`default_records`: the grid sweep (Q(λ) and every method); `other_records`: this
    step's runs of `GOLD_METHODS`. None when the step has no records."""
    if not any(other_records.get(m) for m in GOLD_METHODS):
        return None
    other = alternative(default)
    base = {m: list(default_records.get(m, ())) for m in ("ql", *GOLD_METHODS)}
    mixed = {"ql": base["ql"], **{m: list(other_records.get(m, ())) for m in GOLD_METHODS}}
    rows = (*gold_rows(default, base, seed=seed), *gold_rows(other, mixed, seed=seed))
    claims = {default: gold_claims(base, seed=seed), other: gold_claims(mixed, seed=seed)}
    return GoldResult(default, other, rows, claims)


def gold_section(result: GoldResult | None) -> list[str]:
    """REPORT.md's section "What the gold's priors know"."""
    if result is None:
        return []
    d, o = result.default, result.other
    out = ["## What the gold's priors know (C4)", "",
           f"The gold's priors Q⁻_G and H⁻_a trained on `{d}` states (the default, read from "
           "the thesis in docs/ALGORITHM.md) and on "
           f"`{o}` states (`tdrl-mj train-priors --gold-samples {o}`): with `in_sight` the "
           "agent has no gold prior while the gold is out of sight. Every other setting of "
           "the two prior sets is the same. Grid, the sweep's tasks, seeds and episodes; "
           "IQM ratio to Q(λ) of the same runs with a 95 % stratified-bootstrap interval; "
           "C6 is not rerun.", "",
           "| method | gold priors | first ÷ Q(λ) | total ÷ Q(λ) | total (thesis's score) ÷ "
           "Q(λ) | near-optimal runs, executed | near-optimal runs, thesis's score |",
           "|---|---|---|---|---|---|---|"]
    order = {m: i for i, m in enumerate(GOLD_METHODS)}
    for r in sorted(result.rows, key=lambda r: (order[r.method], r.setting != d)):
        out.append(f"| {LABELS.get(r.method, r.method)} | `{r.setting}` | "
                   f"{r.first.format(3)} | {r.total.format(3)} | {r.total_t.format(3)} | "
                   f"{r.near_runs}/{r.runs} | {r.near_t_runs}/{r.runs} |")
    cols = list(next(iter(result.claims.values())))
    out += ["", "Claims under each prior set (same verdict rules as above):", "",
            "| claim | gold priors | " + " | ".join(cols) + " |",
            "|---|---|" + "---|" * len(cols)]
    for claim in GOLD_CLAIMS:
        for setting in (d, o):
            cells = [CLAIM_MARK[result.claims[setting][c][claim].verdict] for c in cols]
            out.append(f"| {claim} | `{setting}` | " + " | ".join(cells) + " |")
    c4 = {s: result.claims[s]["faithful · executed"]["C4"].parts[0] for s in (d, o)}
    out += ["", "C4 (Δ ÷ ∇, primitives executed): " + "; ".join(
        f"`{s}` {c.ratio.format(3)}" for s, c in c4.items()) + "."]
    return out


def gold_json(result: GoldResult | None) -> dict[str, Any]:
    if result is None:
        return {}
    return {"default": result.default, "other": result.other,
            "rows": [asdict(r) for r in result.rows],
            "claims": {s: {k: {c: v.verdict for c, v in d.items()} for k, d in by.items()}
                       for s, by in result.claims.items()}}
