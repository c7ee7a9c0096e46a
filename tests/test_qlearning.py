"""Watkins Q(λ): the fast active-set table against a slow full-table reference, the tie and
trace-cut rules, Boltzmann at extreme values, and convergence to the BFS optimum."""

from __future__ import annotations

import math

import numpy as np
import pytest

from tdrl_mj.agents.base import Agent, Observation
from tdrl_mj.agents.qlearning import (
    QLambdaAgent,
    QLambdaConfig,
    QLambdaTable,
    boltzmann_choice,
    boltzmann_probabilities,
)
from tdrl_mj.agents.registry import known_methods, make_agent
from tdrl_mj.experiments.runner import run_episode, task_info
from tdrl_mj.world.grid import GridWorld
from tdrl_mj.world.layout import parse_layout


class ReferenceQLambda:
    """Obviously right Watkins Q(λ): a full eligibility table and a full sweep per step."""

    def __init__(self, num_states: int, num_actions: int, alpha: float, lam: float,
                 gamma: float) -> None:
        self.q = np.zeros((num_states, num_actions))
        self.e = np.zeros((num_states, num_actions))
        self.alpha, self.lam, self.gamma = alpha, lam, gamma

    def is_greedy(self, s: int, a: int) -> bool:
        return bool(self.q[s, a] == self.q[s].max())

    def after_choice(self, greedy: bool) -> None:
        if greedy:
            self.e *= self.gamma * self.lam
        else:
            self.e[:] = 0.0

    def update(self, s: int, a: int, r: float, s2: int, terminated: bool) -> None:
        target = r if terminated else r + self.gamma * float(self.q[s2].max())
        delta = target - float(self.q[s, a])
        self.e[s, a] = 1.0
        self.q += (self.alpha * delta) * self.e


def _drive(fast: QLambdaTable, ref: ReferenceQLambda, rng: np.random.Generator,
           num_states: int, num_actions: int, transitions: np.ndarray, rewards: np.ndarray,
           terminal: int, steps: int) -> tuple[int, int]:
    """Run both through the same random MDP; actions chosen to hit ties often.

    Returns (non-greedy choices, choices that were greedy only through a tie)."""
    cuts = ties = 0
    s = int(rng.integers(num_states))
    for _ in range(steps):
        if rng.random() < 0.2:  # force a tie for the maximum in both tables
            other = int(rng.integers(num_actions))
            fast.q[s, other] = ref.q[s, other] = fast.q[s].max()
        row = fast.q[s]
        best = np.flatnonzero(row == row.max())
        if rng.random() < 0.7:
            a = int(rng.choice(best))  # greedy, often one of several tied maxima
            ties += len(best) > 1
        else:
            a = int(rng.integers(num_actions))
        greedy_fast, greedy_ref = fast.is_greedy(s, a), ref.is_greedy(s, a)
        assert greedy_fast == greedy_ref
        cuts += not greedy_fast
        fast.continue_traces(greedy_fast)
        ref.after_choice(greedy_ref)
        s2 = int(transitions[s, a])
        done = s2 == terminal
        r = float(rewards[s, a])
        fast.update(s, a, r, s2, done)
        ref.update(s, a, r, s2, done)
        assert np.array_equal(fast.q, ref.q)
        assert np.array_equal(fast.traces(), ref.e)
        if done:
            fast.reset_traces()
            ref.e[:] = 0.0
            s = int(rng.integers(num_states - 1))
        else:
            s = s2
    return cuts, ties


@pytest.mark.parametrize("seed", range(6))
def test_fast_table_equals_full_sweep_reference(seed: int) -> None:
    rng = np.random.default_rng(seed)
    num_states, num_actions = 12, 4
    transitions = rng.integers(0, num_states, size=(num_states, num_actions))
    # rewards on a coarse lattice so equal values, hence ties, keep arising
    rewards = rng.choice([-1.0, 0.0, 0.0, 1.0], size=(num_states, num_actions))
    lam, gamma = [(0.9, 1.0), (0.5, 0.9), (0.0, 1.0), (1.0, 1.0), (0.8, 0.95), (0.9, 1.0)][seed]
    fast = QLambdaTable(num_states, num_actions, alpha=0.5, lam=lam, gamma=gamma)
    ref = ReferenceQLambda(num_states, num_actions, 0.5, lam, gamma)
    cuts, ties = _drive(fast, ref, rng, num_states, num_actions, transitions, rewards,
                        terminal=num_states - 1, steps=3_000)
    assert cuts > 50 and ties > 50  # both branches were exercised


def test_ties_do_not_cut_traces() -> None:
    table = QLambdaTable(4, 3, alpha=0.5, lam=0.9)
    # all-zero Q: every action ties for the maximum, so every choice is greedy
    for s in range(3):
        assert table.is_greedy(s, 2)
        assert table.continue_traces(True) is False
        table.update(s, 2, 0.0, s + 1, False)
    traces = table.traces()
    assert traces[0, 2] == pytest.approx(0.81) and traces[1, 2] == pytest.approx(0.9)
    assert traces[2, 2] == 1.0 and table.active_traces == 3
    # a strict loser cuts every trace
    table.q[3] = [1.0, 0.0, 1.0]
    assert table.is_greedy(3, 0) and table.is_greedy(3, 2) and not table.is_greedy(3, 1)
    assert table.continue_traces(table.is_greedy(3, 1)) is True
    assert table.active_traces == 0 and not table.traces().any()


