"""REPORT.md, table2.md and claims.json of the reproduction, written from an `Analysis`.

Nothing here types a number in: every value is formatted from `repro_stats` results (which
come from the run records) or from the provenance the pipeline passes in (command, config,
commit, wall times of this invocation). Verdicts follow fixed rules (`repro_stats.
part_verdict`), and the section on what did not hold is assembled from conditions on the
data — each sentence there exists because a number crossed a stated threshold.
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from tdrl_mj.agents.tdrl.priors import Priors
from tdrl_mj.experiments.metrics import NEAR_OPTIMAL_RATIO, NEAR_OPTIMAL_WINDOW
from tdrl_mj.experiments.repro_figures import FIGURES
from tdrl_mj.experiments.repro_maps import IN_WORLD_STARTS, Table2Eval, Table2Report
from tdrl_mj.experiments.repro_stats import (
    CLAIMS,
    EARLY_EPISODES,
    FAR_FACTOR,
    LABELS,
    LAST_EPISODES,
    METHOD_FAMILIES,
    METRICS,
    SCORINGS,
    VERDICT_TEXT,
    Analysis,
    ClaimResult,
    Comparison,
    MethodStats,
    PursuitStats,
    Unconverged,
    paired_later_episodes,
    part_verdict,
    poi_verdict,
    pursuit_stats,
    ratio_verdict,
    unconverged,
)
from tdrl_mj.experiments.training import fit_rows
from tdrl_mj.world.layout import Cell, Layout

CLAIM_MARK = {"held": "✔ held", "weaker": "◐ partly", "not shown": "✘ not shown",
              "did not hold": "✘ did not hold", "reversed": "✘ reversed", "no data": "– no data"}


@dataclass
class Provenance:
    """What the report says about how it was made (all passed in by the pipeline)."""

    command: str
    profile: str
    git_commit: str | None
    git_dirty: bool | None
    sweep_manifest: dict[str, Any]
    priors: dict[str, Any]
    maps_config: dict[str, Any]
    timings: dict[str, float]
    step_notes: dict[str, str] = field(default_factory=dict)
    episodes_note: str = ""
    history: list[dict[str, Any]] = field(default_factory=list)
    """Earlier invocations on this directory (from timing.json): the one that computed the
    records is usually not this one, which may only have redrawn the outputs."""
    lock: str | None = None
    """Short sha256 of `requirements.lock`, the exact package versions (None: no lock)."""
    table1: dict[str, Any] = field(default_factory=dict)
    """The Table 1 world sweep's config."""
    sweep_dir: str = "sweep"
    """The directory of the sweep with every method (`sweep_manifest`'s)."""
    physics_manifest: dict[str, Any] | None = None
    """Under a physics invocation, the manifest of the physics sweep (in `sweep/`)."""
    physics: dict[str, Any] = field(default_factory=dict)
    """... and its config."""


def fmt(x: float, digits: int = 3) -> str:
    return f"{x:.{digits}f}"


# --------------------------------------------------------------------------- claims
def comparison_row(claim_id: str, comp: Comparison, verdict: str) -> str:
    return (f"| {claim_id} | {LABELS[comp.a]} vs {LABELS[comp.b]} | {comp.metric} | "
            f"{comp.runs} | {fmt(comp.iqm_a, 2)} | {fmt(comp.iqm_b, 2)} | "
            f"{comp.ratio.format(3)} | "
            f"{poi_text(comp)} | {CLAIM_MARK[verdict]} |")


def poi_text(comp: Comparison) -> str:
    """P(A < B) with its interval; on an STD score the share of bootstrap resamples in
    which A's band is narrower, which is one number (no interval of its own)."""
    if comp.metric.startswith("std"):
        return f"{comp.poi.point:.3f} (share of resamples)"
    return comp.poi.format(3)


COMPARISON_HEAD = ("| claim | A vs B | score | paired runs | IQM A | IQM B | IQM A ÷ IQM B "
                   "[95 % CI] | P(A < B) [95 % CI] | verdict |\n"
                   "|---|---|---|---|---|---|---|---|---|")


FAMILY_TEXT = {"faithful": "the thesis's methods (TDRL and its ablations)",
               "plus": "TDRL+ (our departures) and its ablations"}
SCORING_TEXT = {"executed": "primitives executed",
                "thesis": "the thesis's score (best path so far; DP over sub-paths for TDRL)"}


def _bar(result: ClaimResult) -> str:
    if result.bar_met is None:
        return ""
    return f" (our ≤ {result.spec.bar:g} bar: {'met' if result.bar_met else 'not met'})"


