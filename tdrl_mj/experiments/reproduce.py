"""The thesis's experiments (§4.2–4.3) end to end, into one directory (`tdrl-mj reproduce`,
whose options `tdrl_mj.cli.reproduce` turns into `Settings`).

    tdrl-mj reproduce                       # full profile: physics, 30 paired runs, E = 40
    tdrl-mj reproduce --backend grid        # the same on the exact grid model
    tdrl-mj reproduce --quick --out /tmp/r  # grid, 2 runs, 6 episodes, tiny priors (< 60 s)

Seven steps (eight on the physics), each timed and printed:

a. **priors** — `train_priors` on the training families M1–M8 (seeded, small), both corner
   variants, into ``<out>/priors`` (skipped when that directory holds priors of the same
   training spec; refused when it holds others), or ``--priors DIR`` to reuse a set; on the
   sweeps' workers (the same set bit for bit as inline);
b. **sweep** — 30 paired runs each on the held-out families M9, M10 (half transposed)
   through `run_sweep` into ``<out>/sweep`` (resumable, any executor): on the grid every
   method of `SWEEP_METHODS` (`ql`, the thesis's `tdrl` and its three ablations,
   `tdrl_plus` and its versions of them, `tdrl_plus` less each departure); on the physics
   `PHYSICS_METHODS` (`ql`, `tdrl`, `tdrl_plus`), for C1 and C2 in MuJoCo;
b′. **sweep_grid** (physics only) — every method of `SWEEP_METHODS` on the exact grid
   model, same tasks and seeds, into ``<out>/sweep_grid``: C1–C6, the departures and the
   curves are judged there;
g. **gold** — what the gold's priors know (`repro_gold`): a prior set that differs from
   step a's only in `TrainConfig.gold_samples` (the other setting, unsplit), trained in the
   background (from step a's learned tasks when step a trained now) into
   ``<out>/priors_gold_<setting>``, and the TDRL methods of C1–C5 rerun with it on the
   complete sweep's run slots into ``<out>/gold/<setting>`` (grid; skipped under --priors);
c. **table1** — `ql`, `tdrl`, `tdrl_plus`, 30 paired runs on the thesis's own Table 1 world
   (half transposed, the grid model) into ``<out>/table1``;
c′. **sizes** — the size sweep (`repro_sizes`): `ql`, `tdrl`, `tdrl_plus` on M9/M10 generated
   at sides 17, 25 and 33 with the 17 × 17 priors, first episodes only, 30 paired runs on
   the grid into ``<out>/sizes/grid-<side>``, and on the physics a smaller paired set at
   side 25 into ``<out>/sizes/physics-25``; side 17 is read from the main sweeps' first
   episodes, which are those runs (`sweep.holds_runs`);
c″. **baseline** (full profile) — the deep-RL baseline (`repro_baseline`): `sb3_dqn`
   pretrained into ``<out>/sb3_dqn`` (in the background from the start) on the priors'
   tasks and primitive budget, then run on a paired subset of the sweep's slots into
   ``<out>/baseline/<backend>``; `ql`, `tdrl` and `tdrl_plus` there are the main sweeps'
   own runs, cut to those episodes. Its runs share one queue, and so one step
   (``sizes+baseline``), with step c′'s (`run_sizes_and_baseline`);
d. **maps** — a few runs of `ql` and `tdrl` on the Table 1 world, their value maps
   extracted after learning, into ``<out>/maps`` (resumable the same way);
e. **outputs** — ``figures/*.png`` (Figs. 14–24), ``table2.md``, ``REPORT.md`` and
   ``claims.json``, all computed from the records (`repro_stats`).

Re-running the same command does no finished run again; it redraws the outputs.

**Episodes per run (E = 40) and the cap (6,000 primitives per episode)**, measured.
Flat Q(λ) becomes near-optimal (5 episodes ≤ 1.1 × optimal) at episode 17–32 (median 23.5)
on M9/M10 (30 paired grid runs, E = 50), so E must reach ~37 for the baseline's near-optimal
claim to be measurable; E = 40 does (28 of 30 ql runs get there) and costs 20 % less than
50. The cap: no `ql` first episode measured exceeded 4,540 primitives (39 runs; thesis
Fig. 16: up to ~160 × an optimum of ~25), so 6,000 cuts no real first episode. It matters
where a method gets stuck: every capped episode costs the full cap (REPORT.md counts them
per method).

Wall time of every invocation is in ``<out>/timing.json`` and in REPORT.md. The twelve
methods of that time (`SWEEP_METHODS` has thirteen now) on the physics took 1,323 s on 2
workers (the sweep alone 1,228 s, 2026-12-17), over twice the 10-minute budget; hence steps
b and b′.
"""

from __future__ import annotations

import contextlib
import copy
import functools
import json
import multiprocessing
import os
import sys
import time
from collections.abc import Callable, Iterator, Sequence
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any

from tqdm import tqdm

from tdrl_mj.agents.sb3.model import PretrainedError
from tdrl_mj.agents.tdrl import plus_ablation
from tdrl_mj.agents.tdrl.config import DEPARTURES, TDRLConfig
from tdrl_mj.agents.tdrl.priors import Priors, PriorsError, resolve_priors
from tdrl_mj.experiments import (
    repro_baseline,
    repro_figures,
    repro_gold,
    repro_maps,
    repro_report,
    repro_sizes,
)
from tdrl_mj.experiments.executor import Executor, make_executor
from tdrl_mj.experiments.pretrain_sb3 import prepare_pretrained, pretrain_spec
from tdrl_mj.experiments.repro_report import (
    Provenance,
    claims_json,
    priors_fit_section,
    write_report,
)
from tdrl_mj.experiments.repro_stats import METHODS, analyse
from tdrl_mj.experiments.runner import fields_before
from tdrl_mj.experiments.store import (
    SweepConfig,
    SweepStore,
    atomic_directory,
    atomic_write_json,
    git_commit,
    git_dirty,
    setting_changes,
)
from tdrl_mj.experiments.sweep import (
    check_tasks,
    first_episodes,
    holds_runs,
    run_sweeps,
)
from tdrl_mj.experiments.tasks import (
    HELD_OUT_FAMILIES,
    PRIOR_TASKS,
    TRAIN_FAMILIES,
    make_tasks,
)
from tdrl_mj.experiments.training import LearnedTasks, TrainConfig, train_priors
from tdrl_mj.experiments.versions import lock_hash
from tdrl_mj.world.generate import DEFAULT_SIZE

