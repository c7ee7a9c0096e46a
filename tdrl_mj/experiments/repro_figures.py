"""Figures 14–24 of the thesis, redrawn from the reproduction's records (matplotlib, Agg).

Every figure carries a footer naming the command that produced it and the number of runs
behind it, so a PNG separated from its report still says where it came from. Curves are
in relative path length (primitives ÷ the task's optimum, BFS + grab) against the episode
number, on a log axis where the values span decades (first episodes cost 10–200 × the
optimum, late ones ~1 ×). Grid maps show row 0 at the top, as Table 1 prints it; walls are
dark grey, free cells without a value (a table that never saw them) white.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")  # before pyplot: no display, same pixels everywhere

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.colors import ListedColormap, TwoSlopeNorm

from tdrl_mj.experiments.metrics import NEAR_OPTIMAL_RATIO, thesis_ratios
from tdrl_mj.experiments.repro_maps import PriorMaps
from tdrl_mj.experiments.repro_stats import LABELS, curve_bands
from tdrl_mj.world.layout import Layout

Record = Mapping[str, Any]
"""One run's JSON record."""

COLORS = {"ql": "tab:red", "tdrl": "tab:blue", "tdrl_no_decomposition": "tab:green",
          "tdrl_no_shaping": "tab:orange", "tdrl_split_corners": "tab:purple",
          "tdrl_plus": "tab:cyan"}
MARKERS = {"ql": "x", "tdrl": "+", "tdrl_no_decomposition": "v", "tdrl_no_shaping": "^",
           "tdrl_split_corners": "s", "tdrl_plus": "*"}
FIG14_METHODS = ("ql", "tdrl", "tdrl_no_decomposition", "tdrl_no_shaping", "tdrl_plus")
FIGURES: dict[str, str] = {
    "fig14_learning_curves.png": "Fig. 14: relative path length per episode (executed "
                                 "primitives), mean ± 1 STD, Q(λ), TDRL, both ablations "
                                 "and TDRL+",
    "fig14_thesis_score.png": "Fig. 14 as the thesis scores it: best path so far for Q(λ), "
                              "the DP over the best executed sub-paths for the TDRL methods",
    "fig15_median_iqr.png": "Fig. 15: the same data as median and interquartile range, and "
                            "the later episodes zoomed",
    "fig16_first_episode_hist.png": "Fig. 16: histograms of the first episode's relative "
                                    "path length, Q(λ) and TDRL",
    "fig17_split_corners.png": "Fig. 17: TDRL against TDRL with convex/concave corners",
    "fig18_single_run.png": "Fig. 18: one TDRL run — executed, best-so-far and DP path "
                            "length; Conf and RelDiscr",
    "fig19_V_flat_Q.png": "Fig. 19: V = max_a Q of flat Q(λ) on the Table 1 world",
    "fig20_V_QG.png": "Fig. 20: V_G = max_a Q_G of TDRL's final-goal table",
    "fig21_H_final_goal.png": "Fig. 21: prior H⁻ — best visible door, and the gold's "
                              "utility relative to the best alternative",
    "fig22_QG_grab_adv.png": "Fig. 22: Q_G(grab) − max of the other primitives (learned)",
    "fig23_prior_Q_grab_adv.png": "Fig. 23: prior Q⁻_G(grab) − max of the other primitives",
    "fig24_prior_Ha_grab_adv.png": "Fig. 24: prior H⁻_a(grab) − max of the other primitives",
    "fig_size_transfer.png": "Transfer to bigger worlds (not in the thesis): first-episode "
                             "ratio to Q(λ) at sides 17, 25, 33 with priors from 17 × 17",
}


def finish_figure(fig: plt.Figure, path: Path, footer: str) -> Path:
    fig.text(0.5, 0.005, footer, ha="center", va="bottom", fontsize=6.5, color="0.3",
             wrap=True)
    fig.tight_layout(rect=(0, 0.04, 1, 1))
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _runs_text(records: Mapping[str, Sequence[Record]], methods: Sequence[str]) -> str:
    counts = {len(records.get(m, [])) for m in methods}
    n = counts.pop() if len(counts) == 1 else "/".join(str(len(records.get(m, [])))
                                                       for m in methods)
    return f"{n} runs per method"


