"""Results on disk — a sweep's and the value-map runs' alike: one directory, a manifest,
one JSON file per finished run (`ResultsStore`).

    OUT/manifest.json                 config, git commit, package versions (sweeps: created)
    OUT/runs/<method>/<task_id>.json  one record each, written once, atomically

Why this shape: a run is the unit of work and of failure. Each record is written to a
temporary file in the same directory and moved into place with `os.replace`, so a sweep
killed at any instant leaves only whole records; re-running the same command skips every
run whose record exists and does the rest. Nothing else keeps state, so there is nothing to
get out of sync. The manifest pins the settings that decide the results; pointing another
configuration at the same directory is refused (`StoreError`) instead of mixing runs
of two experiments. The manifest pins the options a sweep names, not the methods' defaults
nor what their directories hold: each record's ``agent_config`` (every setting spelled out)
and ``provenance`` (the fingerprint of its prior set or model) are checked on resume
instead (`ResultsStore.unfinished`), so runs of a changed default or a retrained set are
never summarised beside runs of the old one. Adding a method to an existing sweep is
allowed — its runs go to their own folder and pair with the others by run index. A
value-map directory (`ResultsStore.open_plain`) pins a plain config dict the same way.
"""

from __future__ import annotations

import contextlib
import importlib.metadata
import importlib.util
import json
import os
import platform
import shutil
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass, field, fields, replace
from pathlib import Path
from typing import Any, TypeVar

import tdrl_mj
from tdrl_mj.experiments.executor import Executor
from tdrl_mj.experiments.runner import (
    DEFAULT_MAX_PRIMITIVES,
    ExpectedRun,
    expected_run,
)
from tdrl_mj.experiments.tasks import RunSlot, make_tasks
from tdrl_mj.world.generate import DEFAULT_SIZE
from tdrl_mj.world.mapfiles import MapSource

MANIFEST = "manifest.json"
FORMAT_VERSION = 1


Record = dict[str, Any]
Spec = TypeVar("Spec")


class StoreError(Exception):
    """The output directory holds results of other settings, or is not a results directory
    (one-line message)."""


@dataclass(frozen=True)
class SweepConfig:
    """Everything that decides a sweep's records (how it is executed does not)."""

    methods: tuple[str, ...]
    """Methods to run; every method runs every slot (paired)."""
    families: tuple[str, ...]
    """Map families (or named maps) the runs are spread over, round-robin."""
    runs: int
    """Runs per method."""
    episodes: int
    """Episodes per run (E)."""
    backend: str = "grid"
    """'grid' (exact, fast) or 'physics' (MuJoCo)."""
    max_primitives: int = DEFAULT_MAX_PRIMITIVES
    """Cap on the primitives of one episode."""
    seed: int = 0
    """Base seed: map seeds and paired agent seeds derive from it."""
    size: int = DEFAULT_SIZE
    """Map side in cells, walls included."""
    agent_kwargs: dict[str, dict[str, Any]] = field(default_factory=dict)
    """Per-method hyperparameter overrides (absent: the method's defaults)."""
    maps: tuple[MapSource, ...] = ()
    """User map files the runs are spread over after the families (name and text: an
    edited file is another map, and the manifest refuses to resume with it)."""

    def slots(self) -> list[RunSlot]:
        return make_tasks(self.families, self.runs, self.seed, maps=self.maps)

    def kwargs_for(self, method: str) -> dict[str, Any]:
        return dict(self.agent_kwargs.get(method, {}))

    def to_dict(self) -> dict[str, Any]:
        out = {f.name: getattr(self, f.name) for f in fields(self)}
        out["methods"], out["families"] = list(self.methods), list(self.families)
        out["agent_kwargs"] = {m: dict(k) for m, k in sorted(self.agent_kwargs.items())}
        out["maps"] = [m.to_dict() for m in self.maps]
        return out

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> SweepConfig:
        known = {f.name for f in fields(cls)}
        kwargs = {k: v for k, v in data.items() if k in known}
        kwargs["methods"] = tuple(kwargs["methods"])
        kwargs["families"] = tuple(kwargs["families"])
        kwargs["maps"] = tuple(MapSource.from_dict(m) for m in kwargs.get("maps", ()))
        return cls(**kwargs)


def config_conflicts(old: SweepConfig, new: SweepConfig) -> list[str]:
    """Names of the settings that differ in a way that would mix two experiments."""
    a, b = old.to_dict(), new.to_dict()
    keys = [k for k in a if k not in ("methods", "agent_kwargs") and a[k] != b[k]]
    keys += [f"agent_kwargs[{m}]" for m in sorted(set(old.methods) & set(new.methods))
             if same_paths(old.kwargs_for(m)) != same_paths(new.kwargs_for(m))]
    return keys


