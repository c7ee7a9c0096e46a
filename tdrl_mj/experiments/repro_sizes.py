"""The size sweep of the reproduction: do priors learned on 17 × 17 worlds carry over to
bigger ones?

The thesis's point is transfer — utilities learned in earlier worlds choose good subgoals
in a new one. Its experiments use one world size; here the held-out families M9/M10 are
generated at `SIZES` (17, 25, 33 cells a side, walls included) and flat Q(λ), the thesis's
TDRL and TDRL+ run on them with the priors trained on 17 × 17 worlds only. The measure is
the first episode (primitives to the first success ÷ Q(λ)'s, IQM with a stratified-
bootstrap interval): the transfer the priors give before the new world has taught anything,
and the score the targets name. So each run is one episode (`EPISODES`), which keeps the
whole sweep to a few minutes; the first episode of a run does not depend on how many follow.

The cap grows with the area (`cap_for`), so that no first episode of Q(λ) is cut: 6,000 at
17 (the main sweep's, above every first episode measured there), × (size / 17)² beyond.

The grid runs 30 paired runs at every side. The physics runs a smaller paired set, because
a first episode in MuJoCo costs about 1 ms a primitive and the bigger worlds' first episodes
are long:

- side 17 is the physics sweep itself: a run's first episode does not depend on how many
  episodes follow it, so where a main sweep has the same tasks, agent seeds, cap and agent
  settings (`sweep.holds_runs`), its records cut to their first episode
  (`sweep.first_episodes`) *are* the size sweep's runs. The same holds for the grid's side
  17 and the grid sweep, which saves rerunning them;
- side 25 runs `PHYSICS_RUNS` paired runs (4 per family; measured 2026-12-17: 4 paired
  runs of the three methods cost 60 s of compute there);
- side 33 is not run on the physics: 4 paired runs there cost 473 s of compute (Q(λ)'s
  first episodes reach 21,632 primitives, TDRL's hit the 22,612 cap in 2 of 4), most of
  the reproduction's budget.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")  # before pyplot: no display, same pixels everywhere

import matplotlib.pyplot as plt

from tdrl_mj.experiments.metrics import Interval
from tdrl_mj.experiments.repro_figures import finish_figure
from tdrl_mj.experiments.repro_stats import LABELS, compare, score_runs
from tdrl_mj.experiments.store import SweepConfig
from tdrl_mj.experiments.tasks import HELD_OUT_FAMILIES
from tdrl_mj.world.generate import DEFAULT_SIZE

SIZES: tuple[int, ...] = (17, 25, 33)
"""Map sides (cells, walls included); the priors are trained at `DEFAULT_SIZE` = 17."""
SIZE_METHODS: tuple[str, ...] = ("ql", "tdrl", "tdrl_plus")
EPISODES = 1
"""Runs are first episodes only (module doc)."""
PHYSICS_SIZES: tuple[int, ...] = (25,)
"""The sides run on the physics besides 17 (which the physics sweep serves; module doc)."""
PHYSICS_RUNS = 8
"""Paired runs per side of `PHYSICS_SIZES` (4 per held-out family, half transposed)."""
BASE_CAP = 6_000
FIGURE = "fig_size_transfer.png"


def cap_for(size: int) -> int:
    """The primitive cap of a first episode at `size`: `BASE_CAP` scaled by the area."""
    return round(BASE_CAP * (size / DEFAULT_SIZE) ** 2)


def size_config(size: int, backend: str, runs: int, seed: int,
                agent_kwargs: Mapping[str, dict[str, Any]],
                methods: tuple[str, ...] = SIZE_METHODS,
                families: tuple[str, ...] = HELD_OUT_FAMILIES) -> SweepConfig:
    """One size's paired sweep (its store directory: `size_dir`); `methods` a subset when
    the others are run elsewhere (`scripts/prior_tasks.py`), `families` the training ones
    for a measurement that must not see the held-out maps (`scripts/free_parameters.py`)."""
    return SweepConfig(methods=methods, families=families, runs=runs,
                       episodes=EPISODES, backend=backend, max_primitives=cap_for(size),
                       seed=seed, size=size,
                       agent_kwargs={m: dict(k) for m, k in agent_kwargs.items()
                                     if m in methods})


def size_dir(size: int, backend: str) -> str:
    """``sizes/<backend>-<size>``, relative to the reproduction's directory."""
    return f"sizes/{backend}-{size}"


@dataclass(frozen=True)
class SizeRow:
    """One method at one size and backend: its first-episode ratio to Q(λ)."""

    size: int
    backend: str
    method: str
    runs: int
    ratio: Interval
    """IQM(first ÷ optimal of the method) ÷ IQM(the same of Q(λ)), paired by run."""
    first_iqm: float
    """IQM of the method's first episode ÷ optimal."""
    ql_first_iqm: float
    capped_runs: int
    """Runs whose first episode hit the cap (its cost is then a lower bound)."""


