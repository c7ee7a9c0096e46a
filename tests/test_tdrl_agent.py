"""The TDRL agent end to end: the registry's methods, what a decision picks, the logs,
bitwise reproducibility across processes, and a smoke comparison with flat Q(λ)."""

from __future__ import annotations

import hashlib
import json
import subprocess
import sys
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from tdrl_mj.agents.base import Observation
from tdrl_mj.agents.registry import known_methods, make_agent, method_spec
from tdrl_mj.agents.tdrl import METHOD_FLAGS, PriorsError, TDRLAgent, TDRLConfig
from tdrl_mj.agents.tdrl.agent import GOLD_KEY, STEP_REWARD, TableKey, instance_key
from tdrl_mj.agents.tdrl.config import plus_options
from tdrl_mj.envs.backends import make_world
from tdrl_mj.experiments.runner import (
    observer,
    run_episode,
    run_task,
    strip_timing,
    task_info,
)
from tdrl_mj.experiments.tasks import Task, make_tasks
from tdrl_mj.world.layout import parse_layout
from tdrl_mj.world.paths import optimal_primitives

ROOT = Path(__file__).resolve().parents[1]

TWO_ROOMS = """
#################
#...............#
#...............#
#...............#
#...............#
#...............#
#...............#
#.......S.......#
########.########
#...............#
#...............#
#...............#
#...............#
#...............#
#..........G....#
#...............#
#################
"""


def _agent_at_start(layout_text: str, priors, **options) -> tuple[TDRLAgent, Observation]:
    world = make_world(parse_layout(layout_text))
    agent = TDRLAgent(TDRLConfig(greedy_subgoals=True, **options), priors=priors)
    agent.begin_task(task_info(world), np.random.default_rng(0))
    return agent, observer(world, agent)(world.reset())


def test_methods_are_registered() -> None:
    assert set(METHOD_FLAGS) <= set(known_methods())
    assert method_spec("tdrl_split_corners").split_corners is True
    assert not method_spec("tdrl").split_corners
    agent = make_agent("tdrl_no_shaping", alpha=0.3)
    assert agent.config.shaping is False and agent.config.q.alpha == 0.3
    assert make_agent("tdrl_no_decomposition").config.decomposition is False
    with pytest.raises(ValueError, match="fixes"):
        make_agent("tdrl_no_shaping", shaping=True)
    with pytest.raises(ValueError, match="unknown tdrl option"):
        make_agent("tdrl", bogus=1)


def test_first_decision_in_two_rooms_picks_the_door(m1_priors) -> None:
    agent, obs = _agent_at_start(TWO_ROOMS, m1_priors)
    ranked = agent.ranked_candidates(obs)
    assert ranked[0][0].startswith("door:"), ranked
    agent.begin_episode(obs)
    assert str(agent._ep.pursuit.key).startswith("door:")


def test_without_decomposition_only_the_goal_is_pursued(m1_priors) -> None:
    agent, obs = _agent_at_start(TWO_ROOMS, m1_priors, decomposition=False)
    assert [str(c.key) for c in agent.candidates(agent.view(obs))] == ["gold"]


def test_without_shaping_tables_start_at_zero(m1_priors) -> None:
    world = make_world(parse_layout(TWO_ROOMS))
    agent = TDRLAgent(TDRLConfig(shaping=False), priors=m1_priors)
    agent.begin_task(task_info(world), np.random.default_rng(1))
    agent.begin_episode(observer(world, agent)(world.reset()))
    start = world.layout.start[0] * agent._shape.cols + world.layout.start[1]
    assert np.all(agent._ep.table.q[start] == 0.0)   # no prior: the row starts at 0
    run_episode(world, agent, max_primitives=300)
    for table in agent._task.tables.values():
        assert np.all(table.q <= 1.0)
    shaped = TDRLAgent(TDRLConfig(), priors=m1_priors)
    shaped.begin_task(task_info(world), np.random.default_rng(1))
    shaped.begin_episode(observer(world, shaped)(world.reset()))
    table = shaped._ep.table
    start = world.layout.start[0] * shaped._shape.cols + world.layout.start[1]
    assert np.any(table.q[start] != 0.0)          # primed from Q⁻ (exploration shaping)


