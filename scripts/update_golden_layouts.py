"""Rewrite the golden ASCII layouts that `tests/test_world_generate.py` compares against.

Run after an intended change to map generation (and review the diff — every changed file is
a changed world for every seed that produced it):

    python scripts/update_golden_layouts.py

It writes ``tests/golden/M{k}_seed{s}.txt`` for seeds 0-2 of every family and
``tests/golden/thesis_table1_seed0.txt``, each the `format_layout` text with S and G.
"""

from __future__ import annotations

import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
GOLDEN = ROOT / "tests" / "golden"
GOLDEN_SEEDS = (0, 1, 2)


def golden_texts() -> dict[str, str]:
    """File name -> expected text, for every golden layout."""
    from tdrl_mj.world.generate import FAMILIES, generate, named_layout
    from tdrl_mj.world.layout import format_layout

    texts = {f"{family}_seed{seed}.txt": format_layout(generate(family, seed))
             for family in FAMILIES for seed in GOLDEN_SEEDS}
    texts["thesis_table1_seed0.txt"] = format_layout(named_layout("thesis_table1", seed=0))
    return texts


def main() -> int:
    sys.path.insert(0, str(ROOT))
    GOLDEN.mkdir(parents=True, exist_ok=True)
    changed = 0
    for name, text in golden_texts().items():
        path = GOLDEN / name
        if not path.exists() or path.read_text(encoding="utf-8") != text:
            path.write_text(text, encoding="utf-8")
            changed += 1
            print(f"wrote {path.relative_to(ROOT)}")
    print(f"{changed} golden layout(s) changed")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