def size_rows(records: Mapping[tuple[int, str], Mapping[str, Sequence[Mapping[str, Any]]]], *,
              seed: int = 0) -> list[SizeRow]:
    """Every (size, backend) with records: TDRL and TDRL+ against Q(λ) on the first episode."""
    rows = []
    for (size, backend), by_method in sorted(records.items()):
        scores = score_runs(by_method)
        for method in SIZE_METHODS[1:]:
            comp = compare(scores, method, "ql", "first", seed=seed)
            if comp is None:
                continue
            capped = sum(s.capped_episodes > 0 for s in scores[method])
            rows.append(SizeRow(size, backend, method, comp.runs, comp.ratio, comp.iqm_a,
                                comp.iqm_b, capped))
    return rows


def size_figure(rows: Sequence[SizeRow], path: Path, footer: str) -> Path | None:
    """First-episode ratio ÷ Q(λ) against the world's size, with 95 % intervals."""
    if not rows:
        return None
    fig, ax = plt.subplots(figsize=(6.2, 4.0))
    for (method, backend), style in {("tdrl", "grid"): ("C0", "o-"),
                                     ("tdrl_plus", "grid"): ("C3", "s-"),
                                     ("tdrl", "physics"): ("C0", "o--"),
                                     ("tdrl_plus", "physics"): ("C3", "s--")}.items():
        mine = [r for r in rows if r.method == method and r.backend == backend]
        if not mine:
            continue
        x = [r.size + (0.4 if backend == "physics" else 0.0) for r in mine]
        y = [r.ratio.point for r in mine]
        err = [[r.ratio.point - r.ratio.low for r in mine],
               [r.ratio.high - r.ratio.point for r in mine]]
        runs = sorted({r.runs for r in mine}, reverse=True)
        runs_text = " / ".join(map(str, runs)) if len(runs) > 1 else str(runs[0])
        ax.errorbar(x, y, yerr=err, fmt=style[1], color=style[0], capsize=3,
                    markerfacecolor="white" if backend == "physics" else style[0],
                    label=f"{LABELS[method]} ({backend}, {runs_text} runs)")
    ax.axhline(1.0, color="0.5", lw=0.8)
    ax.axvline(DEFAULT_SIZE, color="0.8", lw=0.8, ls=":")
    ax.set_xticks(sorted({r.size for r in rows}))
    ax.set_xlabel("map side (cells); priors trained at 17")
    ax.set_ylabel("first episode: IQM ratio to Q(λ)")
    ax.set_ylim(bottom=0.0)
    ax.legend(fontsize=7)
    ax.set_title("Transfer to bigger worlds (held-out M9/M10)", fontsize=9)
    return finish_figure(fig, path, footer)


def size_section(rows: Sequence[SizeRow], served: Sequence[tuple[int, str, str]] = ()
                 ) -> list[str]:
    """REPORT.md's table of the size sweep; `served` names the (side, backend, directory)
    whose runs are a main sweep's first episodes (`sweep.holds_runs`)."""
    if not rows:
        return []
    sides = sorted({r.size for r in rows})
    physics = sorted({(r.size, r.runs) for r in rows if r.backend == "physics"})
    missing = [s for s in sides if s not in {side for side, _ in physics}]
    out = ["## Transfer to bigger worlds", "",
           f"Held-out M9/M10 generated at {', '.join(map(str, sides))} cells a side, the "
           "priors trained on "
           "17 × 17 worlds only; one episode per run (the first, where the priors alone act), "
           "cap 6,000 × (side ÷ 17)² primitives. Ratio = IQM(first ÷ optimal) of the method "
           "÷ that of Q(λ), paired by run, 95 % stratified-bootstrap interval "
           f"([{FIGURE}](figures/{FIGURE})).", "",
           *(["On the physics, paired runs per side: " + ", ".join(
               f"{side}: {runs}" for side, runs in physics)
              + (f"; side {', '.join(map(str, missing))} is not run there, its first "
                 "episodes are too long for the time budget (`tdrl_mj/experiments/"
                 "repro_sizes.py`)" if missing else "") + ".", ""] if physics else []),
           *(["Read from the main sweeps, not run again: "
              + ", ".join(f"side {side} on the {backend} from `{name}/`"
                          for side, backend, name in served)
              + ". A sweep's first episodes are these runs: the same tasks, agent seeds, cap "
              "and settings, and a first episode does not depend on how many follow.", ""]
             if served else []),
           "| side | backend | method | paired runs | IQM first ÷ optimal | Q(λ)'s | ratio to "
           "Q(λ) [95 % CI] | capped first episodes |", "|---|---|---|---|---|---|---|---|"]
    for r in rows:
        out.append(f"| {r.size} | {r.backend} | {LABELS[r.method]} | {r.runs} | "
                   f"{r.first_iqm:.1f} | {r.ql_first_iqm:.1f} | {r.ratio.format(3)} | "
                   f"{r.capped_runs} |")
    return out


