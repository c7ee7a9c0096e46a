"""The subgoal tables of one task and which of their rows have been initialised.

TDRL keeps one Q(λ) table per subgoal (instance, type-level search, or the gold), created
the first time that subgoal is pursued. With exploration shaping a table's row at a cell is
filled from the prior Q⁻ the first time the table needs it there (`TDRLAgent._ensure_row`),
so beside each table goes one boolean per cell saying whether that has happened: a row of
zeros cannot say it (a shaped row may be all zeros, an unshaped row always is).
"""

from __future__ import annotations

from collections.abc import Iterator, Mapping
from typing import TypeVar

import numpy as np

from tdrl_mj.agents.qlearning import QLambdaTable

K = TypeVar("K")


class TableBank(Mapping[K, QLambdaTable]):
    """Key → `QLambdaTable` in order of creation, with each table's initialised-row mask.

    Reads like a dict of tables (`bank[key]`, `len(bank)`, iteration in creation order);
    `add` creates a table, `seen` / `mark` track its initialised rows.
    """

    def __init__(self, num_cells: int, num_actions: int, *, alpha: float, lam: float,
                 gamma: float) -> None:
        self.num_cells, self.num_actions = num_cells, num_actions
        self.alpha, self.lam, self.gamma = float(alpha), float(lam), float(gamma)
        self._tables: dict[K, QLambdaTable] = {}
        self._seen: dict[K, np.ndarray] = {}

    # ----------------------------------------------------------------- mapping
    def __getitem__(self, key: K) -> QLambdaTable:
        return self._tables[key]

    def __iter__(self) -> Iterator[K]:
        return iter(self._tables)

    def __len__(self) -> int:
        return len(self._tables)

    # ----------------------------------------------------------------- tables
    def add(self, key: K) -> QLambdaTable:
        """A new all-zero table for `key` (which must not have one yet), no row seen."""
        if key in self._tables:
            raise KeyError(f"table {key} exists already")
        table = QLambdaTable(self.num_cells, self.num_actions, alpha=self.alpha, lam=self.lam,
                             gamma=self.gamma)
        self._tables[key] = table
        self._seen[key] = np.zeros(self.num_cells, dtype=bool)
        return table

    # ----------------------------------------------------------------- rows
    def seen(self, key: K, cell: int) -> bool:
        """Whether `key`'s row at `cell` has been initialised."""
        return bool(self._seen[key][cell])

    def mark(self, key: K, cell: int) -> None:
        self._seen[key][cell] = True

    def seen_mask(self, key: K) -> np.ndarray:
        """A copy of `key`'s initialised-row mask, one bool per cell."""
        return self._seen[key].copy()

    def set_seen_mask(self, key: K, mask: np.ndarray | bytes) -> None:
        values = np.frombuffer(mask, dtype=np.uint8) if isinstance(mask, bytes) else mask
        self._seen[key][:] = np.asarray(values, dtype=bool)
