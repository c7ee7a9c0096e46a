"""`tdrl-mj reproduce`: the thesis's experiments (§4.2–4.3) end to end, into one directory.

    tdrl-mj reproduce                       # full profile: physics, 30 paired runs, E = 40
    tdrl-mj reproduce --backend grid        # the same on the exact grid model
    tdrl-mj reproduce --quick --out /tmp/r  # grid, 2 runs, 6 episodes, tiny priors (< 60 s)

Four steps, each timed and printed:

a. **priors** — `train_priors` on the training families M1–M8 (seeded, small), both corner
   variants, into ``<out>/priors`` (skipped when that directory holds priors of the same
   training spec; refused when it holds others), or ``--priors DIR`` to reuse a set;
b. **sweep** — `ql`, `tdrl`, `tdrl_no_decomposition`, `tdrl_no_shaping`,
   `tdrl_split_corners`, 30 paired runs each on the held-out families M9, M10 (half
   transposed) through `run_sweep` into ``<out>/sweep`` (resumable, any executor);
c. **maps** — a few runs of `ql` and `tdrl` on the thesis's Table 1 world, their value maps
   extracted after learning, into ``<out>/maps`` (resumable the same way);
d. **outputs** — ``figures/*.png`` (Figs. 14–24), ``table2.md``, ``REPORT.md`` and
   ``claims.json``, all computed from the records (`repro_stats`).

Re-running the same command does no finished run again; it redraws the outputs.

**Episodes per run (E = 40) and the cap (6,000 primitives per episode)**, measured.
Flat Q(λ) becomes near-optimal (5 episodes ≤ 1.1 × optimal) at episode 17–32 (median 23.5)
on M9/M10 (30 paired grid runs, E = 50), so E must reach ~37 for the baseline's near-optimal
claim to be measurable; E = 40 does (28 of 30 ql runs get there) and costs 20 % less than
50. The cap: no `ql` first episode measured exceeded 4,540 primitives (39 runs; thesis
Fig. 16: up to ~160 × an optimum of ~25), so 6,000 cuts no real first episode. It matters
where a method gets stuck: every capped episode costs the full cap. An earlier TDRL of this
build got stuck in 2–5 of 30 tasks per variant (233 capped episodes, 1.4M of the grid
profile's 3.0M primitives); the converging one (TDRLConfig's departures) had 2 capped
episodes, in one run, in the committed physics reproduction (REPORT.md). Wall time of every
invocation is in ``<out>/timing.json``: for the committed ``results/`` the full physics
profile takes ~3.5 min on 2 cores (the sweep ~3 min, with the compiled fast path of
`tdrl_mj.sim.native`), the grid profile under a minute.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import shlex
import sys
import time
from collections.abc import Iterator
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any

try:  # the top-level CLI's error type, so its handler prints us in one line
    from tdrl_mj.cli import CliError
except ImportError:  # pragma: no cover - a build without the top-level CLI

    class CliError(Exception):  # type: ignore[no-redef]
        """An expected, user-facing failure: one line on stderr, exit status 2."""


DEFAULT_OUT = "results"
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
    train: dict[str, Any] = field(default_factory=dict)
    """`TrainConfig` overrides."""


PROFILES = {
    "full": Profile("full", "physics", 30, 40, 6_000, 3, 24, {"achievability_tasks": 8}),
    "quick": Profile("quick", "grid", 2, 6, 5_000, 1, 8,
                     {"hidden": 8, "epochs": 5, "extra_starts": 2, "max_episodes": 40,
                      "achievability_tasks": 2, "achievability_episodes": 1,
                      "achievability_max_primitives": 2_000}),
}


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


# --------------------------------------------------------------------------- command line
def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the `reproduce` subcommand (called by `tdrl_mj.cli`)."""
    p = subparsers.add_parser("reproduce", help="the thesis's experiments end to end: priors, "
                              "sweep, value maps, figures, REPORT.md",
                              description=__doc__.split("\n\n")[0])
    p.add_argument("--quick", action="store_true",
                   help="grid, 2 runs, 6 episodes, tiny priors (CI smoke profile, < 60 s)")
    p.add_argument("--out", default=DEFAULT_OUT, help=f"output directory (default: "
                   f"{DEFAULT_OUT}/)")
    p.add_argument("--workers", default=None,
                   help="parallel workers (default: all CPUs; 1 with --quick)")
    p.add_argument("--executor", default="local", help="local | ray (default: local)")
    p.add_argument("--ray-address", default=None, help="join this Ray cluster (with --executor"
                   " ray; default: a private local instance)")
    p.add_argument("--runs", default=None, help="paired runs per method (default: 30; "
                   "2 with --quick)")
    p.add_argument("--episodes", default=None, help="episodes per run E (default: 40; "
                   "6 with --quick)")
    p.add_argument("--backend", default=None, help="physics | grid (default: physics; grid "
                   "with --quick)")
    p.add_argument("--priors", default="train", help="DIR of a prior set to reuse, or "
                   "'train' (default): train into <out>/priors")
    p.add_argument("--seed", default="0", help="base seed of tasks, agents and priors")
    p.add_argument("--no-progress", action="store_true", help="no progress bars")
    p.set_defaults(func=reproduce_command)