def _respelled(old: SweepConfig, new: SweepConfig) -> SweepConfig:
    """`old` in `new`'s spelling (no conflicts left, see `config_conflicts`): `new`'s common
    settings, and `new`'s agent options for the methods both sweeps have; the options of
    methods `new` does not name stay as `old` has them."""
    kwargs = dict(old.agent_kwargs)
    for method in set(old.methods) & set(new.methods):
        kwargs.pop(method, None)
        if new.kwargs_for(method):
            kwargs[method] = new.kwargs_for(method)
    return replace(new, methods=old.methods, agent_kwargs=kwargs)


PATH_KWARGS = ("priors",)
"""Agent options that name a directory: equal when they name the same one, so a sweep
written with an absolute path resumes from a relative spelling and vice versa."""


def same_paths(kwargs: dict[str, Any]) -> dict[str, Any]:
    return {k: os.path.realpath(v) if k in PATH_KWARGS and isinstance(v, str) else v
            for k, v in kwargs.items()}


# --------------------------------------------------------------------------- provenance
def _git(args: list[str], where: Path) -> str | None:
    try:
        done = subprocess.run(["git", *args], cwd=where, capture_output=True, text=True,
                              timeout=10, check=False)
    except (OSError, subprocess.SubprocessError):
        return None
    return done.stdout.strip() if done.returncode == 0 else None


def git_commit(path: Path | None = None) -> str | None:
    """`git rev-parse HEAD` of the checkout holding the package, or None outside git."""
    return _git(["rev-parse", "HEAD"], path or Path(__file__).resolve().parent)


def git_dirty(path: Path | None = None, *, exclude: Path | None = None) -> bool | None:
    """Whether tracked files differ from that commit (the commit alone would then lie).

    `exclude`: a directory whose changes do not count — the output directory of the run
    asking, when it lies inside the checkout (a committed ``results/`` being rewritten by a
    resume is the run's own output, not a change to the code that made it)."""
    where = path or Path(__file__).resolve().parent
    spec: list[str] = []
    top = _git(["rev-parse", "--show-toplevel"], where)
    if top is None:
        return None
    if exclude is not None:
        out, root = Path(exclude).resolve(), Path(top).resolve()
        if out == root:
            return False    # the whole checkout is the run's output: nothing else to change
        if out.is_relative_to(root):
            spec = ["--", ".", f":(exclude){out.relative_to(root).as_posix()}"]
    status = _git(["status", "--porcelain", "--untracked-files=no", *spec], Path(top))
    return None if status is None else bool(status)


def _version(dist: str) -> str | None:
    try:
        return importlib.metadata.version(dist)
    except importlib.metadata.PackageNotFoundError:
        return None


def package_versions() -> dict[str, str | None]:
    """Versions that can change results. Read from package metadata, not by importing
    (importing torch alone takes seconds); a package that is absent is None."""
    versions: dict[str, str | None] = {"python": platform.python_version()}
    for dist, module in (("tdrl_mj", "tdrl_mj"), ("numpy", "numpy"), ("mujoco", "mujoco"),
                         ("torch", "torch"), ("scipy", "scipy")):
        found = importlib.util.find_spec(module) is not None
        versions[dist] = _version(dist) if found else None
    if versions["tdrl_mj"] is None:  # a source checkout, not installed
        versions["tdrl_mj"] = getattr(tdrl_mj, "__version__", "source checkout")
    return versions


# --------------------------------------------------------------------------- records
RECORD_FIELDS = ("method", "task_id", "task", "backend", "optimal", "episodes")
"""Fields every stored record has (sweep and value-map runs alike)."""
EPISODE_FIELDS = ("primitives", "ratio", "success")
"""Fields every episode of a record has (what the summaries read)."""


def record_problem(record: Any, path: Path) -> str | None:
    """Why `record`, read from `path` (runs/<method>/<task_id>.json), is not a sound record;
    None when it is."""
    if not isinstance(record, dict):
        return f"not a JSON object but {type(record).__name__}"
    missing = [f for f in RECORD_FIELDS if f not in record]
    if missing:
        return f"fields missing: {', '.join(missing)}"
    if (record["method"], record["task_id"]) != (path.parent.name, path.stem):
        return f"holds {record['method']}/{record['task_id']}, not the run its name says"
    episodes = record["episodes"]
    if not isinstance(episodes, list) or not episodes:
        return "no episodes"
    if not all(isinstance(e, dict) and all(f in e for f in EPISODE_FIELDS) for e in episodes):
        return f"an episode lacks {', '.join(EPISODE_FIELDS)}"
    return None