DEFAULT_OUT = "results"
SWEEP_METHODS: tuple[str, ...] = (*METHODS, *(plus_ablation(d) for d in DEPARTURES))
"""Step b's methods: the thesis's five, `tdrl_plus` and its versions of the ablations, and
`tdrl_plus` less each departure (what each departure buys)."""
PHYSICS_METHODS: tuple[str, ...] = ("ql", "tdrl", "tdrl_plus")
"""With ``--backend physics``, the methods step b runs on MuJoCo: flat Q(λ), the thesis's TDRL
and TDRL+ (C1 and C2 on the physics); every method of `SWEEP_METHODS` then also runs on
the exact grid model (step b′, `GRID_SWEEP`), where C1–C6 are judged. Twelve methods (of the
time) on the physics took 1,228 s of the 10-minute budget alone."""
GRID_SWEEP = "sweep_grid"
"""Step b′'s directory (physics profile only; with ``--backend grid`` step b is that sweep)."""
TABLE1_LAYOUT = "thesis_table1"
TABLE1_METHODS: tuple[str, ...] = ("ql", "tdrl", "tdrl_plus")
"""Step c's methods on the thesis's own world (C1 and C2 there, for both families)."""
TABLE1_BACKEND = "grid"
"""Step c runs on the exact grid model, which agrees with the physics cell for cell (tested),
to keep the whole reproduction within its time budget."""
PRIORS_SPEC = "reproduce_priors.json"
DROPPED_LOG_KEYS = ("subgoals", "abandonments")
"""Per-decision lists of TDRL's episode log (up to 400 entries each): dropped from the
stored records, which keep the counts ('decisions', 'abandon_count'), so 150 runs stay a few
MB instead of ~60 MB."""


@dataclass(frozen=True)
class Profile:
    """The defaults of one profile; command-line options override the first three."""

    name: str
    backend: str
    runs: int
    episodes: int
    max_primitives: int
    map_runs: int
    prior_tasks: int
    table1_runs: int
    size_runs: int = 0
    """Paired runs per side of the size sweep on the grid (`repro_sizes`)."""
    sizes: tuple[int, ...] = repro_sizes.SIZES
    """The sides of the size sweep."""
    physics_size_runs: int = 0
    """Under a physics invocation, paired runs per side of `physics_sizes` on the physics;
    side 17 on the physics is always the physics sweep's runs (`size_configs`)."""
    physics_sizes: tuple[int, ...] = ()
    baseline: bool = False
    """Run the deep-RL baseline (`repro_baseline`): its pretraining alone costs minutes."""
    baseline_shapes: dict[str, tuple[int, int]] = field(
        default_factory=lambda: dict(repro_baseline.SHAPES))
    """(paired runs, episodes) of the baseline per backend; at most the main sweeps' own,
    so that Q(λ), TDRL and TDRL+ are read from them (`source_for`)."""
    baseline_budget: int | None = None
    """At most this many pretraining primitives for `sb3_dqn` (None: the priors' own count,
    the comparison the baseline is for; the smoke profile only caps it)."""
    train: dict[str, Any] = field(default_factory=dict)
    """`TrainConfig` overrides."""
    prior_heldout_tasks: int = 8
    """Tasks of the held-out families that score the trained nets (`training.heldout_fit`)."""


QUICK_TRAIN: dict[str, Any] = {"hidden": 8, "epochs": 5, "extra_starts": 2, "max_episodes": 40,
                               "achievability_tasks": 2, "achievability_episodes": 1,
                               "achievability_max_primitives": 2_000}
"""Tiny priors (`TrainConfig` overrides) for the quick and smoke profiles."""

PROFILES = {
    "full": Profile("full", "physics", 30, 40, 6_000, 3, PRIOR_TASKS, 30, size_runs=30,
                    physics_size_runs=repro_sizes.PHYSICS_RUNS,
                    physics_sizes=repro_sizes.PHYSICS_SIZES, baseline=True),
    "quick": Profile("quick", "grid", 2, 6, 5_000, 1, 8, 2, size_runs=2, sizes=(17, 21),
                     train=QUICK_TRAIN, prior_heldout_tasks=2),
    "smoke": Profile("smoke", "physics", 2, 3, 6_000, 1, 8, 2, size_runs=1, sizes=(17, 21),
                     physics_size_runs=1, physics_sizes=(21,), baseline=True,
                     baseline_shapes={"grid": (1, 2), "physics": (1, 1)},
                     baseline_budget=3_000, train=QUICK_TRAIN, prior_heldout_tasks=2),
}
"""`full` is the reproduction; `quick` the CI smoke run of the grid profile (``--quick``);
`smoke` every step and branch of the full profile — the physics sweep beside the grid's,
the physics size set, the baseline read partly from the sweeps — at toy sizes, for the
tests (Python only: it shows nothing worth reading)."""


@dataclass(frozen=True)
class Settings:
    """A resolved invocation: profile, overrides, where, how, and its canonical command."""

    profile: Profile
    out: Path
    backend: str
    runs: int
    episodes: int
    workers: int
    executor: str
    ray_address: str | None
    priors: str | None
    """A prior directory to reuse; None: train into <out>/priors."""
    seed: int
    command: str
    progress: bool = False


# --------------------------------------------------------------------------- timing
def timing_history(out: Path) -> list[dict[str, Any]]:
    """The invocations recorded in `<out>/timing.json`, oldest first (an older file holding
    a single invocation counts as one)."""
    path = Path(out) / "timing.json"
    if not path.is_file():
        return []
    data = json.loads(path.read_text(encoding="utf-8"))
    if "invocations" in data:
        return list(data["invocations"])
    return [data] if "command" in data else []


class Steps:
    """Times the pipeline's steps and prints one line per step."""

    def __init__(self, total: int) -> None:
        self.total, self.seconds, self.notes = total, {}, {}
        self._began = time.perf_counter()

    @contextlib.contextmanager
    def step(self, name: str) -> Iterator[dict[str, str]]:
        note: dict[str, str] = {"text": ""}
        began = time.perf_counter()
        print(f"[{len(self.seconds) + 1}/{self.total}] {name} ...", flush=True)
        yield note
        self.seconds[name] = time.perf_counter() - began
        self.notes[name] = note["text"]
        print(f"[{len(self.seconds)}/{self.total}] {name}: {note['text']} "
              f"({self.seconds[name]:.1f} s)", flush=True)

    def elapsed(self) -> float:
        return time.perf_counter() - self._began


