"""Achievability of subgoals, thesis §3.7 (docs/ALGORITHM.md) (Figures 10 and 11).

Dynamic form, per subgoal kind (a type, and separately a type's "search" entries): a
histogram over the normalised pursuit length r = l / (1 + D0), with l the primitives spent
so far and D0 the initial distance. `learn_achievability` (thesis §3.4.2):

- success at r → +1 in r's bin;
- any other end at r (abandoned, switched, interrupted) → +1 spread evenly over the bins
  above r's bin (a censored sample: "it would have taken longer than r").

P(R > r) is the histogram mass beyond r (linear inside r's bin; in the open last bin a
Pareto tail, lo / r) over the total; a pursuit is abandoned when it falls below θ. With no
data P = 1: nothing is abandoned on no evidence.

The static form A_g(s) "used at the decision point before the subgoal is chosen" (§3.4.1)
is the same PDF read at length 0: P(R > 0). Under learn_achievability's updates every
pursuit puts its mass at or beyond its own length, so P(R > 0) = 1 for every kind — an
abandoned pursuit is a censored sample, not a failure. The agent therefore scores with H*
and InvFreq alone, and achievability acts while pursuing (`p_beyond` < θ), as
pick_next_subgoal computes A only "if not Fij(s)" (§3.4.2). (An earlier reading counted
abandoned pursuits as failures of a per-D0 success fraction; pursuits of the gold, mostly
cut short by switches, then rated the goal below every corner: `docs/ALGORITHM.md`.)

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


def r_value(length: int, d0: float) -> float:
    """r = l / (1 + D0)."""
    return length / (1.0 + d0)


def _beyond(above: float, inside_mass: float, b: int, r: float) -> float:
    """The histogram mass beyond r in bin b: all of it above the bin, and the bin's share
    beyond r (linear, or the Pareto tail of the open last bin)."""
    lo, hi = R_EDGES[b], R_EDGES[b + 1]
    inside = lo / r if math.isinf(hi) else (hi - r) / (hi - lo)
    return above + inside_mass * max(0.0, min(1.0, inside))


class Achievability:
    """Per-kind histograms over r, with the two update rules."""

    def __init__(self) -> None:
        self.nr = len(R_EDGES) - 1
        self._hist: dict[str, np.ndarray] = {}
        self._sums: dict[str, dict[int, tuple[float, float, float]]] = {}
        """`p_beyond`'s sums per kind and bin — (total, mass above the bin, the bin) — as
        `p_beyond_reference` forms them; dropped when the kind's histogram changes."""

    # ----------------------------------------------------------------- updates
    def _h(self, kind: Hashable) -> np.ndarray:
        key = str(kind)
        hist = self._hist.get(key)
        if hist is None:
            hist = self._hist[key] = np.zeros(self.nr)
        return hist

    @staticmethod
    def r_bin(r: float) -> int:
        return min(bisect.bisect_right(R_EDGES, r) - 1, len(R_EDGES) - 2)

    def success(self, kind: Hashable, r: float) -> None:
        """The pursuit reached its subgoal at normalised length r."""
        self._h(kind)[self.r_bin(r)] += 1.0
        self._sums.pop(str(kind), None)

    def failure(self, kind: Hashable, r: float) -> None:
        """The pursuit ended otherwise at r: +1 spread over the bins above r's bin (the last
        bin, open-ended, takes it itself when nothing lies above)."""
        hist = self._h(kind)
        b = self.r_bin(r)
        if b + 1 < self.nr:
            hist[b + 1:] += 1.0 / (self.nr - b - 1)
        else:
            hist[b] += 1.0
        self._sums.pop(str(kind), None)

    # ----------------------------------------------------------------- queries
    def p_beyond(self, kind: Hashable, r: float) -> float:
        """P(R > r) from the histogram; 1 with no data. Linear inside a bounded bin; the
        open last bin [lo, ∞) gets a Pareto tail, P(R > r | R > lo) = lo / r, so that a
        pursuit running ever longer is eventually abandoned (with a flat tail the censored
        mass every abandonment puts there would keep P above θ for good).

        Asked after every primitive, while a histogram changes only when a pursuit ends: the
        sums are kept per bin until then (the same numpy sums, so the value is bit for bit
        `p_beyond_reference`'s, tested)."""
        key = str(kind)
        hist = self._hist.get(key)
        if hist is None:
            return 1.0
        b = self.r_bin(r)
        sums = self._sums.setdefault(key, {})
        got = sums.get(b)
        if got is None:
            got = sums[b] = (float(hist.sum()), float(hist[b + 1:].sum()), float(hist[b]))
        total, above, inside_mass = got
        if total <= 0.0:
            return 1.0
        return _beyond(above, inside_mass, b, r) / total

    def p_beyond_reference(self, kind: Hashable, r: float) -> float:
        """`p_beyond` from the histogram itself, every time."""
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

    # ----------------------------------------------------------------- persistence
    def copy(self) -> Achievability:
        out = Achievability()
        out._hist = {k: v.copy() for k, v in self._hist.items()}
        return out

    def normalized(self, mass: float) -> Achievability:
        """A copy where each kind's histogram sums to at most `mass`: a prior that a new
        task's own pursuits can outweigh within a few dozen."""
        out = self.copy()
        for v in out._hist.values():
            total = float(v.sum())
            if total > mass:
                v *= mass / total
        return out

    def to_dict(self) -> dict[str, Any]:
        return {"r_edges": [e if math.isfinite(e) else None for e in R_EDGES],
                "hist": {k: [round(float(x), 6) for x in v] for k, v in sorted(self._hist.items())}}

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> Achievability:
        out = cls()
        edges = [math.inf if e is None else float(e) for e in data.get("r_edges", R_EDGES)]
        if tuple(edges) != R_EDGES:
            raise ValueError("achievability histograms use other bin edges; retrain the priors")
        out._hist = {k: np.asarray(v, dtype=np.float64) for k, v in data["hist"].items()}
        return out