def _int(text: Any, flag: str, minimum: int) -> int:
    try:
        value = int(str(text))
    except ValueError:
        raise CliError(f"{flag} must be an integer, got {text!r}") from None
    if value < minimum:
        raise CliError(f"{flag} must be at least {minimum}, got {value}")
    return value


def _cpus() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not Linux
        return os.cpu_count() or 1


def _backend(name: str) -> str:
    """The backend name, checked here so a typo fails before priors are trained."""
    import importlib.util

    if name not in ("grid", "physics"):
        raise CliError(f"unknown backend {name!r} (use physics or grid)")
    if name == "physics" and importlib.util.find_spec("mujoco") is None:
        raise CliError("the physics backend needs mujoco (pip install mujoco; or --backend "
                       "grid)")
    return name


def settings_from_args(args: argparse.Namespace) -> Settings:
    """Validate the options (CliError, one line) and resolve the profile's defaults."""
    profile = PROFILES["quick" if args.quick else "full"]
    backend = _backend(args.backend or profile.backend)
    runs = _int(args.runs or profile.runs, "--runs", 1)
    episodes = _int(args.episodes or profile.episodes, "--episodes", 1)
    workers = _int(args.workers or (1 if args.quick else _cpus()), "--workers", 1)
    if args.executor not in ("local", "ray"):
        raise CliError(f"unknown executor {args.executor!r} (use local or ray)")
    if args.ray_address and args.executor != "ray":
        raise CliError("--ray-address needs --executor ray")
    priors = None if args.priors in (None, "train") else str(Path(args.priors).resolve())
    seed = _int(args.seed, "--seed", 0)
    words = ["tdrl-mj", "reproduce", *(["--quick"] if args.quick else []), "--out", args.out,
             "--backend", backend, "--runs", runs, "--episodes", episodes,
             "--priors", args.priors or "train", "--seed", seed, "--workers", workers,
             "--executor", args.executor]
    if args.ray_address:
        words += ["--ray-address", args.ray_address]
    return Settings(profile=profile, out=Path(args.out), backend=backend, runs=runs,
                    episodes=episodes, workers=workers, executor=args.executor,
                    ray_address=args.ray_address, priors=priors, seed=seed,
                    command=" ".join(shlex.quote(str(w)) for w in words),
                    progress=not args.no_progress)


def reproduce_command(args: argparse.Namespace) -> int:
    reproduce(settings_from_args(args))
    return 0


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


def priors_spec(settings: Settings) -> dict[str, Any]:
    """What decides the trained priors (their cache key): the training settings, and the
    TDRL configuration whose pursuits fill the achievability histograms."""
    from tdrl_mj.agents.tdrl.config import TDRLConfig
    from tdrl_mj.agents.tdrl.training import TrainConfig
    from tdrl_mj.experiments.tasks import DEFAULT_SIZE, TRAIN_FAMILIES

    cfg = replace(TrainConfig(), **settings.profile.train)
    agent = {k: v for k, v in asdict(TDRLConfig()).items()
             if k not in ("priors", "split_corners")}
    return {"families": list(TRAIN_FAMILIES), "tasks": settings.profile.prior_tasks,
            "seed": settings.seed, "size": DEFAULT_SIZE, "variants": ["unsplit", "split"],
            "train_config": asdict(cfg), "achievability_agent": agent}


