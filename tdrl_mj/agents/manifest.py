"""The manifest of a saved model directory (priors, a pretrained baseline), read once, and
the fingerprint of what such a directory holds (`fingerprint`).

Both kinds of directory hold a ``manifest.json`` naming its format and version; a directory
without one, or of another format or version, is refused with one line that says how to
make a readable one (`error`, the kind's own exception, so the command layer prints it).
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path
from typing import Any

import numpy as np


def read_manifest(path: Path, *, format: str, version: int, what: str, make: str, fix: str,
                  error: type[Exception]) -> dict[str, Any]:
    """``path/manifest.json``, checked to be `format` at `version`; `what` names the kind
    ("a prior set"), `make` the command that makes one, `fix` what to do about an old one."""
    manifest_path = path / "manifest.json"
    if not manifest_path.is_file():
        raise error(f"{path}: no manifest.json (not {what}; make one with {make})")
    manifest = json.loads(manifest_path.read_text())
    if manifest.get("format") != format or manifest.get("format_version") != version:
        raise error(f"{path}: format {manifest.get('format')!r} version "
                    f"{manifest.get('format_version')!r}, this build reads {format!r} "
                    f"version {version} ({fix})")
    return manifest


def fingerprint(arrays: dict[str, np.ndarray], settings: Any) -> str:
    """16 hex digits of a sha256 over the arrays (by name, float32 as saved, so a set in
    memory and the same set loaded back agree) and the JSON of `settings`: what a model
    directory holds that decides an agent's behaviour. A run record keeps it (the agent's
    ``provenance``), so a set retrained under the same directory is not taken for the one
    that made the record (`ResultsStore.unfinished`)."""
    digest = hashlib.sha256(json.dumps(settings, sort_keys=True, default=str).encode())
    for name in sorted(arrays):
        value = np.ascontiguousarray(np.asarray(arrays[name], dtype=np.float32))
        digest.update(f"{name}{value.shape}".encode())
        digest.update(value.tobytes())
    return digest.hexdigest()[:16]


def file_stamp(*paths: Path) -> tuple[Any, ...]:
    """(name, inode, mtime, size) of each file that exists: a set saved again in the same place
    gets another stamp, so a memo keyed on it never serves the set it replaced."""
    return tuple((p.name, st.st_ino, st.st_mtime_ns, st.st_size)
                 for p in paths if p.is_file() for st in [p.stat()])
