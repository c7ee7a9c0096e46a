"""The experiment harness end to end: paired tasks, the results store, executors that agree
bitwise (inline, process pool, Ray), a sweep killed midway and resumed, and the CLI's
one-line errors."""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from tdrl_mj.agents.registry import make_agent, register_method
from tdrl_mj.agents.tdrl.config import DEPARTURES
from tdrl_mj.experiments.executor import LocalExecutor, RayExecutor
from tdrl_mj.experiments.runner import observer, run_task, strip_timing
from tdrl_mj.experiments.store import StoreError, SweepConfig, SweepStore, git_dirty
from tdrl_mj.experiments.sweep import all_specs, run_sweep, run_sweeps
from tdrl_mj.experiments.tasks import (
    HELD_OUT_FAMILIES,
    TRAIN_FAMILIES,
    Task,
    make_tasks,
    parse_families,
)
from tdrl_mj.world import generate
from tdrl_mj.world.grid import GridWorld

ROOT = Path(__file__).resolve().parents[1]
SMALL = SweepConfig(methods=("ql",), families=("M9", "M10"), runs=4, episodes=4,
                    max_primitives=4_000)


def _records(out: Path) -> dict[tuple[str, str], dict]:
    found = {}
    for path in sorted((out / "runs").glob("*/*.json")):
        record = json.loads(path.read_text())
        found[(record["method"], record["task_id"])] = strip_timing(record)
    return found


def _expected_keys(config: SweepConfig) -> set[tuple[str, str]]:
    return {(s.method, s.task.id) for s in all_specs(config)}


# --------------------------------------------------------------------------- tasks
def test_tasks_are_paired_stable_and_half_transposed() -> None:
    slots = make_tasks(("M9", "M10"), 8, base_seed=3)
    assert [s.task.id for s in slots[:3]] == ["M9-s30000-N", "M10-s30001-N", "M9-s30002-T"]
    assert len({s.task.id for s in slots}) == 8 and len({s.agent_seed for s in slots}) == 8
    assert slots == make_tasks("M9,M10", 8, base_seed=3)  # a pure function of its inputs
    for fam in ("M9", "M10"):
        mine = [s.task.transposed for s in slots if s.task.family == fam]
        assert sum(mine) == len(mine) // 2
    assert Task.parse("M9-s0012-T") == Task("M9", 12, True)
    assert Task.parse(Task("thesis_table1", 4).id) == Task("thesis_table1", 4)
    assert parse_families("train") == TRAIN_FAMILIES
    assert parse_families("heldout") == HELD_OUT_FAMILIES == ("M9", "M10")
    assert parse_families("m1-M3,M2") == ("M1", "M2", "M3")
    with pytest.raises(ValueError, match="unknown family 'M11'"):
        parse_families("M11")


def test_every_method_gets_the_same_slot() -> None:
    register_method("ql_alpha03", lambda **kw: __import__(
        "tdrl_mj.agents.registry", fromlist=["make_agent"]).make_agent("ql", alpha=0.3, **kw),
        replace=True)
    config = SweepConfig(methods=("ql", "ql_alpha03"), families=("M9",), runs=2, episodes=1)
    specs = all_specs(config)
    assert [(s.method, s.run_index) for s in specs] == [
        ("ql", 0), ("ql_alpha03", 0), ("ql", 1), ("ql_alpha03", 1)]
    assert specs[0].task == specs[1].task and specs[0].agent_seed == specs[1].agent_seed


def test_run_record_is_a_pure_function_of_its_inputs() -> None:
    task = make_tasks(("M9",), 1)[0]
    a = run_task(task.task, "ql", episodes=3, seed=task.agent_seed, max_primitives=3_000)
    b = run_task(task.task, "ql", episodes=3, seed=task.agent_seed, max_primitives=3_000)
    assert strip_timing(a.to_dict()) == strip_timing(b.to_dict())
    assert a.optimal >= 2 and a.episodes[0].ratio == a.episodes[0].primitives / a.optimal
    assert all(e.success or e.primitives == 3_000 for e in a.episodes)
    assert "trace_cut_fraction" in a.episodes[0].log


