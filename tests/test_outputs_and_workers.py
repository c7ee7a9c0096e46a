"""Damaged records are rerun, workers die with their parent, a killed video leaves no
temporary file, and records and manifests are 0644 (issue 15, items 3 and 4)."""

from __future__ import annotations

import json
import os
import signal
import stat
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from tdrl_mj.cli.video import remove_stale_temporary, terminated_as_interrupt
from tdrl_mj.experiments.runner import strip_timing
from tdrl_mj.experiments.store import SweepConfig
from tdrl_mj.experiments.sweep import run_sweep, summaries
from tdrl_mj.render.video import VideoWriter, temporary_path

ROOT = Path(__file__).resolve().parents[1]
TINY = SweepConfig(methods=("ql",), families=("M9",), runs=5, episodes=2, max_primitives=2_000)


def _records(out: Path) -> dict[str, dict]:
    return {p.name: strip_timing(json.loads(p.read_text()))
            for p in sorted((out / "runs" / "ql").glob("*.json"))}


def test_damaged_records_are_rerun_with_a_warning(tmp_path: Path,
                                                  capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "sweep"
    run_sweep(TINY, out)
    whole = _records(out)
    paths = sorted((out / "runs" / "ql").glob("*.json"))
    paths[0].write_text(paths[0].read_text()[:40])               # truncated
    paths[1].write_text("{}")                                     # field-less
    paths[2].write_text(json.dumps({**json.loads(paths[2].read_text()), "episodes": []}))
    paths[3].write_text("[1, 2, 3]")                              # not a record
    capsys.readouterr()
    again = run_sweep(TINY, out)
    err = capsys.readouterr().err
    assert (again.completed, again.skipped) == (4, 1)
    for path in paths[:4]:
        assert f"damaged record {path}" in err
    assert _records(out) == whole
    assert summaries(TINY, again.store)[0].runs == TINY.runs


def test_records_and_manifests_are_0644(tmp_path: Path) -> None:
    out = tmp_path / "sweep"
    old = os.umask(0o022)
    try:
        run_sweep(TINY, out)
    finally:
        os.umask(old)
    for path in [out / "manifest.json", *(out / "runs").glob("*/*.json")]:
        assert stat.S_IMODE(path.stat().st_mode) == 0o644, path


def _children(pid: int) -> list[int]:
    found = []
    for task in Path(f"/proc/{pid}/task").iterdir():
        found += map(int, (task / "children").read_text().split())
    return found


def _alive(pid: int) -> bool:
    try:
        status = Path(f"/proc/{pid}/status").read_text()
    except OSError:
        return False
    return "\nState:\tZ" not in status


@pytest.mark.skipif(not Path("/proc/self/task").is_dir(), reason="needs Linux /proc")
def test_workers_die_with_their_parent(tmp_path: Path) -> None:
    """SIGKILL only the sweep's main process (as the OOM killer would): its pool workers and
    the resource tracker must be gone within seconds."""
    out = tmp_path / "killed"
    argv = [sys.executable, "-m", "tdrl_mj.cli", "run", "--method", "ql", "--families", "M9",
            "--runs", "12", "--episodes", "40", "--max-primitives", "20000", "--workers", "2",
            "--out", str(out), "--no-progress"]
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    proc = subprocess.Popen(argv, cwd=ROOT, env=env, start_new_session=True,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    children: list[int] = []
    try:
        deadline = time.monotonic() + 120
        while len(children) < 3:  # two workers and the resource tracker
            assert proc.poll() is None and time.monotonic() < deadline
            children = _children(proc.pid)
            time.sleep(0.05)
        time.sleep(1.0)  # let the workers reach their initializer
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(timeout=30)
        deadline = time.monotonic() + 15
        while any(map(_alive, children)) and time.monotonic() < deadline:
            time.sleep(0.1)
        assert not [pid for pid in children if _alive(pid)]
    finally:
        for pid in children:
            if _alive(pid):
                os.kill(pid, signal.SIGKILL)
        if proc.poll() is None:
            proc.kill()
            proc.wait()


def test_sigterm_while_filming_leaves_no_temporary(tmp_path: Path) -> None:
    path = tmp_path / "v.mp4"
    frame = np.zeros((120, 160, 3), dtype=np.uint8)
    before = signal.getsignal(signal.SIGTERM)  # not SIG_DFL after an earlier ray.init
    with pytest.raises(KeyboardInterrupt), terminated_as_interrupt(), \
            VideoWriter(path, 160, 120, 30, "mp4v") as writer:
        writer.write(frame)
        os.kill(os.getpid(), signal.SIGTERM)
        time.sleep(5)  # interrupted at once by the handler
    assert not path.exists() and not temporary_path(path).exists()
    assert signal.getsignal(signal.SIGTERM) is before


def test_a_stale_temporary_is_removed_on_the_next_start(tmp_path: Path) -> None:
    path = tmp_path / "v.mp4"
    temporary_path(path).write_bytes(b"half an mp4")
    remove_stale_temporary(path)
    assert not temporary_path(path).exists()