def load_record(path: Path) -> Record | None:
    """The record in `path`, or None (and one warning line naming the file) when it is
    damaged: a record that a killed writer or a hand edit broke is rerun, never summarised."""
    try:
        record = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, ValueError) as exc:
        problem: str | None = f"unreadable ({type(exc).__name__})"
    else:
        problem = record_problem(record, path)
    if problem is None:
        return record
    print(f"tdrl-mj: warning: damaged record {path} ({problem}); it is rerun",
          file=sys.stderr)
    return None


def read_manifest(path: Path) -> dict[str, Any]:
    """A results directory's manifest: `StoreError` (one line naming it) when it is not a
    readable JSON object with a config, so a damaged one is no traceback."""
    try:
        manifest = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, ValueError) as exc:
        manifest, why = None, f"unreadable, {type(exc).__name__}"
    else:
        why = "no config in it"
    if not isinstance(manifest, dict) or not isinstance(manifest.get("config"), dict):
        raise StoreError(f"{path} is damaged ({why}); move it away to start over, or choose "
                         "another --out")
    return manifest


# --------------------------------------------------------------------------- store
FILE_MODE = 0o644
"""Mode of records and manifests (less the umask), as every other output file has."""


def _umask() -> int:
    """The process umask (read by setting it, then set back at once)."""
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


@contextlib.contextmanager
def atomic_directory(path: Path, *, replace_existing: bool = False) -> Iterator[Path]:
    """Fill a directory so that `path` is either as it was or complete: the body writes
    into a hidden sibling, renamed onto `path` when it returns. An interrupted body (a kill,
    an error) leaves only the sibling, removed by the next attempt, so a resumed run finds
    nothing half-written to refuse. `path` must be absent or an empty directory, unless
    `replace_existing`: then a `path` with contents is renamed away just before the new one
    takes its place and deleted after (`train-priors --replace`), so no file of the old
    directory survives beside the new ones."""
    path = Path(path)
    staging = path.parent / f".{path.name}.partial"
    old = path.parent / f".{path.name}.old"
    for debris in (staging, old):
        if debris.exists():
            shutil.rmtree(debris)
    staging.mkdir(parents=True)
    try:
        yield staging
        if replace_existing and path.is_dir() and any(path.iterdir()):
            path.rename(old)
        elif path.is_dir():
            path.rmdir()          # empty (the caller checked); rename needs it gone
        os.replace(staging, path)
    except BaseException:
        shutil.rmtree(staging, ignore_errors=True)
        raise
    shutil.rmtree(old, ignore_errors=True)


