"""Inverse visitation frequency, equation (3) as reconstructed in docs/ALGORITHM.md.

Per subgoal candidate, InvFreq ∈ (0, 1], starting at 1:

- chosen, or visited → InvFreq ← f1 · InvFreq   (short-term: not the same subgoal again at
  once; the agent calls `chosen` for both, see `TDRLConfig.invfreq_visits`)
- every decision, every candidate → InvFreq ← InvFreq + f2 · (1 − InvFreq)   (recovery)

f2 < f1 < 1. It is the dominant factor before the goal is first reached (§3.6): it drives
the agent to try other subgoals when its favourite keeps failing to lead anywhere.
"""

from __future__ import annotations

from collections.abc import Hashable


class InvFreq:
    """InvFreq values for any hashable candidate key; unseen keys are at 1.

    Recovery is applied lazily: a key's value stores the decision count at its last change,
    and the k recoveries since are applied in closed form (1 − x) ← (1 − f2)^k (1 − x) — the
    same numbers as updating every key at every decision, without touching every key.
    """

    def __init__(self, f1: float = 0.5, f2: float = 0.05) -> None:
        if not 0.0 <= f2 < f1 < 1.0:
            raise ValueError(f"InvFreq needs 0 <= f2 < f1 < 1, got f1={f1}, f2={f2}")
        self.f1, self.f2 = f1, f2
        self._decisions = 0
        self._values: dict[Hashable, tuple[float, int]] = {}

    def decision(self) -> None:
        """A subgoal decision happens: every candidate recovers by f2 towards 1."""
        self._decisions += 1

    def value(self, key: Hashable) -> float:
        stored = self._values.get(key)
        if stored is None:
            return 1.0
        x, at = stored
        k = self._decisions - at
        return 1.0 - (1.0 - x) * (1.0 - self.f2) ** k if k else x

    def chosen(self, key: Hashable) -> None:
        """`key` was picked at this decision, or visited since: decay by f1."""
        self._values[key] = (self.f1 * self.value(key), self._decisions)

    def snapshot(self) -> dict[str, float]:
        """Current values of every key that differs from 1 (for logs and state_dict)."""
        return {str(k): self.value(k) for k in self._values}
