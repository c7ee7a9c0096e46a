"""A sweep: every method × every paired run slot, executed anywhere, stored run by run.

`plan` lists the runs a config asks for that the store does not hold yet (slot-major, so a
sweep stopped early still holds *paired* runs of every method); `run_sweep` executes them
with any executor and writes each record as it arrives, in this process only (workers never
touch the directory, so two of them cannot race on a file). `execute_run` is the pure,
picklable unit of work: a `RunSpec` in, a record dict out.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from tdrl_mj.experiments.executor import Executor, LocalExecutor
from tdrl_mj.experiments.metrics import MethodSummary, summarize
from tdrl_mj.experiments.runner import run_task
from tdrl_mj.experiments.store import SweepConfig, SweepStore
from tdrl_mj.experiments.tasks import Task, TaskError


@dataclass(frozen=True)
class RunSpec:
    """Everything one run depends on; small and picklable (sent to workers)."""

    method: str
    task: Task
    agent_seed: int
    run_index: int
    episodes: int
    backend: str
    max_primitives: int
    size: int
    agent_kwargs: dict[str, Any] = field(default_factory=dict)


def execute_run(spec: RunSpec) -> dict[str, Any]:
    """Run one spec and return its JSON-able record (the function workers execute)."""
    record = run_task(spec.task, spec.method, episodes=spec.episodes, backend=spec.backend,
                      seed=spec.agent_seed, max_primitives=spec.max_primitives,
                      agent_kwargs=spec.agent_kwargs, size=spec.size,
                      run_index=spec.run_index)
    return record.to_dict()


def holds_runs(sweep: SweepConfig, config: SweepConfig) -> bool:
    """Whether `sweep`'s records hold every run of the smaller sweep `config`: the same
    tasks (families, maps, seed, size) and agent seeds for at least its runs, the same
    backend and cap, every method of `config` with the same settings, and at least its
    episodes. A run's first episodes do not depend on how many follow, so those records cut
    to `config`'s episodes (`first_episodes`) are `config`'s runs (tests/test_sizes.py
    runs both and compares them)."""
    return (sweep.backend == config.backend and sweep.families == config.families
            and sweep.maps == config.maps and sweep.seed == config.seed
            and sweep.size == config.size and sweep.max_primitives == config.max_primitives
            and sweep.runs >= config.runs and sweep.episodes >= config.episodes
            and all(m in sweep.methods and sweep.kwargs_for(m) == config.kwargs_for(m)
                    for m in config.methods))


def first_episodes(record: Mapping[str, Any], episodes: int) -> dict[str, Any]:
    """A run record cut to its first `episodes` episodes (see `holds_runs`); its wall time
    is theirs."""
    kept = list(record["episodes"][:episodes])
    return {**record, "episodes": kept,
            "wall_time": sum(float(e.get("wall_time", 0.0)) for e in kept)}


def check_tasks(config: SweepConfig) -> None:
    """Generate every map once up front, so a bad family/seed fails here in one line
    (`TaskError`) instead of inside a worker halfway through the sweep."""
    try:
        for slot in config.slots():
            slot.task.layout(size=config.size)
    except ValueError as exc:  # LayoutError and generation errors are ValueErrors
        raise TaskError(str(exc).splitlines()[0]) from None


def all_specs(config: SweepConfig) -> list[RunSpec]:
    """Every run of the sweep, slot-major (run 0 of every method, then run 1, ...)."""
    return [RunSpec(method=method, task=slot.task, agent_seed=slot.agent_seed,
                    run_index=slot.index, episodes=config.episodes, backend=config.backend,
                    max_primitives=config.max_primitives, size=config.size,
                    agent_kwargs=config.kwargs_for(method))
            for slot in config.slots() for method in config.methods]


def plan(config: SweepConfig, store: SweepStore) -> tuple[list[RunSpec], int]:
    """(runs still to do, number already finished); `StoreError` when a finished run was
    made with another agent configuration than its method's now (`ResultsStore.unfinished`)."""
    specs = all_specs(config)
    todo = store.unfinished(specs)
    return todo, len(specs) - len(todo)


@dataclass
class SweepResult:
    store: SweepStore
    completed: int
    """Runs executed by this call."""
    skipped: int
    """Runs found finished and not redone."""


def run_sweep(config: SweepConfig, out: Path | str, *, executor: Executor | None = None,
              on_record: Callable[[dict[str, Any]], None] | None = None,
              on_plan: Callable[[int, int], None] | None = None,
              transform: Callable[[dict[str, Any]], dict[str, Any]] | None = None
              ) -> SweepResult:
    """Execute what `out` lacks of `config`; `on_plan(todo, done)` is called once before
    the first run, `on_record(record)` after each record is safely on disk. `transform`
    makes the stored form of a record (the reproduction's compaction): written once."""
    return run_sweeps([(config, out)], executor=executor, on_record=on_record,
                      on_plan=on_plan, transform=transform)[0]


def execute_tagged(item: tuple[int, RunSpec]) -> tuple[int, dict[str, Any]]:
    """`execute_run` of a (sweep index, spec) pair, the index passed through: the unit of
    work of `run_sweeps`, which sends the runs of several sweeps to one executor."""
    index, spec = item
    return index, execute_run(spec)


def run_sweeps(sweeps: Sequence[tuple[SweepConfig, Path | str]], *,
               executor: Executor | None = None,
               on_record: Callable[[dict[str, Any]], None] | None = None,
               on_plan: Callable[[int, int], None] | None = None,
               transform: Callable[[dict[str, Any]], dict[str, Any]] | None = None
               ) -> list[SweepResult]:
    """`run_sweep` of every (config, out) at once: their runs go to `executor` as one
    queue, the sweeps in the order given (each slot-major), so a worker that finishes
    early takes the next sweep's runs instead of waiting for the slowest run of this one
    (put the sweeps of long runs first). Each record is written to its own sweep's
    directory as it arrives; the records are those each sweep gets run alone (a run is a
    pure function of its spec; tests/test_sweep.py compares the two). `on_plan(todo,
    done)` is called once, with the totals."""
    stores = [SweepStore.open(out, config) for config, out in sweeps]
    plans = [plan(config, store) for (config, _), store in zip(sweeps, stores, strict=True)]
    if on_plan is not None:
        on_plan(sum(len(todo) for todo, _ in plans), sum(done for _, done in plans))
    items = [(index, spec) for index, (todo, _) in enumerate(plans) for spec in todo]
    completed = [0] * len(stores)
    for _, (index, record) in (executor or LocalExecutor(1)).imap(execute_tagged, items):
        if transform is not None:
            record = transform(record)
        stores[index].write(record)
        completed[index] += 1
        if on_record is not None:
            on_record(record)
    return [SweepResult(store, n, done)
            for store, n, (_, done) in zip(stores, completed, plans, strict=True)]


def summaries(config: SweepConfig, store: SweepStore, *, reps: int = 2_000,
              seed: int = 0) -> list[MethodSummary]:
    """Per-method summary of the finished runs, stratified by map family."""
    rng = np.random.default_rng(seed)
    out = []
    for method in config.methods:
        records = store.records(method)
        if records:
            strata = [r["task"]["family"] for r in records]
            out.append(summarize(records, method=method, strata=strata, reps=reps, rng=rng))
    return out