# --------------------------------------------------------------------------- store
def test_store_resumes_and_refuses_another_config(tmp_path: Path) -> None:
    out = tmp_path / "sweep"
    first = run_sweep(SMALL, out)
    assert (first.completed, first.skipped) == (4, 0)
    again = run_sweep(SMALL, out)
    assert (again.completed, again.skipped) == (0, 4)
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["config"]["runs"] == 4 and "git_commit" in manifest
    assert manifest["versions"]["numpy"] and manifest["versions"]["python"]
    other = SweepConfig(**{**SMALL.__dict__, "episodes": 5, "max_primitives": 10})
    with pytest.raises(StoreError) as info:
        SweepStore.open(out, other)
    message = str(info.value)
    assert "episodes, max_primitives" in message and "--out" in message
    assert "\n" not in message
    # a new method joins the same paired sweep
    register_method("ql_alpha03", lambda **kw: __import__(
        "tdrl_mj.agents.registry", fromlist=["make_agent"]).make_agent("ql", alpha=0.3, **kw),
        replace=True)
    more = SweepConfig(**{**SMALL.__dict__, "methods": ("ql", "ql_alpha03")})
    result = run_sweep(more, out)
    assert (result.completed, result.skipped) == (4, 4)
    assert json.loads((out / "manifest.json").read_text())["config"]["methods"] == [
        "ql", "ql_alpha03"]
    assert set(_records(out)) == _expected_keys(more)


_DRIFTING_ALPHA = {"value": 0.7}


@pytest.mark.parametrize("departure", sorted(DEPARTURES))
def test_a_record_from_before_a_departure_existed_reads_as_without_it(departure: str) -> None:
    """A `tdrl_plus` record made before one of its departures existed lacks the field; it
    reads as the field's default (`runner.fields_before`: off, the thesis's form), so a
    resume refuses it beside today's `tdrl_plus` rather than taking it for a run with the
    departure on, while the faithful method, which keeps the default, is unaffected."""
    from tdrl_mj.experiments.runner import expected_run
    from tdrl_mj.experiments.store import config_drift

    (name, value), = DEPARTURES[departure].items()
    for method, differs in (("tdrl_plus", True), ("tdrl", False)):
        now = expected_run(method, {})
        older = {k: v for k, v in now.config.items() if k != name}
        drift = config_drift(older, now.config, now.before)   # as `unfinished` asks
        assert (f"{name} False → {value!r}" in drift) == differs, (method, drift)


def test_a_resume_refuses_runs_made_under_other_agent_defaults(tmp_path: Path) -> None:
    """The manifest pins the options a sweep names, not the method's defaults: a default
    changed between two invocations (here a method whose factory reads a module value) must
    not resume beside the old runs. The check reads each record's agent_config; deleting
    the method's folder reruns it."""
    register_method("ql_drifting", lambda **kw: make_agent(
        "ql", **{"alpha": _DRIFTING_ALPHA["value"], **kw}), replace=True)
    config = replace(SMALL, methods=("ql", "ql_drifting"))
    out = tmp_path / "sweep"
    assert run_sweep(config, out).completed == 8
    _DRIFTING_ALPHA["value"] = 0.3
    try:
        with pytest.raises(StoreError) as info:
            run_sweep(config, out)
        message = str(info.value)
        assert "ql_drifting" in message and "alpha 0.7 → 0.3" in message
        assert str(out / "runs" / "ql_drifting") in message and "\n" not in message
        shutil.rmtree(out / "runs" / "ql_drifting")
        again = run_sweep(config, out)
        assert (again.completed, again.skipped) == (4, 4)
        record = json.loads(next((out / "runs" / "ql_drifting").glob("*.json")).read_text())
        assert record["agent_config"]["alpha"] == 0.3
        # an option added since (absent from the record) is not a difference; one the
        # record has and the configuration lost is
        path = next((out / "runs" / "ql_drifting").glob("*.json"))
        stored = json.loads(path.read_text())
        stored["agent_config"].pop("lam")
        path.write_text(json.dumps(stored))
        assert run_sweep(config, out).skipped == 8
        stored["agent_config"]["retired_option"] = 1
        path.write_text(json.dumps(stored))
        with pytest.raises(StoreError, match="retired_option 1 → 'absent'"):
            run_sweep(config, out)
        shutil.rmtree(out / "runs" / "ql_drifting")
        assert run_sweep(config, out).completed == 4
        # a record without its configuration cannot be vouched for either
        path = next((out / "runs" / "ql").glob("*.json"))
        stored = json.loads(path.read_text())
        del stored["agent_config"]
        path.write_text(json.dumps(stored))
        with pytest.raises(StoreError, match="older than that field"):
            run_sweep(config, out)
    finally:
        _DRIFTING_ALPHA["value"] = 0.7