def atomic_write_json(path: Path, data: Any) -> None:
    """Write JSON so readers only ever see the old file or the whole new one."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        os.fchmod(fd, FILE_MODE & ~_umask())  # mkstemp makes 0600; outputs are 0644
        with os.fdopen(fd, "w", encoding="utf-8") as fh:
            json.dump(data, fh, indent=1, sort_keys=True, allow_nan=True)
            fh.write("\n")
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise


class ResultsStore:
    """One results directory: its manifest and one record per finished run."""

    def __init__(self, root: Path | str) -> None:
        self.root = Path(root)

    @classmethod
    def open_plain(cls, root: Path | str, config: dict[str, Any]) -> ResultsStore:
        """Create `root` with a manifest of `config`, or check that its manifest holds the
        same config (prior directories compared resolved; the caller's spelling is kept)."""
        store = cls(root)
        path = store.root / MANIFEST
        if path.is_file():
            manifest = read_manifest(path)
            old, new = manifest["config"], json.loads(json.dumps(config))
            if _same_config_paths(old) != _same_config_paths(new):
                differ = sorted(k for k in set(old) | set(new) if old.get(k) != new.get(k))
                raise StoreError(f"{store.root} holds a map experiment with other settings "
                                 f"({', '.join(differ)} differ); use another --out")
            if old != new:  # only a path's spelling differs: keep the caller's form
                manifest["config"] = new
                atomic_write_json(path, manifest)
        else:
            atomic_write_json(path, {"config": config, "git_commit": git_commit(),
                                     "versions": package_versions()})
        return store

    def manifest(self) -> dict[str, Any]:
        return json.loads((self.root / MANIFEST).read_text(encoding="utf-8"))

    def record_path(self, method: str, task_id: str) -> Path:
        return self.root / "runs" / method / f"{task_id}.json"

    def stored(self, method: str, task_id: str) -> Record | None:
        """The sound record of this run, or None: a damaged one (truncated, not a record,
        fields missing) is reported on stderr and counts as not done, so a resume reruns
        it and overwrites it."""
        path = self.record_path(method, task_id)
        return load_record(path) if path.is_file() else None

    def unfinished(self, specs: Iterable[Spec]) -> list[Spec]:
        """The run specs (each with ``method``, ``task`` and ``agent_kwargs``) this store holds
        no sound record of. A record held is checked against the agent configuration and
        the provenance (the prior set's or model's fingerprint) the spec would run with now
        (`expected_run`): one made otherwise — a default changed since, a prior set
        retrained in place, a record older than these fields — raises `StoreError` naming
        the method and what differs, instead of being resumed beside runs of the new
        configuration. Directories (`PATH_KWARGS`) are left to the manifest, which compares
        them resolved."""
        expected: dict[tuple[str, str], ExpectedRun] = {}
        todo = []
        for spec in specs:
            record = self.stored(spec.method, spec.task.id)
            if record is None:
                todo.append(spec)
                continue
            key = (spec.method, json.dumps(spec.agent_kwargs, sort_keys=True, default=str))
            if key not in expected:
                expected[key] = expected_run(spec.method, dict(spec.agent_kwargs))
            now = expected[key]
            drift = (config_drift(record.get("agent_config"), now.config, now.before)
                     or provenance_drift(record.get("provenance", {}), now.provenance))
            if drift:
                raise StoreError(
                    f"{self.root / 'runs' / spec.method} holds {spec.method} runs made with "
                    f"{drift}; delete that folder to rerun them, or use another --out")
        return todo

    def write(self, record: Record) -> Path:
        path = self.record_path(record["method"], record["task_id"])
        atomic_write_json(path, record)
        return path

    def read(self, method: str, task_id: str) -> Record:
        return json.loads(self.record_path(method, task_id).read_text(encoding="utf-8"))

    def records(self, method: str) -> list[Record]:
        """The finished records of `method`, in run-index order."""
        folder = self.root / "runs" / method
        if not folder.is_dir():
            return []
        loaded = (load_record(p) for p in sorted(folder.glob("*.json")))
        out = [r for r in loaded if r is not None]
        return sorted(out, key=lambda r: (r.get("run_index") is None, r.get("run_index") or 0,
                                          r["task_id"]))

    def fill(self, todo: Iterable[Spec], work: Callable[[Spec], Record], executor: Executor, *,
             transform: Callable[[Record], Record] | None = None,
             on_record: Callable[[Record], None] | None = None) -> int:
        """Run `work` on every spec of `todo` with `executor` and write each record once, as
        it arrives (`transform`ed first: the stored form); `on_record` sees it on disk.
        Returns the number of records written."""
        written = 0
        for _, record in executor.imap(work, todo):
            if transform is not None:
                record = transform(record)
            self.write(record)
            written += 1
            if on_record is not None:
                on_record(record)
        return written

    def _remove_stale_temporaries(self) -> None:
        """Temporary files of writers killed mid-write are never records; drop them."""
        runs = self.root / "runs"
        if runs.is_dir():
            for tmp in runs.glob("*/.*.tmp"):
                with contextlib.suppress(OSError):
                    tmp.unlink()


def config_drift(stored: Any, expected: dict[str, Any],
                 before: dict[str, Any] | None = None) -> str:
    """How a record's ``agent_config`` differs from `expected` ('' when it does not), in
    `setting_changes`' terms with directories left out (see `ResultsStore.unfinished`);
    `before` is what a record lacking a later-added field ran with (the config class's
    ``BEFORE_FIELDS``)."""
    if not isinstance(stored, dict):
        return "no agent_config (a record older than that field)"
    changes = setting_changes(stored, expected, before=before, skip=PATH_KWARGS)
    return f"another agent configuration ({', '.join(changes)})" if changes else ""


def setting_changes(stored: dict[str, Any], now: dict[str, Any], *,
                    before: dict[str, Any] | None = None,
                    skip: Iterable[str] = ()) -> list[str]:
    """``name stored → now`` for each setting (nested ones dotted, those named in `skip`
    left out) that `stored` holds and `now` holds otherwise or lacks. A setting only `now`
    has is an option added since, its default the behaviour from before it existed: no
    change — unless `before` (nested like the settings) says what a `stored` lacking it ran
    with, for a field whose default changed the behaviour. The one rule for run records
    (`config_drift`) and the specs a cached prior set is checked by."""
    skipped = set(skip)
    plain_now = json.loads(json.dumps(now))
    return [f"{name} {old!r} → {new!r}"
            for name, old, new in _differences(_with_before(stored, before or {}, plain_now),
                                               plain_now)
            if name.split(".")[-1] not in skipped]


def _with_before(stored: dict[str, Any], before: dict[str, Any],
                 now: dict[str, Any]) -> dict[str, Any]:
    """`stored` with each setting of `before` that it lacks and `now` holds filled in
    (nested dicts merged): a setting neither holds is no difference."""
    out = dict(stored)
    for name, value in before.items():
        if name not in now:
            continue
        if name not in out:
            out[name] = value
        elif isinstance(value, dict) and isinstance(out[name], dict) and isinstance(
                now[name], dict):
            out[name] = _with_before(out[name], value, now[name])
    return out


def provenance_drift(stored: dict[str, str], expected: dict[str, str]) -> str:
    """How a record's ``provenance`` differs from `expected` ('' when it does not), worded
    for `StoreError`."""
    changes = [f"{name} {stored.get(name, 'none')} → {expected.get(name, 'none')}"
               for name in sorted(set(stored) | set(expected))
               if stored.get(name) != expected.get(name)]
    return (f"another prior set or model than the one it would use now (fingerprint "
            f"{', '.join(changes)})") if changes else ""


def _differences(old: dict[str, Any], new: dict[str, Any], prefix: str = ""
                 ) -> list[tuple[str, Any, Any]]:
    out = []
    for name in sorted(old):
        a, b = old[name], new.get(name, "absent")
        if isinstance(a, dict) and isinstance(b, dict):
            out += _differences(a, b, f"{prefix}{name}.")
        elif a != b:
            out.append((f"{prefix}{name}", a, b))
    return out


def _same_config_paths(config: dict[str, Any]) -> dict[str, Any]:
    """A plain config with prior directories resolved, so two spellings of one path match."""
    kwargs = {m: same_paths(kw) for m, kw in config.get("agent_kwargs", {}).items()}
    return {**config, "agent_kwargs": kwargs}


class SweepStore(ResultsStore):
    """A sweep's directory: `open` creates it or checks that its `SweepConfig` matches."""

    def __init__(self, root: Path | str, config: SweepConfig) -> None:
        super().__init__(root)
        self.config = config

    @classmethod
    def open(cls, root: Path | str, config: SweepConfig) -> SweepStore:
        root = Path(root)
        if root.exists() and not root.is_dir():
            raise StoreError(f"{root} is a file, not a results directory "
                             "(choose another --out)")
        path = root / MANIFEST
        if path.exists():
            manifest = read_manifest(path)
            try:
                old = SweepConfig.from_dict(manifest["config"])
            except (KeyError, TypeError, ValueError) as exc:
                raise StoreError(f"{path} is damaged ({type(exc).__name__}: {exc}); move it "
                                 "away to start over, or choose another --out") from None
            differ = config_conflicts(old, config)
            if differ:
                raise StoreError(
                    f"{root} holds a sweep with other settings ({', '.join(differ)} differ); "
                    "use another --out, or repeat that sweep's settings to resume it")
            respelled = _respelled(old, config)
            if respelled.to_dict() != old.to_dict():
                # Only a path's spelling differs: keep the caller's (e.g. relative) form.
                manifest["config"] = respelled.to_dict()
                atomic_write_json(path, manifest)
                old = respelled
            added = [m for m in config.methods if m not in old.methods]
            if added:  # a new method joins the same paired sweep
                merged = dict(old.agent_kwargs)
                merged.update({m: config.kwargs_for(m) for m in added
                               if config.kwargs_for(m)})
                manifest["config"] = replace(old, methods=old.methods + tuple(added),
                                             agent_kwargs=merged).to_dict()
                atomic_write_json(path, manifest)
        elif root.exists() and any(p for p in root.iterdir() if not p.name.startswith(".")):
            raise StoreError(f"{root} is not empty and has no {MANIFEST} "
                             "(choose another --out)")
        else:
            atomic_write_json(path, {"format": FORMAT_VERSION, "config": config.to_dict(),
                                     "git_commit": git_commit(), "git_dirty": git_dirty(),
                                     "versions": package_versions(),
                                     "created": time.strftime("%Y-%m-%dT%H:%M:%S%z")})
        store = cls(root, config)
        store._remove_stale_temporaries()
        return store