# --------------------------------------------------------------------------- a. priors
@dataclass(frozen=True)
class PriorsInfo:
    dir: Path
    status: str
    spec: dict[str, Any]
    tasks: LearnedTasks | None = field(default=None, compare=False, repr=False)
    """The tasks this invocation learned to train the set (None when it was cached or
    given): step g's set, which differs only in `gold_samples`, starts from them."""


def priors_spec(settings: Settings) -> dict[str, Any]:
    """What decides the trained priors (their cache key): the training settings, and the
    TDRL configuration whose pursuits fill the achievability histograms."""
    cfg = replace(TrainConfig(), **settings.profile.train)
    agent = {k: v for k, v in asdict(TDRLConfig()).items()
             if k not in ("priors", "split_corners")}
    return {"families": list(TRAIN_FAMILIES), "tasks": settings.profile.prior_tasks,
            "seed": settings.seed, "size": DEFAULT_SIZE, "variants": ["unsplit", "split"],
            "train_config": asdict(cfg), "achievability_agent": agent,
            "heldout_families": list(HELD_OUT_FAMILIES),
            "heldout_tasks": settings.profile.prior_heldout_tasks}


def prepare_priors(settings: Settings, executor: Executor | None = None) -> PriorsInfo:
    """Reuse --priors DIR, or the cached <out>/priors, or train them there on `executor`'s
    workers (`PriorsError` when the directory cannot serve: one line for the command
    layer)."""
    if settings.priors is not None:
        for split in (False, True):
            if resolve_priors(settings.priors, split).split_corners != split:
                raise PriorsError(f"{settings.priors} holds one prior set; the sweep "
                                  "needs both variants (unsplit/ and split/ subfolders)")
        return PriorsInfo(Path(settings.priors), "given (--priors)", {"dir": settings.priors})
    return prepare_trained((settings.out / "priors").resolve(), priors_spec(settings),
                           settings, executor=executor)


def gold_priors_spec(spec: dict[str, Any]) -> dict[str, Any]:
    """Step g's prior set: step a's training `spec` with the other `gold_samples`
    (`repro_gold.alternative`), unsplit only."""
    spec = copy.deepcopy(spec)
    spec["train_config"]["gold_samples"] = repro_gold.alternative(
        spec["train_config"]["gold_samples"])
    spec["variants"] = ["unsplit"]
    return spec


def prepare_trained(root: Path, spec: dict[str, Any], settings: Settings, *,
                    executor: Executor | None = None, learned: LearnedTasks | None = None
                    ) -> PriorsInfo:
    """The prior set of `spec` at `root`: cached when its spec file matches, refused when
    the directory holds anything else, else trained there (on `executor`'s workers, from
    `learned` tasks when given: `train_priors` refuses tasks that are not this spec's)."""
    spec_path = root / PRIORS_SPEC
    if spec_path.is_file():
        changes = spec_changes(json.loads(spec_path.read_text(encoding="utf-8")), spec)
        if changes:
            raise PriorsError(f"{root} holds priors trained with other settings "
                              f"({', '.join(changes)}); use another --out, or --priors "
                              f"{root} to reuse them as they are")
        return PriorsInfo(root, "cached (same training spec, not retrained)", spec)
    if root.exists() and any(root.iterdir()):
        raise PriorsError(f"{root} is not empty and has no {PRIORS_SPEC} (use another --out)")
    tasks = train_into(root, spec, settings, executor=executor, learned=learned)
    return PriorsInfo(root, "trained by this invocation", spec, tasks)


def spec_changes(stored: dict[str, Any], spec: dict[str, Any]) -> list[str]:
    """How a cached prior set's training spec differs from `spec`, by the rule run records
    are checked by (`store.setting_changes`): a TDRL setting added since the set was trained
    reads as what it ran with (`runner.fields_before`), so a field that leaves the
    achievability agent's behaviour alone does not force every cached set to be retrained,
    and one that changed it does."""
    return setting_changes(stored, spec,
                           before={"achievability_agent": fields_before(TDRLConfig)})


def train_into(root: Path, spec: dict[str, Any], settings: Settings, *,
               executor: Executor | None = None, learned: LearnedTasks | None = None
               ) -> LearnedTasks | None:
    """Train the spec's variants and save them; the spec file is written last (marks
    success). Returns the tasks learned for it (`TrainResult.tasks`)."""
    slots = make_tasks(spec["families"], spec["tasks"], spec["seed"])
    layouts = [s.task.layout(size=spec["size"]) for s in slots]
    held = (make_tasks(spec["heldout_families"], spec["heldout_tasks"], spec["seed"])
            if spec["heldout_tasks"] else [])
    heldout = [s.task.layout(size=spec["size"]) for s in held]
    cfg = TrainConfig(**spec["train_config"])
    result = train_priors(layouts, seed=spec["seed"], cfg=cfg, variants=spec["variants"],
                          heldout=heldout, executor=executor, learned=learned,
                          meta={"command": settings.command, "families": spec["families"],
                                "task_ids": [s.task.id for s in slots], "size": spec["size"],
                                "heldout_families": spec["heldout_families"],
                                "heldout_task_ids": [s.task.id for s in held]})
    with atomic_directory(root) as staging:   # a killed training leaves no half set
        for variant, priors in result.priors.items():
            priors.save(staging / variant)
        (staging / "COMMAND.txt").write_text(settings.command + "\n", encoding="utf-8")
        atomic_write_json(staging / PRIORS_SPEC, spec)
    return result.tasks


# --------------------------------------------------------------------------- baseline
BASELINE_DIR = "sb3_dqn"


def prepare_baseline(settings: Settings, priors: PriorsInfo) -> tuple[Path, str]:
    """Pretrain (or reuse) the `sb3_dqn` baseline into ``<out>/sb3_dqn``: on the tasks the
    priors were trained on, with the primitives their training spent (their manifest's
    `primitives`); returns the model directory (for ``agent_kwargs={"sb3_dqn": {"model":
    ...}}``) and a status line. `PretrainedError` for a directory of another spec, or priors
    that record no count (trained before the count existed: retrain them)."""
    meta = resolve_priors(priors.dir, False).meta
    budget = meta.get("primitives")
    if not isinstance(budget, int) or budget <= 0:
        raise PretrainedError(f"{priors.dir}: the priors record no primitive count, so the "
                              "baseline's budget is unknown (retrain them with train-priors)")
    if settings.profile.baseline_budget is not None:
        budget = min(budget, settings.profile.baseline_budget)
    spec = pretrain_spec(tasks=int(meta["tasks"]), seed=int(meta["seed"]), budget=budget,
                         size=int(meta.get("size", DEFAULT_SIZE)),
                         families=meta.get("families", TRAIN_FAMILIES))
    root = settings.out / BASELINE_DIR
    _, status = prepare_pretrained(root, spec, command=settings.command)
    return root, status