def _two_rooms(start: tuple[int, int], gold: tuple[int, int]) -> str:
    """TWO_ROOMS with the start and the gold moved."""
    rows = [list(r.replace("S", ".").replace("G", ".")) for r in TWO_ROOMS.strip().splitlines()]
    rows[start[0]][start[1]], rows[gold[0]][gold[1]] = "S", "G"
    return "\n".join("".join(r) for r in rows)


def test_in_sight_gold_priors_say_nothing_with_the_gold_out_of_sight(m1_priors) -> None:
    """`gold_samples='in_sight'` priors: out of the gold's sight the gold's table has no
    prior row (it starts at 0) and H⁻_a is 0; in sight both are the nets' values."""
    from dataclasses import replace as dc_replace

    blind = dc_replace(m1_priors, gold_samples="in_sight")
    hidden = _two_rooms(start=(1, 14), gold=(14, 14))  # the wall between them
    for priors, primed in ((m1_priors, True), (blind, False)):
        agent, obs = _agent_at_start(hidden, priors, decomposition=False)
        assert not any(sg.kind.value == "gold" for sg in obs.visible)  # another room
        view = agent.view(obs)
        assert ("gold" in view.q_type) is primed
        assert any(h != 0.0 for h in view.h_action) is primed
        agent.begin_episode(obs)
        assert bool(np.any(agent._ep.table.q[view.index] != 0.0)) is primed
    in_sight = _two_rooms(start=(9, 1), gold=(14, 14))
    agent, obs = _agent_at_start(in_sight, blind, decomposition=False)
    assert any(sg.kind.value == "gold" for sg in obs.visible)
    view = agent.view(obs)
    assert any(h != 0.0 for h in view.h_action)
    agent.begin_episode(obs)
    assert np.any(agent._ep.table.q[view.index] != 0.0)


def test_episode_logs_are_compact_json(m1_priors) -> None:
    world = make_world(Task("M1", 11).layout())
    agent = TDRLAgent(TDRLConfig(), priors=m1_priors)
    agent.begin_task(task_info(world), np.random.default_rng(2))
    logs = [run_episode(world, agent, max_primitives=20_000).log for _ in range(3)]
    for log in logs:
        json.dumps(log)
        assert {"subgoals", "abandonments", "conf", "rel_discr", "trace_cut_fraction"} <= set(log)
        assert 0.0 <= log["trace_cut_fraction"] <= 1.0
        for step, key, score in log["subgoals"]:
            assert isinstance(step, int) and isinstance(key, str) and score >= 0.0
        for _, _, reason in log["abandonments"]:
            assert reason in ("achievability", "switch", "other_instance")
    assert logs[0]["subgoals"][0][0] == 0
    assert logs[0]["conf"] >= 0.0 and logs[-1]["conf"] > 0.0   # gold reached: Conf grows
    assert logs[0]["rel_discr"] is None                        # no H⁺ before the first success


def test_agent_needs_features_and_a_matching_world(m1_priors) -> None:
    world = make_world(parse_layout(TWO_ROOMS))
    agent = TDRLAgent(TDRLConfig(), priors=m1_priors)
    agent.begin_task(task_info(world), np.random.default_rng(0))
    with pytest.raises(ValueError, match="feature observations"):
        agent.begin_episode(Observation(world.layout.start))
    split = TDRLAgent(TDRLConfig(split_corners=True), priors=m1_priors)
    with pytest.raises(PriorsError, match="split"):
        split.begin_task(task_info(world), np.random.default_rng(0))


def test_split_corner_method_runs_with_the_default_split_priors() -> None:
    record = run_task(Task("M2", 4), "tdrl_split_corners", episodes=1, seed=3)
    assert record.episodes[0].success
    kinds = {key.split(":")[0] for _, key, _ in record.episodes[0].log["subgoals"]}
    assert "corner" not in kinds


def test_oracle_distances_is_analysis_only(m1_priors) -> None:
    assert TDRLConfig().oracle_distances is False
    layout = parse_layout(TWO_ROOMS)
    world = make_world(layout)
    agent = TDRLAgent(TDRLConfig(oracle_distances=True), priors=m1_priors)
    with pytest.raises(ValueError, match="set_oracle"):
        agent.begin_task(task_info(world), np.random.default_rng(0))
    agent.set_oracle(layout)
    agent.begin_task(task_info(world), np.random.default_rng(0))
    assert run_episode(world, agent, max_primitives=20_000).success