def claims_section(analysis: Analysis, p: Provenance | None = None) -> list[str]:
    backend = (p.sweep_manifest.get("config", {}).get("backend") if p is not None else None)
    where = ([f"Judged on `{p.sweep_dir}/`, every method on the **{backend}** backend"
              + (" (the exact model the physics agrees with, cell for cell; the physics "
                 "sweep of Q(λ), TDRL and TDRL+ follows in \"On the physics\")."
                 if p.physics else ".")] if p is not None else [])
    out = ["## Thesis claims (§4.3)", "", *where, "",
           "Each claim is judged for " + " and for ".join(FAMILY_TEXT.values()) + ", and "
           "under two scorings of a run: the **primitives it executed**, and **the thesis's "
           "score** (§4.3.1: \"The optimal path in the case of RL is the best executed path "
           "so far, and in the case of TDRL it is the optimal path as the DP derived "
           "concatenation of the best executed paths between subgoals\" — which, the thesis "
           "notes, \"provides some bias towards TDRL\").", "",
           "Scores (per run, ÷ the task's optimum; lower is better): "
           + "; ".join(f"**{k}** = {v}" for k, v in METRICS.items()) + ".",
           "A comparison *A vs B* is paired by run index (same task and seed). The ratio is "
           "IQM(A) ÷ IQM(B) with a 95 % stratified-bootstrap interval (strata = map family, "
           "run indices resampled jointly for both methods); P(A < B) is the probability "
           "of improvement (ties ½) with its stratified-bootstrap interval — on *near* it "
           "counts a run that never became near-optimal as worse than any that did. "
           "Verdict rules (\"significantly lower\" read as a 95 % interval below 1): "
           "**held** = interval entirely below 1; **not shown** = ratio < 1, interval "
           "includes 1; **did not hold** = ratio ≥ 1; **reversed** = interval entirely above "
           "1. A claim with several parts holds only if every part does. On *near* the same "
           "rules are applied to P(A < B) against ½ as well and the worse reading counts. "
           "The thesis gives no factor for C1 and C2; **our own bar** of ≤ ½ (the whole "
           "interval below ½) is shown beside their verdicts and is not part of them. C3–C6 "
           "compare learning curves (Figs. 14, 15, 17) and are judged on *total*, the area "
           "under the curve; C6's \"lower STD\" compares the across-run STD of the curve, "
           "averaged over episodes, and its P(A < B) is the share of bootstrap resamples in "
           "which A's band is narrower (one number, no interval).", "",
           "| claim | thesis | source | " + " | ".join(
               f"{f} · {sc}" for f in METHOD_FAMILIES for sc in SCORINGS) + " |",
           "|---|---|---|" + "---|" * (len(METHOD_FAMILIES) * len(SCORINGS))]
    for k, spec in enumerate(CLAIMS):
        cells = [CLAIM_MARK[r.verdict] + _bar(r)
                 for r in (analysis.claims[f, sc][k] for f in METHOD_FAMILIES for sc in SCORINGS)]
        out.append(f"| {spec.id} | {spec.text} | {spec.source} | {' | '.join(cells)} |")
    for family in METHOD_FAMILIES:
        for scoring in SCORINGS:
            out += ["", f"### {FAMILY_TEXT[family]}, scored by {SCORING_TEXT[scoring]}", "",
                    COMPARISON_HEAD]
            for result in analysis.claims[family, scoring]:
                for comp, verdict in zip(result.parts, result.part_verdicts, strict=True):
                    out.append(comparison_row(result.spec.id, comp, verdict))
    return out


def departures_section(analysis: Analysis) -> list[str]:
    if not analysis.departures:
        return []
    out = ["## What each departure buys", "",
           "TDRL+ against TDRL+ less one departure (paired runs): a ratio below 1 is what the "
           "departure buys on that score, here on the held-out families. The departures and "
           "the measurements that chose them (training families only) are in "
           "`docs/ALGORITHM.md`; `python scripts/departures.py` measures all of them again "
           "there, the same way (`docs/departures.md`).", "", COMPARISON_HEAD]
    out += [comparison_row("–", c, part_verdict(c)) for c in analysis.departures]
    return out


def supporting_section(analysis: Analysis) -> list[str]:
    out = ["## Every claim pair on every score", "",
           "The same comparisons on all six scores.", "", COMPARISON_HEAD]
    for comp in analysis.supporting:
        out.append(comparison_row("–", comp, part_verdict(comp)))
    return out