def test_a_resume_refuses_runs_made_with_a_prior_set_since_replaced(tmp_path: Path) -> None:
    """Records keep the fingerprint of the prior set they ran with: the same directory
    holding another set (retrained in place) stops the resume, and the per-process prior
    cache does not serve the old set for the new files."""
    from tdrl_mj.agents.tdrl.priors import DEFAULT_DIR, Priors, cached_priors

    shipped = Priors.load(DEFAULT_DIR / "unsplit")
    shipped.save(tmp_path / "priors" / "unsplit")
    config = replace(SMALL, methods=("tdrl",), runs=2, episodes=1,
                     agent_kwargs={"tdrl": {"priors": str(tmp_path / "priors")}})
    out = tmp_path / "sweep"
    assert run_sweep(config, out).completed == 2
    record = json.loads(next((out / "runs" / "tdrl").glob("*.json")).read_text())
    assert record["provenance"] == {"priors": shipped.fingerprint()}
    assert run_sweep(config, out).skipped == 2
    # a record from before invfreq_visits existed ran with InvFreq on choice alone: refused
    path = next((out / "runs" / "tdrl").glob("*.json"))
    original = path.read_text()
    older = json.loads(original)
    del older["agent_config"]["invfreq_visits"]
    path.write_text(json.dumps(older))
    with pytest.raises(StoreError, match="invfreq_visits 'none' → 'passing'"):
        run_sweep(config, out)
    path.write_text(original)
    time.sleep(0.01)  # another mtime even on coarse clocks
    retrained = Priors.load(DEFAULT_DIR / "unsplit")
    retrained.achievability = retrained.achievability.normalized(1.0)
    retrained.save(tmp_path / "priors" / "unsplit")
    assert cached_priors(tmp_path / "priors", False).fingerprint() == retrained.fingerprint()
    assert retrained.fingerprint() != shipped.fingerprint()
    with pytest.raises(StoreError) as info:
        run_sweep(config, out)
    message = str(info.value)
    assert "another prior set" in message and shipped.fingerprint() in message
    assert retrained.fingerprint() in message and "\n" not in message


# --------------------------------------------------------------------------- executors
def test_executors_give_identical_records(tmp_path: Path) -> None:
    inline = tmp_path / "inline"
    pool = tmp_path / "pool"
    run_sweep(SMALL, inline, executor=LocalExecutor(1))
    run_sweep(SMALL, pool, executor=LocalExecutor(2))
    reference = _records(inline)
    assert set(reference) == _expected_keys(SMALL)
    assert _records(pool) == reference


def test_sweeps_in_one_queue_write_what_each_sweep_writes_alone(tmp_path: Path) -> None:
    """`run_sweeps`: two sweeps (one of them half done already) as one queue on two
    workers give each directory the records `run_sweep` gives it alone, and count per
    sweep what they did."""
    other = replace(SMALL, methods=("ql", "tdrl"), runs=2, episodes=2, size=21)
    run_sweep(other, tmp_path / "joint_b", executor=LocalExecutor(1))
    next((tmp_path / "joint_b" / "runs" / "tdrl").glob("*.json")).unlink()
    results = run_sweeps([(SMALL, tmp_path / "joint_a"), (other, tmp_path / "joint_b")],
                         executor=LocalExecutor(2))
    assert [(r.completed, r.skipped) for r in results] == [(4, 0), (1, 3)]
    run_sweep(other, tmp_path / "alone_b", executor=LocalExecutor(1))
    assert _records(tmp_path / "joint_a") == _records_of_inline(tmp_path)
    assert _records(tmp_path / "joint_b") == _records(tmp_path / "alone_b")
    assert set(_records(tmp_path / "joint_b")) == _expected_keys(other)


def _worker_pid(_: int) -> int:
    return os.getpid()


def test_a_kept_pool_serves_every_imap_until_closed_or_broken_off(tmp_path: Path) -> None:
    """`keep_pool`: one pool for every sweep of an invocation (same worker processes, the
    same records as a pool per sweep), and an imap that does not finish shuts it down."""
    executor = LocalExecutor(2, keep_pool=True)
    try:
        run_sweep(SMALL, tmp_path / "kept", executor=executor)
        pool = executor._pool
        kept = set(pool._processes)          # the pool's worker processes
        first = {pid for _, pid in executor.imap(_worker_pid, range(8))}
        again = {pid for _, pid in executor.imap(_worker_pid, range(8))}
        # which worker takes which item is the scheduler's business (under load one may
        # take them all); what must hold is that no imap brought processes of its own
        assert executor._pool is pool and first | again <= kept and os.getpid() not in kept
        assert _records(tmp_path / "kept") == _records_of_inline(tmp_path)
        stream = executor.imap(_worker_pid, range(8))
        next(stream)
        stream.close()                       # abandoned mid-way: the pool is shut down
        assert executor._pool is None
        assert {pid for _, pid in executor.imap(_worker_pid, range(8))}.isdisjoint(kept)
    finally:
        executor.close()
    assert executor._pool is None