def test_agent_counts_trace_cuts() -> None:
    agent = QLambdaAgent(QLambdaConfig(temperature0=1e6, temperature_min=1e6))
    world = GridWorld(parse_layout("#####\n#S..#\n#...#\n#..G#\n#####\n"))
    agent.begin_task(task_info(world), np.random.default_rng(0))
    record = run_episode(world, agent, max_primitives=2_000)
    log = record.log
    assert 0.0 < log["trace_cut_fraction"] < 1.0
    assert log["trace_cut_fraction"] == log["exploratory_actions"] / record.primitives


@pytest.mark.parametrize("temperature", [1.0, 1e-3, 1e-300, 0.0])
def test_boltzmann_stays_finite_at_extreme_values(temperature: float) -> None:
    prefs = [1e300, -1e300, 0.0, 1e300 * 0.5, -1e300]
    probs = boltzmann_probabilities(prefs, temperature)
    assert np.all(np.isfinite(probs)) and math.isclose(probs.sum(), 1.0)
    assert probs[0] == probs.max() and probs[1] == 0.0
    rng = np.random.default_rng(1)
    picks = {boltzmann_choice(prefs, temperature, rng) for _ in range(200)}
    assert picks == {0}


def test_boltzmann_matches_softmax_and_spreads_ties() -> None:
    prefs = [0.3, 0.1, 0.3, -0.2]
    probs = boltzmann_probabilities(prefs, 0.1)
    expected = np.exp(np.array(prefs) / 0.1)
    np.testing.assert_allclose(probs, expected / expected.sum(), rtol=1e-12)
    rng = np.random.default_rng(3)
    counts = np.bincount([boltzmann_choice(prefs, 0.1, rng) for _ in range(20_000)],
                         minlength=4) / 20_000
    np.testing.assert_allclose(counts, probs, atol=0.015)
    greedy = np.bincount([boltzmann_choice(prefs, 0.0, rng) for _ in range(2_000)],
                         minlength=4)
    assert greedy[1] == greedy[3] == 0 and min(greedy[0], greedy[2]) > 850


@pytest.mark.parametrize("seed", range(5))
def test_converges_to_the_bfs_optimum_on_a_small_map(seed: int) -> None:
    layout = parse_layout("#########\n"
                          "#S..#...#\n"
                          "#.#.#.#.#\n"
                          "#...#..G#\n"
                          "#.#...#.#\n"
                          "#########\n")
    world = GridWorld(layout)
    # Convergence to the optimum needs exploration that never stops: a temperature floor.
    # (The default floor is 0, tuned for short runs; it can settle on a detour for good.)
    agent = QLambdaAgent(QLambdaConfig(temperature0=0.01, temperature_min=0.005))
    agent.begin_task(task_info(world), np.random.default_rng(seed))
    records = [run_episode(world, agent, max_primitives=5_000) for _ in range(80)]
    assert all(r.success for r in records)
    # the greedy policy, followed from the start, takes exactly the optimal primitives
    world.reset()
    for steps in range(1, 100):  # noqa: B007
        if world.step(agent.greedy_action(world.cell)).grabbed:
            break
    assert steps == world.optimal_primitives == 11
    assert min(r.ratio for r in records[-10:]) == 1.0


def test_registry_and_state_roundtrip() -> None:
    assert "ql" in known_methods()
    agent = make_agent("ql", alpha=0.3)
    assert isinstance(agent, Agent) and agent.config.alpha == 0.3
    with pytest.raises(ValueError, match=r"known: .*ql"):
        make_agent("nope")
    with pytest.raises(ValueError, match="unknown ql option"):
        make_agent("ql", beta=1)
    world = GridWorld(parse_layout("#####\n#S..#\n#..G#\n#####\n"))
    agent.begin_task(task_info(world), np.random.default_rng(0))
    run_episode(world, agent, max_primitives=500)
    clone = make_agent("ql", alpha=0.3)
    clone.load_state_dict(agent.state_dict())
    np.testing.assert_array_equal(clone.values(), agent.values())
    assert clone.episode == agent.episode == 1


def test_flat_agent_gets_no_features() -> None:
    seen: list[Observation] = []
    agent = QLambdaAgent()
    original = agent.act

    def spy(obs: Observation) -> int:
        seen.append(obs)
        return original(obs)

    agent.act = spy  # type: ignore[method-assign]
    world = GridWorld(parse_layout("#####\n#S..#\n#..G#\n#####\n"))
    agent.begin_task(task_info(world), np.random.default_rng(0))
    run_episode(world, agent, max_primitives=200)
    assert seen and all(o.features is None and o.visible is None for o in seen)


