"""The `frontier` departure: a search for a gold never seen walks to the nearest untried way
into a cell not stood on (`tdrl_mj.agents.tdrl.frontier`)."""

from __future__ import annotations

import numpy as np

from tdrl_mj.agents.base import Observation
from tdrl_mj.agents.tdrl import TDRLAgent, TDRLConfig
from tdrl_mj.agents.tdrl.agent import GOLD_KEY
from tdrl_mj.agents.tdrl.config import plus_options
from tdrl_mj.agents.tdrl.frontier import (
    Frontier,
    nearest_frontier_move,
    nearest_frontier_move_reference,
)
from tdrl_mj.envs.backends import make_world
from tdrl_mj.experiments.runner import run_episode, task_info
from tdrl_mj.world.actions import Action
from tdrl_mj.world.layout import parse_layout

# Gold behind the wall, out of sight until the agent is through the door.
HIDDEN_GOLD = """
#############
#...........#
#...........#
#.....S.....#
#...........#
#.###########
#...........#
#...........#
#..........G#
#############
"""


def _random_state(rng: np.random.Generator, rows: int, cols: int):
    """A random walk's executed transitions and tried moves on an open rows × cols grid."""
    tried: set[tuple[int, int]] = set()
    frontier = Frontier(rows, cols, lambda cell, action: (cell, action) in tried)
    out: dict[int, list[int]] = {c: [] for c in range(rows * cols)}
    here = int(rng.integers(rows * cols))
    stood = {here}
    for _ in range(int(rng.integers(0, 60))):
        action = int(rng.integers(5))
        tried.add((here, action))
        nxt = here
        if action < 4 and rng.random() < 0.8:   # otherwise: a wall that isn't drawn
            moved = frontier.neighbour(here, *[(-1, 0), (0, 1), (1, 0), (0, -1)][action])
            nxt = here if moved is None else moved
        if nxt != here and nxt not in out[here]:
            out[here].append(nxt)
        here = nxt
        stood.add(here)
    return frontier, out, stood, here


def test_the_frontier_rule_equals_its_plain_reference() -> None:
    rng = np.random.default_rng(0)
    outcomes = set()
    for _ in range(400):
        rows, cols = int(rng.integers(1, 6)), int(rng.integers(1, 7))
        frontier, out, stood, here = _random_state(rng, rows, cols)
        row = list(rng.normal(size=5))
        goal = None if rng.random() < 0.5 else int(rng.integers(rows * cols))
        args = (frontier, here, row, out.__getitem__, stood.__contains__, goal)
        fast = nearest_frontier_move(*args)
        assert fast == nearest_frontier_move_reference(*args)
        outcomes.add((fast, goal is None))
    assert len(outcomes) == 10      # every move and "none left", with a goal and without


def test_the_rule_walks_to_the_nearest_open_move_and_ranks_moves_there_by_the_table() -> None:
    tried = {(cell, int(action)) for cell in (0, 1, 2) for action in Action}
    frontier = Frontier(1, 6, lambda cell, action: (cell, action) in tried)   # cells 0 … 5
    out = {0: [1], 1: [0, 2], 2: [1, 3], 3: [2], 4: [], 5: []}
    stood = {0, 1, 2, 3}
    args = (out.__getitem__, stood.__contains__)
    assert nearest_frontier_move(frontier, 0, [0.0] * 5, *args) == Action.EAST
    assert nearest_frontier_move(frontier, 3, [0.0] * 5, *args) == Action.EAST
    tried.add((3, int(Action.EAST)))           # tried: a wall after all; nothing open is left
    assert nearest_frontier_move(frontier, 0, [0.0] * 5, *args) is None
    open_grid = Frontier(3, 3, lambda cell, action: False)   # at the centre, all open
    row = [0.1, -0.2, 0.3, 0.0, 9.0]           # GRAB is never an exploring move
    assert nearest_frontier_move(open_grid, 4, row, {4: []}.__getitem__,
                                 set().__contains__) == Action.SOUTH
    # The gold seen at the north-west corner: the move toward it, whatever the table says.
    assert nearest_frontier_move(open_grid, 4, row, {4: []}.__getitem__,
                                 set().__contains__, goal=0) == Action.NORTH


class _FrontierChecking(TDRLAgent):
    """Tracks the executed stream itself and checks each primitive of a search for a gold
    never seen against the reference rule on what the stream showed."""

    def begin_episode(self, obs: Observation) -> None:
        if not hasattr(self, "stood"):
            self.stood, self.out, self.tried_log = {obs.cell}, {}, set()
            self.gold_at, self.reached, self.checked = None, False, 0
        self._note_gold(obs)
        self._here = obs.cell
        super().begin_episode(obs)

    def _note_gold(self, obs: Observation) -> None:
        self.gold_in_sight = None
        for sg in obs.visible or ():
            if sg.kind.value == "gold":
                self.gold_in_sight = self.gold_at = sg.cell

    def act(self, obs: Observation) -> int:
        action = super().act(obs)
        if (self.config.frontier_search and self._ep.pursuit.key == GOLD_KEY
                and self.gold_in_sight is None and not self.reached):
            cols = self._shape.cols
            index = {cell: cell[0] * cols + cell[1] for cell in self.stood}
            tried = {(index[cell], a) for cell, a in self.tried_log}
            frontier = Frontier(self._shape.rows, cols, lambda c, a: (c, a) in tried)
            succ = {index[u]: [index[v] for v in vs] for u, vs in self.out.items()}
            here = index[obs.cell]
            row = self._ep.table.row(here)
            goal = None if self.gold_at is None else self.gold_at[0] * cols + self.gold_at[1]
            want = nearest_frontier_move_reference(
                frontier, here, row, lambda c: succ.get(c, []),
                set(index.values()).__contains__, goal)
            if want is not None:
                assert action == want
                self.checked += 1
        return action

    def observe(self, action: int, reward: float, next_obs: Observation,
                terminated: bool) -> None:
        self.tried_log.add((self._here, action))
        if next_obs.cell != self._here:
            self.out.setdefault(self._here, [])
            if next_obs.cell not in self.out[self._here]:
                self.out[self._here].append(next_obs.cell)
        self.stood.add(next_obs.cell)
        self._here = next_obs.cell
        self.reached |= terminated
        self._note_gold(next_obs)
        super().observe(action, reward, next_obs, terminated)


def test_a_blind_gold_search_follows_the_frontier_and_only_it(m1_priors) -> None:
    """With `frontier_search`, every primitive of a pursuit of the gold out of sight before
    it was first reached is the reference rule's on the executed stream (toward the gold's
    last sighting once it was seen); the executed pairs it reads survive a state_dict;
    without it the same seed's first episode is another."""
    world = make_world(parse_layout(HIDDEN_GOLD))
    agents, lengths = {}, {}
    for on in (True, False):
        agent = _FrontierChecking(TDRLConfig(**{**plus_options(), "frontier_search": on}),
                                  priors=m1_priors)
        agent.begin_task(task_info(world), np.random.default_rng(4))
        for _ in range(3):
            lengths.setdefault(on, []).append(
                run_episode(world, agent, max_primitives=5_000).primitives)
        agents[on] = agent
    assert agents[True].checked > 0 and agents[False].checked == 0
    assert agents[False]._task.frontier is None
    assert lengths[True] != lengths[False]
    source = agents[True]
    clone = TDRLAgent(source.config, priors=m1_priors)
    clone.begin_task(task_info(world), np.random.default_rng(4))
    clone.load_state_dict(source.state_dict())
    assert clone._task.conf.executed_pairs == source._task.conf.executed_pairs != frozenset()