def _records_of_inline(tmp_path: Path) -> dict:
    run_sweep(SMALL, tmp_path / "inline", executor=LocalExecutor(1))
    return _records(tmp_path / "inline")


def test_ray_executor_gives_identical_records(tmp_path: Path) -> None:
    pytest.importorskip("ray", reason="Ray is not installed (pip install 'tdrl_mj[ray]')")
    run_sweep(SMALL, tmp_path / "inline", executor=LocalExecutor(1))
    executor = RayExecutor(num_cpus=2)
    try:
        run_sweep(SMALL, tmp_path / "ray", executor=executor)
    finally:
        executor.close()
    assert _records(tmp_path / "ray") == _records(tmp_path / "inline")


# --------------------------------------------------------------------------- kill + resume
KILL_CONFIG = SweepConfig(methods=("ql",), families=("M9", "M10"), runs=16, episodes=40,
                          max_primitives=20_000)


def _cli(out: Path) -> list[str]:
    c = KILL_CONFIG
    return [sys.executable, "-m", "tdrl_mj.cli", "run", "--method", "ql", "--families",
            ",".join(c.families), "--runs", str(c.runs), "--episodes", str(c.episodes),
            "--max-primitives", str(c.max_primitives), "--workers", "2", "--out", str(out),
            "--no-progress"]


def _env() -> dict[str, str]:
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join(p for p in (str(ROOT), env.get("PYTHONPATH")) if p)
    return env


def _worker_pids(parent: int) -> list[int]:
    """Pool workers of `parent` (spawned children running spawn_main, not the tracker)."""
    pids = []
    for task in Path(f"/proc/{parent}/task").iterdir():
        children = (task / "children").read_text().split()
        for pid in map(int, children):
            cmdline = Path(f"/proc/{pid}/cmdline").read_bytes().replace(b"\0", b" ")
            if b"spawn_main" in cmdline and b"resource_tracker" not in cmdline:
                pids.append(pid)
    return pids


