"""Subgoal utility, equation (1) of the thesis as reconstructed in docs/ALGORITHM.md.

    h_g(s) = ( D(s,g)^p + D*(g,G)^p ) / D(s,G)^p          H_g(s) = 1 / h_g(s)

Exploratory search for a target D steps away costs about D^p steps, so H is the factor by
which going via g first shortens the search: 1 for g = G, 2 for a subgoal halving the path
(p = 2), n for n equal segments, below 1 for a subgoal no nearer than the goal.

Three pieces live here, each with a slow, obviously right reference beside it (tested equal):

- `h_utility`: the formula itself;
- `dstar_powers`: D*(g,G)^p, the cheapest chain of subgoal segments from g to G — a
  Dijkstra from G backwards over the complete graph of instances with edge costs D^p
  (`dstar_powers_reference` enumerates every chain);
- `ExperiencedGraph` and `h_plus`: the online H⁺ of the current task, with D1, D2, D3 by
  BFS over the transitions the agent has actually executed (`h_plus_reference` runs
  Floyd–Warshall over the same edges).

Distances to the final goal G count the GRAB as a step ("steps until success"), in D(s,G),
D*(g,G) and H⁺'s D2 and D3 alike, so a decomposition through G's own cell costs nothing
extra and s = G has D(s,G) = 1, never 0.
"""

from __future__ import annotations

import heapq
import itertools
import math
from collections import deque
from collections.abc import Iterable, Sequence

import numpy as np

INF = math.inf


# --------------------------------------------------------------------------- equation (1)
def h_utility(d_sg: float, dstar_p: float, d_sG: float, p: float = 2.0) -> float:
    """H_g(s) = D(s,G)^p / (D(s,g)^p + D*(g,G)^p); `dstar_p` is D*(g,G)^p already powered.

    Returns 0 when g or G is unreachable (infinite distance), and 1 when g is G (d_sg =
    d_sG, dstar_p = 0). A zero denominator (standing on g with g = G) also gives 1.
    """
    if not (math.isfinite(d_sg) and math.isfinite(dstar_p) and math.isfinite(d_sG)):
        return 0.0
    num = d_sG ** p
    den = d_sg ** p + dstar_p
    if den <= 0.0:
        return 1.0
    return num / den


def dstar_powers(dist: np.ndarray, goal: int, p: float = 2.0) -> np.ndarray:
    """D*(g,G)^p for every instance g: min over chains g → g' → … → G of Σ D(segment)^p.

    `dist[i, j]` is the distance from instance i to instance j (inf when unknown), `goal`
    the index of G. Dijkstra from G over reversed edges with costs D^p, O(n²) for the dense
    graph — the DP "from G backwards" (docs/ALGORITHM.md, eq. 1).
    """
    n = dist.shape[0]
    cost = np.power(np.asarray(dist, dtype=np.float64), p)
    best = np.full(n, INF)
    best[goal] = 0.0
    done = np.zeros(n, dtype=bool)
    heap = [(0.0, goal)]
    while heap:
        value, j = heapq.heappop(heap)
        if done[j]:
            continue
        done[j] = True
        through = cost[:, j] + value          # reach j from every i, then j's best chain
        better = (~done) & (through < best)
        for i in np.flatnonzero(better):
            best[i] = through[i]
            heapq.heappush(heap, (float(through[i]), int(i)))
    return best


def dstar_powers_reference(dist: np.ndarray, goal: int, p: float = 2.0) -> np.ndarray:
    """Every simple chain from each g to G enumerated (small n only): obviously right."""
    n = dist.shape[0]
    others = [k for k in range(n) if k != goal]
    best = np.full(n, INF)
    best[goal] = 0.0
    for g in others:
        rest = [k for k in others if k != g]
        for length in range(len(rest) + 1):
            for chain in itertools.permutations(rest, length):
                path = (g, *chain, goal)
                total = sum(float(dist[a, b]) ** p for a, b in itertools.pairwise(path))
                best[g] = min(best[g], total)
    return best