def prepare_priors(settings: Settings) -> PriorsInfo:
    """Reuse --priors DIR, or the cached <out>/priors, or train them there."""
    from tdrl_mj.agents.tdrl.priors import PriorsError, resolve_priors

    if settings.priors is not None:
        try:
            for split in (False, True):
                if resolve_priors(settings.priors, split).split_corners != split:
                    raise PriorsError(f"{settings.priors} holds one prior set; the sweep "
                                      "needs both variants (unsplit/ and split/ subfolders)")
        except PriorsError as exc:
            raise CliError(str(exc)) from None
        return PriorsInfo(Path(settings.priors), "given (--priors)", {"dir": settings.priors})
    root = (settings.out / "priors").resolve()
    spec = priors_spec(settings)
    spec_path = root / PRIORS_SPEC
    if spec_path.is_file():
        if json.loads(spec_path.read_text(encoding="utf-8")) != json.loads(json.dumps(spec)):
            raise CliError(f"{root} holds priors trained with other settings; use another "
                           f"--out, or --priors {root} to reuse them as they are")
        return PriorsInfo(root, "cached (same training spec, not retrained)", spec)
    if root.exists() and any(root.iterdir()):
        raise CliError(f"{root} is not empty and has no {PRIORS_SPEC} (use another --out)")
    train_into(root, spec, settings)
    return PriorsInfo(root, "trained by this invocation", spec)


def train_into(root: Path, spec: dict[str, Any], settings: Settings) -> None:
    """Train both variants and save them; the spec file is written last (marks success)."""
    from tdrl_mj.agents.tdrl.training import TrainConfig, train_priors
    from tdrl_mj.experiments.store import atomic_write_json
    from tdrl_mj.experiments.tasks import make_tasks

    slots = make_tasks(spec["families"], spec["tasks"], spec["seed"])
    layouts = [s.task.layout(size=spec["size"]) for s in slots]
    cfg = TrainConfig(**spec["train_config"])
    result = train_priors(layouts, seed=spec["seed"], cfg=cfg, variants=spec["variants"],
                          meta={"command": settings.command, "families": spec["families"],
                                "task_ids": [s.task.id for s in slots], "size": spec["size"]})
    for variant, priors in result.priors.items():
        priors.save(root / variant)
    (root / "COMMAND.txt").write_text(settings.command + "\n", encoding="utf-8")
    atomic_write_json(root / PRIORS_SPEC, spec)


# --------------------------------------------------------------------------- b. sweep
def portable_path(path: Path) -> str:
    """`path` relative to the working directory when it lies below it, so a committed
    manifest (results/) resumes from any checkout run from its root."""
    resolved = Path(path).resolve()
    try:
        return str(resolved.relative_to(Path.cwd().resolve()))
    except ValueError:
        return str(resolved)


def sweep_config(settings: Settings, priors_dir: Path) -> Any:
    from tdrl_mj.experiments.repro_stats import METHODS
    from tdrl_mj.experiments.store import SweepConfig
    from tdrl_mj.experiments.tasks import HELD_OUT_FAMILIES

    return SweepConfig(methods=METHODS, families=HELD_OUT_FAMILIES, runs=settings.runs,
                       episodes=settings.episodes, backend=settings.backend,
                       max_primitives=settings.profile.max_primitives, seed=settings.seed,
                       agent_kwargs={m: {"priors": portable_path(priors_dir)} for m in METHODS
                                     if m.startswith("tdrl")})


def compact_record(record: dict[str, Any]) -> dict[str, Any]:
    """The record without TDRL's per-decision log lists (see `DROPPED_LOG_KEYS`)."""
    episodes = [{**e, "log": {k: v for k, v in e.get("log", {}).items()
                              if k not in DROPPED_LOG_KEYS}} for e in record["episodes"]]
    return {**record, "episodes": episodes}