def baseline_configs(settings: Settings, priors_dir: Path, model_dir: Path
                     ) -> dict[str, SweepConfig]:
    """The baseline's paired sweeps per backend (`repro_baseline`): the grid, and the
    physics too under a physics invocation."""
    kwargs = {**_priors_kwargs(repro_baseline.BASELINE_METHODS, priors_dir),
              "sb3_dqn": {"model": portable_path(model_dir)}}
    backends = ("grid",) if settings.backend == "grid" else ("grid", "physics")
    shapes = settings.profile.baseline_shapes
    return {b: repro_baseline.baseline_config(b, runs=shapes[b][0], episodes=shapes[b][1],
                                              seed=settings.seed,
                                              max_primitives=settings.profile.max_primitives,
                                              size=DEFAULT_SIZE, agent_kwargs=kwargs)
            for b in backends}


def baseline_sources(settings: Settings, sweeps: Sweeps, priors_dir: Path, model_dir: Path
                     ) -> dict[str, Source]:
    """`baseline_configs` as `Source`s: Q(λ), TDRL and TDRL+ read from the sweeps, `sb3_dqn`
    run in ``<out>/baseline/<backend>``."""
    return {b: source_for(sweeps, config, repro_baseline.baseline_dir(b))
            for b, config in baseline_configs(settings, priors_dir, model_dir).items()}


# --------------------------------------------------------------------------- b. sweep
def portable_path(path: Path, base: Path | None = None) -> str:
    """`path` relative to `base` (default: the working directory) when it lies below it, so
    a committed manifest (results/) resumes from any checkout run from its root, and the
    report names files as seen from its own directory."""
    resolved = Path(path).resolve()
    try:
        return str(resolved.relative_to(Path(base or Path.cwd()).resolve()))
    except ValueError:
        return str(resolved)


def sweep_config(settings: Settings, priors_dir: Path, *, backend: str | None = None
                 ) -> SweepConfig:
    """Step b (`backend` None: the invocation's) or b′ ('grid' under a physics invocation)
    on the held-out families: `SWEEP_METHODS`, or `PHYSICS_METHODS` on the physics."""
    backend = settings.backend if backend is None else backend
    methods = PHYSICS_METHODS if backend == "physics" else SWEEP_METHODS
    return SweepConfig(methods=methods, families=HELD_OUT_FAMILIES, runs=settings.runs,
                       episodes=settings.episodes, backend=backend,
                       max_primitives=settings.profile.max_primitives, seed=settings.seed,
                       agent_kwargs=_priors_kwargs(methods, priors_dir))


@dataclass(frozen=True)
class Sweeps:
    """Step b's sweep, and under a physics invocation step b′'s grid sweep beside it."""

    main: SweepConfig
    grid: SweepConfig | None = None

    @property
    def complete(self) -> tuple[SweepConfig, str]:
        """The sweep holding every method of `SWEEP_METHODS` and its directory name: where
        C1–C6, the departures and the curves are computed."""
        return (self.grid, GRID_SWEEP) if self.grid is not None else (self.main, "sweep")

    @property
    def physics(self) -> SweepConfig | None:
        return self.main if self.main.backend == "physics" else None

    def named(self) -> list[tuple[SweepConfig, str]]:
        """Every sweep of the invocation with its directory name."""
        return [(c, n) for c, n in ((self.main, "sweep"), (self.grid, GRID_SWEEP))
                if c is not None]


def sweeps_for(settings: Settings, priors_dir: Path) -> Sweeps:
    main = sweep_config(settings, priors_dir)
    grid = sweep_config(settings, priors_dir, backend="grid") if main.backend != "grid" else None
    return Sweeps(main, grid)


def table1_config(settings: Settings, priors_dir: Path) -> SweepConfig:
    """Step c: `TABLE1_METHODS` on the thesis's Table 1 world, paired, half transposed."""
    return SweepConfig(methods=TABLE1_METHODS, families=(TABLE1_LAYOUT,),
                       runs=settings.profile.table1_runs, episodes=settings.episodes,
                       backend=TABLE1_BACKEND, max_primitives=settings.profile.max_primitives,
                       seed=settings.seed,
                       agent_kwargs=_priors_kwargs(TABLE1_METHODS, priors_dir))


def _priors_kwargs(methods: tuple[str, ...], priors_dir: Path) -> dict[str, dict[str, Any]]:
    return {m: {"priors": portable_path(priors_dir)} for m in methods if m.startswith("tdrl")}


def compact_record(record: dict[str, Any]) -> dict[str, Any]:
    """The record without TDRL's per-decision log lists (see `DROPPED_LOG_KEYS`)."""
    episodes = [{**e, "log": {k: v for k, v in e.get("log", {}).items()
                              if k not in DROPPED_LOG_KEYS}} for e in record["episodes"]]
    return {**record, "episodes": episodes}


def _bar(settings: Settings, desc: str) -> tqdm:
    return tqdm(total=0, unit="run", desc=desc, file=sys.stderr, dynamic_ncols=True,
                disable=True if not settings.progress else None)


def run_reproduction_sweep(settings: Settings, config: SweepConfig, executor: Executor,
                           name: str = "sweep") -> tuple[int, int]:
    """Step b (or c, `name` = its directory); returns (runs done now, runs kept from
    before). Each record is stored once, compacted."""
    return run_reproduction_sweeps(settings, [(config, name)], executor, name)[0]


def run_reproduction_sweeps(settings: Settings, sweeps: Sequence[tuple[SweepConfig, str]],
                            executor: Executor, desc: str) -> list[tuple[int, int]]:
    """`run_reproduction_sweep` of several (config, directory) pairs as one queue
    (`sweep.run_sweeps`, in the order given); returns (done now, kept) of each."""
    bar = _bar(settings, desc)

    def on_plan(todo: int, done: int) -> None:
        bar.reset(total=todo + done)
        bar.update(done)

    try:
        results = run_sweeps([(config, settings.out / name) for config, name in sweeps],
                             executor=executor, on_plan=on_plan,
                             on_record=lambda _record: bar.update(1), transform=compact_record)
    finally:
        bar.close()
    return [(r.completed, r.skipped) for r in results]


