"""`tdrl-mj demo`: the main job on an embedded default, as `make demo` runs it.

On worlds of the held-out families (M9, M10 — maps the shipped priors never saw), on real
MuJoCo physics, the thesis's TDRL and TDRL+ (with our departures, `docs/ALGORITHM.md`),
both with the shipped default priors, against flat Q(λ), a few episodes each on the same
paired tasks. It prints each method's first-episode primitives and their ratio to Q(λ)'s,
writes a learning-curve PNG and one recorded episode video of TDRL, and says where.
"""

from __future__ import annotations

import argparse
import statistics
import time
from pathlib import Path

import numpy as np

from tdrl_mj.cli import validate
from tdrl_mj.experiments.runner import run_task
from tdrl_mj.experiments.tasks import RunSlot, make_tasks
from tdrl_mj.experiments.video import record_task_video
from tdrl_mj.world.describe import describe

DEFAULT_OUT = "demo_out"
METHODS = ("ql", "tdrl", "tdrl_plus")
LABELS = {"ql": "flat Q(λ)", "tdrl": "TDRL (the thesis's)", "tdrl_plus": "TDRL+ (ours)"}


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "demo", help="TDRL and TDRL+ vs flat Q(λ) on held-out worlds, on physics (make demo)")
    parser.add_argument("--runs", default="4", help="paired tasks (default 4)")
    parser.add_argument("--episodes", default="8", help="episodes per run (default 8)")
    parser.add_argument("--backend", default="physics", help="physics (default) | grid")
    parser.add_argument("--out", default=DEFAULT_OUT, help="where the PNG and mp4 go")
    parser.add_argument("--no-video", action="store_true", help="skip the episode video")
    parser.set_defaults(func=run_demo)


def run_demo(args: argparse.Namespace) -> int:
    """Run both methods on the paired tasks, print and plot the result, film one episode."""
    runs = validate.runs(args.runs)
    episodes = validate.episodes(args.episodes)
    backend = validate.backend(args.backend)
    began = time.perf_counter()
    out = validate.out_dir(args.out)
    out.mkdir(parents=True, exist_ok=True)
    slots = make_tasks(("M9", "M10"), runs, base_seed=0)
    print(f"First task, {slots[0].task.id} (held-out family; the priors never saw it):")
    print(describe(slots[0].task.layout()))
    curves: dict[str, list[list[float]]] = {m: [] for m in METHODS}
    firsts: dict[str, list[int]] = {m: [] for m in METHODS}
    for slot in slots:
        for method in curves:
            record = run_task(slot.task, method, episodes=episodes, backend=backend,
                              seed=slot.agent_seed, run_index=slot.index)
            curves[method].append([e.ratio for e in record.episodes])
            firsts[method].append(record.episodes[0].primitives)
            print(f"  {slot.task.id:<12} {method:<9} first episode "
                  f"{record.episodes[0].primitives:>6} primitives "
                  f"(optimal {record.optimal}), last {record.episodes[-1].primitives}")
    _print_summary(firsts)
    png = _plot(curves, out / "learning_curve.png", backend)
    print(f"learning curve: {png}")
    if not args.no_video:
        print(f"episode video:  {_video(slots[0], out, backend, episodes)}")
    print(f"demo finished in {time.perf_counter() - began:.0f} s")
    return 0


def _print_summary(firsts: dict[str, list[int]]) -> None:
    medians = {m: statistics.median(v) for m, v in firsts.items()}
    ratios = ", ".join(f"{LABELS[m]} / Q(λ) = {medians[m] / medians['ql']:.2f}"
                       for m in METHODS[1:])
    print("median first-episode primitives: "
          + ", ".join(f"{LABELS[m]} {medians[m]:.0f}" for m in METHODS)
          + f"  ({ratios}; over {len(firsts['ql'])} paired tasks)")


def _plot(curves: dict[str, list[list[float]]], path: Path, backend: str) -> Path:
    import matplotlib  # heavy: only the demo's plot needs it

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 4), dpi=120)
    for method, runs in curves.items():
        data = np.array(runs)
        episodes = np.arange(1, data.shape[1] + 1)
        median = np.median(data, axis=0)
        ax.plot(episodes, median, marker="o", label=LABELS[method])
        ax.fill_between(episodes, data.min(axis=0), data.max(axis=0), alpha=0.2)
    ax.set_yscale("log")
    ax.set_xlabel("episode")
    ax.set_ylabel("primitives / optimal (log)")
    ax.set_title(f"Held-out worlds, {backend} backend: median and range of "
                 f"{len(curves['ql'])} paired runs", fontsize=9)
    ax.axhline(1.0, color="grey", lw=0.8, ls="--")
    ax.legend()
    fig.text(0.01, 0.01, "made by: tdrl-mj demo", fontsize=7, color="grey")
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    return path


def _video(slot: RunSlot, out: Path, backend: str, episodes: int) -> Path:
    path = out / f"tdrl_{slot.task.id}.mp4"
    return record_task_video(slot.task, "tdrl", path, backend=backend,
                             episodes_before=episodes - 1, seed=slot.agent_seed)
