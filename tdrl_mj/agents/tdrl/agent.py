"""The TDRL agent: a subgoal level choosing what to pursue next and an action level of one
Watkins Q(λ) table per pursued subgoal (thesis §3.4.2; `docs/ALGORITHM.md` has every rule
with the passage it rests on).

Subgoal level (pick_next_subgoal). Candidates at a decision point s are the visible
instances (the one the agent stands on excluded), one "search for type i" entry per type
with no instance in sight, and the final goal G. Each is scored

    score = H*(s) · InvFreq^(1 − Conf)

and sampled by Boltzmann over log score (temperature falling with Conf; or greedy). H* mixes
the prior H⁻ and the online H⁺ by Conf (eq. 4); H⁺ exists once G has been reached, and is 0
for an instance never executed on a way to G (eq. (1) with an infinite distance). InvFreq
falls when an instance is chosen and when the agent walks over it on the way to another
(eq. 3, "visitation frequency based"); it dominates while Conf is low and fades as it rises
(§3.6). Achievability acts while
pursuing: its static form, P(R > 0) of the learned PDF, is 1 (see `achievability`). The
final goal has H = 1 whether it is visible or not — "search for the gold" and "go to the
gold" are the same pursuit of the same table Q_G, whose rows see the gold's features where
the gold is in sight and an empty slot elsewhere. A search entry for a door or corner type
has its own type-level table, rewarded on standing on any instance of that type.

Decision points: the episode start; reaching the target; abandoning it. While pursuing g
chosen at s0, after every primitive (§3.7):

- switch (eq. 5): some encountered visible m has H⁺_m(s) > H⁺_g(s0) + k·STD(H⁺_g) — H* where
  no H⁺ exists yet (before G is first reached);
- achievability: P(R > r) < θ with r = l / (1 + D0).

Reaching another instance m first raises the commitment question (§3.7), answered by those
two rules. Switch candidates are the *encountered* instances (§3.7: "compares the H value of
the intended and encountered subgoals"): those not in sight when g was chosen — the ones in
sight were weighed by that decision — and not stood on earlier in the episode.

Action level: logits Q_g(s,·)/T + w_a·H⁻_a(f(s),·), T flat Q(λ)'s schedule ("in the same way
as traditional RL", §3.4.2). Only the pursued table learns, from the local reward (+1 on
reaching g — for G the grab —, −0.01 per primitive) by the shared `QLambdaTable` (Watkins,
replacing traces, ties greedy); the pursuit is its episode, so traces reset at each new
pursuit. A row is initialised from Q⁻ the first time the table needs that cell
(exploration shaping), or to 0 without shaping.

`tdrl_plus`'s departures (`config.DEPARTURES`) change four places, each marked: the known
path exempt from InvFreq and eq. (5), self-loops already executed (a wall, an empty grab)
valued exactly in every table, the search for a gold not yet reached walked to the
nearest untried way into a new cell (`frontier`) instead of by Q_G's type-level rows, and
the subgoal taken as the best score instead of sampled (`greedy_subgoals`).

What the agent knows: only observations. Visible instances carry their cells (the thesis's
external identifier of instances); the gold's cell is known once it has been seen. The
map, BFS distances and the optimum never reach it, except through `set_oracle` for the
analysis-only `oracle_distances` option.

Besides learning, the agent keeps the thesis's own score of a TDRL run (§4.3.1), the DP
over the best executed sub-paths between decision points (`SubPaths`), logged per episode
as ``dp_path``.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field
from typing import Any, NamedTuple

import numpy as np

from tdrl_mj.agents.base import Observation, TaskInfo
from tdrl_mj.agents.qlearning import QLambdaTable, boltzmann_choice
from tdrl_mj.agents.tdrl.achievability import Achievability, r_value
from tdrl_mj.agents.tdrl.confidence import Confidence, RelDiscr, RunningStd, h_star
from tdrl_mj.agents.tdrl.config import TDRLConfig
from tdrl_mj.agents.tdrl.frontier import Frontier, nearest_frontier_move
from tdrl_mj.agents.tdrl.invfreq import InvFreq
from tdrl_mj.agents.tdrl.priors import (
    Priors,
    PriorsError,
    cached_priors,
    encode_instance,
    encode_state,
)
from tdrl_mj.agents.tdrl.tables import TableBank
from tdrl_mj.agents.tdrl.utility import GOAL_NODE, ExperiencedGraph, SubPaths, h_plus
from tdrl_mj.world.features import instance_feature, max_distance
from tdrl_mj.world.geometry import cell_center
from tdrl_mj.world.layout import Cell, Layout

GOLD = "gold"
REACH_REWARD = 1.0 - 0.01   # +1 on reaching the subgoal, −0.01 for the primitive itself
STEP_REWARD = -0.01
MAX_LOG_ENTRIES = 400
"""Per-episode cap on logged decisions and abandonments (the count is always exact)."""


class TableKey(NamedTuple):
    """What a Q table (and InvFreq, STD, a pursuit) belongs to: an instance of a type, the
    type-level "search for type i" entry, or the final goal. Printed as the logs show it:
    ``door:5``, ``search:corner``, ``gold``."""

    kind: str
    ident: int | None = None
    """The instance's id; None for the gold and for a search."""
    search: bool = False

    def __str__(self) -> str:
        if self.search:
            return f"search:{self.kind}"
        return self.kind if self.ident is None else f"{self.kind}:{self.ident}"

    @classmethod
    def parse(cls, text: str) -> TableKey:
        """The key `str(key)` printed (state_dict keys, `table_values`' argument)."""
        head, _, tail = text.partition(":")
        if head == "search":
            return cls(tail, None, True)
        return cls(head, int(tail)) if tail else cls(head)