# --------------------------------------------------------------------------- g. gold
def gold_setting(priors: PriorsInfo) -> str | None:
    """The `gold_samples` step g measures: the other one than step a's set was trained
    with; None under --priors DIR (the two sets must share one training spec, and DIR's is
    not known)."""
    if "train_config" not in priors.spec:
        return None
    return repro_gold.alternative(priors.spec["train_config"]["gold_samples"])


def gold_priors_root(settings: Settings, setting: str) -> Path:
    """``<out>/priors_gold_<setting>``, resolved: where step g's prior set lives."""
    return (settings.out / repro_gold.priors_dir(setting)).resolve()


def gold_config(settings: Settings, sweeps: Sweeps, setting: str) -> SweepConfig:
    """Step g's paired grid sweep (`repro_gold`) with the set at `gold_priors_root`."""
    kwargs = _priors_kwargs(repro_gold.GOLD_METHODS, gold_priors_root(settings, setting))
    return repro_gold.gold_config(sweeps.complete[0], kwargs)


def start_gold_priors(settings: Settings, priors: PriorsInfo, background: Background) -> None:
    """Step g's prior set, started in the background (nothing under --priors DIR), from the
    tasks step a learned when it trained now (the two specs differ only in what the learned
    tasks teach, `gold_priors_spec`: the set is bitwise the one learned from scratch)."""
    setting = gold_setting(priors)
    if setting is not None:
        background.start("gold priors", functools.partial(prepare_trained,
                                                          learned=priors.tasks),
                         gold_priors_root(settings, setting), gold_priors_spec(priors.spec),
                         settings)


def run_gold(settings: Settings, sweeps: Sweeps, priors: PriorsInfo, executor: Executor,
             background: Background) -> str:
    """Step g: take the other gold-prior set (`start_gold_priors`), run its sweep; the
    step's note."""
    setting = gold_setting(priors)
    if setting is None:
        return "skipped: --priors given (step g trains its set from this invocation's spec)"
    info: PriorsInfo = background.take("gold priors")
    done, kept = run_reproduction_sweep(settings, gold_config(settings, sweeps, setting),
                                        executor, repro_gold.gold_dir(setting))
    return (f"gold priors on {setting} states {info.status}; {done} runs done now, {kept} "
            "kept from before")


# --------------------------------------------------------------------------- c′. sizes
def size_configs(settings: Settings, priors_dir: Path) -> dict[tuple[int, str], SweepConfig]:
    """The size sweep (`repro_sizes`) per (side, backend): every side of the profile on the
    grid; under a physics invocation also side 17 on the physics, with the physics sweep's
    runs (it holds them: `size_sources`), and `physics_sizes` with `physics_size_runs`."""
    kwargs = _priors_kwargs(repro_sizes.SIZE_METHODS, priors_dir)
    profile = settings.profile
    wanted = {(size, "grid"): profile.size_runs for size in profile.sizes}
    if settings.backend == "physics":
        wanted[DEFAULT_SIZE, "physics"] = settings.runs
        wanted.update({(size, "physics"): profile.physics_size_runs
                       for size in profile.physics_sizes})
    return {(size, backend): repro_sizes.size_config(size, backend, runs, settings.seed, kwargs)
            for (size, backend), runs in wanted.items() if runs > 0}


def size_sources(settings: Settings, sweeps: Sweeps, priors_dir: Path
                 ) -> dict[tuple[int, str], Source]:
    """`size_configs`, each read from the main sweep of its backend where that sweep holds
    its runs (side 17 in the full profile), else run in ``<out>/sizes/<backend>-<side>``."""
    return {key: source_for(sweeps, config, repro_sizes.size_dir(*key))
            for key, config in size_configs(settings, priors_dir).items()}


# --------------------------------------------------------------------------- small sweeps
@dataclass(frozen=True)
class Source:
    """A small paired sweep of the reproduction (one side of the size sweep, one backend of
    the baseline) and where its records come from: the methods a main sweep already holds
    (`sweep.holds_runs`, method by method) are read from there, cut to the config's
    episodes; the others run in ``<out>/<directory>``."""

    config: SweepConfig
    directory: str
    sweep: tuple[SweepConfig, str] | None = None
    """(config, directory name) of the main sweep the `served` methods are read from."""
    served: tuple[str, ...] = ()

    @property
    def to_run(self) -> SweepConfig | None:
        """The config of what ``<out>/<directory>`` runs (None: everything is served)."""
        rest = tuple(m for m in self.config.methods if m not in self.served)
        return replace(self.config, methods=rest) if rest else None


def source_for(sweeps: Sweeps, config: SweepConfig, directory: str) -> Source:
    """`config`'s `Source`: the first main sweep that holds any of its methods serves
    those."""
    for sweep, name in sweeps.named():
        served = tuple(m for m in config.methods
                       if holds_runs(sweep, replace(config, methods=(m,))))
        if served:
            return Source(config, directory, (sweep, name), served)
    return Source(config, directory)


def run_sources(settings: Settings, sources: Sequence[Source], executor: Executor,
                desc: str) -> list[tuple[int, int, int]]:
    """Run what no main sweep serves of each source, all as one queue in the order given
    (`run_reproduction_sweeps`: put the long runs first); returns, per source, (runs done
    now, kept from before, read from a main sweep)."""
    own = iter(run_reproduction_sweeps(
        settings, [(s.to_run, s.directory) for s in sources if s.to_run is not None],
        executor, desc))
    return [(*(next(own) if s.to_run is not None else (0, 0)),
             s.config.runs * len(s.served)) for s in sources]


def summed(counts: Sequence[tuple[int, int, int]]) -> tuple[int, int, int]:
    """`run_sources`' counts summed over sources (zeros for none)."""
    done, kept, served = (sum(c[i] for c in counts) for i in range(3))
    return done, kept, served


def load_source(settings: Settings, source: Source) -> dict[str, list[dict[str, Any]]]:
    """A small sweep's records per method: the served ones from their main sweep (its runs
    of the config's slots, cut to its episodes), the rest from its own directory."""
    records = ({} if source.to_run is None else
               load_records(settings, source.to_run, source.directory))
    if source.sweep is not None:
        held = load_records(settings, *source.sweep)
        wanted = {s.task.id for s in source.config.slots()}
        records.update({m: [first_episodes(r, source.config.episodes) for r in held[m]
                            if r["task_id"] in wanted] for m in source.served})
    return {m: records[m] for m in source.config.methods}


