"""`tdrl-mj bench priors`: the prior training inline and on local workers, side by side.

The reproduction trains its prior set (both corner variants) before anything else can run,
and a second set for step g that differs only in `TrainConfig.gold_samples`. Two ways make
that cheaper, both without changing a bit of either set:

- **workers**: the tasks are learned as one job each and the variants trained as one job
  each on a local executor (`train_priors(executor=...)`), against all of it inline;
- **shared tasks**: the second set starts from the first set's learned tasks
  (`train_priors(learned=...)`), against learning them again.

Each pair runs in alternating order (inline first, then the other; the fastest of the
repeats counts), and the sets each pair makes are compared file for file: the bench fails
loudly if a faster way trained something else.
"""

from __future__ import annotations

import tempfile
import time
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path

from tdrl_mj.experiments.executor import LocalExecutor
from tdrl_mj.experiments.tasks import HELD_OUT_FAMILIES, PRIOR_TASKS, TRAIN_FAMILIES, make_tasks
from tdrl_mj.experiments.training import TrainConfig, TrainResult, train_priors
from tdrl_mj.world.layout import Layout

WORKERS = 2
"""The workers the reproduction's 2-core budget gives the training."""


def _tasks(quick: bool) -> tuple[list[Layout], list[Layout], TrainConfig]:
    """The reproduction's training and held-out tasks and settings (--quick: fewer tasks,
    fewer epochs)."""
    count, held, cfg = (8, 2, replace(TrainConfig(), epochs=10)) if quick else (
        PRIOR_TASKS, 8, TrainConfig())
    layouts = [s.task.layout() for s in make_tasks(TRAIN_FAMILIES, count, 0)]
    heldout = [s.task.layout() for s in make_tasks(HELD_OUT_FAMILIES, held, 0)]
    return layouts, heldout, cfg


def _saved(result: TrainResult, where: Path) -> dict[str, bytes]:
    for variant, priors in result.priors.items():
        priors.save(where / variant)
    return {str(p.relative_to(where)): p.read_bytes() for p in sorted(where.rglob("*"))
            if p.is_file()}


def _timed(train: Callable[[], TrainResult]) -> tuple[float, TrainResult]:
    began = time.perf_counter()
    result = train()
    return time.perf_counter() - began, result


def _pair(name: str, slow: Callable[[], TrainResult], fast: Callable[[], TrainResult],
          repeats: int, scratch: Path) -> tuple[float, float, TrainResult]:
    """Both ways `repeats` times in alternation; their fastest, after checking that every
    repeat saved the same files."""
    best = [float("inf"), float("inf")]
    files: dict[str, bytes] | None = None
    kept: TrainResult | None = None
    for r in range(repeats):
        for k, train in enumerate((slow, fast)):
            seconds, result = _timed(train)
            best[k] = min(best[k], seconds)
            saved = _saved(result, scratch / f"{name}-{r}-{k}")
            if files is None:
                files, kept = saved, result
            elif saved != files:
                raise AssertionError(f"bench priors: the two ways of '{name}' saved different "
                                     "prior sets")
    assert kept is not None
    return best[0], best[1], kept


def print_bench_priors(quick: bool = False) -> None:
    layouts, heldout, cfg = _tasks(quick)
    repeats = 2 if quick else 1
    print(f"prior training: {len(layouts)} tasks of {','.join(TRAIN_FAMILIES)} "
          f"(+{len(heldout)} held-out), both variants, {cfg.epochs} epochs; "
          f"fastest of {repeats} in alternation")
    executor = LocalExecutor(WORKERS, keep_pool=True)
    try:
        with tempfile.TemporaryDirectory() as tmp:
            scratch = Path(tmp)
            inline, pooled, first = _pair(
                "workers", lambda: train_priors(layouts, seed=0, cfg=cfg, heldout=heldout),
                lambda: train_priors(layouts, seed=0, cfg=cfg, heldout=heldout,
                                     executor=executor), repeats, scratch)
            print(f"inline              : {inline:7.1f} s")
            print(f"{WORKERS} workers           : {pooled:7.1f} s  ({inline / pooled:.2f} × "
                  "faster, the same sets bit for bit; the first repeat starts the pool)")
            gold = replace(cfg, gold_samples="in_sight")
            fresh, shared, _ = _pair(
                "shared", lambda: train_priors(layouts, seed=0, cfg=gold, variants=("unsplit",),
                                               heldout=heldout),
                lambda: train_priors(layouts, seed=0, cfg=gold, variants=("unsplit",),
                                     heldout=heldout, learned=first.tasks), repeats, scratch)
            print(f"gold set, inline    : {fresh:7.1f} s")
            print(f"  from shared tasks : {shared:7.1f} s  ({fresh / shared:.2f} × faster, "
                  "the same set bit for bit)")
    finally:
        executor.close()