def _bar(settings: Settings, desc: str) -> Any:
    from tqdm import tqdm

    return tqdm(total=0, unit="run", desc=desc, file=sys.stderr, dynamic_ncols=True,
                disable=True if not settings.progress else None)


def run_reproduction_sweep(settings: Settings, config: Any, executor: Any) -> tuple[int, int]:
    """Step b; returns (runs done now, runs kept from before)."""
    from tdrl_mj.experiments.store import SweepStore, atomic_write_json
    from tdrl_mj.experiments.sweep import run_sweep

    root = settings.out / "sweep"
    store = SweepStore(root, config)
    bar = _bar(settings, "sweep")

    def on_plan(todo: int, done: int) -> None:
        bar.reset(total=todo + done)
        bar.update(done)

    def on_record(record: dict[str, Any]) -> None:
        atomic_write_json(store.record_path(record["method"], record["task_id"]),
                          compact_record(record))
        bar.update(1)

    try:
        result = run_sweep(config, root, executor=executor, on_plan=on_plan,
                           on_record=on_record)
    finally:
        bar.close()
    return result.completed, result.skipped


# --------------------------------------------------------------------------- c. maps
def maps_config(settings: Settings, priors_dir: Path) -> dict[str, Any]:
    from tdrl_mj.experiments.repro_maps import MAP_LAYOUT, MAP_METHODS

    return {"layout": MAP_LAYOUT, "methods": list(MAP_METHODS),
            "runs": settings.profile.map_runs, "episodes": settings.episodes,
            "backend": settings.backend, "max_primitives": settings.profile.max_primitives,
            "seed": settings.seed, "transposed": False,
            "agent_kwargs": {"tdrl": {"priors": portable_path(priors_dir)}}}


def run_maps(settings: Settings, config: dict[str, Any], executor: Any) -> tuple[int, int]:
    from tdrl_mj.experiments.repro_maps import MapStoreError, run_map_experiment

    try:
        return run_map_experiment(settings.out / "maps", config, executor, compact_record)
    except MapStoreError as exc:
        raise CliError(str(exc)) from None


# --------------------------------------------------------------------------- d. outputs
def load_records(settings: Settings, config: Any) -> dict[str, list[dict[str, Any]]]:
    """The sweep's records of this config's run slots, per method (compacted)."""
    from tdrl_mj.experiments.store import SweepStore

    store = SweepStore(settings.out / "sweep", config)
    wanted = {s.task.id for s in config.slots()}
    return {m: [compact_record(r) for r in store.records(m) if r["task_id"] in wanted]
            for m in config.methods}


def curve_outputs(settings: Settings, records: dict[str, list[dict[str, Any]]]) -> None:
    """Figs. 14–18 from the sweep's records."""
    from tdrl_mj.experiments import repro_figures

    n = {len(v) for v in records.values()}
    runs_text = f"{n.pop() if len(n) == 1 else sorted(n)} runs per method"
    footer = (f"{settings.command}  ·  {runs_text}, {settings.backend}, "
              f"E = {settings.episodes}, M9/M10")
    repro_figures.curve_figures(settings.out / "figures", records, footer)


def map_outputs(settings: Settings, priors: PriorsInfo, map_config: dict[str, Any]
                ) -> tuple[tuple[int, int], dict[str, list[dict[str, Any]]]]:
    """Figs. 19–24 and table2.md; returns (Table 2 agreement, the map runs' records)."""
    from tdrl_mj.agents.tdrl.priors import resolve_priors
    from tdrl_mj.experiments import repro_figures, repro_maps, repro_report

    root = settings.out / "maps"
    recs = {m: repro_maps.map_records(root, m) for m in map_config["methods"]}
    layout = repro_maps.map_layout(0)
    pmaps = repro_maps.prior_maps(resolve_priors(priors.dir, False), layout)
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
    table2 = repro_report.write_table2(settings.out / "table2.md", layout, pmaps.choice,
                                       repro_maps.thesis_table2(layout),
                                       command=settings.command, priors_dir=str(priors.dir))
    return table2, recs