def _start_and_kill(out: Path, target: str) -> int:
    proc = subprocess.Popen(_cli(out), cwd=ROOT, env=_env(), start_new_session=True,
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    deadline = time.monotonic() + 120
    try:
        while not list((out / "runs").glob("*/*.json")):
            assert proc.poll() is None, proc.stderr.read().decode()
            assert time.monotonic() < deadline, "no record appeared"
            time.sleep(0.01)
        if target == "group":
            os.killpg(proc.pid, signal.SIGKILL)
        else:
            workers = _worker_pids(proc.pid)
            assert workers, "no pool worker found"
            os.kill(workers[0], signal.SIGKILL)
        proc.wait(timeout=60)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
        proc.stderr.close()
    return proc.returncode


@pytest.mark.parametrize("target", ["group", "worker"])
def test_killed_sweep_resumes_without_lost_or_duplicated_runs(tmp_path: Path,
                                                              target: str) -> None:
    out = tmp_path / "killed"
    code = _start_and_kill(out, target)
    assert code != 0
    partial = list((out / "runs").glob("*/*.json"))
    assert 1 <= len(partial) < KILL_CONFIG.runs, "the kill did not land midway"
    resumed = subprocess.run(_cli(out), cwd=ROOT, env=_env(), capture_output=True, text=True,
                             timeout=300)
    assert resumed.returncode == 0, resumed.stderr
    assert f"{len(partial)} were already done" in resumed.stdout
    records = list((out / "runs").glob("*/*.json"))
    assert len(records) == KILL_CONFIG.runs
    assert not list((out / "runs").glob("*/.*.tmp"))
    indices = sorted(json.loads(p.read_text())["run_index"] for p in records)
    assert indices == list(range(KILL_CONFIG.runs))
    uninterrupted = tmp_path / "whole"
    run_sweep(KILL_CONFIG, uninterrupted, executor=LocalExecutor(2))
    assert _records(out) == _records(uninterrupted)


# --------------------------------------------------------------------------- CLI errors
@pytest.mark.parametrize("argv, fragment", [
    (["--method", "nope"], "unknown method 'nope'"),
    (["--families", "M9,M99"], "unknown family 'M99'"),
    (["--backend", "lego"], "unknown backend 'lego'"),
    (["--runs", "0"], "--runs must be positive"),
    (["--runs", "many"], "--runs must be an integer"),
    (["--episodes", "-3"], "--episodes must be positive"),
    (["--workers", "0"], "--workers must be positive"),
    (["--max-primitives", "0"], "--max-primitives must be positive"),
    (["--seed", "-1"], "--seed must be at least 0"),
    (["--executor", "dask"], "unknown executor 'dask'"),
    (["--ray-address", "auto"], "--ray-address needs --executor ray"),
])
def test_bad_cli_input_is_one_line_and_exit_2(tmp_path: Path, capsys: pytest.CaptureFixture,
                                              argv: list[str], fragment: str) -> None:
    from tdrl_mj.cli import main

    code = main(["run", "--out", str(tmp_path / "o"), "--no-progress", *argv])
    err = capsys.readouterr().err
    assert code == 2
    assert err.count("\n") == 1 and err.startswith("tdrl-mj: error: ") and fragment in err
    assert not (tmp_path / "o").exists()


def test_cli_refuses_an_out_dir_of_another_sweep(tmp_path: Path,
                                                 capsys: pytest.CaptureFixture) -> None:
    from tdrl_mj.cli import main

    base = ["run", "--families", "M9", "--runs", "2", "--max-primitives", "3000",
            "--out", str(tmp_path / "o"), "--no-progress"]
    assert main([*base, "--episodes", "2"]) == 0
    out = capsys.readouterr().out
    assert "IQM first-episode ratio" in out and "ql" in out
    assert main([*base, "--episodes", "3"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "episodes differ" in err


# --------------------------------------------------------------------------- observations
class _FeatureProbe:
    """A random agent that asks for features and keeps every observation it is shown."""

    name = "probe"
    needs_features = True

    def __init__(self) -> None:
        self.seen: list = []

    def begin_task(self, info, rng) -> None:
        self.info, self.rng = info, rng

    def begin_episode(self, obs) -> None:
        self.seen.append(obs)

    def act(self, obs) -> int:
        return int(self.rng.integers(self.info.num_actions))

    def observe(self, action, reward, next_obs, terminated) -> None:
        self.seen.append(next_obs)

    def end_episode(self) -> dict:
        return {}


def test_feature_agents_get_features_and_instance_features() -> None:
    import math

    import numpy as np

    from tdrl_mj.envs.backends import make_world
    from tdrl_mj.experiments.runner import run_episode, task_info

    layout = Task("M9", 0).layout()
    world = make_world(layout, "grid")
    agent = _FeatureProbe()
    info = task_info(world)
    assert info.shape == layout.shape and info.subgoal_types == ("gold", "door", "corner")
    assert info.feature_layout["size"] == 18
    agent.begin_task(info, np.random.default_rng(0))
    run_episode(world, agent, max_primitives=300)
    assert len(agent.seen) > 50
    for obs in agent.seen[::7]:
        np.testing.assert_array_equal(obs.features, world.features(obs.cell))
        assert obs.visible == world.visible_subgoals(obs.cell)
        assert len(obs.subgoal_features) == len(obs.visible)
        for g, (dist, _) in zip(obs.visible, obs.subgoal_features, strict=True):
            assert dist == pytest.approx(math.hypot(g.cell[0] - obs.cell[0],
                                                    g.cell[1] - obs.cell[1]))


def test_a_prior_path_resumes_under_another_spelling(tmp_path: Path, monkeypatch) -> None:
    """A manifest written with an absolute prior path accepts the relative spelling of the
    same directory (and keeps it), so a committed results/ resumes from any checkout."""
    monkeypatch.chdir(tmp_path)
    (tmp_path / "priors").mkdir()
    absolute = replace(SMALL, agent_kwargs={"ql": {"priors": str(tmp_path / "priors")}})
    relative = replace(SMALL, agent_kwargs={"ql": {"priors": "priors"}})
    SweepStore.open(tmp_path / "s", absolute)
    SweepStore.open(tmp_path / "s", relative)
    manifest = json.loads((tmp_path / "s" / "manifest.json").read_text())
    assert manifest["config"]["agent_kwargs"]["ql"]["priors"] == "priors"
    other = replace(SMALL, agent_kwargs={"ql": {"priors": "elsewhere"}})
    with pytest.raises(StoreError, match="differ"):
        SweepStore.open(tmp_path / "s", other)


def test_resuming_with_fewer_methods_keeps_the_others_settings(tmp_path: Path) -> None:
    """Reopening a two-method sweep for one of its methods leaves the other method's agent
    options in the manifest, so a later resume with the other method's default options is
    still refused (it would mix two experiments)."""
    (tmp_path / "priors").mkdir()
    both = replace(SMALL, methods=("ql", "tdrl"),
                   agent_kwargs={"tdrl": {"priors": str(tmp_path / "priors")}})
    SweepStore.open(tmp_path / "s", both)
    SweepStore.open(tmp_path / "s", replace(SMALL, methods=("ql",)))
    manifest = json.loads((tmp_path / "s" / "manifest.json").read_text())
    assert manifest["config"]["agent_kwargs"] == {"tdrl": {"priors": str(tmp_path / "priors")}}
    with pytest.raises(StoreError, match=r"agent_kwargs\[tdrl\]"):
        SweepStore.open(tmp_path / "s", replace(SMALL, methods=("ql", "tdrl")))


def test_grid_observations_built_once_per_cell_equal_fresh_ones() -> None:
    """The grid observer caches one `Observation` per cell; from every free cell, and on a
    second visit, it equals the one built afresh (`per_cell=False`, the reference)."""
    layout = generate.generate("M9", 0)
    world = GridWorld(layout)
    agent = make_agent("tdrl")
    cached, fresh = observer(world, agent), observer(world, agent, per_cell=False)
    for _ in range(2):
        for cell in layout.free_cells:
            world.reset(cell)
            a, b = cached(cell), fresh(cell)
            assert (a.cell, a.visible, a.subgoal_features) == (b.cell, b.visible,
                                                               b.subgoal_features)
            assert np.array_equal(a.features, b.features)


def test_physics_observer_skips_cells_tdrl_knows_and_changes_nothing() -> None:
    """On the physics, the default observer gives TDRL the cell alone where it holds its view
    already (`knows_cell`): the episodes, the agent's learning and the physics state are bit
    for bit those of sensing at every primitive (`skip_known=False`), with fewer senses."""
    from tdrl_mj.experiments.runner import run_episode, start_run

    def episodes(skip: bool) -> tuple[list[dict], bytes, int]:
        run = start_run(generate.generate("M9", 1), "tdrl", rng=4, backend="physics")
        world, agent = run.world, run.agent
        senses = 0
        features = world.features

        def counted():
            nonlocal senses
            senses += 1
            return features()

        world.features = counted
        observe = observer(world, agent) if skip else observer(world, agent, skip_known=False)
        recs = [strip_timing({"e": run_episode(world, agent, max_primitives=400,
                                               observe_fn=observe).__dict__})["e"]
                for _ in range(3)]
        state = world.physics.data.qpos.tobytes() + world.physics.data.qvel.tobytes()
        return recs, state, senses

    lazy, full = episodes(True), episodes(False)
    assert lazy[0] == full[0] and lazy[1] == full[1]
    assert sum(r["primitives"] for r in full[0]) + 3 == full[2]
    assert lazy[2] < full[2] / 2


def test_git_dirty_leaves_out_the_runs_own_output_directory(tmp_path: Path) -> None:
    """A resume rewriting a committed results/ is the run's own output: the report still
    names a clean commit. A change anywhere else in the checkout is not."""
    def git(*args: str) -> None:
        subprocess.run(["git", *args], cwd=tmp_path, check=True, capture_output=True)

    git("init", "-q")
    (tmp_path / "code.py").write_text("x = 1\n")
    (tmp_path / "results").mkdir()
    (tmp_path / "results" / "REPORT.md").write_text("old\n")
    git("add", ".")
    git("-c", "user.name=t", "-c", "user.email=t@t", "commit", "-q", "-m", "init")
    assert git_dirty(tmp_path) is False
    (tmp_path / "results" / "REPORT.md").write_text("new\n")
    assert git_dirty(tmp_path) is True
    assert git_dirty(tmp_path, exclude=tmp_path / "results") is False
    (tmp_path / "code.py").write_text("x = 2\n")
    assert git_dirty(tmp_path, exclude=tmp_path / "results") is True
