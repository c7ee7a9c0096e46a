"""TDRL's utility, InvFreq, confidence and achievability: the properties docs/ALGORITHM.md
states, and every fast routine against its slow reference."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from tdrl_mj.agents.tdrl.achievability import R_EDGES, Achievability, r_value
from tdrl_mj.agents.tdrl.confidence import (
    Confidence,
    RelDiscr,
    RunningStd,
    confidence_reference,
    h_star,
)
from tdrl_mj.agents.tdrl.config import TDRLConfig
from tdrl_mj.agents.tdrl.invfreq import InvFreq
from tdrl_mj.agents.tdrl.utility import (
    GOAL_NODE,
    ExperiencedGraph,
    SubPaths,
    all_pairs_reference,
    chain_h,
    dstar_powers,
    dstar_powers_reference,
    h_plus,
    h_plus_reference,
    h_utility,
    subpaths_shortest_reference,
)


# --------------------------------------------------------------------------- equation (1)
def test_h_is_one_when_the_subgoal_is_the_goal() -> None:
    for d in (1.0, 3.0, 17.0):
        assert h_utility(d, 0.0, d, p=2.0) == pytest.approx(1.0)
        assert h_utility(d, 0.0, d, p=1.0) == pytest.approx(1.0)


def test_a_halving_subgoal_gives_two_with_p2() -> None:
    # s --5-- g --5-- G: D(s,g)=5, D*(g,G)^2 = 25, D(s,G)=10
    assert h_utility(5.0, 25.0, 10.0, p=2.0) == pytest.approx(2.0)


@pytest.mark.parametrize("n", [1, 2, 3, 5, 8])
def test_n_equal_segments_give_n(n: int) -> None:
    d = 3.0
    # D* of the first subgoal over a chain of n-1 further equal segments, by the DP
    dist = np.full((n, n), math.inf)
    for i in range(n - 1):
        dist[i, i + 1] = d
    np.fill_diagonal(dist, 0.0)
    dstar = dstar_powers(dist, goal=n - 1, p=2.0)
    h = h_utility(d, dstar[0], n * d, p=2.0)   # s --d-- g0 --d-- ... --d-- G
    assert h == pytest.approx(float(n))
    assert chain_h([d] * n, p=2.0) == pytest.approx(float(n))


def test_a_subgoal_no_nearer_than_the_goal_is_worth_less_than_one() -> None:
    rng = np.random.default_rng(0)
    for _ in range(200):
        d_sG = float(rng.integers(1, 30))
        d_sg = d_sG + float(rng.integers(0, 10))
        dstar = float(rng.uniform(0.1, 900.0))   # g ≠ G: some positive cost remains
        assert h_utility(d_sg, dstar, d_sG, p=2.0) < 1.0


def test_unreachable_is_zero() -> None:
    assert h_utility(math.inf, 4.0, 5.0) == 0.0
    assert h_utility(3.0, math.inf, 5.0) == 0.0


# --------------------------------------------------------------------------- D* DP
@pytest.mark.parametrize("seed", range(12))
def test_dstar_fast_equals_brute_force(seed: int) -> None:
    rng = np.random.default_rng(seed)
    n = int(rng.integers(2, 7))
    dist = rng.integers(1, 12, size=(n, n)).astype(float)
    dist[rng.random((n, n)) < 0.25] = math.inf      # some unknown segments
    np.fill_diagonal(dist, 0.0)
    goal = int(rng.integers(n))
    p = float(rng.choice([1.0, 2.0, 3.0]))
    np.testing.assert_allclose(dstar_powers(dist, goal, p), dstar_powers_reference(dist, goal, p))


def test_dstar_prefers_a_chain_with_p2() -> None:
    # g -4- m -4- G and g -8- G directly: 16 + 16 < 64
    dist = np.array([[0, 4, 8], [4, 0, 4], [8, 4, 0]], dtype=float)
    assert dstar_powers(dist, goal=2, p=2.0)[0] == pytest.approx(32.0)
    assert dstar_powers(dist, goal=2, p=1.0)[0] == pytest.approx(8.0)


# --------------------------------------------------------------------------- H⁺
def _line_graph(n: int) -> ExperiencedGraph:
    graph = ExperiencedGraph(n)
    for i in range(n - 1):
        graph.add(i, i + 1)
        graph.add(i + 1, i)
    return graph


def test_h_plus_is_one_on_a_shortest_experienced_path() -> None:
    graph = _line_graph(10)
    for g in range(3, 10):
        assert h_plus(graph, 2, g, 9) == pytest.approx(1.0)


def test_h_plus_is_below_one_on_a_detour() -> None:
    graph = _line_graph(10)   # s = 5, G = 9, g = 2 lies behind s
    assert h_plus(graph, 5, 2, 9) < 1.0


def test_h_plus_needs_experience() -> None:
    graph = ExperiencedGraph(4)
    graph.add(0, 1)
    assert h_plus(graph, 0, 1, 3) is None      # G never reached from here
    assert h_plus(graph, 0, 3, 3, g_is_goal=True) is None


@pytest.mark.parametrize("seed", range(8))
def test_h_plus_equals_floyd_warshall_reference(seed: int) -> None:
    rng = np.random.default_rng(seed)
    n = 12
    graph = ExperiencedGraph(n)
    for _ in range(30):
        u, v = (int(x) for x in rng.integers(n, size=2))
        graph.add(u, v)
    reference = all_pairs_reference(n, graph.edges)
    for s in range(n):
        np.testing.assert_array_equal(graph.distances_from(s), reference[s])
        np.testing.assert_array_equal(graph.distances_to(s), reference[:, s])
    for s in range(n):
        for g in range(n):
            fast = h_plus(graph, s, g, 0)
            slow = h_plus_reference(n, graph.edges, s, g, 0)
            assert (fast is None) == (slow is None)
            if fast is not None:
                assert fast == pytest.approx(slow)
                assert fast <= 1.0 + 1e-12


def test_graph_cache_follows_new_edges() -> None:
    graph = _line_graph(4)
    assert graph.distances_from(0)[3] == 3.0
    graph.add(0, 3)
    assert graph.distances_from(0)[3] == 1.0


def test_h_plus_caches_only_distances_to_targets() -> None:
    """H⁺ is asked from every cell the agent stands on; its cache must grow with the
    targets (the gold, the instances), not with the sources, or a big map thrashes it."""
    graph = _line_graph(40)
    for s in range(40):
        for g in (5, 10, 20):
            h_plus(graph, s, g, 39)
    assert {key for key in graph._cache} == {(True, 39), (True, 5), (True, 10), (True, 20)}


@pytest.mark.parametrize("seed", range(6))
def test_repaired_distances_equal_a_fresh_bfs_after_every_edge(seed: int) -> None:
    """The cached arrays are repaired edge by edge; after each edge every one of them must
    equal a from-scratch BFS (and Floyd–Warshall), including the small-cache reset."""
    rng = np.random.default_rng(seed)
    n = 15
    graph = ExperiencedGraph(n)
    graph.MAX_CACHED = 9  # force cache resets too
    for _ in range(60):
        u, v = (int(x) for x in rng.integers(n, size=2))
        for node in (int(x) for x in rng.integers(n, size=3)):   # warm a few entries
            graph.distances_from(node)
            graph.distances_to(node)
        graph.add(u, v)
        for (reverse, node), dist in graph._cache.items():
            assert dist == graph._bfs(node, reverse), (reverse, node)
    reference = all_pairs_reference(n, graph.edges)
    for s in range(n):
        np.testing.assert_array_equal(graph.distances_from(s), reference[s])
        np.testing.assert_array_equal(graph.distances_to(s), reference[:, s])


# --------------------------------------------------------------------------- InvFreq
def test_invfreq_decays_on_choice_and_recovers() -> None:
    inv = InvFreq(f1=0.5, f2=0.05)
    assert inv.value("a") == 1.0
    inv.decision()
    inv.chosen("a")
    assert inv.value("a") == pytest.approx(0.5)
    assert inv.value("b") == 1.0
    inv.decision()
    assert inv.value("a") == pytest.approx(0.5 + 0.05 * 0.5)
    inv.chosen("a")
    assert inv.value("a") == pytest.approx(0.5 * 0.525)
    for _ in range(500):
        inv.decision()
    assert inv.value("a") == pytest.approx(1.0, abs=1e-9)
    assert 0.0 < inv.value("a") <= 1.0


def test_invfreq_lazy_recovery_equals_eager_updates() -> None:
    rng = np.random.default_rng(3)
    inv = InvFreq(0.5, 0.05)
    eager = {k: 1.0 for k in "abcd"}
    for _ in range(300):
        inv.decision()
        for k in eager:
            eager[k] += 0.05 * (1.0 - eager[k])
        pick = "abcd"[int(rng.integers(4))]
        inv.chosen(pick)
        eager[pick] *= 0.5
        for k in eager:
            assert inv.value(k) == pytest.approx(eager[k], rel=1e-9)


def test_invfreq_rejects_bad_coefficients() -> None:
    with pytest.raises(ValueError):
        InvFreq(0.05, 0.5)


# --------------------------------------------------------------------------- confidence
def test_confidence_is_zero_until_the_goal_is_reached() -> None:
    conf = Confidence(beta=0.8, window_factor=4.0)
    for i in range(50):
        conf.step(i % 3, 0)
    assert conf.end_episode(success=False, length=50) == 0.0
    assert conf.conf == 0.0


def test_confidence_counts_steps_that_explore_a_new_pair() -> None:
    """raw = 1 − (steps executing a pair for the first time) / steps over the window: an
    agent repeating its best path exactly exploits fully and reaches 1 (§3.6)."""
    conf = Confidence(beta=0.8, window_factor=2.0)
    for i in range(10):          # first success: 10 new pairs, best path 10 → W = 20
        conf.step(i, 1)
    c1 = conf.end_episode(success=True, length=10)
    assert conf.window_size() == 20
    assert conf.raw == pytest.approx(0.0)
    assert c1 == pytest.approx(0.0)
    for i in range(10):          # the same path again: 10 new over 20 steps
        conf.step(i, 1)
    c2 = conf.end_episode(success=True, length=10)
    assert conf.raw == pytest.approx(0.5)
    assert c2 == pytest.approx(0.2 * 0.5)
    for i in range(10):          # once more: the window holds only repeats now
        conf.step(i, 1)
    conf.end_episode(success=True, length=10)
    assert conf.raw == pytest.approx(1.0)
    for i in range(5):           # half the path through new pairs
        conf.step(i, 2)
    for i in range(5, 10):
        conf.step(i, 1)
    conf.end_episode(success=True, length=10)
    assert conf.raw == pytest.approx(1.0 - 5 / 20)


@pytest.mark.parametrize("seed", range(5))
def test_confidence_equals_the_recount_from_every_step(seed: int) -> None:
    rng = np.random.default_rng(seed)
    conf = Confidence(beta=0.5, window_factor=1.5)
    steps: list[tuple[int, int]] = []
    for episode in range(12):
        length = int(rng.integers(5, 30))
        for _ in range(length):
            key = (int(rng.integers(0, 12)), int(rng.integers(0, 3)))
            steps.append(key)
            conf.step(*key)
        conf.end_episode(success=episode % 3 != 2, length=length)
        window = conf.window_size()
        if window is not None:
            assert conf.raw == pytest.approx(confidence_reference(steps, window))


def test_confidence_window_shrinks_with_a_better_path() -> None:
    conf = Confidence(beta=0.5, window_factor=1.0)
    for i in range(8):
        conf.step(i, 0)
    conf.end_episode(True, 8)
    for i in range(4):
        conf.step(100 + i, 0)
    conf.end_episode(True, 4)
    assert conf.window_size() == 4
    assert conf.raw == pytest.approx(0.0)


def test_h_star_mixes_by_confidence() -> None:
    assert h_star(2.0, None, 0.9) == 2.0
    assert h_star(2.0, 1.0, 0.0) == 2.0
    assert h_star(2.0, 1.0, 1.0) == 1.0
    assert h_star(2.0, 1.0, 0.25) == pytest.approx(1.75)


def test_subgoal_temperature_falls_with_confidence() -> None:
    cfg = TDRLConfig(subgoal_temperature0=0.4, subgoal_temperature_min=0.1)
    assert TDRLConfig().subgoal_temperature(1.0) == 0.0  # default: T0 (1 − Conf), §5.2
    assert cfg.subgoal_temperature(0.0) == pytest.approx(0.4)
    assert cfg.subgoal_temperature(1.0) == pytest.approx(0.1)
    assert cfg.subgoal_temperature(0.5) == pytest.approx(0.25)


def test_running_std_and_rel_discr() -> None:
    std = RunningStd()
    assert std.std("g", 0.3) == 0.3
    values = [1.0, 2.0, 4.0, 7.0]
    for v in values:
        std.add("g", v)
    assert std.std("g", 0.3) == pytest.approx(float(np.std(values, ddof=1)))
    rel = RelDiscr()
    assert rel.value() is None
    rel.add(2.0, 1.0)
    rel.add(1.0, None)
    rel.add(1.0, 1.5)
    assert rel.value() == pytest.approx((0.5 + 0.5) / 2)


# --------------------------------------------------------------------------- achievability
def test_achievability_success_and_censored_updates() -> None:
    ach = Achievability()
    assert ach.p_beyond("door", 5.0) == 1.0       # no data: never abandon
    assert ach.p_beyond("door", 0.0) == 1.0       # the static A = P(R > 0) is 1
    ach.success("door", 1.2)
    hist = ach._hist["door"]
    assert hist.sum() == pytest.approx(1.0)
    assert hist[ach.r_bin(1.2)] == pytest.approx(1.0)
    ach.failure("door", 1.2)
    above = hist[ach.r_bin(1.2) + 1:]
    assert above.sum() == pytest.approx(1.0)
    assert np.allclose(above, above[0])           # spread evenly over the bins above
    assert hist[:ach.r_bin(1.2) + 1].sum() == pytest.approx(1.0)
    assert ach.p_beyond("door", 0.0) == pytest.approx(1.0)  # censored, not failed


def test_achievability_tail_probability() -> None:
    ach = Achievability()
    for _ in range(99):
        ach.success("corner", 0.8)
    ach.success("corner", 20.0)
    assert ach.p_beyond("corner", 0.1) > 0.95
    assert ach.p_beyond("corner", 2.0) == pytest.approx(0.01)
    assert ach.p_beyond("corner", 30.0) == 0.0
    values = [ach.p_beyond("corner", r) for r in np.linspace(0, 40, 81)]
    assert all(a >= b - 1e-12 for a, b in itertools.pairwise(values))


def test_achievability_last_bin_and_round_trip() -> None:
    ach = Achievability()
    ach.failure("gold", 1e6)
    assert ach._hist["gold"][-1] == 1.0
    assert r_value(10, 4.0) == pytest.approx(2.0)
    back = Achievability.from_dict(ach.to_dict())
    np.testing.assert_array_equal(back._hist["gold"], ach._hist["gold"])
    assert len(R_EDGES) - 1 == ach.nr
    small = ach.normalized(0.5)
    assert small._hist["gold"].sum() == pytest.approx(0.5)


def test_achievability_open_last_bin_has_a_pareto_tail() -> None:
    """Censored samples pile up in the open last bin [256, ∞); its P(R > r) falls as
    lo / r there, so any pursuit is abandoned eventually (θ = 0.05 here at r = 4 × 256)."""
    ach = Achievability()
    lo = R_EDGES[-2]
    for _ in range(8):
        ach.success("door", 1.0)
    for _ in range(2):
        ach.failure("door", lo + 1.0)       # in the last bin: it keeps the mass
    share = 2 / 10
    assert ach.p_beyond("door", lo) == pytest.approx(share)
    assert ach.p_beyond("door", 2 * lo) == pytest.approx(share / 2)
    assert ach.p_beyond("door", 4 * lo) == pytest.approx(0.05)
    assert ach.p_beyond("door", 1e9) < 1e-6


# --------------------------------------------------------------------------- thesis score
def test_subpaths_concatenate_the_best_executed_segments() -> None:
    """§4.3.1: TDRL's score is "the DP derived concatenation of the best executed paths
    between subgoals": segments of different episodes combine, the best length counts."""
    paths = SubPaths()
    assert paths.shortest(0) is None
    paths.add(0, 5, 9)          # episode 1: start → door in 9, door → gold in 12
    paths.add(5, GOAL_NODE, 12)
    assert paths.shortest(0) == 21
    paths.add(0, 5, 6)          # episode 2: a better way to the door
    paths.add(5, 7, 30)         # and a detour that does not help
    paths.add(7, GOAL_NODE, 2)
    assert paths.shortest(0) == 18
    paths.add(0, 5, 40)         # a worse repeat keeps the best
    paths.add(3, 3, 4)          # a pursuit ending where it began carries nothing
    assert paths.best[0, 5] == 6 and (3, 3) not in paths.best
    assert paths.shortest(5) == 12


