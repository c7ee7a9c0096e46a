"""Confidence in the task-specific utilities, and the H* mix — equation (4).

- raw confidence: "the ratio over a moving window of uniquely executed states-action pairs
  vs. all actions steps (which represents an exploitation factor)" (§3.6). A step is
  *uniquely executed* when its (s, a) pair is executed for the first time in the task: it
  explores. raw = 1 − (such steps) / (all steps) over the last W primitives, W =
  window_factor × the best path length so far: an agent that only walks pairs it has
  walked before exploits fully and reaches 1. (The earlier reading, 1 − distinct pairs /
  steps in the window, is capped at 1 − 1/window_factor even when the best path is repeated
  exactly, so the prior H⁻ kept a weight of at least ¼ in H* for good; `docs/ALGORITHM.md`.)
- Conf ← β·Conf + (1 − β)·raw at every episode end; Conf = 0 until G was reached once;
- H*_g(s) = Conf·H⁺_g(s) + (1 − Conf)·H⁻_g(s) where H⁺ exists, else H⁻;
- RelDiscr = mean |H⁺ − H⁻| / H⁻ over an episode's decisions; STD of H per instance;
- the subgoal temperature falls as Conf rises (`TDRLConfig.subgoal_temperature`).
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Hashable, Iterable


class Confidence:
    """The moving window of exploring / exploiting steps and the per-episode momentum."""

    def __init__(self, beta: float = 0.8, window_factor: float = 4.0) -> None:
        self.beta, self.window_factor = beta, window_factor
        self.conf = 0.0
        self.raw = 0.0
        self.best_length: int | None = None
        self._executed: set[tuple[int, int]] = set()
        self._window: deque[bool] = deque()
        """True for a step whose (s, a) was new to the task."""
        self._new_in_window = 0

    @property
    def goal_reached(self) -> bool:
        return self.best_length is not None

    def window_size(self) -> int | None:
        """W in primitives, or None before the first success (no best path yet)."""
        if self.best_length is None:
            return None
        return max(1, math.ceil(self.window_factor * self.best_length))

    def executed(self, state: int, action: int) -> bool:
        """Whether the pair (`state`, `action`) has been executed in this task."""
        return (state, action) in self._executed

    @property
    def executed_pairs(self) -> frozenset[tuple[int, int]]:
        return frozenset(self._executed)

    def restore_executed(self, pairs: Iterable[tuple[int, int]]) -> None:
        """Mark `pairs` as executed (a restored agent's memory; the window is left alone)."""
        self._executed.update((int(s), int(a)) for s, a in pairs)

    def step(self, state: int, action: int) -> None:
        """One primitive was executed."""
        key = (state, action)
        new = key not in self._executed
        if new:
            self._executed.add(key)
            self._new_in_window += 1
        self._window.append(new)
        self._trim()

    def _trim(self) -> None:
        size = self.window_size()
        limit = size if size is not None else 1 << 17  # no best path yet: a cap only
        while len(self._window) > limit:
            if self._window.popleft():
                self._new_in_window -= 1

    def raw_confidence(self) -> float:
        """1 − (steps that executed a new pair) / steps over the window; 0 when empty."""
        steps = len(self._window)
        return 1.0 - self._new_in_window / steps if steps else 0.0

    def end_episode(self, success: bool, length: int) -> float:
        """Fold the episode into Conf (momentum β); returns the new Conf."""
        if success and (self.best_length is None or length < self.best_length):
            self.best_length = length
        self._trim()
        if self.best_length is None:
            self.conf = self.raw = 0.0
            return 0.0
        self.raw = self.raw_confidence()
        self.conf = self.beta * self.conf + (1.0 - self.beta) * self.raw
        return self.conf


def confidence_reference(steps: list[tuple[int, int]], window: int) -> float:
    """raw confidence recomputed from the whole step list (slow, obviously right)."""
    recent = range(max(0, len(steps) - window), len(steps))
    if not recent:
        return 0.0
    first = {}
    for i, key in enumerate(steps):
        first.setdefault(key, i)
    new = sum(first[steps[i]] == i for i in recent)
    return 1.0 - new / len(recent)


def h_star(h_minus: float, h_plus: float | None, conf: float) -> float:
    """H* = Conf·H⁺ + (1 − Conf)·H⁻; H⁻ where no H⁺ exists yet (eq. 4)."""
    if h_plus is None:
        return h_minus
    return conf * h_plus + (1.0 - conf) * h_minus


class RunningStd:
    """Welford's running standard deviation per key (STD of H per instance)."""

    def __init__(self) -> None:
        self._stats: dict[Hashable, tuple[int, float, float]] = {}

    def add(self, key: Hashable, value: float) -> None:
        n, mean, m2 = self._stats.get(key, (0, 0.0, 0.0))
        n += 1
        delta = value - mean
        mean += delta / n
        m2 += delta * (value - mean)
        self._stats[key] = (n, mean, m2)

    def std(self, key: Hashable, default: float) -> float:
        """Sample STD, or `default` until two values have been seen."""
        n, _, m2 = self._stats.get(key, (0, 0.0, 0.0))
        if n < 2:
            return default
        return math.sqrt(m2 / (n - 1))


class RelDiscr:
    """Mean |H⁺ − H⁻| / H⁻ over one episode's decisions (Figure 18b)."""

    def __init__(self) -> None:
        self.total, self.count = 0.0, 0

    def add(self, h_minus: float, h_plus: float | None) -> None:
        if h_plus is None or h_minus <= 0.0:
            return
        self.total += abs(h_plus - h_minus) / h_minus
        self.count += 1

    def value(self) -> float | None:
        return self.total / self.count if self.count else None

    def reset(self) -> None:
        self.total, self.count = 0.0, 0