RUN_SNIPPET = """
import hashlib, json
from tdrl_mj.experiments.runner import run_task, strip_timing
from tdrl_mj.experiments.tasks import Task
record = run_task(Task("M1", 7, True), "tdrl", episodes=4, seed=11)
text = json.dumps(strip_timing(record.to_dict()), sort_keys=True)
print(hashlib.sha256(text.encode()).hexdigest(), sum(e.primitives for e in record.episodes))
"""


def test_a_tdrl_run_is_bitwise_reproducible_across_processes() -> None:
    outs = [subprocess.run([sys.executable, "-c", RUN_SNIPPET], capture_output=True, text=True,
                           cwd=ROOT, check=True, timeout=240).stdout.split()
            for _ in range(2)]
    assert outs[0] == outs[1]
    assert int(outs[0][1]) > 0
    record = run_task(Task("M1", 7, True), "tdrl", episodes=4, seed=11)
    here = hashlib.sha256(json.dumps(strip_timing(record.to_dict()), sort_keys=True)
                          .encode()).hexdigest()
    assert here == outs[0][0]


def test_tdrl_finds_the_gold_faster_than_flat_q_on_held_out_families() -> None:
    """Smoke check of the thesis's main claim on M9/M10 (never seen by the default priors):
    median first-episode primitives over 10 paired runs, TDRL below flat Q(λ)."""
    first: dict[str, list[int]] = {"ql": [], "tdrl": []}
    for slot in make_tasks("M9,M10", 10, 2024):
        for method in first:
            record = run_task(slot.task, method, episodes=1, seed=slot.agent_seed)
            first[method].append(record.episodes[0].primitives)
    assert np.median(first["tdrl"]) < np.median(first["ql"]), first


def test_run_command_passes_priors_to_tdrl_methods(tmp_path: Path,
                                                    capsys: pytest.CaptureFixture[str]) -> None:
    from tdrl_mj.agents.tdrl.priors import DEFAULT_DIR
    from tdrl_mj.cli import main

    out = tmp_path / "runs"
    argv = ["run", "--method", "tdrl", "--families", "M1", "--runs", "1", "--episodes", "1",
            "--out", str(out), "--priors", str(DEFAULT_DIR), "--no-progress"]
    assert main(argv) == 0
    records = list(out.rglob("*.json"))
    assert any(str(DEFAULT_DIR) in r.read_text() for r in records)
    assert main(["run", "--method", "ql", "--priors", str(DEFAULT_DIR), "--out",
                 str(tmp_path / "x")]) == 2
    assert main(["run", "--method", "tdrl", "--priors", str(tmp_path), "--out",
                 str(tmp_path / "y")]) == 2
    err = capsys.readouterr().err
    assert "--priors only applies" in err and "no prior set" in err


def _agent_after_a_success(priors, **options) -> tuple[TDRLAgent, Observation]:
    """An agent that has reached the gold once on TWO_ROOMS, back at the start cell."""
    world = make_world(parse_layout(TWO_ROOMS))
    agent = TDRLAgent(TDRLConfig(**options), priors=priors)
    agent.begin_task(task_info(world), np.random.default_rng(4))
    assert run_episode(world, agent, max_primitives=20_000).success
    return agent, observer(world, agent)(world.reset())


@pytest.mark.parametrize("mode", ["passing", "all", "none"])
def test_invfreq_counts_visits_as_the_thesis_words_it(m1_priors, mode: str) -> None:
    """InvFreq is "success and visitation frequency based" (§3.6): besides a choice, an
    arrival at an instance decays it (`invfreq_visits`), the pursued target's own arrival
    only with 'all'. Over a real episode: the instances below 1 are exactly the chosen ones
    under 'none', and every chosen or stood-on one otherwise."""
    agent, _ = _agent_at_start(TWO_ROOMS, m1_priors, invfreq_visits=mode)
    inv = agent._task.invfreq
    target, passed = (instance_key("corner", 901), instance_key("corner", 902))
    agent._count_visits(SimpleNamespace(here_keys=frozenset({target, passed})), target)
    f1 = agent.config.f1
    assert inv.value(passed) == (1.0 if mode == "none" else f1)
    assert inv.value(target) == (f1 if mode == "all" else 1.0)

    world = make_world(parse_layout(TWO_ROOMS))
    walked_over = 0
    for seed in range(3, 9):
        agent = TDRLAgent(TDRLConfig(invfreq_visits=mode), priors=m1_priors)
        agent.begin_task(task_info(world), np.random.default_rng(seed))
        run_episode(world, agent, max_primitives=2_000)
        chosen = {TableKey.parse(key) for _, key, _ in agent._ep.decisions}
        below = {key for key, value in agent._task.invfreq.snapshot().items() if value < 1.0}
        instances = {key for key in chosen if not key.search and key != GOLD_KEY}
        stood_on = agent._ep.reached - {GOLD_KEY}
        if mode == "none":
            assert below == {str(k) for k in chosen}
        else:
            assert {str(k) for k in instances | stood_on} <= below
        walked_over += bool(stood_on - instances)
    assert walked_over, "some episode should walk over an unchosen instance"