# --------------------------------------------------------------------------- curves
def _mean_band(ax: plt.Axes, records: Sequence[Record], method: str, *,
               thesis: bool = False) -> None:
    b = curve_bands(records, thesis=thesis)
    low = np.maximum(b["mean"] - b["std"], 1.0)  # a log axis cannot show ≤ 0; 1 = optimum
    ax.fill_between(b["episode"], low, b["mean"] + b["std"], color=COLORS[method], alpha=0.15)
    ax.plot(b["episode"], b["mean"], color=COLORS[method], marker=MARKERS[method],
            markersize=4, markevery=max(1, len(b["episode"]) // 12), label=LABELS[method])


def _median_band(ax: plt.Axes, records: Sequence[Record], method: str, start: int = 1) -> None:
    b = curve_bands(records)
    keep = b["episode"] >= start
    ax.fill_between(b["episode"][keep], b["q25"][keep], b["q75"][keep], color=COLORS[method],
                    alpha=0.15)
    ax.plot(b["episode"][keep], b["median"][keep], color=COLORS[method],
            marker=MARKERS[method], markersize=4, markevery=max(1, int(keep.sum()) // 12),
            label=LABELS[method])


def _curve_axes(ax: plt.Axes, *, log: bool = True) -> None:
    ax.axhline(1.0, color="k", lw=0.8, ls=":")
    ax.axhline(NEAR_OPTIMAL_RATIO, color="0.5", lw=0.6, ls="--")
    if log:
        ax.set_yscale("log")
    ax.set_xlabel("episode")
    ax.set_ylabel("relative path length (primitives ÷ optimal)")
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=7)


def fig14(records: Mapping[str, Sequence[Record]], path: Path, footer: str, *,
          thesis: bool = False) -> Path:
    methods = [m for m in FIG14_METHODS if records.get(m)]
    fig, ax = plt.subplots(figsize=(7, 4.6))
    for m in methods:
        _mean_band(ax, records[m], m, thesis=thesis)
    _curve_axes(ax)
    if thesis:
        ax.set_ylabel("thesis's score ÷ optimal (best path so far; DP for TDRL)")
    ax.set_title(f"Fig. 14 — mean ± 1 STD over runs ({_runs_text(records, methods)}; "
                 "band clipped at 1 on the log axis)" + (
                     "\nscored as the thesis does (§4.3.1)" if thesis else ""), fontsize=9)
    return finish_figure(fig, path, footer)


def fig15(records: Mapping[str, Sequence[Record]], path: Path, footer: str) -> Path:
    methods = [m for m in FIG14_METHODS if records.get(m)]
    fig, (a, b) = plt.subplots(1, 2, figsize=(11, 4.6))
    episodes = min(len(records[m][0]["episodes"]) for m in methods)
    start = min(5, episodes)
    for m in methods:
        _median_band(a, records[m], m)
        _median_band(b, records[m], m, start=start)
    _curve_axes(a)
    _curve_axes(b)
    a.set_title(f"median and IQR ({_runs_text(records, methods)})", fontsize=9)
    b.set_title(f"episodes {start}–{episodes} zoomed (median and IQR)", fontsize=9)
    return finish_figure(fig, path, footer)


def fig16(records: Mapping[str, Sequence[Record]], path: Path, footer: str) -> Path:
    methods = [m for m in ("ql", "tdrl") if records.get(m)]
    firsts = {m: np.array([r["episodes"][0]["ratio"] for r in records[m]]) for m in methods}
    every = np.concatenate(list(firsts.values()))
    lo, hi = max(every.min(), 1e-3) * 0.9, every.max() * 1.1
    bins = np.geomspace(lo, hi, 16)
    fig, axes = plt.subplots(len(methods), 1, figsize=(7, 2.6 * len(methods) + 0.6),
                             sharex=True, squeeze=False)
    for ax, m in zip(axes[:, 0], methods, strict=True):
        ax.hist(firsts[m], bins=bins, color=COLORS[m], alpha=0.7, edgecolor="k")
        ax.set_xscale("log")
        ax.set_ylabel("runs")
        ax.set_title(f"{LABELS[m]}: first episode, {len(firsts[m])} runs, "
                     f"median {np.median(firsts[m]):.1f}×, max {firsts[m].max():.1f}×",
                     fontsize=9)
        ax.grid(alpha=0.3)
    axes[-1, 0].set_xlabel("relative path length of the first episode (primitives ÷ optimal,"
                           " log-spaced bins)")
    return finish_figure(fig, path, footer)


def fig17(records: Mapping[str, Sequence[Record]], path: Path, footer: str) -> Path:
    methods = [m for m in ("tdrl", "tdrl_split_corners") if records.get(m)]
    fig, (a, b) = plt.subplots(1, 2, figsize=(11, 4.6))
    for m in methods:
        _mean_band(a, records[m], m)
        _median_band(b, records[m], m)
    _curve_axes(a)
    _curve_axes(b)
    a.set_title(f"mean ± 1 STD ({_runs_text(records, methods)})", fontsize=9)
    b.set_title("median and IQR", fontsize=9)
    return finish_figure(fig, path, footer)


def representative_run(records: Sequence[Record]) -> Record:
    """The run with the median total primitives (lower middle for an even count)."""
    ordered = sorted(records, key=lambda r: (sum(e["primitives"] for e in r["episodes"]),
                                             r["run_index"]))
    return ordered[(len(ordered) - 1) // 2]


def fig18(records: Mapping[str, Sequence[Record]], path: Path, footer: str) -> Path | None:
    if not records.get("tdrl"):
        return None
    run = representative_run(records["tdrl"])
    eps = run["episodes"]
    x = np.arange(1, len(eps) + 1)
    ratio = np.array([e["ratio"] for e in eps])
    best = np.minimum.accumulate(np.where([e["success"] for e in eps], ratio, np.inf))
    conf = np.array([_num(e["log"].get("conf")) for e in eps])
    rel = np.array([_num(e["log"].get("rel_discr")) for e in eps])
    fig, (a, b) = plt.subplots(2, 1, figsize=(7, 6.4), sharex=True)
    a.plot(x, ratio, color="tab:blue", marker="+", label="executed")
    a.plot(x, np.where(np.isfinite(best), best, np.nan), color="k", ls="--",
           label="best executed episode so far")
    a.plot(x, thesis_ratios(run), color="tab:red", ls="-", lw=1.0,
           label="DP over the best executed sub-paths (the thesis's 'optimal path')")
    a.axhline(1.0, color="k", lw=0.8, ls=":")
    a.set_yscale("log")
    a.set_ylabel("relative path length\n(primitives ÷ optimal)")
    a.set_title(f"(a) one TDRL run: {run['task_id']} (median total of "
                f"{len(records['tdrl'])} runs)", fontsize=9)
    a.legend(fontsize=7)
    a.grid(alpha=0.3, which="both")
    b.plot(x, conf, color="tab:green", label="Conf")
    b.set_ylabel("Conf (0–1)")
    b.set_ylim(-0.02, 1.02)
    twin = b.twinx()
    twin.plot(x, rel, color="tab:orange", ls="-.", label="RelDiscr")
    twin.set_ylabel("RelDiscr = mean |H⁺ − H⁻| / H⁻")
    b.set_xlabel("episode")
    b.set_title("(b) confidence and relative discrepancy per episode (agent's episode log)",
                fontsize=9)
    lines = b.get_lines() + twin.get_lines()
    b.legend(lines, [ln.get_label() for ln in lines], fontsize=7)
    b.grid(alpha=0.3)
    return finish_figure(fig, path, footer)


def _num(value: Any) -> float:
    return float("nan") if value is None else float(value)


# --------------------------------------------------------------------------- maps
def heatmap(grid: np.ndarray, layout: Layout, path: Path, *, title: str, label: str,
            footer: str, diverging: bool = False) -> Path:
    """A value map over the grid: walls dark grey, cells without a value white."""
    walls = np.asarray(layout.walls)
    data = np.where(walls, np.nan, np.asarray(grid, dtype=float))
    fig, ax = plt.subplots(figsize=(6.4, 5.6))
    cmap = plt.get_cmap("RdBu_r" if diverging else "viridis").with_extremes(bad="white")
    finite = data[np.isfinite(data)]
    norm = None
    if diverging and finite.size and finite.min() < 0 < finite.max():
        norm = TwoSlopeNorm(0.0, finite.min(), finite.max())
    image = ax.imshow(np.ma.masked_invalid(data), cmap=cmap, norm=norm,
                      interpolation="nearest")
    ax.imshow(np.ma.masked_where(~walls, walls.astype(float)),
              cmap=ListedColormap(["0.25"]), interpolation="nearest")
    gr, gc = layout.gold
    ax.plot(gc, gr, marker="*", markerfacecolor="none", markeredgecolor="k", markersize=16,
            ls="none", label="gold (instance 15)")
    ax.legend(loc="lower right", fontsize=7, framealpha=0.8)
    fig.colorbar(image, ax=ax, label=label, shrink=0.85)
    ax.set_xlabel("column (cell)")
    ax.set_ylabel("row (cell)")
    ax.set_title(title, fontsize=9)
    return finish_figure(fig, path, footer)


def map_figures(out: Path, layout: Layout, learned: Mapping[str, np.ndarray | None],
                priors: PriorMaps, footers: Mapping[str, str]) -> list[Path]:
    """Figs. 19–24; `learned` holds the run-mean maps 'V', 'V_G', 'grab_adv_G'."""
    paths = []
    nothing = np.full(layout.shape, np.nan)
    specs = [
        ("fig19_V_flat_Q.png", learned.get("V"), "Fig. 19 — flat Q(λ): V(s) = max_a Q(s, a)",
         "V (return to go: +1 at the grab, −0.01 per primitive)", False, "learned_ql"),
        ("fig20_V_QG.png", learned.get("V_G"), "Fig. 20 — TDRL: V_G(s) = max_a Q_G(s, a) "
         "(white: Q_G never used there)", "V_G (same units as Fig. 19)", False, "learned_tdrl"),
        ("fig22_QG_grab_adv.png", learned.get("grab_adv_G"), "Fig. 22 — TDRL: Q_G(s, grab) − "
         "max_a≠grab Q_G(s, a)", "Q difference (return units)", True, "learned_tdrl"),
        ("fig23_prior_Q_grab_adv.png", priors.q_grab_adv, "Fig. 23 — prior Q⁻_G(s, grab) − "
         "max_a≠grab Q⁻_G(s, a)", "Q⁻ difference (return units)", True, "priors"),
        ("fig24_prior_Ha_grab_adv.png", priors.ha_grab_adv, "Fig. 24 — prior H⁻_a(grab) − "
         "max_a≠grab H⁻_a (action outcomes as subgoals)", "H⁻ difference", True, "priors"),
    ]
    for name, grid, title, label, div, footer in specs:
        paths.append(heatmap(nothing if grid is None else grid, layout, out / name,
                             title=title, label=label, footer=footers[footer], diverging=div))
    paths.append(fig21(out / "fig21_H_final_goal.png", layout, priors, footers["priors"]))
    return paths


def fig21(path: Path, layout: Layout, priors: PriorMaps, footer: str) -> Path:
    """Two panels: H⁻ of the best visible door; 1 / max(1, best visible H⁻)."""
    walls = np.asarray(layout.walls)
    fig, axes = plt.subplots(1, 2, figsize=(11.5, 5.2))
    panels = ((priors.best_door_h, "(a) H⁻ of the best visible door (white: none visible)",
               "H⁻ (prior utility, eq. 1, p = 2)"),
              (priors.gold_relative_h, "(b) gold's H (= 1 by eq. 1) relative to the best "
               "visible instance: 1 / max(1, max H⁻)", "relative H of the final goal"))
    for ax, (grid, title, label) in zip(axes, panels, strict=True):
        cmap = plt.get_cmap("viridis").with_extremes(bad="white")
        image = ax.imshow(np.ma.masked_invalid(np.where(walls, np.nan, grid)), cmap=cmap,
                          interpolation="nearest")
        ax.imshow(np.ma.masked_where(~walls, walls.astype(float)),
                  cmap=ListedColormap(["0.25"]), interpolation="nearest")
        ax.plot(layout.gold[1], layout.gold[0], marker="*", markerfacecolor="none",
                markeredgecolor="k", markersize=16, ls="none")
        fig.colorbar(image, ax=ax, label=label, shrink=0.8)
        ax.set_title(title, fontsize=8.5)
        ax.set_xlabel("column (cell)")
        ax.set_ylabel("row (cell)")
    fig.suptitle("Fig. 21 — the priors have no H net for the gold (H_G = 1 by construction): "
                 "shown instead", fontsize=9)
    return finish_figure(fig, path, footer)


def curve_figures(out: Path, records: Mapping[str, Sequence[Record]], footer: str
                  ) -> list[Path]:
    """Figs. 14–18 from the sweep's records."""
    made = [fig14(records, out / "fig14_learning_curves.png", footer),
            fig14(records, out / "fig14_thesis_score.png", footer, thesis=True),
            fig15(records, out / "fig15_median_iqr.png", footer),
            fig16(records, out / "fig16_first_episode_hist.png", footer),
            fig17(records, out / "fig17_split_corners.png", footer),
            fig18(records, out / "fig18_single_run.png", footer)]
    return [p for p in made if p is not None]
