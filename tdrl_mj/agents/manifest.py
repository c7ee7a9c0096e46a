"""The manifest of a saved model directory (priors, a pretrained baseline), read once.

Both kinds of directory hold a ``manifest.json`` naming its format and version; a directory
without one, or of another format or version, is refused with one line that says how to
make a readable one (`error`, the kind's own exception, so the command layer prints it).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any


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