def method_section(analysis: Analysis, title: str = "## Per method") -> list[str]:
    out = [title, "",
           f"Late = median over runs of each run's median relative path length in its last "
           f"{LAST_EPISODES} episodes. Near-optimal = {NEAR_OPTIMAL_WINDOW} successive "
           f"successful episodes at ≤ {NEAR_OPTIMAL_RATIO:g} × optimal. Capped = episodes "
           "that hit the per-episode primitive cap without reaching the gold.", "",
           "The last two columns score by the thesis's score instead (best path so far; the "
           "DP over the best executed sub-paths for the TDRL methods).", "",
           "| method | runs | first: IQM [95 % CI] | first: median | first: max | "
           "near-optimal runs | median episode reached | late | total: IQM [95 % CI] | "
           "capped episodes (runs) | across-run STD (mean over episodes) | "
           "thesis's score: near-optimal runs | thesis's score: late |",
           "|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for s in analysis.stats.values():
        reached = "–" if s.median_episodes_to_near is None else fmt(s.median_episodes_to_near,
                                                                     1)
        out.append(f"| {LABELS[s.method]} | {s.runs} | "
                   f"{s.first_iqm.format(2)} | "
                   f"{fmt(s.first_median, 2)} | {fmt(s.first_max, 2)} | "
                   f"{round(100 * s.near_fraction)} % | {reached} | {fmt(s.late_median, 2)} | "
                   f"{s.total_iqm.format(1)} | "
                   f"{s.capped_episodes} ({s.capped_runs}) | {fmt(s.mean_std, 2)} | "
                   f"{round(100 * s.near_fraction_t)} % | {fmt(s.late_median_t, 2)} |")
    return out


# --------------------------------------------------------------------------- what failed
def observations(result: ClaimResult, analysis: Analysis) -> list[str]:
    """Sentences about a claim that did not fully hold, each triggered by a data condition."""
    lines = []
    for comp, verdict in zip(result.parts, result.part_verdicts, strict=True):
        if verdict == "held":
            continue
        a, b = analysis.stats[comp.a], analysis.stats[comp.b]
        lines.append(f"- **{LABELS[comp.a]} vs {LABELS[comp.b]}, score *{comp.metric}***: "
                     f"IQM {fmt(comp.iqm_a, 2)} vs {fmt(comp.iqm_b, 2)}, ratio "
                     f"{comp.ratio.format(3)}, P(A < B) "
                     f"{poi_text(comp)} — "
                     f"{_reading(comp, verdict)}.")
        lines += [f"  - {_curve_facts(s, thesis=comp.metric.endswith('_t'))}" for s in (a, b)]
        lines += [f"  - {text}" for text in _conditions(comp, verdict, a, b, analysis)]
    return lines


def _reading(comp: Comparison, verdict: str) -> str:
    """The verdict in words; on *near* also what each of the two readings says."""
    text = f"{CLAIM_MARK[verdict]}: {VERDICT_TEXT[verdict]}"
    if not comp.metric.startswith("near"):
        return text
    return (f"{text} (by the ratio: {ratio_verdict(comp.ratio)}; by P(A < B) "
            f"against ½: {poi_verdict(comp.poi)}; the worse counts)")


def _plural(n: int, word: str) -> str:
    return f"{n} {word}{'' if n == 1 else 's'}"


def _curve_facts(s: MethodStats, *, thesis: bool = False) -> str:
    """A method's curve in one sentence, by executed primitives and, for a comparison on
    the thesis's score, by that score too."""
    reached = ("" if s.median_episodes_to_near is None
               else f" (median episode {fmt(s.median_episodes_to_near, 1)})")
    by_thesis = (f" Under the thesis's score: near-optimal in {round(100 * s.near_fraction_t)} "
                 f"% of runs, late median {fmt(s.late_median_t, 2)} × optimal." if thesis else "")
    return (f"{LABELS[s.method]}: first episode IQM {fmt(s.first_iqm.point, 2)} × optimal; "
            f"near-optimal in {round(100 * s.near_fraction)} % of {s.runs} runs{reached}; "
            f"late median {fmt(s.late_median, 2)} × optimal over the last "
            f"{min(LAST_EPISODES, s.episodes)} of {s.episodes} episodes; "
            + (f"{_plural(s.capped_episodes, 'episode')} capped, in "
               f"{_plural(s.capped_runs, 'run')}." if s.capped_episodes
               else "no episode capped.") + by_thesis)


def _find(analysis: Analysis, a: str, b: str, metric: str) -> Comparison | None:
    return next((c for c in analysis.supporting if (c.a, c.b, c.metric) == (a, b, metric)),
                None)


def _conditions(comp: Comparison, verdict: str, a: MethodStats, b: MethodStats,
                analysis: Analysis) -> list[str]:
    out = []
    if comp.metric.startswith("std"):
        out.append(f"Across-run STD of the curve, mean over episodes: "
                   f"{fmt(comp.iqm_a, 2)} for {LABELS[a.method]} against {fmt(comp.iqm_b, 2)} "
                   f"for {LABELS[b.method]}; {LABELS[a.method]}'s band was narrower in "
                   f"{round(100 * comp.poi.point)} % of the bootstrap resamples.")
        return out
    if comp.metric in ("near", "total") and a.near_fraction < 0.5 <= b.near_fraction:
        out.append(f"{LABELS[a.method]}'s learning curve does not settle near the optimum "
                   f"within the {a.episodes} episodes (late {fmt(a.late_median, 2)} × vs "
                   f"{fmt(b.late_median, 2)} × for {LABELS[b.method]}): after the goal has "
                   "been found, every further episode still costs it more.")
    if comp.metric == "near" and a.near_fraction == 0.0 == b.near_fraction:
        out.append("Neither method became near-optimal in any run, so on this score both "
                   "count their whole budget: the comparison is one of total cost.")
    elif comp.metric == "near" and a.near_fraction < 1.0:
        out.append(f"{round(100 * (1 - a.near_fraction))} % of {LABELS[a.method]}'s runs never "
                   "became near-optimal; their *near* score is the whole budget's primitives, "
                   "a lower bound on the true cost.")
        u = _locked_in(analysis) if a.method == "tdrl" else None
        if u is not None:
            out.append(f"{u.near_by_thesis} of those {u.missed} runs executed a near-optimal "
                       "route (by the thesis's score) and keep walking longer ones: only the "
                       "pursued subgoal's table learns (the lock-in finding under "
                       "\"Mechanisms\").")
    first = _find(analysis, comp.a, comp.b, "first")
    if not comp.metric.startswith("first") and first is not None and first.ratio.high < 1.0:
        out.append(f"On the first episode alone {LABELS[comp.a]} is cheaper (ratio "
                   f"{first.ratio.format(3)}); the "
                   "difference arises in the later episodes.")
        later = _later_split(analysis, comp.a, comp.b)
        if later is not None:
            out.append(later)
    if a.capped_episodes:
        out.append(f"{LABELS[a.method]} hit the per-episode cap in "
                   f"{_plural(a.capped_episodes, 'episode')} of "
                   f"{_plural(a.capped_runs, 'run')} ({', '.join(a.capped_tasks)}): it got "
                   "stuck there, and those runs dominate its mean curve (Figs. 14, 17).")
    if verdict == "not shown":
        out.append(f"The interval includes 1 with {comp.runs} paired runs: this sample cannot "
                   "tell the two apart.")
    return out


def _later_split(analysis: Analysis, a: str, b: str) -> str | None:
    """Where the later episodes' difference lies: the sentence, from the paired records."""
    records = analysis.records
    if not records.get(a) or not records.get(b):
        return None
    la, lb = paired_later_episodes(records[a], records[b])
    if not la.runs:
        return None
    rest = (la.primitives - la.far_primitives) - (lb.primitives - lb.far_primitives)
    return (f"After the first episode {LABELS[a]} executes {la.primitives:,} primitives and "
            f"{LABELS[b]} {lb.primitives:,} (sums over the {la.runs} paired runs). The "
            f"episodes still costing more than {FAR_FACTOR:g} × optimal hold "
            f"{la.far_primitives:,} of the first ({_plural(la.far_episodes, 'episode')}) and "
            f"{lb.far_primitives:,} of the second ({lb.far_episodes}); the other episodes "
            f"differ by {rest:+,} primitives.")


def failures_section(analysis: Analysis) -> list[str]:
    out = ["## What did not hold (generated from the records)", "",
           "Each line below is printed because the numbers met its condition (see "
           "`tdrl_mj/experiments/repro_report.py`, `_conditions`); none is typed in."]
    for (family, scoring), results in analysis.claims.items():
        failed = [r for r in results if r.verdict != "held"]
        out += ["", f"### {FAMILY_TEXT[family]}, scored by {SCORING_TEXT[scoring]}", ""]
        if not failed:
            out.append("Every claim held.")
        for result in failed:
            out += ["", f"#### {result.spec.id} — {CLAIM_MARK[result.verdict]}", ""]
            out += observations(result, analysis) or ["- no paired runs to compare."]
    return out


def _pct(x: float | None) -> str:
    return "–" if x is None else f"{100 * x:.0f} %"


def mechanisms_section(analysis: Analysis) -> list[str]:
    """Where each method's primitives go, and the sentences those numbers trigger."""
    stats = {m: pursuit_stats(m, rs) for m, rs in analysis.records.items()}
    lo, hi = EARLY_EPISODES
    out = ["## Mechanisms (measured from the records)", "",
           "Where the primitives go. A *pursuit* is one subgoal chosen and followed until it "
           "is reached or abandoned; the TDRL agents log, per episode, their decisions and "
           "the primitives spent pursuing the final goal itself.", "",
           f"| method | episodes {lo}–{hi}: mean relative path length | first episode: "
           "primitives per pursuit (median over runs) | first episode: share pursuing the "
           "final goal | episodes 2–E: share pursuing the final goal | last episodes: "
           "decisions per episode (median) | Conf at the end (median) |",
           "|---|---|---|---|---|---|---|"]
    for m, st in stats.items():
        per = "–" if st.per_pursuit_first is None else fmt(st.per_pursuit_first, 1)
        late = "–" if st.late_decisions is None else fmt(st.late_decisions, 1)
        conf = "–" if st.final_conf is None else fmt(st.final_conf, 2)
        out.append(f"| {LABELS.get(m, m)} | {fmt(st.early_ratio, 2)} | {per} | "
                   f"{_pct(st.goal_share_first)} | {_pct(st.goal_share_later)} | {late} | "
                   f"{conf} |")
    findings = [*_mechanism_findings(stats, analysis.stats), *lock_in_findings(analysis)]
    return out + (["", *findings] if findings else [])


def _locked_in(analysis: Analysis) -> Unconverged | None:
    """TDRL's unconverged runs when the records say they lock in (some missed run is
    near-optimal by the thesis's score), else None: the condition of every lock-in line."""
    if "tdrl" not in analysis.records:
        return None
    tdrl = unconverged(analysis.records["tdrl"], analysis.scores["tdrl"])
    return tdrl if tdrl.near_by_thesis and tdrl.worst_late is not None else None


def lock_in_findings(analysis: Analysis) -> list[str]:
    """Why faithful TDRL runs miss near-optimality, when the records say they lock in
    (`_locked_in`)."""
    tdrl = _locked_in(analysis)
    if tdrl is None:
        return []
    line = (f"- {tdrl.missed} of TDRL's {tdrl.runs} runs never became near-optimal by "
            f"executed primitives (≤ {NEAR_OPTIMAL_RATIO} × optimal in "
            f"{NEAR_OPTIMAL_WINDOW} successive episodes), yet all end within "
            f"{fmt(tdrl.worst_late, 2)} × optimal (late median), and {tdrl.steady} repeat "
            f"one route in each of their last {LAST_EPISODES} episodes. {tdrl.near_by_thesis} "
            "of them are near-optimal by the thesis's score: a near-optimal route is among the "
            "transitions they executed, and they do not take it, because only the pursued "
            "subgoal's table learns (§3.4.2): a shorter way walked "
            "while another subgoal was pursued is not in the table that would need it, and "
            "with the action temperature decayed as Q(λ)'s nothing tries it again "
            "(docs/ALGORITHM.md, \"Why some runs lock in\").")
    if "ql" in analysis.records:
        flat = unconverged(analysis.records["ql"], analysis.scores["ql"])
        line += (f" Q(λ), whose one table learns from every step, misses in {flat.missed} "
                 f"of {flat.runs} runs ({flat.steady} on one repeated route).")
    return [line]


def _mechanism_findings(stats: Mapping[str, PursuitStats],
                        method_stats: Mapping[str, MethodStats]) -> list[str]:
    """Sentences about the mechanisms, each printed because its condition holds."""
    out = []
    tdrl, nodec = stats.get("tdrl"), stats.get("tdrl_no_decomposition")
    noshape = stats.get("tdrl_no_shaping")
    lo, hi = EARLY_EPISODES
    if tdrl is not None and tdrl.goal_share_later is not None and tdrl.goal_share_later >= 0.5:
        out.append(f"- After its first success TDRL spends {_pct(tdrl.goal_share_later)} of "
                   "its primitives pursuing the final goal directly (first episode: "
                   f"{_pct(tdrl.goal_share_first)}): as Conf rises, H* moves from the prior "
                   "H⁻ to the online H⁺, which is 1 for the goal and at most 1 for every "
                   "other instance, and InvFreq's weight fades (§3.6).")
    faithful = method_stats.get("tdrl")
    if (tdrl is not None and faithful is not None and tdrl.late_decisions is not None
            and tdrl.final_conf is not None and faithful.late_median > NEAR_OPTIMAL_RATIO
            and tdrl.late_decisions > 1):
        out.append(f"- At the end TDRL still makes {fmt(tdrl.late_decisions, 1)} subgoal "
                   f"decisions per episode (median over its last {LAST_EPISODES}) at a "
                   f"median Conf of {fmt(tdrl.final_conf, 2)}, and its late episodes cost "
                   f"{fmt(faithful.late_median, 2)} × optimal: while Conf < 1 the prior keeps a "
                   "weight 1 − Conf in H* (eq. 4), and a corner's H⁻ (p = 2, often 2–3) "
                   "times that weight lifts instances next to the known way above the goal's "
                   "H = 1, so the agent hops between them; every new pair walked on such a "
                   "hop lowers the next Conf again.")
    if (tdrl is not None and nodec is not None and tdrl.early_ratio > nodec.early_ratio
            and tdrl.goal_share_first is not None and nodec.goal_share_first is not None):
        out.append(f"- Right after the first success TDRL costs more than ∇: episodes "
                   f"{lo}–{hi} cost {fmt(tdrl.early_ratio, 2)} × optimal on average against "
                   f"{fmt(nodec.early_ratio, 2)} × for {LABELS['tdrl_no_decomposition']}. "
                   f"In the first episode TDRL pursued the final goal for "
                   f"{_pct(tdrl.goal_share_first)} of its primitives (∇: "
                   f"{_pct(nodec.goal_share_first)}), and only the pursued table learns "
                   "(§3.4.2), so its goal table Q_G learned from that share of the steps "
                   "alone, where ∇'s learned from all of them.")
    if (noshape is not None and tdrl is not None and noshape.per_pursuit_first is not None
            and tdrl.per_pursuit_first is not None
            and noshape.per_pursuit_first > 2 * tdrl.per_pursuit_first):
        out.append(f"- Without shaping a pursuit costs {fmt(noshape.per_pursuit_first, 1)} "
                   "primitives in the first episode (median over runs) against "
                   f"{fmt(tdrl.per_pursuit_first, 1)} with it: every subgoal's table starts at "
                   "0, so each subgoal is searched for without guidance. The decomposition "
                   "shortens the searches (eq. 1) but does not make them guided, which is "
                   "what shaping does for every pursuit.")
    return out


# --------------------------------------------------------------------------- report
def provenance_section(p: Provenance, analysis: Analysis) -> list[str]:
    commit = p.git_commit or "unknown (not a git checkout)"
    dirty = {True: " (uncommitted changes in tracked files outside this directory)",
             False: " (clean)",
             None: ""}[p.git_dirty]
    runs = sum(len(v) for v in analysis.records.values())
    cfg = p.sweep_manifest.get("config", {})
    return ["## Command", "", "```", p.command, "```", "",
            "## Provenance and configuration", "",
            f"- profile: **{p.profile}**; git commit at report time: `{commit}`{dirty}; the "
            f"sweep directory was created at commit "
            f"`{p.sweep_manifest.get('git_commit') or 'unknown'}`.",
            *physics_provenance(p),
            f"- `{p.sweep_dir}/`: {runs} run records — {cfg.get('runs')} runs per method of "
            f"{', '.join(cfg.get('methods', []))} on {', '.join(cfg.get('families', []))} "
            f"(round-robin, half transposed), {cfg.get('episodes')} episodes each, backend "
            f"**{cfg.get('backend')}**, cap {cfg.get('max_primitives')} primitives per "
            f"episode, base seed {cfg.get('seed')}. {p.episodes_note}",
            f"- priors: {p.priors.get('status')} — `{p.priors.get('dir')}`",
            f"- versions: {json.dumps(p.sweep_manifest.get('versions', {}), sort_keys=True)}; "
            f"lock file `requirements.lock` sha256 `{p.lock or 'none (not a checkout)'}`",
            "", "<details><summary>the evaluated agents' configurations (from the records): "
            "`tdrl` in full, every other method as the fields in which it differs</summary>",
            "", "```json", json.dumps(agent_configs(analysis), indent=1, sort_keys=True), "```",
            "", "</details>", "",
            "<details><summary>sweep, Table 1 world, priors and value-map settings "
            "(JSON)</summary>", "", "```json",
            json.dumps({p.sweep_dir: cfg, "table1": p.table1, "priors": p.priors,
                        "maps": p.maps_config, **({"sweep": p.physics} if p.physics else {})},
                       indent=1, sort_keys=True), "```", "",
            "</details>"]


def physics_provenance(p: Provenance) -> list[str]:
    if not p.physics:
        return []
    cfg = p.physics
    return [f"- `sweep/`: {cfg.get('runs')} runs per method of "
            f"{', '.join(cfg.get('methods', []))} on {', '.join(cfg.get('families', []))}, "
            f"backend **{cfg.get('backend')}** (MuJoCo), the same tasks, seeds, episodes and "
            "cap as below; C1 and C2 are judged there too (section \"On the physics\")."]


def agent_configs(analysis: Analysis) -> dict[str, Any]:
    """`tdrl`'s agent config in full and every other method's difference from it, as the
    records store them (what actually ran)."""
    configs = {m: recs[0]["agent_config"] for m, recs in analysis.records.items() if recs}
    base = configs.get("tdrl", {})
    out: dict[str, Any] = {"tdrl": base}
    for method, config in configs.items():
        if method != "tdrl":
            out[method] = ({k: v for k, v in config.items() if base.get(k) != v}
                           if method.startswith("tdrl") else config)
    return out


def table1_section(table1: Analysis, cfg: Mapping[str, Any]) -> list[str]:
    if not table1.records:
        return []
    intro = (f"{cfg.get('runs')} paired runs per method of {', '.join(cfg.get('methods', []))} "
             f"on the Table 1 world (start placed by seed, half transposed), "
             f"{cfg.get('episodes')} episodes each, backend **{cfg.get('backend')}** (the exact "
             "grid model the physics agrees with). The claims that need only these methods:")
    return subset_section(f"## The thesis's own world ({cfg.get('families', ['?'])[0]})",
                          intro, table1, "### Per method on the Table 1 world")


def physics_section(physics: Analysis | None, cfg: Mapping[str, Any]) -> list[str]:
    if physics is None or not physics.records:
        return []
    intro = (f"{cfg.get('runs')} paired runs per method of {', '.join(cfg.get('methods', []))} "
             f"on {', '.join(cfg.get('families', []))} in MuJoCo (backend "
             f"**{cfg.get('backend')}**): the same tasks and agent seeds as the grid sweep "
             "above, the primitives run by the physics and the subgoals sensed by its "
             "raycasts from the base's actual pose (so TDRL's features, and its runs, differ "
             "from the grid's in detail). The claims that need only these methods:")
    lock_in = lock_in_findings(physics)
    return [*subset_section("## On the physics (MuJoCo)", intro, physics,
                            "### Per method on the physics"),
            *(["", *lock_in] if lock_in else [])]


def subset_section(title: str, intro: str, analysis: Analysis, method_title: str
                   ) -> list[str]:
    """C1 and C2 (the claims that need only Q(λ), TDRL and TDRL+) of a smaller sweep."""
    out = [title, "", intro, "",
           "| claim | " + " | ".join(f"{f} · {sc}" for f in METHOD_FAMILIES
                                    for sc in SCORINGS) + " |",
           "|---|" + "---|" * (len(METHOD_FAMILIES) * len(SCORINGS))]
    for k, spec in enumerate(CLAIMS[:2]):
        cells = [CLAIM_MARK[r.verdict] + _bar(r)
                 for r in (analysis.claims[f, sc][k] for f in METHOD_FAMILIES
                           for sc in SCORINGS)]
        out.append(f"| {spec.id} | {' | '.join(cells)} |")
    out += ["", COMPARISON_HEAD]
    for (_, _), results in analysis.claims.items():
        for result in results[:2]:
            for comp, verdict in zip(result.parts, result.part_verdicts, strict=True):
                out.append(comparison_row(result.spec.id, comp, verdict))
    return [*out, "", *method_section(analysis, method_title)]


def timing_section(p: Provenance, analysis: Analysis, map_seconds: float) -> list[str]:
    out = ["## Wall time (this invocation)", "", "| step | seconds | what |", "|---|---|---|"]
    for name, secs in p.timings.items():
        out.append(f"| {name} | {secs:.1f} | {p.step_notes.get(name, '')} |")
    if p.history:
        out += ["", "Earlier invocations on this directory (timing.json, oldest first):", "",
                "| command | steps (s) | total (s) |", "|---|---|---|"]
        for entry in p.history:
            steps = ", ".join(f"{k} {v:.1f}" for k, v in entry.get("seconds", {}).items())
            out.append(f"| `{entry.get('command', '?')}` | {steps} | "
                       f"{entry.get('total', float('nan')):.1f} |")
    stored = sum(r["wall_time"] for rs in analysis.records.values() for r in rs)
    out += ["", f"Compute time stored in the records (sum over runs, any number of workers, "
                f"also counts runs finished by earlier invocations): `{p.sweep_dir}/` "
                f"{stored:.1f} s, "
                f"value-map runs {map_seconds:.1f} s."]
    return out


def figures_section(runs_text: str, analysis: Analysis) -> list[str]:
    out = ["## Figures", "", f"In `figures/` ({runs_text}):", ""]
    out += [f"- [{name}](figures/{name}) — {caption}" for name, caption in FIGURES.items()]
    spread = [f"{LABELS[m]} up to {fmt(analysis.stats[m].first_max, 1)} × optimal (median "
              f"{fmt(analysis.stats[m].first_median, 1)} ×)" for m in ("ql", "tdrl")
              if m in analysis.stats]
    if spread:
        out += ["", f"Fig. 16's spread of first episodes: {'; '.join(spread)}. The thesis "
                    "reports about 160 × for Q-learning and 80 × for TDRL."]
    return out


def write_report(path: Path, analysis: Analysis, p: Provenance, *, table1: Analysis,
                 table2: Table2Report, map_runs: Mapping[str, int],
                 map_seconds: float, physics: Analysis | None = None,
                 sizes: list[str] | None = None, baseline: list[str] | None = None,
                 gold: list[str] | None = None, priors_fit: list[str] | None = None) -> Path:
    runs = "; ".join(f"{LABELS[m]} {s.runs} runs" for m, s in analysis.stats.items())
    maps = ", ".join(f"{LABELS[m]} {n}" for m, n in map_runs.items())
    lines = ["# Reproduction of the thesis's experiments (§4.2–4.3)", "",
             "Generated by `tdrl-mj reproduce` from the run records in `sweep/`"
             + (f", `{p.sweep_dir}/`" if p.sweep_dir != "sweep" else "")
             + (", `gold/`" if gold else "") + ", `table1/`" + (", `sizes/`" if sizes else "")
             + (", `baseline/`" if baseline else "") + " and `maps/`; "
             "every number is computed by `tdrl_mj/experiments/repro_stats.py` from those "
             "records. Re-running the command below regenerates this file.", "",
             *provenance_section(p, analysis), "", *timing_section(p, analysis, map_seconds),
             "", *claims_section(analysis, p), "", *method_section(analysis), "",
             *physics_section(physics, p.physics), "",
             *departures_section(analysis), "", *(gold or []), "",
             *table1_section(table1, p.table1), "",
             *(sizes or []), "", *(baseline or []), "",
             *supporting_section(analysis), "", *failures_section(analysis), "",
             *mechanisms_section(analysis), "",
             *figures_section(f"curves: {runs}; value maps: runs on thesis_table1 of {maps}",
                              analysis),
             "", *(priors_fit or []), "", *table2_section(table2), "",
             "## Notes", "",
             "- Note: the *near* score of a run that never became near-optimal is the "
             "budget's total primitives (censored); P(A < B) on *near* treats such runs as "
             "worst instead. Both are shown, and a *near* verdict is the worse of the two.",
             f"- Note: an episode that hits the cap counts with the cap's "
             f"{p.sweep_manifest.get('config', {}).get('max_primitives')} primitives, a lower "
             "bound on what it would have cost; a first-episode maximum equal to the cap ÷ "
             "the optimum is such an episode.",
             "- Note: the thesis's own curves score TDRL by a DP over the best executed "
             "sub-paths and flat RL by its best path so far (§4.3.1); every claim above is "
             "judged both that way and by the primitives each method actually executed, the "
             "stricter reading. `docs/ALGORITHM.md` gives the algorithm with the thesis "
             "passage behind each rule, and `tdrl_plus`'s departures.",
             "- Note: value maps (Figs. 19, 20, 22) are means over the map runs; the prior maps "
             "(Figs. 21, 23, 24, Table 2) are evaluated on the exact grid sensors at cell "
             "centres."]
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return path


def claims_json(analysis: Analysis) -> dict[str, Any]:
    """The claims and statistics as data (the report's numbers, unformatted)."""
    def comp(c: Comparison) -> dict[str, Any]:
        return {"a": c.a, "b": c.b, "metric": c.metric, "runs": c.runs, "iqm_a": c.iqm_a,
                "iqm_b": c.iqm_b, "ratio": vars(c.ratio), "poi": vars(c.poi)}

    def claim(r: ClaimResult) -> dict[str, Any]:
        return {"id": r.spec.id, "text": r.spec.text, "verdict": r.verdict,
                "our_bar": r.spec.bar, "our_bar_met": r.bar_met,
                "parts": [comp(c) | {"verdict": v}
                          for c, v in zip(r.parts, r.part_verdicts, strict=True)]}

    return {"claims": {f"{family}/{scoring}": [claim(r) for r in results]
                       for (family, scoring), results in analysis.claims.items()},
            "supporting": [comp(c) for c in analysis.supporting],
            "departures": [comp(c) for c in analysis.departures],
            "methods": {m: {"runs": s.runs, "first_iqm": vars(s.first_iqm),
                            "total_iqm": vars(s.total_iqm), "near_fraction": s.near_fraction,
                            "near_fraction_thesis": s.near_fraction_t,
                            "late_median": s.late_median, "late_median_thesis": s.late_median_t,
                            "capped_episodes": s.capped_episodes}
                        for m, s in analysis.stats.items()}}


# --------------------------------------------------------------------------- Table 2
TABLE2_ROWS = (("priors", "ours: the priors' H⁻"),
               ("oracle", "ceiling: eq. (1), p = 2, true shortest paths"),
               ("nearest", "floor: the nearest visible instance"),
               ("straight", "geometry: eq. (1), p = 2, straight lines to the gold's exact "
                            "position, walls ignored"))


def table2_table(report: Table2Report) -> list[str]:
    """Agreement (tie-aware and strict) and regret of every scorer, all from
    `repro_maps.table2_eval`; TDRL's learned H* last when the map runs hold it."""
    out = ["| scorer | agreement (ties count) | strict | mean H(pick) ÷ best H |",
           "|---|---:|---:|---:|"]
    rows = [(label, getattr(report, key)) for key, label in TABLE2_ROWS]
    if report.in_world is not None:
        rows.append((f"capacity: the same nets and training on this world itself "
                     f"({IN_WORLD_STARTS} starts)", report.in_world))
    if report.learned is not None:
        each = sorted(e.agree for e in report.learned_each)
        rows.append((f"TDRL's learned H* (eq. 4) after the map runs' episodes: argmax of the "
                     f"mean of {len(each)} runs (each run alone: {each[0]}–{each[-1]})",
                     report.learned))
    for label, e in rows:
        out.append(f"| {label} | **{e.agree} / {e.total} ({e.percent:.1f} %)** | "
                   f"{e.strict} | {e.ratio:.3f} |")
    return out


TABLE2_READING = (
    "The geometry row tells eq. (1) more than f(s) holds — the gold's exact position, even "
    "out of sight — and nothing of the walls; that it agrees less often than the priors says "
    "the thesis's picks follow this world's walls, which a prior learned in other worlds "
    "cannot see. The capacity row trains the priors' nets, "
    "with the same settings, on this world: what they can represent once transfer is out "
    "of the question (`repro_maps.in_world_priors`). The learned row is the thesis's \"H function "
    "in the subgoal level\" (§4.2) after learning here: H* = Conf·H⁺ + (1 − Conf)·H⁻, "
    "H⁺ from the transitions each run executed, evaluated at every cell.")


def table2_section(report: Table2Report) -> list[str]:
    n_inv = len(report.priors.invisible)
    return ["## Table 2", "",
            "The argmax-H⁻ subgoal of every free cell of the Table 1 world against the "
            "thesis's Table 2, beside the eq. (1) oracle (what perfect priors would pick), "
            "the nearest visible instance, eq. (1) over straight lines, the same nets "
            "trained on this world, and TDRL's own H* after learning it, scored by the same code "
            "(`repro_maps.table2_eval`):", "", *table2_table(report), "",
            f"A cell agrees when the labels match or the thesis's pick ties ours within "
            f"1e-9 in the scorer's own score. In {n_inv} cells the thesis's pick is not "
            "visible under our occlusion (or is the instance the cell stands on), so no "
            "scorer here can agree there. The last column is the regret: eq. (1)'s true H of "
            "the pick ÷ the best visible instance's, averaged over cells (1: no regret). "
            "Grids side by side in [table2.md](table2.md).", "", TABLE2_READING]


PRIOR_FIT_COLUMNS = ("n val", "n held-out", "val R²", "held-out R²", "val rank acc",
                     "held-out rank acc")


def priors_fit_section(priors: Priors, label: str) -> list[str]:
    """How well each prior net fits, from its manifest (`training.fit_rows`): on validation
    tasks of the training families and on tasks of families it never saw. `label` names the
    set as the reader finds it (a path relative to the report)."""
    table = fit_rows(priors, PRIOR_FIT_COLUMNS)
    held = ", ".join(priors.meta.get("heldout_families", []))
    where = (f" and on {priors.meta.get('heldout_tasks', 0)} tasks of families never "
             f"trained on ({held}; `training.heldout_fit`)" if held else
             " (this set was not scored on held-out families)")
    return ["## The prior nets", "",
            f"Fit of the nets in `{label}`: R² on validation tasks of the training "
            f"families (every fifth task, not trained on){where}; for the Q⁻ nets "
            "also the share of states "
            "whose best primitive the net picks (rank acc). H⁻ nets predict log H, Q⁻ nets "
            "the steps until success after each primitive, H⁻_a (`ha`) log H of each "
            "primitive's outcome.", "",
            "| " + " | ".join(table[0]) + " |", "|" + "---|" * len(table[0]),
            *("| " + " | ".join(r) + " |" for r in table[1:])]


def _grid_text(layout: Layout, labels: Mapping[Cell, int]) -> list[str]:
    rows, cols = layout.shape
    return ["".join(f"{labels.get((r, c), '·') if layout.is_free((r, c)) else '#':>3}"
                    for c in range(cols)) for r in range(rows)]


def table2_marks(e: Table2Eval, thesis: Mapping[Cell, int]) -> dict[Cell, str]:
    """'=' same label, '~' a tie in our score, '!' the thesis's pick is not visible to us,
    'x' differs."""
    tied, invisible = set(e.tied), set(e.invisible)
    return {c: ("=" if e.picks.get(c) == v else "~" if c in tied else
                "!" if c in invisible else "x") for c, v in thesis.items()}


def write_table2(path: Path, layout: Layout, report: Table2Report, *, command: str,
                 priors_dir: str) -> Table2Report:
    """The three scorers' rates, ours beside the thesis's, and a cell-by-cell mark grid."""
    e, thesis = report.priors, report.thesis
    marks = table2_marks(e, thesis)
    rows, cols = layout.shape
    agree = ["".join(f"{marks.get((r, c), '#'):>3}" for c in range(cols)) for r in range(rows)]
    lines = ["# Table 2 — subgoal of choice (argmax H) per cell of the Table 1 world", "",
             f"Command: `{command}` (no runs: computed from the prior nets in "
             f"`{priors_dir}/unsplit`).", "",
             "Ours: for each free cell, the visible instance (the one the cell is on excluded) "
             "with the highest prior H⁻ from the cell's features; the gold's H is 1 by eq. (1); "
             "27 = grab on the gold's cell. Labels are the thesis's instance numbers.", "",
             f"**Agreement: {e.agree} of {e.total} free cells ({e.percent:.1f} %)**, ties in "
             f"our score counting ({e.strict} with the same label).", "",
             *table2_table(report), "", TABLE2_READING, "",
             f"Thesis picks not visible under our occlusion: {len(e.invisible)} cells "
             f"(marked ! below).", "",
             "Left: ours; middle: the thesis's Table 2; right: agreement (= same, ~ tie in "
             "our score, ! the thesis's pick is not visible to us, x differs, # wall).", "",
             "```"]
    for a, b, c in zip(_grid_text(layout, e.picks), _grid_text(layout, thesis), agree,
                       strict=True):
        lines.append(f"{a}   |{b}   |{c}")
    lines.append("```")
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return report