def _gold(agent: TDRLAgent, obs: Observation):
    return next(c for c in agent.candidates(agent.view(obs)) if c.key == GOLD_KEY)


@pytest.mark.parametrize("exempt", [True, False])
def test_invfreq_fades_with_confidence_and_the_known_path_is_exempt(m1_priors,
                                                                     exempt: bool) -> None:
    """The thesis: InvFreq weighs InvFreq^(1 − Conf) (dominant while Conf is low, §3.6).
    `known_path_exempt` (a departure): the goal with an executed path s → G scores H* alone."""
    agent, obs = _agent_after_a_success(m1_priors, known_path_exempt=exempt)
    gold = _gold(agent, obs)
    for _ in range(3):
        agent._task.invfreq.chosen(GOLD_KEY)     # picked again and again: InvFreq ≤ 1/8
    inv = agent._task.invfreq.value(GOLD_KEY)
    for conf in (0.0, 0.5, 0.9):
        agent._task.conf.conf = conf
        score = agent.score(agent.view(obs), gold).total
        # H⁺ = 1 on a known path and H⁻ = 1 for the goal: H* = 1
        assert score == pytest.approx(1.0 if exempt else inv ** (1.0 - conf))


@pytest.mark.parametrize("exempt", [True, False])
def test_eq5_compares_h_plus_so_a_known_goal_is_not_switched(m1_priors, exempt: bool) -> None:
    """Eq. (5) "compares the H+ value of the intended and encountered subgoals" (§3.7): the
    goal's H⁺ is 1, no instance's exceeds 1, so only an impossible H⁺ would switch it;
    `known_path_exempt` skips eq. (5) altogether. Achievability still may abandon."""
    agent, obs = _agent_after_a_success(m1_priors, known_path_exempt=exempt, theta=0.0)
    view = agent.view(obs)
    gold = _gold(agent, obs)
    agent.candidates = lambda view: [gold]            # the decision can only pick the goal
    agent.begin_episode(obs)
    assert agent._ep.pursuit.key == GOLD_KEY
    assert agent._ep.pursuit.value0 == pytest.approx(1.0)
    assert agent.current_target.h_star == pytest.approx(1.0)   # H⁻ = H⁺ = 1 for the goal
    others = [c for c in TDRLAgent.candidates(agent, view)
              if c.key != GOLD_KEY and not c.search]
    assert all(agent.score(view, c).value <= 1.0 + 1e-12 for c in others)
    # every eq. (5) value here is an H⁺ ≤ 1, so the switch test is not even run (below) ...
    assert agent._switch_values_at_most_one(view.index)
    agent._best_switch = lambda view, pursuit: 1e9   # an impossible encountered subgoal
    assert agent._abandon_reason(view, agent._ep.pursuit) is None
    # ... and it would switch only for such an impossible value
    agent._switch_values_at_most_one = lambda s: False
    reason = agent._abandon_reason(view, agent._ep.pursuit)
    assert reason == (None if exempt else "switch")


def _switch_test_run(method: str, task: int = 3) -> dict:
    """The run both switch tests record, timings stripped: 12 episodes on M9 #3 (or
    #`task`)."""
    return strip_timing(run_task(Task("M9", task), method, episodes=12, seed=5,
                                 max_primitives=3_000).to_dict())