GOLD_KEY = TableKey(GOLD)


def search_key(kind: str) -> TableKey:
    return TableKey(kind, None, True)


def instance_key(kind: str, ident: int) -> TableKey:
    return TableKey(kind, ident)


# --------------------------------------------------------------------------- per-cell view
@dataclass
class CellView:
    """Everything the agent derives from one cell's (static) observation, computed once."""

    index: int
    state_enc: np.ndarray
    instances: list[tuple[TableKey, str, int, float]]
    """Visible non-gold instances not at this cell: (key, type, cell index, distance)."""
    visible_types: frozenset[str]
    """Types with a visible instance other than one at this cell (no search entry then)."""
    here_types: frozenset[str]
    """Types of the instance(s) at this cell (a search for such a type succeeds here)."""
    here_keys: frozenset[TableKey]
    gold: tuple[int, float] | None
    """(cell index, distance) of the gold when visible."""
    h_inst: dict[TableKey, float] = field(default_factory=dict)
    h_search: dict[str, float] = field(default_factory=dict)
    """Type-level H⁻ by type (the "search for type i" entries)."""
    q_rows: dict[TableKey, np.ndarray] = field(default_factory=dict)
    """Q⁻ rows by table key for visible instances and the gold; `q_type` otherwise."""
    q_type: dict[str, np.ndarray] = field(default_factory=dict)
    """Type-level Q⁻ rows by type (empty f_g)."""
    h_action: list[float] = field(default_factory=list)
    switch: tuple[Any, list[tuple[float, str, TableKey]]] | None = None
    """(`TDRLAgent._switch_key`, [(eq. 5 value, printed key, key)] best first) for the
    switch rule, cached; ties fall by the printed key."""


@dataclass
class Candidate:
    key: TableKey
    kind: str
    ach_kind: str
    cell: int | None
    h_minus: float
    d0: float
    search: bool


class Score(NamedTuple):
    """A candidate's numbers at a decision point."""

    total: float
    """H*·InvFreq^(1 − Conf): what the Boltzmann choice weighs."""
    value: float
    """What eq. 5 compares: H⁺, or H* where no H⁺ exists yet."""
    h_star: float
    on_path: bool
    """(`known_path_exempt`) on a shortest executed path to G: exempt from InvFreq and
    eq. 5."""


@dataclass
class Pursuit:
    key: TableKey
    ach_kind: str
    target: int | None
    search_kind: str | None
    value0: float
    std: float
    d0: float
    seen0: frozenset[TableKey] = frozenset()
    """Instances visible when the pursuit was chosen: they were weighed then, so only
    newly encountered ones may trigger a switch."""
    length: int = 0
    h_star: float = 0.0
    """H* of the target at the decision that chose it (what a video overlay shows)."""
    start_cell: int = -1
    """The cell the pursuit began on (a node of the sub-path graph `SubPaths`)."""
    known_goal: bool = False
    """(`known_path_exempt`, a departure) begun where an executed path to G through the
    target was known — G itself, or an instance on a shortest such path: eq. 5 does not
    interrupt it."""


@dataclass(frozen=True)
class Target:
    """What the agent pursues now, as a video overlay shows it."""

    key: str
    """Table key: 'gold', 'door:5', 'search:corner', ..."""
    cell: tuple[int, int] | None
    """The instance's (row, col); None for a search (no instance in sight)."""
    h_star: float
    """H* of the subgoal at the decision that chose it."""


@dataclass(frozen=True)
class TaskShape:
    """Sizes and vocabularies of the task, fixed at `begin_task`."""

    rows: int
    cols: int
    actions: int
    placeholder: float
    """The empty slots' distance (the map diagonal)."""
    scale: float
    """The priors' distance scale."""
    types: tuple[str, ...]
    """Subgoal types other than the gold."""

    @property
    def num_cells(self) -> int:
        return self.rows * self.cols


@dataclass
class TaskState:
    """What the agent learns about one task (created by `begin_task`)."""

    rng: np.random.Generator
    graph: ExperiencedGraph
    gold_cell: int | None
    invfreq: InvFreq
    conf: Confidence
    ach: Achievability
    tables: TableBank[TableKey]
    """The subgoal tables, and per table the cells whose row has been initialised (from Q⁻
    or to 0)."""
    views: dict[int, CellView] = field(default_factory=dict)
    known: dict[TableKey, int] = field(default_factory=dict)
    """Cells of the instances (and the gold) seen so far."""
    std: RunningStd = field(default_factory=RunningStd)
    rel: RelDiscr = field(default_factory=RelDiscr)
    subpaths: SubPaths = field(default_factory=SubPaths)
    self_loops: dict[int, tuple[int, ...]] = field(default_factory=dict)
    """(`exact_self_loops`, a departure) cell → the primitives executed there that left the
    agent in it."""
    frontier: Frontier | None = None
    """(`frontier_search`, a departure) the rule's view of the grid (the moves tried at each
    cell are `conf`'s record of executed pairs)."""
    cached_cells: int = 0


