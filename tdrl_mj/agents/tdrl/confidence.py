"""Confidence in the task-specific utilities, and the H* mix — equation (4), TDRL_SPEC §6.

- raw confidence = 1 − unique (s, a) / steps over the last W primitives, W = window_factor ×
  the best path length so far: repeating known paths means exploiting;
- Conf ← β·Conf + (1 − β)·raw at every episode end; Conf = 0 until G was reached once;
- H*_g(s) = Conf·H⁺_g(s) + (1 − Conf)·H⁻_g(s) where H⁺ exists, else H⁻;
- RelDiscr = mean |H⁺ − H⁻| / H⁻ over an episode's decisions; STD of H per instance;
- the subgoal temperature falls as Conf rises (`TDRLConfig.subgoal_temperature`).
"""

from __future__ import annotations

import math
from collections import Counter, deque
from collections.abc import Hashable


class Confidence:
    """The moving window of (s, a) pairs and the per-episode momentum."""

    def __init__(self, beta: float = 0.8, window_factor: float = 4.0,
                 normalize: bool = False) -> None:
        self.beta, self.window_factor = beta, window_factor
        self.normalize = normalize
        self.conf = 0.0
        self.raw = 0.0
        self.best_length: int | None = None
        self._window: deque[tuple[int, int]] = deque()
        self._counts: Counter[tuple[int, int]] = Counter()

    @property
    def goal_reached(self) -> bool:
        return self.best_length is not None

    def window_size(self) -> int | None:
        """W in primitives, or None before the first success (no best path yet)."""
        if self.best_length is None:
            return None
        return max(1, math.ceil(self.window_factor * self.best_length))

    def step(self, state: int, action: int) -> None:
        """One primitive was executed."""
        key = (state, action)
        self._window.append(key)
        self._counts[key] += 1
        self._trim()

    def _trim(self) -> None:
        size = self.window_size()
        limit = size if size is not None else 1 << 17  # no best path yet: a cap only
        while len(self._window) > limit:
            old = self._window.popleft()
            left = self._counts[old] - 1
            if left:
                self._counts[old] = left
            else:
                del self._counts[old]

    def raw_confidence(self) -> float:
        """1 − unique/steps over the current window (0 for an empty window); with `normalize`,
        divided by its maximum 1 − 1/window_factor (repeating the best path exactly → 1)."""
        steps = len(self._window)
        raw = 1.0 - len(self._counts) / steps if steps else 0.0
        if self.normalize and self.window_factor > 1.0:
            raw = min(1.0, raw / (1.0 - 1.0 / self.window_factor))
        return raw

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


def h_star(h_minus: float, h_plus: float | None, conf: float, form: str = "linear") -> float:
    """H* = Conf·H⁺ + (1 − Conf)·H⁻ ('linear', the spec), or H⁺^Conf · H⁻^(1 − Conf)
    ('geometric', the same mix in log space); H⁻ where no H⁺ exists yet."""
    if h_plus is None:
        return h_minus
    if form == "geometric":
        if h_plus <= 0.0 or h_minus <= 0.0:
            return conf * h_plus + (1.0 - conf) * h_minus if conf < 1.0 else h_plus
        return math.exp(conf * math.log(h_plus) + (1.0 - conf) * math.log(h_minus))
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
