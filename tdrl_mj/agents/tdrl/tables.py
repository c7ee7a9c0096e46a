"""The subgoal tables of one task, stacked in one array.

TDRL keeps one Q(λ) table per subgoal (instance, type-level search, or the gold). Each is a
`QLambdaTable` whose `q` is a view into one (capacity, cells, actions) array, and which
cells of each table have been initialised (from the prior Q⁻, or to 0) is one boolean
(capacity, cells) array beside it. The stacking exists for `tdrl_plus`'s off-policy
departure, which updates *every* table with every transition: done table by table in
Python, that loop was most of `tdrl_plus`'s cost per primitive; done here as one vectorised
step it costs what a few tables did. `offpolicy_update_reference` is the table-by-table
loop, kept as the obviously right version (tested equal, bit for bit: both do the same
float64 operations in the same order for each table).
"""

from __future__ import annotations

from collections.abc import Iterator, Mapping, Sequence
from typing import TypeVar

import numpy as np

from tdrl_mj.agents.qlearning import QLambdaTable

K = TypeVar("K")


class TableBank(Mapping[K, QLambdaTable]):
    """Key → `QLambdaTable`, in order of creation, with stacked storage (see module doc).

    Reads like a dict of tables (`bank[key]`, `len(bank)`, iteration in creation order);
    `add` creates a table, `seen` / `mark` track the initialised rows.
    """

    def __init__(self, num_cells: int, num_actions: int, *, alpha: float, lam: float,
                 gamma: float, capacity: int = 8) -> None:
        self.num_cells, self.num_actions = num_cells, num_actions
        self.alpha, self.lam, self.gamma = float(alpha), float(lam), float(gamma)
        self._q = np.zeros((max(1, capacity), num_cells, num_actions))
        self._seen = np.zeros((max(1, capacity), num_cells), dtype=bool)
        self._tables: dict[K, QLambdaTable] = {}
        self._slot: dict[K, int] = {}

    # ----------------------------------------------------------------- mapping
    def __getitem__(self, key: K) -> QLambdaTable:
        return self._tables[key]

    def __iter__(self) -> Iterator[K]:
        return iter(self._tables)

    def __len__(self) -> int:
        return len(self._tables)

    def slot(self, key: K) -> int | None:
        """The index of `key`'s table in the stack (creation order), or None."""
        return self._slot.get(key)

    # ----------------------------------------------------------------- tables
    def add(self, key: K) -> QLambdaTable:
        """A new all-zero table for `key` (which must not have one yet)."""
        if key in self._tables:
            raise KeyError(f"table {key} exists already")
        n = len(self._tables)
        if n == self._q.shape[0]:
            self._grow()
        table = QLambdaTable(self.num_cells, self.num_actions, alpha=self.alpha, lam=self.lam,
                             gamma=self.gamma)
        table.adopt(self._q[n])
        self._tables[key] = table
        self._slot[key] = n
        return table

    def _grow(self) -> None:
        """Double the capacity; every table is re-pointed at its rows of the new array."""
        cap = self._q.shape[0]
        q = np.zeros((2 * cap, self.num_cells, self.num_actions))
        seen = np.zeros((2 * cap, self.num_cells), dtype=bool)
        q[:cap], seen[:cap] = self._q, self._seen
        self._q, self._seen = q, seen
        for i, table in enumerate(self._tables.values()):
            table.adopt(q[i])

    # ----------------------------------------------------------------- rows
    def seen(self, key: K, cell: int) -> bool:
        """Whether `key`'s row at `cell` has been initialised."""
        return bool(self._seen[self._slot[key], cell])

    def mark(self, key: K, cell: int) -> None:
        self._seen[self._slot[key], cell] = True

    def seen_mask(self, key: K) -> np.ndarray:
        """A copy of `key`'s initialised-row mask, one bool per cell."""
        return self._seen[self._slot[key]].copy()

    def set_seen_mask(self, key: K, mask: np.ndarray | bytes) -> None:
        values = np.frombuffer(mask, dtype=np.uint8) if isinstance(mask, bytes) else mask
        self._seen[self._slot[key]] = np.asarray(values, dtype=bool)

    def unseen(self, skip: K, cells: Sequence[int]) -> list[K]:
        """The keys other than `skip` (creation order) lacking a row at any of `cells`."""
        n = len(self._tables)
        missing = ~self._seen[:n, cells[0]]
        for cell in cells[1:]:
            missing |= ~self._seen[:n, cell]
        missing[self._slot[skip]] = False
        if not missing.any():
            return []
        keys = list(self._tables)
        return [keys[j] for j in np.flatnonzero(missing)]

    # ----------------------------------------------------------------- learning
    def offpolicy_update(self, skip: K, s: int, a: int, s2: int, done: np.ndarray,
                         reach_reward: float, step_reward: float) -> None:
        """One-step Q-learning of every table but `skip`'s on the transition (s, a, s2):
        Q(s,a) += α (target − Q(s,a)), target = reach_reward where `done` (one bool per
        table, creation order), else step_reward + γ max_b Q(s2, b)."""
        n = len(self._tables)
        q = self._q[:n]
        old = q[:, s, a].copy()
        best_next = q[:, s2, :].max(axis=1)
        target = np.where(done, reach_reward, step_reward + self.gamma * best_next)
        new = old + self.alpha * (target - old)
        j = self._slot[skip]
        new[j] = old[j]
        q[:, s, a] = new


def offpolicy_update_reference(tables: Mapping[K, QLambdaTable], skip: K, s: int, a: int,
                               s2: int, done: Mapping[K, bool], reach_reward: float,
                               step_reward: float) -> None:
    """`TableBank.offpolicy_update` table by table with `QLambdaTable.one_step_update`."""
    for key, table in tables.items():
        if key == skip:
            continue
        hit = done[key]
        table.one_step_update(s, a, reach_reward if hit else step_reward, s2, hit)