@dataclass
class EpisodeState:
    """One episode's progress (created by `begin_episode`)."""

    temperature: float
    sub_temperature: float
    start_cell: int
    view: CellView
    """The current cell's view (`observe` moves it along)."""
    table: QLambdaTable | None = None
    """The pursued subgoal's table."""
    pursuit: Pursuit | None = None
    steps: int = 0
    exploratory: int = 0
    goal_steps: int = 0
    decisions: list[list[Any]] = field(default_factory=list)
    abandons: list[list[Any]] = field(default_factory=list)
    n_decisions: int = 0
    n_abandons: int = 0
    reached: set[TableKey] = field(default_factory=set)
    success: bool = False
    gold_seen_at: int | None = None
    """Primitives executed before the gold was first in sight in this episode (0: at the
    start; None: never)."""
    blind_goal_steps: int = 0
    """Primitives of pursuits of the final goal taken with the gold out of sight: the search
    for the gold (REPORT, "Where the first episode goes")."""
    blind_goal_new_cells: int = 0
    """Of `blind_goal_steps`, those that entered a cell not stood on before in this task."""
    unmoved: int = 0
    """Primitives that left the agent in its cell (a wall, or a grab away from the gold)."""


class TDRLAgent:
    """TDRL on any `World` that reports features (docs/ALGORITHM.md); see the module doc."""

    needs_features = True

    def __init__(self, config: TDRLConfig | None = None, *, priors: Priors | None = None,
                 name: str = "tdrl") -> None:
        self.config = config or TDRLConfig()
        self.name = name
        self._priors_override = priors
        self.priors: Priors | None = priors
        self._oracle: Layout | None = None
        self.episode = 0
        self._shape: TaskShape | None = None
        self._task: TaskState | None = None
        self._ep: EpisodeState | None = None

    @classmethod
    def from_kwargs(cls, name: str = "tdrl", **kwargs: Any) -> TDRLAgent:
        """Factory for the registry: flat options (see `TDRLConfig.from_kwargs`); a
        `priors` value may be a directory or a loaded `Priors`."""
        priors = kwargs.get("priors")
        loaded = None
        if isinstance(priors, Priors):
            loaded = kwargs.pop("priors")
        elif priors is not None:
            kwargs["priors"] = str(priors)
        return cls(TDRLConfig.from_kwargs(**kwargs), priors=loaded, name=name)

    def provenance(self) -> dict[str, str]:
        """What besides its config decides this agent's runs: the fingerprint of the prior
        set it runs (or will run) with — loaded here if no task has begun (cached per
        process), so a sweep can check its records before running anything."""
        priors = self.priors or cached_priors(self.config.priors, self.config.split_corners)
        return {"priors": priors.fingerprint()}

    def set_oracle(self, layout: Layout) -> None:
        """Analysis only (`oracle_distances`): H⁺ from the true map's BFS distances."""
        self._oracle = layout

    # ----------------------------------------------------------------- task
    def begin_task(self, info: TaskInfo, rng: np.random.Generator) -> None:
        cfg = self.config
        if cfg.split_corners != info.split_corners:
            want = "split" if cfg.split_corners else "unsplit"
            raise PriorsError(f"{self.name} expects a world with {want} corner types but "
                              f"the world reports {'split' if info.split_corners else 'unsplit'}"
                              " ones (build it with make_world(..., split_corners="
                              f"{cfg.split_corners}))")
        priors = self._priors_override or cached_priors(cfg.priors, info.split_corners)
        priors.check_layout(info.feature_layout, info.split_corners)
        self.priors = priors
        rows, cols = info.shape
        self._shape = shape = TaskShape(rows, cols, info.num_actions, max_distance(info.shape),
                                        priors.distance_scale,
                                        tuple(t for t in priors.types if t != GOLD))
        graph = (self._oracle_graph() if cfg.oracle_distances
                 else ExperiencedGraph(shape.num_cells))
        q = cfg.q
        self._task = TaskState(rng, graph, self._oracle_gold(), InvFreq(cfg.f1, cfg.f2),
                               Confidence(cfg.beta, cfg.window_factor),
                               priors.achievability.copy(),
                               TableBank(shape.num_cells, shape.actions, alpha=q.alpha,
                                         lam=q.lam, gamma=q.gamma))
        if cfg.frontier_search:
            self._task.frontier = Frontier(rows, cols, self._task.conf.executed)
        self._ep = None
        self.episode = 0

    def _oracle_graph(self) -> ExperiencedGraph:
        if self._oracle is None:
            raise ValueError("oracle_distances=True needs agent.set_oracle(layout) first "
                             "(analysis only)")
        graph = ExperiencedGraph(self._shape.num_cells)
        cols = self._shape.cols
        for cell in self._oracle.free_cells:
            for nxt in self._oracle.neighbours(cell):
                graph.add(cell[0] * cols + cell[1], nxt[0] * cols + nxt[1])
        return graph

    def _oracle_gold(self) -> int | None:
        if self._oracle is None or not self.config.oracle_distances:
            return None
        return self._oracle.gold[0] * self._shape.cols + self._oracle.gold[1]

    # ----------------------------------------------------------------- cell views
    def knows_cell(self, cell: Cell) -> bool:
        """Whether the agent holds its view of `cell` already: an observation there is then
        read for its cell alone (`_view` returns the cached view), so the runner need not
        sense f(s) for it (`runner.observer`, on the physics)."""
        return self._task is not None and (
            cell[0] * self._shape.cols + cell[1]) in self._task.views

    def _view(self, obs: Observation) -> CellView:
        r, c = obs.cell
        index = r * self._shape.cols + c
        view = self._task.views.get(index)
        if view is None:
            view = self._build_view(obs, index)
            if self._task.cached_cells < self.config.max_cached_cells:
                self._task.views[index] = view
                self._task.cached_cells += 1 + len(view.instances)
        return view

    def _build_view(self, obs: Observation, index: int) -> CellView:
        if obs.features is None or obs.visible is None or obs.subgoal_features is None:
            raise ValueError("TDRL needs feature observations (the runner provides them for "
                             "agents with needs_features=True)")
        cols = self._shape.cols
        state_enc = encode_state(obs.features, self._shape.placeholder, self._shape.scale)
        instances, gold = [], None
        here_types, here_keys, visible_types = set(), set(), set()
        by_type: dict[str, list[tuple[TableKey, tuple[float, float]]]] = {
            t: [] for t in self._shape.types}
        for sg, pair in zip(obs.visible, obs.subgoal_features, strict=True):
            kind = sg.kind.value
            cell = sg.cell[0] * cols + sg.cell[1]
            if kind == GOLD:
                gold = (cell, float(pair[0]))
                self._task.known.setdefault(GOLD_KEY, cell)
                continue
            if kind not in by_type:
                continue
            key = instance_key(kind, sg.id)
            self._task.known[key] = cell
            if cell == index:
                here_types.add(kind)
                here_keys.add(key)
                continue
            instances.append((key, kind, cell, float(pair[0])))
            visible_types.add(kind)
            by_type[kind].append((key, (float(pair[0]), float(pair[1]))))
        view = CellView(index, state_enc, instances, frozenset(visible_types),
                        frozenset(here_types), frozenset(here_keys), gold)
        self._fill_priors(view, obs, by_type)
        return view

    def _fill_priors(self, view: CellView, obs: Observation,
                     by_type: dict[str, list[tuple[TableKey, tuple[float, float]]]]) -> None:
        priors, scale = self.priors, self._shape.scale
        empty = encode_instance(None, scale)
        for kind, items in by_type.items():
            enc = np.vstack([encode_instance(p, scale) for _, p in items] + [empty])
            h = priors.h_minus(kind, view.state_enc, enc)
            q = priors.q_minus(kind, view.state_enc, enc) if self.config.shaping else None
            for i, (key, _) in enumerate(items):
                view.h_inst[key] = float(h[i])
                if q is not None:
                    view.q_rows[key] = q[i]
            view.h_search[kind] = float(h[-1])
            if q is not None:
                view.q_type[kind] = q[-1]
        if self.config.shaping:
            gold_pair = None
            for sg, pair in zip(obs.visible, obs.subgoal_features, strict=True):
                if sg.kind.value == GOLD:
                    gold_pair = (float(pair[0]), float(pair[1]))
            defined = priors.gold_prior_defined(gold_pair is not None)
            if defined:  # in-sight-only priors say nothing with the gold out of sight
                enc = encode_instance(gold_pair, scale)[None, :]
                row = priors.q_minus(GOLD, view.state_enc, enc)[0]
                if gold_pair is None:
                    view.q_type[GOLD] = row     # the gold out of sight: the empty-slot prior
                else:
                    view.q_rows[GOLD_KEY] = row
            view.h_action = (priors.h_action(view.state_enc).tolist() if defined
                             else [0.0] * self._shape.actions)
        else:
            view.h_action = [0.0] * self._shape.actions

    # ----------------------------------------------------------------- tables
    def _table(self, key: TableKey) -> QLambdaTable:
        table = self._task.tables.get(key)
        if table is None:
            table = self._task.tables.add(key)
        return table

    def _prior_row(self, key: TableKey, view: CellView) -> np.ndarray | None:
        """Q⁻ for table `key` at a cell: with f_g in sight (the view's own row), remembered
        (the instance's cell is known but it is out of sight from here), or the type-level
        empty f_g (a search, the gold out of sight, an instance not seen yet)."""
        cell = None
        if key not in view.q_rows and not key.search and key != GOLD_KEY:
            cell = self._task.known.get(key)
        if cell is None:
            row = view.q_rows.get(key)
            return row if row is not None else view.q_type.get(key.kind)
        cols, rows = self._shape.cols, self._shape.rows
        here = cell_center(divmod(view.index, cols), rows)
        there = cell_center(divmod(cell, cols), rows)
        enc = encode_instance(instance_feature(here, there), self._shape.scale, in_sight=False)
        return self.priors.q_minus(key.kind, view.state_enc, enc[None, :])[0]

    def _ensure_row(self, key: TableKey, view: CellView) -> None:
        """Initialise `key`'s row at `view` (from Q⁻ with shaping, else 0) if it has none
        (asked after every primitive: the common case, a row already there, returns at once)."""
        tables = self._task.tables
        if tables.seen(key, view.index):
            return
        tables.mark(key, view.index)
        if self.config.shaping:
            row = self._prior_row(key, view)
            if row is not None:
                tables[key].q[view.index] = row

    def _reaches(self, key: TableKey, view: CellView, terminated: bool) -> bool:
        """Whether arriving at `view` completes the pursuit of `key`."""
        if key == GOLD_KEY:
            return terminated
        if key.search:
            return key.kind in view.here_types
        return key in view.here_keys

    # ----------------------------------------------------------------- episode
    def begin_episode(self, obs: Observation) -> None:
        if self._task is None:
            raise RuntimeError("call begin_task(info, rng) before begin_episode")
        self._task.rel.reset()
        view = self._view(obs)
        self._ep = EpisodeState(
            temperature=self.config.q.temperature(self.episode),
            sub_temperature=self.config.subgoal_temperature(self._task.conf.conf),
            start_cell=view.index, view=view,
            gold_seen_at=0 if view.gold is not None else None)
        self._decide(view)

    def act(self, obs: Observation) -> int:
        ep = self._ep
        view, table = ep.view, ep.table  # the observation's cell: `observe` moved it there
        row = table.row(view.index)
        if self.config.exact_self_loops:
            loops = self._task.self_loops.get(view.index)
            if loops:
                row = self._value_self_loops(table, view.index, row, loops)
        temp = ep.temperature
        move = self._frontier_move(view, row)
        if move is not None:
            action = move
        elif temp > 0.0:
            w_a = self.config.w_a  # without shaping, h_action is all zeros
            prefs = [q / temp + w_a * h for q, h in zip(row, view.h_action, strict=True)]
            action = boltzmann_choice(prefs, 1.0, self._task.rng)
        else:
            action = boltzmann_choice(row, 0.0, self._task.rng)
        greedy = row[action] >= max(row)
        table.continue_traces(greedy)
        if not greedy:
            ep.exploratory += 1
        return action

    def _frontier_move(self, view: CellView, row: list[float]) -> int | None:
        """(`frontier_search`) The frontier rule's move in a pursuit of the gold while it is
        out of sight and has never been reached in the task (toward its last sighting if it
        was seen); None elsewhere, and where no open move is reachable: the table decides."""
        task = self._task
        if (task.frontier is None or task.gold_cell is not None or view.gold is not None
                or self._ep.pursuit.key != GOLD_KEY):
            return None
        return nearest_frontier_move(task.frontier, view.index, row, task.graph.successors,
                                     task.graph.visited, task.known.get(GOLD_KEY))

    @staticmethod
    def _value_self_loops(table: QLambdaTable, s: int, row: list[float],
                          loops: tuple[int, ...]) -> list[float]:
        """(`exact_self_loops`) Write the Bellman value of each known self-loop at `s`,
        −0.01 + the best of the other primitives, into `table`'s row; the row as it is now."""
        others = [q for a, q in enumerate(row) if a not in loops]
        if not others:
            return row  # every primitive stays here: nothing to compare with
        value = STEP_REWARD + max(others)
        for a in loops:
            table.q[s, a] = value
            row[a] = value
        return row

    def observe(self, action: int, reward: float, next_obs: Observation,
                terminated: bool) -> None:
        ep, task = self._ep, self._task
        prev, view = ep.view, self._view(next_obs)
        s, s2 = prev.index, view.index
        pursuit = ep.pursuit
        if pursuit.key == GOLD_KEY:
            ep.goal_steps += 1
            if prev.gold is None:
                ep.blind_goal_steps += 1
                ep.blind_goal_new_cells += int(s2 != s and not task.graph.visited(s2))
        task.graph.add(s, s2)
        task.conf.step(s, action)
        ep.steps += 1
        pursuit.length += 1
        if s2 == s and not terminated:
            ep.unmoved += 1
            if self.config.exact_self_loops:
                loops = task.self_loops.get(s, ())
                if action not in loops:
                    task.self_loops[s] = (*loops, action)
        if ep.gold_seen_at is None and view.gold is not None:
            ep.gold_seen_at = ep.steps
        if terminated:
            task.gold_cell = s2
            ep.success = True
        ep.reached |= view.here_keys
        if view.here_keys and s2 != s:
            self._count_visits(view, pursuit.key)
        reached = self._reaches(pursuit.key, view, terminated)
        self._learn(pursuit.key, prev, view, action, reached)
        ep.view = view
        if terminated:
            self._end_pursuit(reached, "episode_end")
            return
        if reached:
            self._end_pursuit(True, "reached")
            self._decide(view)
            return
        reason = self._abandon_reason(view, pursuit)
        if reason is not None:
            self._log_abandon(pursuit.key, reason)
            self._end_pursuit(False, reason)
            self._decide(view)

    def _count_visits(self, view: CellView, target: TableKey) -> None:
        """Arriving at instances decays their InvFreq as choosing them does (eq. 3:
        "success and visitation frequency based", §3.6): a search that walks over a corner
        on its way elsewhere has visited it. `invfreq_visits` says which arrivals count."""
        mode = self.config.invfreq_visits
        if mode == "none":
            return
        for key in view.here_keys:
            if mode == "all" or key != target:
                self._task.invfreq.chosen(key)

    def _learn(self, key: TableKey, prev: CellView, view: CellView, action: int,
               reached: bool) -> None:
        """Q(λ) of the pursued subgoal's table on the transition: the thesis updates only
        "the Q value function for the selected subgoal" (§3.4.2), every other table waits."""
        self._ensure_row(key, view)
        self._ep.table.update(prev.index, action, REACH_REWARD if reached else STEP_REWARD,
                              view.index, reached)

    def end_episode(self) -> dict[str, Any]:
        ep, task = self._ep, self._task
        if ep.pursuit is not None:
            self._end_pursuit(False, "episode_end")
        conf = task.conf.end_episode(ep.success, ep.steps)
        steps = ep.steps
        rel = task.rel.value()
        log = {"subgoals": ep.decisions, "decisions": ep.n_decisions,
               "abandonments": ep.abandons, "abandon_count": ep.n_abandons,
               "conf": round(conf, 6), "conf_raw": round(task.conf.raw, 6),
               "rel_discr": None if rel is None else round(rel, 6),
               "trace_cut_fraction": ep.exploratory / steps if steps else 0.0,
               "goal_primitives": ep.goal_steps,
               "gold_seen_at": ep.gold_seen_at,
               "blind_goal_primitives": ep.blind_goal_steps,
               "blind_goal_new_cells": ep.blind_goal_new_cells,
               "unmoved_primitives": ep.unmoved,
               "temperature": ep.temperature,
               "subgoal_temperature": round(ep.sub_temperature, 6),
               "tables": len(task.tables),
               "dp_path": task.subpaths.shortest(ep.start_cell)}
        self.episode += 1
        return log

    # ----------------------------------------------------------------- subgoal level
    def candidates(self, view: CellView) -> list[Candidate]:
        """The decision's candidates at `view` (pick_next_subgoal, docs/ALGORITHM.md)."""
        out: list[Candidate] = []
        if self.config.decomposition:
            for key, kind, cell, dist in view.instances:
                out.append(Candidate(key, kind, kind, cell, view.h_inst[key], dist, False))
            for kind in self._shape.types:
                if kind not in view.visible_types:
                    out.append(Candidate(search_key(kind), kind, str(search_key(kind)), None,
                                         view.h_search[kind], 0.0, True))
        if view.gold is not None:
            out.append(Candidate(GOLD_KEY, GOLD, GOLD, view.gold[0], 1.0, view.gold[1], False))
        else:
            out.append(Candidate(GOLD_KEY, GOLD, str(search_key(GOLD)), None, 1.0, 0.0, True))
        return out

    def _h_plus(self, s: int, cand: Candidate) -> float | None:
        """H⁺ once G has been reached (§3.4.2 update_and_learn_H+: "if Gk reached once"),
        from eq. (1) at p_online over the executed transitions. An instance never executed
        on a way s → g → G has an infinite D1 or D2, so eq. (1) gives 0 (so does a search
        entry, which has no instance to go through); None while G is not yet known
        reachable from s (then H* is H⁻)."""
        if not self._online_known():
            return None
        if cand.key == GOLD_KEY:
            return h_plus(self._task.graph, s, cand.cell, self._task.gold_cell, g_is_goal=True)
        if not math.isfinite(self._task.graph.distances_to(self._task.gold_cell)[s]):
            return None
        if cand.search:
            return 0.0
        hp = h_plus(self._task.graph, s, cand.cell, self._task.gold_cell, self.config.p_online)
        return 0.0 if hp is None else hp

    def _online_known(self) -> bool:
        """Whether H⁺ exists yet: G reached once (or the oracle's distances)."""
        task = self._task
        return task.gold_cell is not None and (task.conf.goal_reached
                                               or self.config.oracle_distances)

    def score(self, view: CellView, cand: Candidate, *, record: bool = False) -> Score:
        """A candidate's score at `view` (see `Score`)."""
        hp = self._h_plus(view.index, cand)
        conf = self._task.conf.conf
        hs = h_star(cand.h_minus, hp, conf)
        if record and not cand.search:
            self._task.rel.add(cand.h_minus, hp)
            if hp is not None:
                self._task.std.add(cand.key, hp)
        # InvFreq is "the dominant factor" while "the confidence ... is still low" and
        # H⁺ "becomes most powerful during the later stages" (§3.6): its weight is 1 − Conf.
        inv = self._task.invfreq.value(cand.key) ** (1.0 - conf)
        on_path = self.config.known_path_exempt and self._on_known_path(view.index, cand, hp)
        if on_path:
            inv = 1.0  # departure: the known way is followed
        # Eq. (5) "compares the H+ value of the intended and encountered subgoals" (§3.7);
        # before G is reached there is no H⁺ and H* (= H⁻) stands in.
        return Score(hs * inv, hs if hp is None else hp, hs, on_path)

    def _eq5_value(self, s: int, cand: Candidate) -> float:
        """`score(...).value` alone (H⁺, or H⁻ where there is none), without the InvFreq
        and H* arithmetic the switch test never reads: it runs after every primitive."""
        hp = self._h_plus(s, cand)
        return cand.h_minus if hp is None else hp

    def _decide(self, view: CellView) -> None:
        """pick_next_subgoal: score the candidates, sample one, start its pursuit."""
        ep, task = self._ep, self._task
        task.invfreq.decision()
        cands = self.candidates(view)
        scored = [self.score(view, c, record=True) for c in cands]
        logs = [math.log(max(s.total, 1e-300)) for s in scored]
        if self.config.greedy_subgoals or ep.sub_temperature <= 0.0:
            choice = logs.index(max(logs))  # departure `greedy_subgoals` (or T = 0)
        else:
            choice = boltzmann_choice(logs, ep.sub_temperature, task.rng)
        cand, best = cands[choice], scored[choice]
        task.invfreq.chosen(cand.key)
        ep.n_decisions += 1
        if len(ep.decisions) < MAX_LOG_ENTRIES:
            ep.decisions.append([ep.steps, str(cand.key), round(best.total, 5)])
        ep.pursuit = Pursuit(cand.key, cand.ach_kind, cand.cell,
                             cand.kind if cand.search else None, best.value,
                             task.std.std(cand.key, self.config.std_default), cand.d0,
                             frozenset(c.key for c in cands if not c.search),
                             start_cell=view.index, known_goal=best.on_path,
                             h_star=best.h_star)
        table = self._table(cand.key)
        self._ensure_row(cand.key, view)
        table.reset_traces()
        ep.table = table

    def _on_known_path(self, s: int, cand: Candidate, hp: float | None) -> bool:
        """The final goal with an executed path s → G, or an instance on a shortest executed
        path s → g → G: H⁺ = 1 at p = 1. (With another `p_online` the score's H⁺ =
        D3^p / (D1^p + D2^p) can reach 1 on a detour too, so the path test takes H⁺ at p = 1
        then.)"""
        if hp is None or hp <= 0.0:
            return False
        if cand.key == GOLD_KEY:
            return True
        if self.config.p_online != 1.0:
            hp = h_plus(self._task.graph, s, cand.cell, self._task.gold_cell, 1.0)
        return hp is not None and hp >= 1.0 - 1e-9

    def _abandon_reason(self, view: CellView, pursuit: Pursuit) -> str | None:
        cfg = self.config
        if not cfg.decomposition:
            return None  # the final goal is the only subgoal: nothing to switch to
        r = r_value(pursuit.length, pursuit.d0)
        if self._task.ach.p_beyond(pursuit.ach_kind, r) < cfg.theta:
            return "achievability"
        if pursuit.known_goal:
            return None
        threshold = pursuit.value0 + cfg.k_std * pursuit.std
        if threshold >= 1.0 and self._switch_values_at_most_one(view.index):
            return None  # no encountered instance can exceed it
        best = self._best_switch(view, pursuit)
        if best is not None and best > threshold:
            return "switch"
        return None

    def _switch_values_at_most_one(self, s: int) -> bool:
        """Whether every eq. (5) value at `s` is at most 1, so that a switch threshold ≥ 1
        is never exceeded and `_best_switch` (after every primitive, the pursuit's main
        cost) need not run: G reached and an executed way s → G known, so `_h_plus` gives
        every candidate an H⁺ (0 for a search entry), and at p_online = 1 an H⁺ is
        D3 / (D1 + D2) with D3 ≤ D1 + D2 on the executed graph — at most 1 exactly, in
        floating point too. (At p < 1 rounding could lift a tie a hair above 1.)
        tests/test_tdrl_agent.py checks the shortcut against `_best_switch` itself."""
        task = self._task
        return (self.config.p_online == 1.0 and self._online_known()
                and math.isfinite(task.graph.distances_to(task.gold_cell)[s]))

    def _best_switch(self, view: CellView, pursuit: Pursuit) -> float | None:
        """The best eq. (5) value (`Score.value`) among newly encountered visible instances
        (gold included) not yet stood on in this episode, from the cell's cached ranking."""
        key = self._switch_key()
        if view.switch is None or view.switch[0] != key:
            view.switch = (key, self._switch_ranking(view))
        return self._first_switch(view.switch[1], pursuit)

    def _best_switch_reference(self, view: CellView, pursuit: Pursuit) -> float | None:
        """`_best_switch` with the ranking computed afresh (what the cache is tested
        against)."""
        return self._first_switch(self._switch_ranking(view), pursuit)

    def _switch_key(self) -> tuple[int, int] | None:
        """What a cell's eq. (5) ranking depends on besides the cell: nothing while H⁺ does
        not exist (every value is the view's own H⁻, fixed), then the executed graph (its
        version counts the edges) and the gold's cell (`_h_plus` reads nothing else)."""
        if not self._online_known():
            return None
        return self._task.gold_cell, self._task.graph.version

    def _switch_ranking(self, view: CellView) -> list[tuple[float, str, TableKey]]:
        """[(eq. 5 value, printed key, key)] of the view's instances, best first (ties by
        the printed key)."""
        ranked = [(self._eq5_value(view.index, cand), str(cand.key), cand.key)
                  for cand in self.candidates(view) if not cand.search]
        ranked.sort(reverse=True)
        return ranked

    def _first_switch(self, ranked: list[tuple[float, str, TableKey]],
                      pursuit: Pursuit) -> float | None:
        for value, _, key in ranked:
            if key != pursuit.key and key not in pursuit.seen0 and key not in self._ep.reached:
                return value
        return None

    def _end_pursuit(self, success: bool, reason: str) -> None:
        ep, task = self._ep, self._task
        p = ep.pursuit
        if p is None:
            return
        end = GOAL_NODE if reason == "episode_end" and ep.success else ep.view.index
        task.subpaths.add(p.start_cell, end, p.length)
        r = r_value(p.length, p.d0)
        if success:
            task.ach.success(p.ach_kind, r)
        else:
            task.ach.failure(p.ach_kind, r)
        ep.pursuit = None

    def _log_abandon(self, key: TableKey, reason: str) -> None:
        self._ep.n_abandons += 1
        if len(self._ep.abandons) < MAX_LOG_ENTRIES:
            self._ep.abandons.append([self._ep.steps, str(key), reason])

    # ----------------------------------------------------------------- inspection
    @property
    def confidence(self) -> float:
        return self._task.conf.conf

    @property
    def achievability(self) -> Achievability:
        return self._task.ach

    @property
    def current_target(self) -> Target | None:
        """The subgoal being pursued and its H* when it was chosen (for video overlays);
        None outside a pursuit."""
        p = None if self._ep is None else self._ep.pursuit
        if p is None:
            return None
        cell = None if p.target is None else divmod(p.target, self._shape.cols)
        return Target(str(p.key), cell, p.h_star)

    def view(self, obs: Observation) -> CellView:
        """The agent's derived view of a cell (priors evaluated; for analysis and figures)."""
        return self._view(obs)

    def ranked_candidates(self, obs: Observation) -> list[tuple[str, float, float]]:
        """[(key, score, H⁻)] best first at `obs` (the score a decision samples by, see
        `Score.total`), without side effects (Table 2)."""
        view = self._view(obs)
        out = [(str(c.key), self.score(view, c).total, c.h_minus)
               for c in self.candidates(view)]
        return sorted(out, key=lambda t: (-t[1], t[0]))

    def subgoal_utilities(self, obs: Observation) -> dict[str, float]:
        """H* (eq. 4) of every instance a decision at `obs` could pick by name (the visible
        ones, and the gold when in sight), without InvFreq or any other side effect: "the H
        function in the subgoal level" whose argmax the thesis's Table 2 shows (§4.2).
        Search entries are left out: they have no instance number to show."""
        view = self._view(obs)
        return {str(c.key): self.score(view, c).h_star
                for c in self.candidates(view) if not c.search}

    def table_values(self, key: str | TableKey = GOLD) -> np.ndarray | None:
        """V(s) = max_a Q_key(s, a) over the rows the table has seen (NaN elsewhere)."""
        if not isinstance(key, TableKey):
            key = TableKey.parse(key)
        table = self._task.tables.get(key)
        if table is None:
            return None
        values = table.q.max(axis=1)
        seen = self._task.tables.seen_mask(key)
        if self.config.shaping:
            values = np.where(seen, values, np.nan)
        return values.reshape(-1, self._shape.cols)

    def state_dict(self) -> dict[str, Any]:
        """Tables, masks and the learned online statistics (enough to inspect or resume)."""
        return {"config": asdict(self.config), "episode": self.episode,
                "tables": {str(k): t.q.copy() for k, t in self._task.tables.items()},
                "rows": {str(k): self._task.tables.seen_mask(k).astype(np.uint8).tobytes()
                         for k in self._task.tables},
                "achievability": self._task.ach.to_dict(), "conf": self._task.conf.conf,
                "best_length": self._task.conf.best_length, "gold_cell": self._task.gold_cell,
                "edges": sorted(self._task.graph.edges), "invfreq": self._task.invfreq.snapshot(),
                "self_loops": {str(s): list(a) for s, a in self._task.self_loops.items()},
                "executed": sorted(self._task.conf.executed_pairs)}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        """Restore tables and statistics saved by `state_dict` (after `begin_task`)."""
        if self._task is None:
            raise RuntimeError("call begin_task(info, rng) before load_state_dict")
        if state["config"] != asdict(self.config):
            raise ValueError("state_dict was saved with another TDRLConfig")
        for text, q in state["tables"].items():
            key = TableKey.parse(text)
            self._table(key).q[:] = q
            self._task.tables.set_seen_mask(key, state["rows"][text])
        self._task.ach = Achievability.from_dict(state["achievability"])
        self._task.conf.conf = float(state["conf"])
        self._task.conf.best_length = state["best_length"]
        self._task.gold_cell = state["gold_cell"]
        for u, v in state["edges"]:
            self._task.graph.add(int(u), int(v))
        self._task.self_loops = {int(s): tuple(int(a) for a in loops)
                                 for s, loops in state.get("self_loops", {}).items()}
        self._task.conf.restore_executed(state.get("executed", []))
        self.episode = int(state["episode"])