def rows_json(rows: Sequence[SizeRow] | Sequence[SearchRow]) -> list[dict[str, Any]]:
    """Rows of either table as claims.json holds them."""
    return [asdict(r) for r in rows]


# --------------------------------------------------------------------------- the search
SEARCH_KEYS = ("gold_seen_at", "blind_goal_primitives", "blind_goal_new_cells",
               "unmoved_primitives")
"""The TDRL episode-log counters the search table reads (`TDRLAgent.end_episode`)."""


@dataclass(frozen=True)
class SearchRow:
    """Where one method's first episodes go at one size: means per run in units of the
    optimal path (means, unlike IQMs, add up: before + after the gold is seen = all)."""

    size: int
    backend: str
    method: str
    runs: int
    first: float
    """Mean first episode ÷ optimal."""
    before_seen: float
    """Mean primitives before the gold was first in sight ÷ optimal (all of a run that
    never saw it)."""
    blind_search: float
    """Mean primitives pursuing the final goal with it out of sight ÷ optimal."""
    blind_new_share: float
    """Of all those primitives, the fraction that entered a cell not stood on before."""
    unmoved_share: float
    """Of all primitives, the fraction that left the agent in its cell."""
    never_seen: int
    """Runs whose first episode never had the gold in sight (capped)."""


def search_rows(records: Mapping[tuple[int, str], Mapping[str, Sequence[Mapping[str, Any]]]]
                ) -> list[SearchRow]:
    """Every (size, backend, TDRL method) whose first episodes carry `SEARCH_KEYS` (records
    written before the counters existed have none and give no row)."""
    rows = []
    for (size, backend), by_method in sorted(records.items()):
        for method in SIZE_METHODS[1:]:
            firsts = [r["episodes"][0] for r in by_method.get(method, ()) if r["episodes"]]
            if not firsts or not all(k in e.get("log", {}) for e in firsts
                                     for k in SEARCH_KEYS):
                continue
            rows.append(_search_row(size, backend, method, firsts))
    return rows


def _search_row(size: int, backend: str, method: str,
                firsts: Sequence[Mapping[str, Any]]) -> SearchRow:
    def mean(values: Sequence[float]) -> float:
        return sum(values) / len(values)

    def seen_at(e: Mapping[str, Any]) -> int:
        at = e["log"]["gold_seen_at"]
        return e["primitives"] if at is None else at

    blind = sum(e["log"]["blind_goal_primitives"] for e in firsts)
    return SearchRow(
        size, backend, method, len(firsts),
        first=mean([e["primitives"] / e["optimal"] for e in firsts]),
        before_seen=mean([seen_at(e) / e["optimal"] for e in firsts]),
        blind_search=mean([e["log"]["blind_goal_primitives"] / e["optimal"] for e in firsts]),
        blind_new_share=(sum(e["log"]["blind_goal_new_cells"] for e in firsts) / blind
                         if blind else 0.0),
        unmoved_share=(sum(e["log"]["unmoved_primitives"] for e in firsts)
                       / sum(e["primitives"] for e in firsts)),
        never_seen=sum(e["log"]["gold_seen_at"] is None for e in firsts))


def search_section(rows: Sequence[SearchRow]) -> list[str]:
    """REPORT.md's account of where the first episodes of the size sweep go."""
    if not rows:
        return []
    out = ["### Where the first episode goes", "",
           "The same first episodes, counted from TDRL's episode log: means per run in units "
           "of the optimal path (means add up, IQMs do not). *Blind search*: primitives of "
           "pursuits of the final goal taken with the gold out of sight (before it was first "
           "seen, or after it went out of sight again), whose rows start from "
           "the type-level Q⁻_G (empty f_G), which knows nothing of where the gold is; *new "
           "cells*: the share of those that entered a cell not stood on before in the task; "
           "*unmoved*: the share of all primitives that left the agent in its cell (a wall, "
           "or a grab away from the gold).", "",
           "| side | backend | method | runs | first ÷ optimal | before the gold is seen | "
           "blind search | new cells in it | unmoved | never saw the gold |",
           "|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        out.append(f"| {r.size} | {r.backend} | {LABELS[r.method]} | {r.runs} | "
                   f"{r.first:.1f} | {r.before_seen:.1f} | {r.blind_search:.1f} | "
                   f"{r.blind_new_share:.0%} | {r.unmoved_share:.0%} | {r.never_seen} |")
    return out