SIZES_AND_BASELINE = "sizes+baseline"
"""The step that runs the size sweep and the sb3 baseline as one queue (`run_sources`)."""


def size_order(key: tuple[int, str]) -> tuple[bool, int]:
    """Sort key of the size sweep's (side, backend) sources, slowest runs first: the
    physics, then the bigger sides."""
    side, backend = key
    return backend != "physics", -side


def run_sizes_and_baseline(settings: Settings, sweeps: Sweeps, priors: PriorsInfo,
                           sizes: dict[tuple[int, str], Source], executor: Executor,
                           background: Background) -> str:
    """The size sweep and, in profiles with it, the baseline's runs (its model taken from
    `background`), as one queue: the baseline's 35–50 s runs first, the size sweep's
    first episodes (a few seconds each) behind them, so that no worker waits on the last
    long run (run one after the other, the baseline's six runs on two workers left one
    idle for 10–20 s). Returns the step's note."""
    size_keys = sorted(sizes, key=size_order)
    sources = [sizes[k] for k in size_keys]
    model_note = ""
    backends: dict[str, Source] = {}
    if settings.profile.baseline:
        model_dir, status = background.take("sb3 model")
        backends = baseline_sources(settings, sweeps, priors.dir, model_dir)
        for source in backends.values():
            check_tasks(source.config)
        model_note = f"sb3_dqn model {status}; "
    counts = run_sources(settings, [*backends.values(), *sources], executor,
                         SIZES_AND_BASELINE if backends else "sizes")
    sdone, skept, sserved = summed(counts[len(backends):])
    sides = ", ".join(f"{side} ({backend})" for side, backend in sizes)
    note = (f"{sdone} first-episode runs at sides {sides} done now, {skept} kept from "
            f"before, {sserved} read from the main sweeps")
    if backends:
        bdone, bkept, bserved = summed(counts[:len(backends)])
        note = (f"{model_note}{bdone} baseline runs done now, {bkept} kept from before, "
                f"{bserved} read from the sweeps; size sweep: {note}")
    return note


# --------------------------------------------------------------------------- c. maps
def maps_config(settings: Settings, priors_dir: Path) -> dict[str, Any]:
    """The value-map experiment of step c (its store's manifest config)."""
    return {"layout": repro_maps.MAP_LAYOUT, "methods": list(repro_maps.MAP_METHODS),
            "runs": settings.profile.map_runs, "episodes": settings.episodes,
            "backend": settings.backend, "max_primitives": settings.profile.max_primitives,
            "seed": settings.seed, "transposed": False,
            "agent_kwargs": {"tdrl": {"priors": portable_path(priors_dir)}}}


def run_maps(settings: Settings, config: dict[str, Any], executor: Executor
             ) -> tuple[int, int]:
    """Step c (`StoreError` when <out>/maps holds another map experiment)."""
    return repro_maps.run_map_experiment(settings.out / "maps", config, executor,
                                         compact_record)


# --------------------------------------------------------------------------- d. outputs
def load_records(settings: Settings, config: SweepConfig, name: str = "sweep"
                 ) -> dict[str, list[dict[str, Any]]]:
    """The sweep's records of this config's run slots, per method (compacted)."""
    store = SweepStore(settings.out / name, config)
    wanted = {s.task.id for s in config.slots()}
    return {m: [compact_record(r) for r in store.records(m) if r["task_id"] in wanted]
            for m in config.methods}


def curve_outputs(settings: Settings, records: dict[str, list[dict[str, Any]]],
                  backend: str) -> None:
    """Figs. 14–18 from the sweep's records."""
    n = {len(v) for v in records.values()}
    runs_text = f"{n.pop() if len(n) == 1 else sorted(n)} runs per method"
    footer = (f"{settings.command}  ·  {runs_text}, {backend}, "
              f"E = {settings.episodes}, M9/M10")
    repro_figures.curve_figures(settings.out / "figures", records, footer)


def draw_curve_figures(settings: Settings, config: SweepConfig, name: str) -> None:
    """`curve_outputs` from the records on disk: a `Background` job (about 5 s of one core)
    that draws beside the outputs step's statistics instead of before them."""
    curve_outputs(settings, load_records(settings, config, name), config.backend)


CURVE_FIGURES = "curve figures"
"""`Background`'s name for `draw_curve_figures`."""

TABLE2_PRIORS = "table2 priors"
"""`Background`'s name for `in_world_table2_priors` (about 10 s of one core), started with
the others and taken by the outputs step, so that every invocation, a resume too, trains it
beside other work instead of before Table 2."""


def in_world_table2_priors(settings: Settings) -> Priors:
    """Table 2's capacity row: step a's training settings, on the Table 1 world itself."""
    spec = priors_spec(settings)
    return repro_maps.in_world_priors(TrainConfig(**spec["train_config"]), settings.seed)


def map_outputs(settings: Settings, priors: PriorsInfo, map_config: dict[str, Any],
                in_world: Callable[[], Priors]
                ) -> tuple[repro_maps.Table2Report, dict[str, list[dict[str, Any]]]]:
    """Figs. 19–24 and table2.md, Table 2's capacity row from `in_world()` (the nets of
    `in_world_table2_priors`, asked for last: they may still be training in the
    background); returns (Table 2 measured, the map runs' records)."""
    root = settings.out / "maps"
    recs = {m: repro_maps.map_records(root, m) for m in map_config["methods"]}
    layout = repro_maps.map_layout(0)
    unsplit = resolve_priors(priors.dir, False)
    pmaps = repro_maps.prior_maps(unsplit, layout)
    learned = {"V": repro_maps.mean_map(recs["ql"], "V"),
               "V_G": repro_maps.mean_map(recs["tdrl"], "V_G"),
               "grab_adv_G": repro_maps.mean_map(recs["tdrl"], "grab_adv_G")}
    base = f"{settings.command}  ·  thesis_table1"
    each = f"{settings.episodes} episodes each ({settings.backend})"
    footers = {"learned_ql": f"{base}: mean of {len(recs['ql'])} Q(λ) runs, {each}",
               "learned_tdrl": f"{base}: mean of {len(recs['tdrl'])} TDRL runs, {each}",
               "priors": f"{base}: computed from the priors {priors.dir.name}/unsplit "
                         "(no runs)"}
    repro_figures.map_figures(settings.out / "figures", layout, learned, pmaps, footers)
    table2 = repro_report.write_table2(settings.out / "table2.md", layout,
                                       repro_maps.table2_report(
                                           unsplit, layout, recs["tdrl"], in_world()),
                                       command=settings.command,
                                       priors_dir=portable_path(priors.dir))
    return table2, recs


