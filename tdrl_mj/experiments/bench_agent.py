"""`tdrl-mj bench agent`: Q(λ) speed on the grid backend, the harness's overhead, the cost
per primitive of the TDRL agents beside Q(λ)'s, and `sb3_dqn`'s update against stock SB3's.

Both numbers come from one process, measured side by side: the same agent class and world,
seeded alike, driven once by a minimal hand-written loop and once by `run_episode`. Seeded
alike, the two walk the very same trajectories (checked: equal primitive counts), so the
time difference is the harness alone — observation building through `observer`, reward
lookup, episode records, timers. Repeats alternate between the two (A B A B ...) and the
fastest of each is compared, so machine noise hits both equally. Target: ≤ 5 % overhead.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any

import numpy as np

from tdrl_mj.agents.base import Observation
from tdrl_mj.agents.qlearning import QLambdaAgent, QLambdaConfig, QLambdaTable
from tdrl_mj.agents.sb3.model import SB3MissingError
from tdrl_mj.envs.backends import World
from tdrl_mj.envs.reward import reward
from tdrl_mj.experiments.runner import DEFAULT_MAX_PRIMITIVES, run_episode, run_task, start_run
from tdrl_mj.experiments.tasks import Task
from tdrl_mj.world.layout import Layout

BENCH_TASK = Task("M5", 0)


def _layout() -> Layout:
    return BENCH_TASK.layout()


def _bare_episodes(world: World, agent: QLambdaAgent, episodes: int) -> int:
    """The minimal loop: what any harness must do, and nothing else."""
    step_reward, gold_reward = reward(False), reward(True)
    start = world.layout.start
    total = 0
    for _ in range(episodes):
        obs = Observation(world.reset(start))
        agent.begin_episode(obs)
        for _ in range(DEFAULT_MAX_PRIMITIVES):
            action = agent.act(obs)
            outcome = world.step(action)
            total += 1
            obs = Observation(outcome.cell)
            agent.observe(action, gold_reward if outcome.grabbed else step_reward, obs,
                          outcome.grabbed)
            if outcome.grabbed:
                break
        agent.end_episode()
    return total


def _harness_episodes(world: World, agent: QLambdaAgent, episodes: int) -> int:
    return sum(run_episode(world, agent, max_primitives=DEFAULT_MAX_PRIMITIVES).primitives
               for _ in range(episodes))


def _timed(loop: Callable[[World, QLambdaAgent, int], int], layout: Layout, episodes: int,
           seed: int) -> tuple[float, int]:
    run = start_run(layout, "ql", rng=seed, agent=QLambdaAgent())
    assert isinstance(run.agent, QLambdaAgent)
    began = time.perf_counter()
    steps = loop(run.world, run.agent, episodes)
    return time.perf_counter() - began, steps


def table_updates_per_second(updates: int = 200_000, seed: int = 0) -> float:
    """The bare `QLambdaTable` (greedy check, trace continuation, update) on a random walk
    over 17×17 cells with the default α and λ, no world; an episode ends every 300 steps."""
    cfg = QLambdaConfig()
    rng = np.random.default_rng(seed)
    table = QLambdaTable(17 * 17, 5, alpha=cfg.alpha, lam=cfg.lam, gamma=cfg.gamma)
    states = rng.integers(0, 17 * 17, size=updates + 1).tolist()
    actions = rng.integers(0, 5, size=updates).tolist()
    began = time.perf_counter()
    for i in range(updates):
        state, action = states[i], actions[i]
        table.continue_traces(table.is_greedy(state, action))
        end = i % 300 == 299
        table.update(state, action, 1.0 if end else -0.01, states[i + 1], end)
        if end:
            table.reset_traces()
    return updates / (time.perf_counter() - began)


AGENT_METHODS: tuple[str, ...] = ("ql", "tdrl", "tdrl_plus")
"""The methods whose cost per primitive the bench compares (TDRL with the shipped priors)."""


def agent_costs(*, episodes: int = 10, repeats: int = 3, seed: int = 0,
                methods: tuple[str, ...] = AGENT_METHODS) -> dict[str, dict[str, float]]:
    """Wall time per primitive of each method through `run_task` on the bench task (grid
    backend: the agent's own cost dominates), the fastest of `repeats` alternating rounds;
    the TDRL agents' first episode includes evaluating the prior nets on new cells."""
    best: dict[str, float] = {}
    steps: dict[str, int] = {}
    for _ in range(repeats):
        for method in methods:
            began = time.perf_counter()
            run = run_task(BENCH_TASK, method, episodes=episodes, seed=seed)
            took = time.perf_counter() - began
            steps[method] = sum(e.primitives for e in run.episodes)
            best[method] = min(best.get(method, took), took)
    base = best[methods[0]] / steps[methods[0]]
    return {m: {"primitives": float(steps[m]), "us_per_primitive": 1e6 * best[m] / steps[m],
                "vs_first": (best[m] / steps[m]) / base} for m in methods}


def _dqn_learner(stock: bool) -> Any:
    """A `DQNLearner` with the held-out config and 3,000 random transitions; `stock`: SB3's
    own batch gathering and single-tensor Adam instead of ours (the same weights, tested)."""
    from tdrl_mj.agents.sb3.config import DQNConfig
    from tdrl_mj.agents.sb3.model import DQNLearner

    learner = DQNLearner(DQNConfig(), obs_dim=38, num_actions=5, net_arch=(64, 64),
                         rng=np.random.default_rng(0))
    if stock:
        learner.use_stock_update()
    buffer = learner.model.replay_buffer
    data = np.random.default_rng(1)
    for _ in range(3_000):
        buffer.add(data.random(38).astype(np.float32), data.random(38).astype(np.float32),
                   np.array([data.integers(5)]), np.array([-0.01]), np.array([False]), [{}])
    return learner


def dqn_update_costs(*, updates: int = 300, repeats: int = 5) -> dict[str, float]:
    """ms per update (`DQNLearner.train`: batch 32, one gradient step) of `sb3_dqn`'s learner
    and of stock SB3's `DQN.train`, alternating rounds, the fastest of each; the update is most of
    `sb3_dqn`'s time (one every 4 primitives) and of the reproduction's baseline."""
    learners = {"ours": _dqn_learner(False), "stock": _dqn_learner(True)}
    best: dict[str, float] = {}
    for _ in range(repeats):
        for name, learner in learners.items():
            began = time.perf_counter()
            for _ in range(updates):
                learner.train()
            took = (time.perf_counter() - began) / updates
            best[name] = min(best.get(name, took), took)
    return {"ours_ms": 1e3 * best["ours"], "stock_ms": 1e3 * best["stock"],
            "ratio": best["ours"] / best["stock"]}


def measure(*, episodes: int = 30, repeats: int = 5, seed: int = 0) -> dict[str, float]:
    """Side-by-side timings; returns the numbers `print_bench_agent` prints."""
    layout = _layout()
    bare, harness = [], []
    steps = 0
    for _ in range(repeats):
        t_bare, steps = _timed(_bare_episodes, layout, episodes, seed)
        t_harness, steps_h = _timed(_harness_episodes, layout, episodes, seed)
        if steps_h != steps:
            raise RuntimeError(f"bare and harness loops diverged ({steps} != {steps_h} steps)")
        bare.append(t_bare)
        harness.append(t_harness)
    return {"steps": float(steps), "bare_s": min(bare), "harness_s": min(harness),
            "bare_steps_per_s": steps / min(bare), "harness_steps_per_s": steps / min(harness),
            "overhead_pct": 100.0 * (min(harness) / min(bare) - 1.0),
            "table_updates_per_s": table_updates_per_second()}


def print_bench_agent(quick: bool = False) -> None:
    """Print Q(λ) updates per second and the harness overhead (one line each)."""
    numbers = measure(episodes=10 if quick else 30, repeats=3 if quick else 5)
    print(f"task {BENCH_TASK.id} (grid backend), {numbers['steps']:.0f} primitives per "
          f"measurement, best of {3 if quick else 5}")
    print(f"Q(λ) table alone      : {numbers['table_updates_per_s']:>10,.0f} updates/s")
    print(f"agent + world, bare   : {numbers['bare_steps_per_s']:>10,.0f} updates/s")
    print(f"agent + world, harness: {numbers['harness_steps_per_s']:>10,.0f} updates/s")
    verdict = "ok" if numbers["overhead_pct"] <= 5.0 else "ABOVE the 5 % target"
    print(f"harness overhead      : {numbers['overhead_pct']:>+9.1f} %  ({verdict})")
    costs = agent_costs(episodes=5 if quick else 10, repeats=2 if quick else 3)
    for method, row in costs.items():
        print(f"{method:<9} / primitive : {row['us_per_primitive']:>10.1f} µs "
              f"({row['vs_first']:.2f} × {AGENT_METHODS[0]}, {row['primitives']:.0f} primitives)")
    try:
        dqn = dqn_update_costs(updates=100 if quick else 300, repeats=3 if quick else 5)
    except SB3MissingError as exc:
        print(f"sb3_dqn update        : not measured ({exc})")
        return
    print(f"sb3_dqn update        : {dqn['ours_ms']:>10.2f} ms  ({dqn['ratio']:.2f} × stock "
          f"SB3's {dqn['stock_ms']:.2f} ms, the same weights)")