# --------------------------------------------------------------------------- H⁺ online
class ExperiencedGraph:
    """The directed graph of transitions the agent has executed in this task (cell indices).

    Distances over it are what the agent has *shown* it can do: a path it never walked is
    not a path here. BFS results are cached per (direction, node) and kept exact as edges
    arrive: a new edge can only shorten distances, so each cached array is repaired by a
    small BFS from the edge's far end instead of being recomputed (H⁺ asks for them after
    every primitive, and during exploration nearly every primitive adds an edge). `_bfs` is
    the from-scratch search the repairs are tested against; `version` counts the edges.
    """

    MAX_CACHED = 512
    """Cached distance arrays at most (each repaired on every new edge); beyond it the
    arrays *from* sources are dropped (one per cell a caller stood on), those *to* a
    target kept unless they alone fill it. `h_plus` asks only for arrays *to* targets (the
    gold and the subgoal instances: ~160 on a 33 × 33 map), so they all stay."""

    def __init__(self, num_nodes: int) -> None:
        self.num_nodes = num_nodes
        self._out: list[list[int]] = [[] for _ in range(num_nodes)]
        self._in: list[list[int]] = [[] for _ in range(num_nodes)]
        self._edges: set[tuple[int, int]] = set()
        self.version = 0
        self._cache: dict[tuple[bool, int], list[float]] = {}

    def add(self, u: int, v: int) -> None:
        """Record a transition u → v (self-loops carry no distance and are ignored)."""
        if u == v or (u, v) in self._edges:
            return
        self._edges.add((u, v))
        self._out[u].append(v)
        self._in[v].append(u)
        self.version += 1
        for (reverse, _), dist in self._cache.items():
            if reverse:      # distances *to* a target: u may now go through v
                if dist[v] + 1.0 < dist[u]:
                    dist[u] = dist[v] + 1.0
                    self._relax(dist, u, self._in)
            elif dist[u] + 1.0 < dist[v]:   # distances *from* a source: v via u
                dist[v] = dist[u] + 1.0
                self._relax(dist, v, self._out)

    @staticmethod
    def _relax(dist: list[float], start: int, adj: list[list[int]]) -> None:
        """Propagate `start`'s lowered distance: a BFS over `adj` that only lowers (unit
        edges, so FIFO order settles each node once)."""
        queue = deque([start])
        while queue:
            x = queue.popleft()
            step = dist[x] + 1.0
            for y in adj[x]:
                if step < dist[y]:
                    dist[y] = step
                    queue.append(y)

    def visited(self, node: int) -> bool:
        """Whether an executed transition entered or left `node`: the agent has stood there
        (a start cell it has not yet left is the one exception, and only while it is there)."""
        return bool(self._in[node] or self._out[node])

    def successors(self, node: int) -> list[int]:
        """The cells an executed transition led to from `node` (the graph's own list)."""
        return self._out[node]

    @property
    def edges(self) -> frozenset[tuple[int, int]]:
        return frozenset(self._edges)

    def _bfs(self, source: int, reverse: bool) -> list[float]:
        """Fewest moves from (`reverse`: to) `source` over the edges so far, from scratch."""
        adj = self._in if reverse else self._out
        dist = [INF] * self.num_nodes
        dist[source] = 0.0
        queue = deque([source])
        while queue:
            u = queue.popleft()
            step = dist[u] + 1.0
            for v in adj[u]:
                if dist[v] == INF:
                    dist[v] = step
                    queue.append(v)
        return dist

    def _cached(self, node: int, reverse: bool) -> list[float]:
        key = (reverse, node)
        hit = self._cache.get(key)
        if hit is None:
            if len(self._cache) >= self.MAX_CACHED:
                self._cache = {k: v for k, v in self._cache.items() if k[0]}
                if len(self._cache) >= self.MAX_CACHED:
                    self._cache.clear()
            hit = self._cache[key] = self._bfs(node, reverse)
        return hit

    def distances_from(self, source: int) -> list[float]:
        """Fewest executed moves from `source` to every node (inf: never shown possible).
        The list is the cache's own: read it, don't change it."""
        return self._cached(source, reverse=False)

    def distances_to(self, target: int) -> list[float]:
        """Fewest executed moves from every node to `target` (the cache's own list)."""
        return self._cached(target, reverse=True)


def h_plus(graph: ExperiencedGraph, s: int, g: int, goal: int, p: float = 1.0,
           g_is_goal: bool = False) -> float | None:
    """H⁺_g(s) = D3^p / (D1^p + D2^p) over experienced transitions; None when undefined.

    D1 = s→g, D2 = g→G, D3 = s→G in steps until success (the grab counts once in D2 and
    D3). With p = 1 (the default, §3.4.1) it is 1 on a shortest experienced path through g
    and below 1 on a detour; it is never above 1 (triangle inequality).
    """
    to_goal = graph.distances_to(goal)
    d3 = to_goal[s] + 1.0
    if g_is_goal:
        return 1.0 if math.isfinite(d3) else None
    # = distances_from(s)[g]; asked as a distance *to* g, because the targets (the gold and
    # the instances) are few while the sources are every cell stood on: their caches stay.
    d1 = graph.distances_to(g)[s]
    d2 = to_goal[g] + 1.0
    if not (math.isfinite(d1) and math.isfinite(d2) and math.isfinite(d3)):
        return None
    return h_utility(d1, d2 ** p, d3, p)


