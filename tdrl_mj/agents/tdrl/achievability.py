"""Achievability of subgoals, TDRL_SPEC §8 and thesis §3.7 (Figures 10 and 11).

Dynamic form, per subgoal kind (a type, and separately a type's "search" entries): a
histogram over the normalised pursuit length r = l / (1 + D0), with l the primitives spent
so far and D0 the initial distance. `learn_achievability` (thesis §3.4.2):

- success at r → +1 in r's bin;
- any other end at r (abandoned, switched, interrupted) → +1 spread evenly over the bins
  above r's bin (a censored sample: "it would have taken longer than r").

P(R > r) is the histogram mass beyond r (linear inside r's bin; in the open last bin a
Pareto tail, lo / r) over the total; a pursuit is abandoned when it falls below θ. With no
data P = 1: nothing is abandoned on no evidence.

Static form A_g(s): the fraction of earlier pursuits of that kind, from a similar initial
distance (bins over D0), that succeeded, Laplace-smoothed towards 1 with one pseudo-success
so that an untried kind is not ruled out: (successes + 1) / (pursuits + 1).

D0 is what the agent can perceive: the Euclidean distance (cells) in f_g(s0); a search
entry has no instance to measure, so its D0 is 0 and r is the raw length.
"""

from __future__ import annotations

import bisect
import math
from collections.abc import Hashable
from typing import Any

import numpy as np

R_EDGES: tuple[float, ...] = (0.0, 0.5, 1.0, 1.5, 2.0, 3.0, 4.0, 6.0, 8.0, 12.0, 16.0, 24.0,
                              32.0, 48.0, 64.0, 96.0, 128.0, 192.0, 256.0, math.inf)
"""Bin edges over r; geometric beyond 2 because pursuit lengths are heavy-tailed."""
D0_EDGES: tuple[float, ...] = (0.0, 2.0, 4.0, 6.0, 9.0, 13.0, math.inf)
"""Bin edges over the initial distance D0 (cells) for the static A."""


def r_value(length: int, d0: float) -> float:
    """r = l / (1 + D0)."""
    return length / (1.0 + d0)


class Achievability:
    """Per-kind histograms over r and success counts over D0, with the two update rules."""

    def __init__(self) -> None:
        self.nr = len(R_EDGES) - 1
        self.nd = len(D0_EDGES) - 1
        self._hist: dict[str, np.ndarray] = {}
        self._static: dict[str, np.ndarray] = {}   # (nd, 2): successes, pursuits

    # ----------------------------------------------------------------- updates
    def _h(self, kind: Hashable) -> np.ndarray:
        key = str(kind)
        hist = self._hist.get(key)
        if hist is None:
            hist = self._hist[key] = np.zeros(self.nr)
        return hist

    def _s(self, kind: Hashable) -> np.ndarray:
        key = str(kind)
        table = self._static.get(key)
        if table is None:
            table = self._static[key] = np.zeros((self.nd, 2))
        return table

    @staticmethod
    def r_bin(r: float) -> int:
        return min(bisect.bisect_right(R_EDGES, r) - 1, len(R_EDGES) - 2)

    @staticmethod
    def d0_bin(d0: float) -> int:
        return min(bisect.bisect_right(D0_EDGES, d0) - 1, len(D0_EDGES) - 2)

    def success(self, kind: Hashable, r: float, d0: float) -> None:
        """The pursuit reached its subgoal at normalised length r."""
        self._h(kind)[self.r_bin(r)] += 1.0
        table = self._s(kind)
        table[self.d0_bin(d0)] += (1.0, 1.0)

    def failure(self, kind: Hashable, r: float, d0: float) -> None:
        """The pursuit ended otherwise at r: +1 spread over the bins above r's bin (the last
        bin, open-ended, takes it itself when nothing lies above)."""
        hist = self._h(kind)
        b = self.r_bin(r)
        if b + 1 < self.nr:
            hist[b + 1:] += 1.0 / (self.nr - b - 1)
        else:
            hist[b] += 1.0
        self._s(kind)[self.d0_bin(d0), 1] += 1.0

    # ----------------------------------------------------------------- queries
    def p_beyond(self, kind: Hashable, r: float) -> float:
        """P(R > r) from the histogram; 1 with no data. Linear inside a bounded bin; the
        open last bin [lo, ∞) gets a Pareto tail, P(R > r | R > lo) = lo / r, so that a
        pursuit running ever longer is eventually abandoned (with a flat tail the censored
        mass every abandonment puts there would keep P above θ for good)."""
        hist = self._hist.get(str(kind))
        if hist is None:
            return 1.0
        total = float(hist.sum())
        if total <= 0.0:
            return 1.0
        b = self.r_bin(r)
        lo, hi = R_EDGES[b], R_EDGES[b + 1]
        inside = lo / r if math.isinf(hi) else (hi - r) / (hi - lo)
        beyond = float(hist[b + 1:].sum()) + float(hist[b]) * max(0.0, min(1.0, inside))
        return beyond / total

    def static(self, kind: Hashable, d0: float) -> float:
        """A: (successes + 1) / (pursuits + 1) of that kind from D0's bin."""
        table = self._static.get(str(kind))
        if table is None:
            return 1.0
        succ, total = table[self.d0_bin(d0)]
        return float((succ + 1.0) / (total + 1.0))

    # ----------------------------------------------------------------- persistence
    def copy(self) -> Achievability:
        out = Achievability()
        out._hist = {k: v.copy() for k, v in self._hist.items()}
        out._static = {k: v.copy() for k, v in self._static.items()}
        return out

    def normalized(self, mass: float) -> Achievability:
        """A copy where each kind's histogram and each D0 bin's pursuit count sum to at most
        `mass`: a prior that a new task's own pursuits can outweigh within a few dozen."""
        out = self.copy()
        for v in out._hist.values():
            total = float(v.sum())
            if total > mass:
                v *= mass / total
        for v in out._static.values():
            for row in v:
                if row[1] > mass:
                    row *= mass / row[1]
        return out

    def to_dict(self) -> dict[str, Any]:
        return {"r_edges": [e if math.isfinite(e) else None for e in R_EDGES],
                "d0_edges": [e if math.isfinite(e) else None for e in D0_EDGES],
                "hist": {k: [round(float(x), 6) for x in v] for k, v in sorted(self._hist.items())},
                "static": {k: [[round(float(a), 6), round(float(b), 6)] for a, b in v]
                           for k, v in sorted(self._static.items())}}

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> Achievability:
        out = cls()
        edges = [math.inf if e is None else float(e) for e in data.get("r_edges", R_EDGES)]
        d_edges = [math.inf if e is None else float(e) for e in data.get("d0_edges", D0_EDGES)]
        if tuple(edges) != R_EDGES or tuple(d_edges) != D0_EDGES:
            raise ValueError("achievability histograms use other bin edges; retrain the priors")
        out._hist = {k: np.asarray(v, dtype=np.float64) for k, v in data["hist"].items()}
        out._static = {k: np.asarray(v, dtype=np.float64).reshape(-1, 2)
                       for k, v in data["static"].items()}
        return out