@pytest.mark.parametrize("method", ["tdrl", "tdrl_no_shaping", "tdrl_split_corners"])
def test_the_switch_shortcut_skips_only_tests_that_cannot_switch(method: str,
                                                                 monkeypatch) -> None:
    """`_abandon_reason` skips `_best_switch` when its threshold is ≥ 1 and every eq. (5)
    value is an H⁺ (`_switch_values_at_most_one`): wherever it does so in these runs, every
    value `_best_switch` would rank is ≤ 1, and the runs are the same as without the
    shortcut, record for record."""
    shortcut = TDRLAgent._switch_values_at_most_one
    taken = []

    def checked(agent: TDRLAgent, s: int) -> bool:
        holds = shortcut(agent, s)
        if holds:
            view = agent._ep.view
            values = [agent._eq5_value(s, c) for c in TDRLAgent.candidates(agent, view)
                      if not c.search]
            assert view.index == s and max(values) <= 1.0, values
            taken.append(s)
        return holds

    monkeypatch.setattr(TDRLAgent, "_switch_values_at_most_one", checked)
    with_shortcut = _switch_test_run(method)
    assert len(taken) > 100
    monkeypatch.setattr(TDRLAgent, "_switch_values_at_most_one", lambda agent, s: False)
    assert _switch_test_run(method) == with_shortcut


@pytest.mark.parametrize(("method", "task"), [("tdrl", 3), ("tdrl_plus", 0)])
def test_the_cached_switch_ranking_is_the_fresh_one(method: str, task: int,
                                                     monkeypatch: pytest.MonkeyPatch) -> None:
    """`_best_switch` reads a cell's eq. (5) ranking from its view while `_switch_key`
    (nothing before H⁺ exists, then the graph's version and the gold's cell) is unchanged:
    at every call in these runs, before and after the goal is first reached, it gives what
    the ranking computed afresh gives, and the runs equal those that never cache. (TDRL+'s
    run is on another map, one where it asks for the ranking often once H⁺ exists: on #3
    it asks 19 times, on #2 50, on #0 64.)"""
    cached = TDRLAgent._best_switch
    calls = {False: 0, True: 0}

    def checked(agent: TDRLAgent, view, pursuit):
        value = cached(agent, view, pursuit)
        assert value == agent._best_switch_reference(view, pursuit)
        calls[agent._online_known()] += 1
        return value

    monkeypatch.setattr(TDRLAgent, "_best_switch", checked)
    with_cache = _switch_test_run(method, task)
    assert calls[False] > 20 and calls[True] > 50, calls
    monkeypatch.setattr(TDRLAgent, "_best_switch", TDRLAgent._best_switch_reference)
    assert _switch_test_run(method, task) == with_cache


def test_an_instance_never_on_a_way_to_the_goal_has_h_plus_zero(m1_priors) -> None:
    """update_and_learn_H+ once G has been reached: D1 or D2 never executed is infinite, so
    eq. (1) gives H⁺ = 0 and H* = (1 − Conf)·H⁻; the goal keeps H⁺ = 1."""
    agent, obs = _agent_after_a_success(m1_priors)
    view = agent.view(obs)
    assert agent._h_plus(view.index, _gold(agent, obs)) == 1.0
    cands = [c for c in agent.candidates(view) if c.key != GOLD_KEY]
    values = [agent._h_plus(view.index, c) for c in cands]
    assert all(v is not None and 0.0 <= v <= 1.0 for v in values)
    assert all(v == 0.0 for c, v in zip(cands, values, strict=True) if c.search)
    agent._task.conf.conf = 0.75
    for cand, hp in zip(cands, values, strict=True):
        assert agent.score(view, cand).h_star == pytest.approx(
            0.75 * hp + 0.25 * cand.h_minus)


def test_only_the_pursued_table_learns(m1_priors) -> None:
    """update_and_learn_Q works on "the Q value function for the selected subgoal" (§3.4.2):
    a table not pursued in the episode keeps every value, while a pursued one learns."""
    agent, _ = _agent_after_a_success(m1_priors)
    before = {k: t.q.copy() for k, t in agent._task.tables.items()}
    world = make_world(parse_layout(TWO_ROOMS))
    run_episode(world, agent, max_primitives=5)
    pursued = {row[1] for row in agent._ep.decisions}
    assert len(before) > len(pursued)            # some existing table is not pursued
    changed = {str(k) for k, t in agent._task.tables.items()
               if k in before and not np.array_equal(t.q, before[k])}
    assert changed and changed <= pursued