def provenance(settings: Settings, sweeps: Sweeps, priors: PriorsInfo,
               map_config: dict[str, Any], steps: Steps) -> Provenance:
    """What REPORT.md says about how it was made (timings are filled in last)."""
    config, name = sweeps.complete
    physics = sweeps.physics
    return Provenance(
        command=settings.command, profile=settings.profile.name, git_commit=git_commit(),
        git_dirty=git_dirty(exclude=settings.out),
        sweep_manifest=SweepStore(settings.out / name, config).manifest(), sweep_dir=name,
        physics_manifest=(None if physics is None else
                          SweepStore(settings.out / "sweep", physics).manifest()),
        priors={"dir": portable_path(priors.dir), "status": priors.status, "spec": priors.spec},
        maps_config=map_config, timings={}, step_notes=steps.notes, lock=lock_hash(),
        episodes_note=("E and the cap are chosen and measured in "
                       "tdrl_mj/experiments/reproduce.py (module docstring)."))


def write_outputs(settings: Settings, sweeps: Sweeps, table1: SweepConfig,
                  priors: PriorsInfo, map_config: dict[str, Any], steps: Steps,
                  in_world: Callable[[], Priors] | None = None,
                  curves_drawn: Callable[[], None] | None = None) -> str:
    """Step e: figures, table2.md, claims.json and REPORT.md from the records on disk;
    returns the step's one-line summary. `in_world`: where Table 2's capacity row gets its
    nets (default: `in_world_table2_priors`, trained here); `curves_drawn`: waits for Figs.
    14–18 drawn elsewhere (`draw_curve_figures` in the background; default: drawn here)."""
    began = time.perf_counter()
    (settings.out / "figures").mkdir(parents=True, exist_ok=True)
    config, name = sweeps.complete
    records = load_records(settings, config, name)
    analysis = analyse(records, seed=settings.seed, departures=tuple(DEPARTURES))
    table1_analysis = analyse(load_records(settings, table1, "table1"), seed=settings.seed)
    physics = (None if sweeps.physics is None else
               analyse(load_records(settings, sweeps.physics), seed=settings.seed))
    if curves_drawn is None:
        curve_outputs(settings, records, config.backend)
    table2, map_recs = map_outputs(settings, priors, map_config, in_world or functools.partial(
        in_world_table2_priors, settings))
    claims = {**claims_json(analysis), TABLE1_LAYOUT: claims_json(table1_analysis)}
    if physics is not None:
        claims["physics"] = claims_json(physics)
    sources = size_sources(settings, sweeps, priors.dir)
    size_records = {key: load_source(settings, source) for key, source in sources.items()}
    sizes = repro_sizes.size_rows(size_records, seed=settings.seed)
    search = repro_sizes.search_rows(size_records)
    repro_sizes.size_figure(sizes, settings.out / "figures" / repro_sizes.FIGURE,
                            f"{settings.command}  ·  priors from 17 × 17 worlds, "
                            "first episodes on held-out M9/M10")
    claims["sizes"] = repro_sizes.rows_json(sizes)
    claims["size_search"] = repro_sizes.rows_json(search)
    sizes_served = sorted((*key, source.sweep[1]) for key, source in sources.items()
                          if source.sweep is not None and source.to_run is None)
    baseline, baseline_served = [], []
    if settings.profile.baseline and (settings.out / BASELINE_DIR).is_dir():
        backends = baseline_sources(settings, sweeps, priors.dir, settings.out / BASELINE_DIR)
        baseline = repro_baseline.baseline_rows(
            {b: load_source(settings, source) for b, source in backends.items()},
            seed=settings.seed)
        baseline_served = [(b, source.served, source.sweep[1])
                           for b, source in backends.items() if source.sweep is not None]
        claims["baseline"] = repro_baseline.baseline_json(baseline)
    gold = gold_outputs(settings, sweeps, priors, records)
    if gold is not None:
        claims["gold"] = repro_gold.gold_json(gold)
    atomic_write_json(settings.out / "claims.json", claims)
    if curves_drawn is not None:
        curves_drawn()
    prov = provenance(settings, sweeps, priors, map_config, steps)
    prov.timings = {**steps.seconds, "outputs (before REPORT.md)": time.perf_counter() - began,
                    "total so far": steps.elapsed()}
    prov.history = timing_history(settings.out)
    prov.table1 = table1.to_dict()
    if sweeps.physics is not None:
        prov.physics = sweeps.physics.to_dict()
    write_report(settings.out / "REPORT.md", analysis, prov, table1=table1_analysis,
                 physics=physics,
                 sizes=_joined(repro_sizes.size_section(sizes, served=sizes_served),
                               repro_sizes.search_section(search)),
                 baseline=repro_baseline.baseline_section(baseline, baseline_served),
                 gold=repro_gold.gold_section(gold), table2=table2,
                 priors_fit=priors_fit_section(resolve_priors(priors.dir, False),
                                               portable_path(priors.dir / "unsplit",
                                                             settings.out)),
                 map_runs={m: len(v) for m, v in map_recs.items()},
                 map_seconds=sum(r.get("wall_time", 0.0) for v in map_recs.values()
                                 for r in v))
    return (f"figures, table2.md, REPORT.md in {settings.out} "
            f"(Table 2 agreement {table2.priors.agree}/{table2.priors.total})")


def _joined(*sections: list[str]) -> list[str]:
    """The non-empty sections, a blank line between them."""
    out: list[str] = []
    for lines in sections:
        if lines:
            if out:
                out.append("")
            out.extend(lines)
    return out


def gold_outputs(settings: Settings, sweeps: Sweeps, priors: PriorsInfo,
                 records: dict[str, list[dict[str, Any]]]) -> repro_gold.GoldResult | None:
    """Step g's analysis beside the complete sweep's records (None when it was skipped)."""
    setting = gold_setting(priors)
    if setting is None:
        return None
    other = load_records(settings, gold_config(settings, sweeps, setting),
                         repro_gold.gold_dir(setting))
    return repro_gold.analyse_gold(records, other,
                                   default=priors.spec["train_config"]["gold_samples"],
                                   seed=settings.seed)


