"""Which exact package versions a result was made with: the lock file's short hash.

Why: physics results depend on the exact mujoco (and numpy, torch, ...) build, so a report
should name the environment it came from. ``requirements.lock`` (made by ``make lock``) pins
every package of the project's venv, and ``make venv`` installs from it; its hash names that
set in one token.

Where the lock lives: at the repository root, beside ``pyproject.toml`` (it is not package
data: a wheel installed elsewhere was not made from it, and `lock_hash` then says None).
"""

from __future__ import annotations

import hashlib
from pathlib import Path

LOCK_FILE = "requirements.lock"
REPO_ROOT = Path(__file__).resolve().parents[2]


def lock_path(root: Path = REPO_ROOT) -> Path | None:
    """The lock file of the checkout this package runs from, or None (not a checkout)."""
    path = root / LOCK_FILE
    return path if path.is_file() else None


def lock_hash(length: int = 12, root: Path = REPO_ROOT) -> str | None:
    """The first `length` hex digits of the lock file's sha256, or None without one."""
    path = lock_path(root)
    if path is None:
        return None
    return hashlib.sha256(path.read_bytes()).hexdigest()[:length]