def test_dp_path_is_logged_and_never_exceeds_the_episode(m1_priors) -> None:
    world = make_world(parse_layout(TWO_ROOMS))
    agent = TDRLAgent(TDRLConfig(), priors=m1_priors)
    agent.begin_task(task_info(world), np.random.default_rng(3))
    best = None
    for _ in range(4):
        record = run_episode(world, agent, max_primitives=20_000)
        dp = record.log["dp_path"]
        assert record.success and dp is not None and dp <= record.primitives
        assert best is None or dp <= best       # the best sub-paths only get better
        best = dp
    assert best >= optimal_primitives(world.layout)   # an executed path, so never shorter


def test_tdrl_plus_is_tdrl_with_every_departure() -> None:
    from tdrl_mj.agents.tdrl import DEPARTURES, plus_ablation
    from tdrl_mj.agents.tdrl.config import TDRLConfig as Config

    faithful = make_agent("tdrl").config
    assert faithful == Config()
    assert not faithful.exact_self_loops
    assert not faithful.known_path_exempt
    plus = make_agent("tdrl_plus").config
    for name, values in DEPARTURES.items():
        for key, value in values.items():
            assert getattr(plus, key) == value != getattr(faithful, key)
            less = make_agent(plus_ablation(name)).config
            assert getattr(less, key) == getattr(faithful, key)


def test_a_detour_is_not_on_the_known_path_whatever_p_online(m1_priors) -> None:
    """`known_path_exempt` covers instances on a shortest executed path only. A detour
    with D1 = 3, D2 = 5, D3 = 7 has H⁺ = 7/8 at p = 1 but 49/34 > 1 at p = 2, so the path
    test must not read the score's H⁺ there; an instance on the shortest path is covered
    with either exponent."""
    from tdrl_mj.agents.tdrl.agent import Candidate
    from tdrl_mj.agents.tdrl.utility import ExperiencedGraph, h_plus

    graph = ExperiencedGraph(13)
    for u, v in [(0, 1), (1, 2), (2, 3), (3, 4), (4, 5), (5, 6), (6, 7),  # s=0 → g=3 → G=7
                 (0, 8), (8, 9), (9, 10), (10, 11), (11, 12), (12, 7)]:  # s → G: 6 steps
        graph.add(u, v)

    def candidate(cell: int) -> Candidate:
        return Candidate(TableKey("door", 1), "door", "door", cell, 1.0, 1.0, False)

    for p, detour_hp in ((1.0, 7 / 8), (2.0, 49 / 34)):
        agent, _ = _agent_at_start(TWO_ROOMS, m1_priors, p_online=p)
        agent._task.graph, agent._task.gold_cell = graph, 7
        hp = h_plus(graph, 0, 3, 7, p)
        assert hp == pytest.approx(detour_hp)
        assert not agent._on_known_path(0, candidate(3), hp), p
        on_path = h_plus(graph, 0, 9, 7, p)  # g = 9 lies on s → G's shortest path
        assert agent._on_known_path(0, candidate(9), on_path), p


def test_table_keys_print_as_the_logs_show_them_and_parse_back() -> None:
    from tdrl_mj.agents.tdrl.agent import instance_key, search_key

    for key, text in ((GOLD_KEY, "gold"), (instance_key("door", 5), "door:5"),
                      (search_key("corner"), "search:corner"),
                      (search_key("gold"), "search:gold")):
        assert str(key) == text and TableKey.parse(text) == key


class _StreamRecording(TDRLAgent):
    """TDRL that keeps (observation, pursuing the gold?, next observation, terminated) per
    primitive of the current episode, as the harness fed them."""

    def begin_episode(self, obs: Observation) -> None:
        self.start, self.stream, self._last = obs, [], obs
        super().begin_episode(obs)

    def observe(self, action: int, reward: float, next_obs: Observation,
                terminated: bool) -> None:
        self.stream.append((self._last, self._ep.pursuit.key == GOLD_KEY, next_obs, terminated))
        self._last = next_obs
        super().observe(action, reward, next_obs, terminated)


