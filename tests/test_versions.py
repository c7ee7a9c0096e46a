"""The lock file: present at the root, exact pins only, and `lock_hash` names it."""

import hashlib
import re

from tdrl_mj.experiments.versions import LOCK_FILE, REPO_ROOT, lock_hash, lock_path


def test_lock_hash_is_the_short_sha256_of_the_root_lock_file():
    path = lock_path()
    assert path == REPO_ROOT / LOCK_FILE
    assert lock_hash() == hashlib.sha256(path.read_bytes()).hexdigest()[:12]
    assert len(lock_hash(8)) == 8


def test_no_lock_means_none(tmp_path):
    assert lock_path(tmp_path) is None and lock_hash(root=tmp_path) is None


def test_lock_pins_every_package_exactly_and_the_cpu_torch():
    lines = [line for line in (REPO_ROOT / LOCK_FILE).read_text().splitlines()
             if line and not line.startswith("#")]
    assert all(re.fullmatch(r"[A-Za-z0-9_.\-]+==[^=\s]+", line) for line in lines), lines
    names = {line.split("==")[0].lower() for line in lines}
    assert {"mujoco", "gymnasium", "numpy", "moviepy", "pytest"} <= names
    assert "tdrl_mj" not in names and "tdrl-mj" not in names
    assert any(line.startswith("torch==") and line.endswith("+cpu") for line in lines)
