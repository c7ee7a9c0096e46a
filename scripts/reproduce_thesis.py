"""Reproduce the thesis's experiments (§4.2–4.3): a thin wrapper around `tdrl-mj reproduce`.

    python scripts/reproduce_thesis.py                 # full profile (physics, 7–13 min, 2 cores)
    python scripts/reproduce_thesis.py --backend grid  # full profile on the grid (~5 min)
    python scripts/reproduce_thesis.py --quick --out /tmp/repro   # smoke profile (< 60 s)

Every option of `tdrl-mj reproduce --help` is passed through. The `__main__` guard matters:
local workers are spawned processes, which re-import this file.
"""

from __future__ import annotations

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # a checkout without install


def main() -> int:
    from tdrl_mj.cli import main as cli_main

    return cli_main(["reproduce", *sys.argv[1:]])


if __name__ == "__main__":
    sys.exit(main())