def provenance(settings: Settings, config: Any, priors: PriorsInfo,
               map_config: dict[str, Any], steps: Steps) -> Any:
    """What REPORT.md says about how it was made (timings are filled in last)."""
    from tdrl_mj.experiments.repro_report import Provenance
    from tdrl_mj.experiments.store import SweepStore, git_commit, git_dirty

    return Provenance(
        command=settings.command, profile=settings.profile.name, git_commit=git_commit(),
        git_dirty=git_dirty(),
        sweep_manifest=SweepStore(settings.out / "sweep", config).manifest(),
        priors={"dir": str(priors.dir), "status": priors.status, "spec": priors.spec},
        maps_config=map_config, timings={}, step_notes=steps.notes,
        episodes_note=("E and the cap are chosen and measured in "
                       "tdrl_mj/experiments/reproduce.py (module docstring)."))


def write_outputs(settings: Settings, config: Any, priors: PriorsInfo,
                  map_config: dict[str, Any], steps: Steps) -> str:
    """Step d: figures, table2.md, claims.json and REPORT.md from the records on disk;
    returns the step's one-line summary."""
    from tdrl_mj.experiments.repro_report import claims_json, write_report
    from tdrl_mj.experiments.repro_stats import analyse
    from tdrl_mj.experiments.store import atomic_write_json

    began = time.perf_counter()
    (settings.out / "figures").mkdir(parents=True, exist_ok=True)
    records = load_records(settings, config)
    analysis = analyse(records, seed=settings.seed)
    curve_outputs(settings, records)
    table2, map_recs = map_outputs(settings, priors, map_config)
    atomic_write_json(settings.out / "claims.json", claims_json(analysis))
    prov = provenance(settings, config, priors, map_config, steps)
    prov.timings = {**steps.seconds, "outputs (before REPORT.md)": time.perf_counter() - began,
                    "total so far": steps.elapsed()}
    prov.history = timing_history(settings.out)
    write_report(settings.out / "REPORT.md", analysis, prov, table2=table2,
                 map_runs={m: len(v) for m, v in map_recs.items()},
                 map_seconds=sum(r.get("wall_time", 0.0) for v in map_recs.values()
                                 for r in v))
    return (f"figures, table2.md, REPORT.md in {settings.out} "
            f"(Table 2 agreement {table2[0]}/{table2[1]})")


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
    """Run steps a–d (see the module doc) and print each step's wall time and the total."""
    from tdrl_mj.experiments.cli_run import check_tasks
    from tdrl_mj.experiments.executor import make_executor
    from tdrl_mj.experiments.store import atomic_write_json

    settings.out.mkdir(parents=True, exist_ok=True)
    steps = Steps(4)
    print(f"reproduce ({settings.profile.name} profile): {settings.command}", flush=True)
    with steps.step("priors") as note:
        priors = prepare_priors(settings)
        note["text"] = f"{priors.status}: {priors.dir}"
    config = sweep_config(settings, priors.dir)
    map_config = maps_config(settings, priors.dir)
    check_tasks(config)
    executor = make_executor(settings.executor, workers=settings.workers,
                             address=settings.ray_address)
    try:
        with steps.step("sweep") as note:
            done, kept = run_reproduction_sweep(settings, config, executor)
            note["text"] = f"{done} runs done now, {kept} kept from before"
        with steps.step("maps") as note:
            mdone, mkept = run_maps(settings, map_config, executor)
            note["text"] = f"{mdone} value-map runs done now, {mkept} kept from before"
    finally:
        executor.close()
    with steps.step("outputs") as note:
        note["text"] = write_outputs(settings, config, priors, map_config, steps)
    total = steps.elapsed()
    entry = {"command": settings.command, "seconds": steps.seconds, "total": total,
             "finished": time.strftime("%Y-%m-%dT%H:%M:%S%z")}
    atomic_write_json(settings.out / "timing.json",
                      {"invocations": [*timing_history(settings.out), entry]})
    print(f"total: {total:.1f} s", flush=True)
    return ReproResult(settings.out, done, kept, mdone, mkept, dict(steps.seconds), total)