def test_search_counters_of_the_episode_log_match_the_executed_stream(m1_priors) -> None:
    """The log's `gold_seen_at`, `blind_goal_primitives`, `blind_goal_new_cells` and
    `unmoved_primitives` (REPORT's "Where the first episode goes") recounted plainly from
    the stream itself: the gold in an observation's visible set, the pursuit at each
    action, the cells the observations came from."""
    def gold_in(obs: Observation) -> bool:
        return any(sg.kind.value == "gold" for sg in obs.visible)

    world = make_world(parse_layout(TWO_ROOMS))
    exercised = [0, 0]
    # less greedy_subgoals: TDRL+'s greedy first choice brings the gold into sight at its
    # first primitive on this map, on every seed, so no blind search would be counted
    options = plus_options(without="greedy_subgoals")
    for seed in range(3):
        agent = _StreamRecording(TDRLConfig(**options), priors=m1_priors)
        agent.begin_task(task_info(world), np.random.default_rng(seed))
        record = run_episode(world, agent, max_primitives=20_000)
        stream = agent.stream
        seen_at = 0 if gold_in(agent.start) else next(
            (t + 1 for t, (_, _, nxt, _) in enumerate(stream) if gold_in(nxt)), None)
        stood, blind, new, unmoved = {agent.start.cell}, 0, 0, 0
        for prev, pursuing_gold, nxt, terminated in stream:
            if pursuing_gold and not gold_in(prev):
                blind += 1
                new += nxt.cell != prev.cell and nxt.cell not in stood
            unmoved += nxt.cell == prev.cell and not terminated
            stood.add(nxt.cell)
        log = record.log
        assert len(stream) == record.primitives
        assert (log["gold_seen_at"], log["blind_goal_primitives"], log["blind_goal_new_cells"],
                log["unmoved_primitives"]) == (seen_at, blind, new, unmoved), seed
        assert blind <= log["goal_primitives"]
        exercised[0] += blind
        exercised[1] += unmoved
    assert all(exercised)       # the counts were exercised, not all zero


class _SelfLoopChecking(TDRLAgent):
    """Notes every executed self-loop, and after every choice checks the pursued table's
    row at the cell: each self-loop executed there earlier holds −0.01 + the best of the
    cell's other primitives (`exact_self_loops`)."""

    def begin_episode(self, obs: Observation) -> None:
        self.executed: set[tuple[int, int]] = getattr(self, "executed", set())
        self.checked = getattr(self, "checked", 0)
        self._cell = obs.cell
        super().begin_episode(obs)

    def act(self, obs: Observation) -> int:
        action = super().act(obs)
        s = self._ep.view.index
        row = self._ep.table.q[s]
        loops = {a for cell, a in self.executed if cell == s}
        if loops and self.config.exact_self_loops:
            best_other = max(q for a, q in enumerate(row) if a not in loops)
            assert all(row[a] == STEP_REWARD + best_other for a in loops)
            self.checked += 1
        self._s = s
        return action

    def observe(self, action: int, reward: float, next_obs: Observation,
                terminated: bool) -> None:
        if next_obs.cell == self._cell and not terminated:
            self.executed.add((self._s, action))
        self._cell = next_obs.cell
        super().observe(action, reward, next_obs, terminated)


@pytest.mark.parametrize("exact", [True, False])
def test_known_self_loops_are_valued_exactly_in_every_table(m1_priors, exact: bool) -> None:
    """`exact_self_loops` (departure `self_loops`): the agent's memory of self-loops is the
    executed stream's (every primitive that left it in its cell, the successful grab not
    one), and whatever table a later pursuit acts by, a self-loop known at the cell holds
    its Bellman value there, so a greedy action level does not execute it again. The thesis's
    TDRL keeps no such memory."""
    world = make_world(parse_layout(TWO_ROOMS))
    agent = _SelfLoopChecking(TDRLConfig(**{**plus_options(), "exact_self_loops": exact}),
                              priors=m1_priors)
    agent.begin_task(task_info(world), np.random.default_rng(3))
    for _ in range(3):
        assert run_episode(world, agent, max_primitives=20_000).success
    known = {(s, a) for s, loops in agent._task.self_loops.items() for a in loops}
    assert agent.executed                          # walls and empty grabs were met
    assert known == (agent.executed if exact else set())
    assert (agent.checked > 0) == exact
    clone = TDRLAgent(agent.config, priors=m1_priors)     # the memory survives a state_dict
    clone.begin_task(task_info(world), np.random.default_rng(3))
    clone.load_state_dict(agent.state_dict())
    assert clone._task.self_loops == agent._task.self_loops