BACKGROUND_ENV: dict[str, str] = {"OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1",
                                  "MKL_NUM_THREADS": "1"}
"""`Background`'s process environment on top of ours: one thread per library. A BLAS or
torch thread pool of its own spins on the cores the sweep's workers need (measured: the
physics sweep's runs took a median 1.4 × as long beside a background with default threads)."""


@contextlib.contextmanager
def _environment(values: dict[str, str]) -> Iterator[None]:
    """`values` set in os.environ for the block, every variable restored after it."""
    saved = {k: os.environ.get(k) for k in values}
    os.environ.update(values)
    try:
        yield
    finally:
        for key, value in saved.items():
            if value is None:
                os.environ.pop(key, None)
            else:
                os.environ[key] = value


class Background:
    """Single-threaded preparations started as soon as their inputs exist, in one spawned
    process, so that they overlap the sweeps: step g's prior set, the baseline's sb3
    pretraining and Table 2's in-world nets (2–4 minutes of one core, most of it sb3's);
    last, the learning-curve figures, beside the outputs step's statistics on the other
    core. Beside a sweep that keeps every core busy they cost half their time instead of
    all of it. Jobs run in the order started; `take(name)` waits for one and re-raises its
    error (the same one-line errors as when run in place). Disabled (Ray, or one worker), every
    job runs in place when taken. The jobs that write directories write them atomically
    (`store.atomic_directory`), so closing early (an error, Ctrl-C) kills the process
    without leaving half a directory behind."""

    def __init__(self, enabled: bool) -> None:
        self._pool = None
        if enabled:
            with _environment(BACKGROUND_ENV):   # inherited when the process spawns
                self._pool = multiprocessing.get_context("spawn").Pool(1)
        self._jobs: dict[str, Callable[[], Any]] = {}
        """Started, not yet taken: each gives the job's result when called."""

    def start(self, name: str, job: Callable[..., Any], *args: Any) -> None:
        self._jobs[name] = (self._pool.apply_async(job, args).get if self._pool is not None
                            else functools.partial(job, *args))

    def take(self, name: str) -> Any:
        return self._jobs.pop(name)()

    def close(self) -> None:
        if self._pool is None:
            return
        if self._jobs:           # left unfinished: an earlier step failed
            self._pool.terminate()
        else:
            self._pool.close()
        self._pool.join()


@dataclass
class ReproResult:
    """What an invocation did, for callers from Python (the command prints it instead)."""

    out: Path
    sweep_done: int
    sweep_kept: int
    maps_done: int
    maps_kept: int
    seconds: dict[str, float]
    total_seconds: float


def reproduce(settings: Settings) -> ReproResult:
    """Run steps a–d (see the module doc) and print each step's wall time and the total.

    Raises `PriorsError`, `StoreError` or `TaskError` (one line each) for a directory or
    task that cannot serve; the command layer prints them."""
    settings.out.mkdir(parents=True, exist_ok=True)
    steps = Steps(7 + (settings.backend != "grid"))   # sweep_grid on the physics only
    print(f"reproduce ({settings.profile.name} profile): {settings.command}", flush=True)
    with contextlib.ExitStack() as closing:   # background first, then the pool
        executor = make_executor(settings.executor, workers=settings.workers,
                                 address=settings.ray_address)
        closing.callback(executor.close)
        with steps.step("priors") as note:
            priors = prepare_priors(settings, executor)
            note["text"] = f"{priors.status}: {portable_path(priors.dir)}"
        sweeps = sweeps_for(settings, priors.dir)
        table1 = table1_config(settings, priors.dir)
        sizes = size_sources(settings, sweeps, priors.dir)
        map_config = maps_config(settings, priors.dir)
        for config in (sweeps.main, sweeps.grid, table1, *(s.config for s in sizes.values())):
            if config is not None:
                check_tasks(config)
        background = Background(settings.executor == "local" and settings.workers > 1)
        closing.callback(background.close)
        start_gold_priors(settings, priors, background)
        if settings.profile.baseline:
            background.start("sb3 model", prepare_baseline, settings,
                             replace(priors, tasks=None))   # the tasks: step g's, not sb3's
        background.start(TABLE2_PRIORS, in_world_table2_priors, settings)
        with steps.step("sweep") as note:
            done, kept = run_reproduction_sweep(settings, sweeps.main, executor)
            note["text"] = (f"{done} runs done now, {kept} kept from before "
                            f"({', '.join(sweeps.main.methods)} on the {sweeps.main.backend})")
        if sweeps.grid is not None:
            with steps.step(GRID_SWEEP) as note:
                gdone, gkept = run_reproduction_sweep(settings, sweeps.grid, executor,
                                                      GRID_SWEEP)
                note["text"] = (f"{gdone} runs of all {len(sweeps.grid.methods)} methods on "
                                f"the grid done now, {gkept} kept from before")
                done, kept = done + gdone, kept + gkept
        with steps.step("gold") as note:
            note["text"] = run_gold(settings, sweeps, priors, executor, background)
        with steps.step("table1") as note:
            tdone, tkept = run_reproduction_sweep(settings, table1, executor, "table1")
            note["text"] = (f"{tdone} runs on {TABLE1_LAYOUT} done now, {tkept} kept from "
                            "before")
        with steps.step(SIZES_AND_BASELINE if settings.profile.baseline else "sizes") as note:
            note["text"] = run_sizes_and_baseline(settings, sweeps, priors, sizes, executor,
                                                  background)
        with steps.step("maps") as note:
            mdone, mkept = run_maps(settings, map_config, executor)
            note["text"] = f"{mdone} value-map runs done now, {mkept} kept from before"
        with steps.step("outputs") as note:
            (settings.out / "figures").mkdir(parents=True, exist_ok=True)
            background.start(CURVE_FIGURES, draw_curve_figures, settings, *sweeps.complete)
            note["text"] = write_outputs(settings, sweeps, table1, priors, map_config, steps,
                                         functools.partial(background.take, TABLE2_PRIORS),
                                         functools.partial(background.take, CURVE_FIGURES))
    total = steps.elapsed()
    entry = {"command": settings.command, "seconds": steps.seconds, "total": total,
             "finished": time.strftime("%Y-%m-%dT%H:%M:%S%z")}
    atomic_write_json(settings.out / "timing.json",
                      {"invocations": [*timing_history(settings.out), entry]})
    print(f"total: {total:.1f} s", flush=True)
    return ReproResult(settings.out, done, kept, mdone, mkept, dict(steps.seconds), total)