@pytest.mark.parametrize("seed", range(6))
def test_subpaths_dijkstra_equals_bellman_ford(seed: int) -> None:
    rng = np.random.default_rng(seed)
    paths = SubPaths()
    nodes = [*range(8), GOAL_NODE]
    for _ in range(25):
        u, v = (int(x) for x in rng.choice(nodes, size=2))
        if u != GOAL_NODE:
            paths.add(u, v, int(rng.integers(1, 20)))
    for start in range(8):
        assert paths.shortest(start) == subpaths_shortest_reference(paths.best, start)


def test_achievability_cached_sums_equal_the_histogram_every_time() -> None:
    """`p_beyond` keeps its sums per bin between updates; interleaved with random updates,
    on copies, normalised and reloaded sets, it is bit for bit `p_beyond_reference`."""
    rng = np.random.default_rng(3)
    ach = Achievability()
    kinds = ("door", "corner", "search:door")
    for _ in range(400):
        kind = kinds[int(rng.integers(3))]
        r = float(rng.choice([0.0, 0.3, 1.7, 5.0, 40.0, 300.0]) * rng.random())
        roll = rng.random()
        if roll < 0.2:
            ach.success(kind, r)
        elif roll < 0.4:
            ach.failure(kind, r)
        for other in (ach, ach.copy(), ach.normalized(3.0),
                      Achievability.from_dict(ach.to_dict())):
            for k in kinds:
                assert other.p_beyond(k, r) == other.p_beyond_reference(k, r)
