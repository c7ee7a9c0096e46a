"""Shared test set-up: headless rendering must be chosen before anything imports mujoco;
`load_script` imports an experiment script of ``scripts/`` as a module, and the scripts'
tests recompute their numbers from the run records with `sweep_records`, `run_costs` and
`iqm_ratio`; `modules_loaded` says what an import pulls into a fresh interpreter;
`m1_priors` are small priors for the agent tests."""

import importlib.util
import json
import os
import subprocess
import sys
from pathlib import Path
from types import ModuleType, SimpleNamespace

import pytest
from scipy import stats

os.environ.setdefault("MUJOCO_GL", "egl")

SCRIPTS = Path(__file__).resolve().parents[1] / "scripts"


def _load(name: str) -> ModuleType:
    spec = importlib.util.spec_from_file_location(name, SCRIPTS / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module   # dataclasses look their module up there
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="session")
def load_script():
    """`load_script("prior_tasks")`: ``scripts/prior_tasks.py``, freshly imported."""
    return _load


@pytest.fixture(scope="session")
def run_quick_script(tmp_path_factory: pytest.TempPathFactory, load_script):
    """`run_quick_script("prior_tasks")` → (out, module): the script's ``--quick`` profile run
    once, one worker, into a fresh directory (each script's tests share that run)."""
    def run(name: str) -> tuple[Path, ModuleType]:
        out = tmp_path_factory.mktemp(name)
        script = load_script(name)
        assert script.main(["--quick", "--out", str(out), "--workers", "1"]) == 0
        return out, script
    return run


def _sweep_records(path: Path, method: str) -> dict[int, dict]:
    return {(data := json.loads(p.read_text()))["run_index"]: data
            for p in sorted((path / "runs" / method).glob("*.json"))}


def _iqm_ratio(mine: dict[int, float], theirs: dict[int, float]) -> float:
    keys = sorted(theirs)
    assert sorted(mine) == keys
    return (stats.trim_mean([mine[i] for i in keys], 0.25)
            / stats.trim_mean([theirs[i] for i in keys], 0.25))


def _first_costs(records: dict[int, dict]) -> dict[int, float]:
    return {i: r["episodes"][0]["primitives"] / r["optimal"] for i, r in records.items()}


def _total_costs(records: dict[int, dict]) -> dict[int, float]:
    return {i: sum(e["primitives"] for e in r["episodes"]) / r["optimal"]
            for i, r in records.items()}


@pytest.fixture(scope="session")
def run_costs():
    """`run_costs.first(records)` / `run_costs.total(records)`: {run index: first-episode /
    all primitives ÷ optimal} of `sweep_records`' records, what the scripts' ratios divide."""
    return SimpleNamespace(first=_first_costs, total=_total_costs)


@pytest.fixture(scope="session")
def sweep_records():
    """`sweep_records(directory, method)` → {run index: record} of one sweep directory."""
    return _sweep_records


@pytest.fixture(scope="session")
def iqm_ratio():
    """`iqm_ratio(mine, theirs)`: IQM(mine) / IQM(theirs) over the same run indices (the
    interquartile mean as scipy computes it, beside the project's own)."""
    return _iqm_ratio


def _modules_loaded(code: str, modules: tuple[str, ...]) -> list[bool]:
    probe = "; ".join(f"print({m!r} in sys.modules)" for m in modules)
    out = subprocess.run([sys.executable, "-c", f"import sys; {code}; {probe}"],
                         capture_output=True, text=True, check=True)
    return [line == "True" for line in out.stdout.split()]


@pytest.fixture(scope="session")
def modules_loaded():
    """`modules_loaded(code, modules)`: run `code` in a fresh interpreter, then say of each
    module name whether it is imported (what an import costs a process is decided there)."""
    return _modules_loaded


def _run_stamps(out: Path) -> dict[Path, int]:
    return {p: p.stat().st_mtime_ns for p in out.rglob("*.json") if "runs" in p.parts}


@pytest.fixture(scope="session")
def rerun_is_idle():
    """`rerun_is_idle(out, script, name)`: the script's ``--quick`` profile run again into
    `out` writes no run record and leaves its ``<name>.json`` as it was (a resume reuses
    every finished run)."""
    def check(out: Path, script: ModuleType, name: str) -> None:
        before, old = _run_stamps(out), json.loads((out / f"{name}.json").read_text())
        assert script.main(["--quick", "--out", str(out), "--workers", "1"]) == 0
        assert _run_stamps(out) == before
        assert json.loads((out / f"{name}.json").read_text()) == old
    return check


@pytest.fixture(scope="session")
def m1_priors():
    """Priors learned quickly on a few generated two-room (M1) maps (imported here, not at
    the top: most test sessions never need torch)."""
    from tdrl_mj.experiments.tasks import make_tasks
    from tdrl_mj.experiments.training import TrainConfig, train_priors

    layouts = [slot.task.layout() for slot in make_tasks("M1", 8, 1)]
    cfg = TrainConfig(epochs=30, extra_starts=6, achievability_tasks=0)
    return train_priors(layouts, seed=0, cfg=cfg, variants=("unsplit",)).priors["unsplit"]