def all_pairs_reference(num_nodes: int, edges: Iterable[tuple[int, int]]) -> np.ndarray:
    """Floyd–Warshall over unit edges: the slow reference for the BFS distances."""
    dist = np.full((num_nodes, num_nodes), INF)
    np.fill_diagonal(dist, 0.0)
    for u, v in edges:
        if u != v:
            dist[u, v] = 1.0
    for k in range(num_nodes):
        dist = np.minimum(dist, dist[:, k:k + 1] + dist[k:k + 1, :])
    return dist


def h_plus_reference(num_nodes: int, edges: Iterable[tuple[int, int]], s: int, g: int,
                     goal: int, p: float = 1.0, g_is_goal: bool = False) -> float | None:
    """H⁺ from Floyd–Warshall distances, for testing `h_plus`."""
    dist = all_pairs_reference(num_nodes, edges)
    d3 = dist[s, goal] + 1.0
    if g_is_goal:
        return 1.0 if math.isfinite(d3) else None
    d1, d2 = dist[s, g], dist[g, goal] + 1.0
    if not all(math.isfinite(x) for x in (d1, d2, d3)):
        return None
    return h_utility(float(d1), float(d2) ** p, float(d3), p)


def chain_h(segments: Sequence[float], p: float = 2.0) -> float:
    """H of the first subgoal of a chain with these segment lengths (n equal segments give
    n^(p-1), i.e. n for p = 2): eq. (1) with D*(g,G)^p the sum over the later segments."""
    total = sum(segments)
    return total ** p / sum(d ** p for d in segments)


# --------------------------------------------------------------------------- thesis score
GOAL_NODE = -1
"""The node a sub-path ends on when its last primitive was the successful grab."""


class SubPaths:
    """The best executed sub-path between decision points, and the DP over them (§4.3.1).

    The thesis scores TDRL by "the DP derived concatenation of the best executed paths
    between subgoals": every pursuit, from the cell where it was chosen to the cell where it
    ended (`GOAL_NODE` after the grab), is an edge weighted by its primitives; an edge keeps
    the shortest length it was ever executed in. The score is the cheapest chain from the
    start cell to `GOAL_NODE`. Every executed episode is such a chain, so the score never
    exceeds the episode's primitives, and it only falls as the task goes on.
    """

    def __init__(self) -> None:
        self.best: dict[tuple[int, int], int] = {}
        self._out: dict[int, dict[int, int]] = {}

    def add(self, start: int, end: int, length: int) -> None:
        """A pursuit from `start` ended on `end` after `length` primitives."""
        if start == end or length <= 0:
            return
        old = self.best.get((start, end))
        if old is None or length < old:
            self.best[start, end] = length
            self._out.setdefault(start, {})[end] = length

    def shortest(self, start: int) -> int | None:
        """Fewest primitives from `start` to the grab over the best sub-paths (Dijkstra);
        None when no chain of executed sub-paths reaches the gold."""
        dist = {start: 0}
        heap = [(0, start)]
        while heap:
            d, u = heapq.heappop(heap)
            if u == GOAL_NODE:
                return d
            if d > dist.get(u, d):
                continue
            for v, w in self._out.get(u, {}).items():
                if d + w < dist.get(v, d + w + 1):
                    dist[v] = d + w
                    heapq.heappush(heap, (d + w, v))
        return None


def subpaths_shortest_reference(best: dict[tuple[int, int], int], start: int) -> int | None:
    """Bellman–Ford over the same edges: the slow reference for `SubPaths.shortest`."""
    dist: dict[int, float] = {start: 0.0}
    for _ in range(len(best) + 1):
        changed = False
        for (u, v), w in best.items():
            if u in dist and dist[u] + w < dist.get(v, INF):
                dist[v] = dist[u] + w
                changed = True
        if not changed:
            break
    goal = dist.get(GOAL_NODE)
    return None if goal is None else int(goal)
