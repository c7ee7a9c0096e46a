"""The value-map experiment of the reproduction (thesis Figs. 19–24, Table 2).

Two kinds of maps over the thesis's Table 1 world (`named_layout("thesis_table1")`, the gold
fixed at instance 15, (9, 9); never transposed here, so every run's maps share the gold):

- **learned** maps need an agent that has learned the task: a few runs of `ql` and `tdrl`
  (`execute_map_run`, a pure picklable function like the sweep's, so any executor runs
  them); each run's record keeps its episodes and the extracted maps — V = max_a Q of the
  flat table (Fig. 19), V_G = max_a Q_G of TDRL's final-goal table and
  Q_G(grab) − max_a≠grab Q_G on the cells that table has seen (Figs. 20, 22);
- **prior** maps are functions of the prior nets and the map alone (`prior_maps`), evaluated
  on the exact grid sensors at cell centres: H⁻ (Fig. 21), Q⁻_G(grab) − max other (Fig. 23),
  H⁻_a(grab) − max other (Fig. 24) and the argmax-H⁻ subgoal of every cell (Table 2).

Fig. 21 and the gold's H: the priors have no H net for the gold — H_G = 1 by eq. (1) — so
"H⁻ at the final goal" is constant. The figure shows instead (a) H⁻ of the best visible door
and (b) the gold's utility relative to the best visible alternative, 1 / max(1, max_g H⁻_g),
the thesis's "normalised relative to the one of other subgoals" (1: go for the gold).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from tdrl_mj.agents.base import Agent
from tdrl_mj.agents.tdrl.agent import GOLD_KEY, instance_key
from tdrl_mj.agents.tdrl.priors import Priors, encode_instance, encode_state
from tdrl_mj.agents.tdrl.utility import dstar_powers, h_utility
from tdrl_mj.experiments.executor import Executor
from tdrl_mj.experiments.runner import agent_provenance, observer, start_run
from tdrl_mj.experiments.store import ResultsStore
from tdrl_mj.experiments.tasks import Task, agent_seed
from tdrl_mj.experiments.training import TrainConfig, reverse_bfs, train_priors
from tdrl_mj.world.actions import NUM_ACTIONS, Action
from tdrl_mj.world.features import FeatureLayout, instance_feature, max_distance
from tdrl_mj.world.geometry import cell_center
from tdrl_mj.world.grid import GridWorld
from tdrl_mj.world.layout import Cell, Layout
from tdrl_mj.world.subgoals import SubgoalType

MAP_LAYOUT = "thesis_table1"
MAP_METHODS: tuple[str, ...] = ("ql", "tdrl")
GRAB = int(Action.GRAB)
GRAB_LABEL = 27
"""Table 2's number for the grab action on the gold's cell."""
MAP_SEED_OFFSET = 500
"""Map runs draw agent seeds from (seed + offset, i): independent of the sweep's pairs."""


def map_layout(seed: int) -> Layout:
    """The Table 1 world with a start drawn from `seed` (gold at instance 15)."""
    return Task(MAP_LAYOUT, seed, False).layout()


# --------------------------------------------------------------------------- learned maps
@dataclass(frozen=True)
class MapRunSpec:
    """One learning run on the Table 1 world (picklable, sent to workers)."""

    method: str
    run_index: int
    task_seed: int
    agent_seed: int
    episodes: int
    backend: str
    max_primitives: int
    agent_kwargs: dict[str, Any] = field(default_factory=dict)

    @property
    def task(self) -> Task:
        return Task(MAP_LAYOUT, self.task_seed, False)


def map_specs(config: dict[str, Any]) -> list[MapRunSpec]:
    """Every run of the map experiment described by `config` (`reproduce.maps_config`)."""
    base = int(config["seed"]) + MAP_SEED_OFFSET
    return [MapRunSpec(method=m, run_index=i, task_seed=i, agent_seed=agent_seed(base, i),
                       episodes=int(config["episodes"]), backend=str(config["backend"]),
                       max_primitives=int(config["max_primitives"]),
                       agent_kwargs=dict(config["agent_kwargs"].get(m, {})))
            for i in range(int(config["runs"])) for m in config["methods"]]


def execute_map_run(spec: MapRunSpec) -> dict[str, Any]:
    """Learn the Table 1 task for `spec.episodes` episodes, then extract the value maps."""
    began = time.perf_counter()
    run = start_run(spec.task.layout(), spec.method, rng=spec.agent_seed, backend=spec.backend,
                    agent_kwargs=spec.agent_kwargs)
    provenance = agent_provenance(run.agent)
    try:
        episodes = [r.to_dict() for r in run.episodes(spec.episodes,
                                                       max_primitives=spec.max_primitives)]
        maps = learned_maps(run.agent)
        utilities = learned_table2(run.agent, spec.task.layout())
    finally:
        run.close()
    record = {"method": spec.method, "task_id": spec.task.id, "task": spec.task.to_dict(),
              "run_index": spec.run_index, "agent_seed": spec.agent_seed,
              "backend": spec.backend, "optimal": run.optimal,
              "agent_config": run.agent_config(spec.agent_kwargs),
              **({"provenance": provenance} if provenance else {}), "episodes": episodes,
              "maps": {k: grid_to_json(v) for k, v in maps.items()}}
    if utilities is not None:
        record[TABLE2_KEY] = utilities
    record["wall_time"] = time.perf_counter() - began
    return record


def learned_maps(agent: Agent) -> dict[str, np.ndarray]:
    """The maps an agent's tables hold: 'V' (flat Q), or 'V_G' and 'grab_adv_G' (TDRL).

    Reads only the agents' public inspection API (`values`, `table_values`, `state_dict`).
    """
    if hasattr(agent, "table_values"):
        out: dict[str, np.ndarray] = {}
        values = agent.table_values("gold")
        state = agent.state_dict()
        q = state["tables"].get("gold")
        if values is None or q is None:
            return out
        cols = values.shape[1]
        seen = np.frombuffer(bytes(state["rows"]["gold"]), dtype=np.uint8).astype(bool)
        out["V_G"] = values
        out["grab_adv_G"] = np.where(seen, grab_advantage(q), np.nan).reshape(-1, cols)
        return out
    return {"V": np.asarray(agent.values(), dtype=float)}


TABLE2_KEY = "table2_h_star"
"""A TDRL map record's learned subgoal utilities: {"r,c": {instance label: H*}}."""


def learned_table2(agent: Agent, layout: Layout) -> dict[str, dict[str, float]] | None:
    """H* (eq. 4) of every Table 2 candidate of every cell, as the agent holds it after its
    episodes (`TDRLAgent.subgoal_utilities`); None for agents without a subgoal level.

    The agent is asked at each free cell with the grid's exact sensors at the cell's centre,
    as the priors are (`prior_scores`); a cell it stood on while learning keeps the view it
    built there, on whichever backend the run used (the rays from the base's pose on the
    physics), since H* is what the agent holds.
    """
    utilities = getattr(agent, "subgoal_utilities", None)
    if utilities is None:
        return None
    world = GridWorld(layout, split_corners=agent.config.split_corners,
                      feature_layout=FeatureLayout.for_corners(agent.config.split_corners))
    observe = observer(world, agent, per_cell=False)
    out: dict[str, dict[str, float]] = {}
    for cell, cand in table2_candidates(layout,
                                        split_corners=agent.config.split_corners).items():
        world.reset(cell)
        h = utilities(observe(cell))
        keys = [candidate_key(kind, ident) for kind, ident in zip(cand.kinds, cand.ids,
                                                                   strict=True)]
        missing = [k for k in keys if k not in h]
        if missing:
            raise ValueError(f"Table 2 cell {cell}: the agent has no utility for {missing}")
        out[f"{cell[0]},{cell[1]}"] = {str(ident): h[k] for ident, k in zip(cand.ids, keys,
                                                                            strict=True)}
    return out


def candidate_key(kind: str, ident: int) -> str:
    """The agent's printed table key (`TableKey`) of a Table 2 candidate."""
    return str(GOLD_KEY if kind == SubgoalType.GOLD.value else instance_key(kind, ident))


def learned_scores(records: Sequence[dict[str, Any]], candidates: dict[Cell, Candidates]
                   ) -> tuple[Scores | None, list[Scores]]:
    """(mean over runs, each run's) learned H* per candidate, in the `Candidates` order, from
    the map records that hold them (`TABLE2_KEY`); (None, []) when none does."""
    each: list[Scores] = []
    for record in records:
        held = record.get(TABLE2_KEY)
        if held is None:
            continue
        each.append({cell: np.array([held[f"{cell[0]},{cell[1]}"][str(i)] for i in c.ids])
                     for cell, c in candidates.items()})
    if not each:
        return None, []
    mean = {cell: np.mean([run[cell] for run in each], axis=0) for cell in candidates}
    return mean, each


def grab_advantage(rows: np.ndarray) -> np.ndarray:
    """Value of GRAB minus the best other primitive, per row of a (n, 5) array."""
    rows = np.atleast_2d(rows)
    others = np.delete(rows, GRAB, axis=1)
    return rows[:, GRAB] - others.max(axis=1)


def grid_to_json(grid: np.ndarray) -> list[list[float | None]]:
    """NaN-free nested lists (None for NaN), so the record is strict JSON."""
    return [[None if not math.isfinite(v) else float(v) for v in row]
            for row in np.asarray(grid, dtype=float)]


def grid_from_json(rows: list[list[float | None]]) -> np.ndarray:
    return np.array([[math.nan if v is None else v for v in row] for row in rows], dtype=float)


# --------------------------------------------------------------------------- the store
def map_records(root: Path, method: str) -> list[dict[str, Any]]:
    """The finished map runs of `method`, in run order."""
    return ResultsStore(root).records(method)


def run_map_experiment(root: Path, config: dict[str, Any], executor: Executor,
                       compact: Callable[[dict[str, Any]], dict[str, Any]] | None = None
                       ) -> tuple[int, int]:
    """Run what `root` lacks; returns (runs done now, runs already there)."""
    store = ResultsStore.open_plain(root, config)
    specs = map_specs(config)
    todo = store.unfinished(specs)
    done = store.fill(todo, execute_map_run, executor, transform=compact)
    return done, len(specs) - len(todo)


def mean_map(records: list[dict[str, Any]], key: str) -> np.ndarray | None:
    """NaN-aware mean of one map over runs (a cell no run has seen stays NaN)."""
    grids = [grid_from_json(r["maps"][key]) for r in records if key in r.get("maps", {})]
    if not grids:
        return None
    stack = np.stack(grids)
    counts = np.sum(np.isfinite(stack), axis=0)
    sums = np.nansum(stack, axis=0)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(counts > 0, sums / np.maximum(counts, 1), np.nan)


# --------------------------------------------------------------------------- prior maps
@dataclass
class PriorMaps:
    """Functions of the priors over the Table 1 grid (NaN on walls)."""

    best_door_h: np.ndarray
    gold_relative_h: np.ndarray
    q_grab_adv: np.ndarray
    ha_grab_adv: np.ndarray
    choice: dict[Cell, int]
    """Table 2: the label of the argmax-H⁻ visible instance (27 on the gold's cell)."""


def prior_maps(priors: Priors, layout: Layout) -> PriorMaps:
    """Evaluate the priors at every free cell of `layout` (grid sensors, cell centres)."""
    world = GridWorld(layout, split_corners=priors.split_corners,
                      feature_layout=FeatureLayout.for_corners(priors.split_corners))
    priors.check_layout(world.feature_layout.describe(), priors.split_corners)
    rows = layout.shape[0]
    shape = layout.shape
    grids = {k: np.full(shape, np.nan) for k in ("door", "rel", "q", "ha")}
    placeholder, scale = max_distance(shape), priors.distance_scale
    for cell in layout.free_cells:
        state = encode_state(world.features(cell), placeholder, scale)
        here = cell_center(cell, rows)
        visible = world.visible_subgoals(cell)
        scored: list[tuple[float, int, str]] = []
        gold_pair = None
        for sg in visible:
            pair = instance_feature(here, cell_center(sg.cell, rows))
            if sg.kind.value == "gold":
                gold_pair = pair
            if sg.cell == cell:
                continue
            h = float(priors.h_minus(sg.kind.value, state,
                                     encode_instance(pair, scale)[None, :])[0])
            scored.append((h, sg.id, sg.kind.value))
        doors = [h for h, _, kind in scored if kind == "door"]
        others = [h for h, _, kind in scored if kind != "gold"]
        r, c = cell
        grids["door"][r, c] = max(doors) if doors else np.nan
        grids["rel"][r, c] = 1.0 / max(1.0, max(others, default=1.0))
        if not priors.gold_prior_defined(gold_pair is not None):
            continue  # Q⁻_G and H⁻_a learned in sight of the gold only: undefined here
        q = priors.q_minus("gold", state, encode_instance(gold_pair, scale)[None, :])
        grids["q"][r, c] = float(grab_advantage(q)[0])
        grids["ha"][r, c] = float(grab_advantage(priors.h_action(state)[None, :])[0])
    cands = table2_candidates(layout, split_corners=priors.split_corners)
    choice = table2_picks(prior_scores(priors, layout, cands), cands, layout.gold)
    return PriorMaps(grids["door"], grids["rel"], grids["q"], grids["ha"], choice)


# --------------------------------------------------------------------------- Table 2
TIE_TOLERANCE = 1e-9
"""Two scores closer than this are a tie: the thesis's pick then agrees with ours."""


@dataclass(frozen=True)
class Candidates:
    """What a cell of Table 2 chooses among: the instances visible from it (the one the cell
    is on excluded), with the facts every scorer needs (same order in every field)."""

    ids: tuple[int, ...]
    kinds: tuple[str, ...]
    pairs: tuple[tuple[float, float], ...]
    """f_g(s): (distance, bearing) from the cell's centre (what the agent sees)."""
    true_h: tuple[float, ...]
    """Eq. (1) with p = 2 over true shortest-path distances of the map (gold: 1)."""


def true_distances(world: GridWorld) -> dict[int, list[float]]:
    """Fewest moves from every cell index to each instance's cell over the whole map (the
    gold's counts its grab: steps until success), by BFS over every free cell's moves."""
    layout, cols = world.layout, world.layout.shape[1]
    index = lambda c: c[0] * cols + c[1]  # noqa: E731 - a one-line local helper
    edges = {(index(cell), index(world.next_cell(cell, a)))
             for cell in layout.free_cells for a in range(NUM_ACTIONS) if a != GRAB}
    out = {sg.id: reverse_bfs(edges, index(sg.cell), layout.shape) for sg in world.subgoals}
    gold = next(sg for sg in world.subgoals if sg.kind is SubgoalType.GOLD)
    out[gold.id] = [d + 1.0 for d in out[gold.id]]
    return out


def table2_candidates(layout: Layout, p: float = 2.0, *, split_corners: bool = False
                      ) -> dict[Cell, Candidates]:
    """Every free cell but the gold's: its visible instances and their true eq.-(1) H.

    D*(g,G) is the DP over all the map's instances (as the priors' training targets), with
    true distances instead of experienced ones: the ceiling the nets are trained towards.
    """
    world = GridWorld(layout, split_corners=split_corners,
                      feature_layout=FeatureLayout.for_corners(split_corners))
    rows, cols = layout.shape
    dist = true_distances(world)
    subs = world.subgoals
    gold = next(k for k, sg in enumerate(subs) if sg.kind is SubgoalType.GOLD)
    pair_d = np.array([[0.0 if a is b else dist[b.id][a.cell[0] * cols + a.cell[1]]
                        for b in subs] for a in subs])
    dstar = dict(zip((sg.id for sg in subs), dstar_powers(pair_d, gold, p), strict=True))
    gold_id = subs[gold].id
    out: dict[Cell, Candidates] = {}
    for cell in layout.free_cells:
        if cell == layout.gold:
            continue
        s = cell[0] * cols + cell[1]
        here = cell_center(cell, rows)
        seen = [sg for sg in world.visible_subgoals(cell) if sg.cell != cell]
        out[cell] = Candidates(
            ids=tuple(sg.id for sg in seen), kinds=tuple(sg.kind.value for sg in seen),
            pairs=tuple(instance_feature(here, cell_center(sg.cell, rows)) for sg in seen),
            true_h=tuple(1.0 if sg.id == gold_id else
                         h_utility(dist[sg.id][s], dstar[sg.id], dist[gold_id][s], p)
                         for sg in seen))
    return out


Scores = dict[Cell, np.ndarray]
"""A scorer's utility of each candidate of each cell (the `Candidates` order)."""


def prior_scores(priors: Priors, layout: Layout, candidates: dict[Cell, Candidates]
                 ) -> Scores:
    """The priors' H⁻ of every candidate from the cell's features (gold: 1 by eq. (1));
    `candidates` from `table2_candidates` with the priors' corner types."""
    world = GridWorld(layout, split_corners=priors.split_corners,
                      feature_layout=FeatureLayout.for_corners(priors.split_corners))
    placeholder, scale = max_distance(layout.shape), priors.distance_scale
    out: Scores = {}
    for cell, cand in candidates.items():
        state = encode_state(world.features(cell), placeholder, scale)
        out[cell] = np.array([float(priors.h_minus(kind, state,
                                                   encode_instance(pair, scale)[None, :])[0])
                              for kind, pair in zip(cand.kinds, cand.pairs, strict=True)])
    return out


def straight_line_scores(layout: Layout, candidates: dict[Cell, Candidates],
                         p: float = 2.0) -> Scores:
    """Eq. (1) with straight-line distances and the gold's exact position, walls ignored
    (one segment g → G): what geometry alone supports. It is told more than f(s) holds (the
    gold's position even out of sight) and nothing of the walls, so where it fails, this
    world's walls decide the thesis's pick."""
    rows = layout.shape[0]
    gx, gy = cell_center(layout.gold, rows)
    out: Scores = {}
    for cell, cand in candidates.items():
        sx, sy = cell_center(cell, rows)
        to_gold = math.hypot(gx - sx, gy - sy)
        row = []
        for kind, (d, theta) in zip(cand.kinds, cand.pairs, strict=True):
            if kind == SubgoalType.GOLD.value:
                row.append(1.0)
                continue
            ix, iy = sx + d * math.cos(theta), sy + d * math.sin(theta)
            row.append(to_gold ** p / (d ** p + math.hypot(gx - ix, gy - iy) ** p))
        out[cell] = np.array(row)
    return out


def oracle_scores(candidates: dict[Cell, Candidates]) -> Scores:
    """The ceiling: eq. (1)'s true H (what a perfect prior would predict)."""
    return {cell: np.array(c.true_h) for cell, c in candidates.items()}


def nearest_scores(candidates: dict[Cell, Candidates]) -> Scores:
    """The floor: the nearest visible instance (minus its straight-line distance)."""
    return {cell: -np.array([d for d, _ in c.pairs]) for cell, c in candidates.items()}


def table2_picks(scores: Scores, candidates: dict[Cell, Candidates], gold: Cell
                 ) -> dict[Cell, int]:
    """The argmax label per cell (ties: the lowest instance number); 27 on the gold."""
    out = {gold: GRAB_LABEL}
    for cell, row in scores.items():
        ids = candidates[cell].ids
        if ids:
            best = max(range(len(ids)), key=lambda k: (row[k], -ids[k]))
            out[cell] = ids[best]
    return out


@dataclass(frozen=True)
class Table2Eval:
    """One scorer against the thesis's Table 2 (cells: the thesis's free cells)."""

    picks: dict[Cell, int]
    strict: int
    """Cells where our label is the thesis's."""
    agree: int
    """`strict` plus cells where the thesis's pick ties ours in our score (≤ 1e-9)."""
    total: int
    ratio: float
    """Mean over cells of true H(our pick) ÷ max true H of the visible instances (1: no
    regret; the gold's cell, where the choice is the grab, counts 1)."""
    tied: tuple[Cell, ...]
    invisible: tuple[Cell, ...]
    """Cells whose thesis pick is not among our candidates (not visible under our occlusion,
    or the instance the cell is on): no scorer here can agree there."""

    @property
    def percent(self) -> float:
        return 100.0 * self.agree / max(self.total, 1)


def table2_eval(scores: Scores, candidates: dict[Cell, Candidates], thesis: dict[Cell, int],
                layout: Layout) -> Table2Eval:
    """Agreement (strict and tie-aware), regret ratio and the thesis picks we cannot see."""
    picks = table2_picks(scores, candidates, layout.gold)
    strict = agree = 0
    ratios: list[float] = []
    tied: list[Cell] = []
    invisible: list[Cell] = []
    for cell, label in sorted(thesis.items()):
        if cell == layout.gold:
            strict += picks.get(cell) == label
            agree += picks.get(cell) == label
            ratios.append(1.0)
            continue
        cand, row = candidates[cell], scores[cell]
        if cand.ids:
            mine = cand.ids.index(picks[cell])
            best = max(cand.true_h)
            ratios.append(cand.true_h[mine] / best if best > 0 else 1.0)
        if label not in cand.ids:
            invisible.append(cell)
            continue
        if picks.get(cell) == label:
            strict += 1
            agree += 1
        elif abs(row[cand.ids.index(label)] - row[cand.ids.index(picks[cell])]) <= TIE_TOLERANCE:
            agree += 1
            tied.append(cell)
    return Table2Eval(picks, strict, agree, len(thesis), float(np.mean(ratios)),
                      tuple(tied), tuple(invisible))


def thesis_table2(layout: Layout) -> dict[Cell, int]:
    """The thesis's Table 2 from the map file's [table2] section: label per free cell."""
    text = dict(layout.extras).get("table2")
    if text is None:
        raise ValueError(f"{layout.label}: no [table2] section in the map file")
    out: dict[Cell, int] = {}
    lines = [ln for ln in text.splitlines() if ln.strip()]
    for r, line in enumerate(lines):
        for c, token in enumerate(line.split()):
            if token != "#":
                out[(r, c)] = int(token)
    return out


@dataclass(frozen=True)
class Table2Report:
    """Table 2 measured by one code path: the priors, the eq.-(1) oracle (ceiling), the
    nearest visible instance (floor), straight-line eq. (1) (what geometry without walls
    supports) and, when the map runs hold it, TDRL's learned H* after its episodes."""

    priors: Table2Eval
    oracle: Table2Eval
    nearest: Table2Eval
    straight: Table2Eval
    thesis: dict[Cell, int]
    learned: Table2Eval | None = None
    """Argmax of the runs' mean H* (None: no map record holds one)."""
    learned_each: tuple[Table2Eval, ...] = ()
    """Each run's own H*, in run order."""
    in_world: Table2Eval | None = None
    """The priors' training run on this world itself (`in_world_priors`): what the nets can
    represent when transfer is taken out of the question."""


IN_WORLD_STARTS = 8
"""Start cells (`map_layout(0..7)`) of the in-world training: the gold stays at 15."""


def in_world_priors(cfg: TrainConfig, seed: int, starts: int = IN_WORLD_STARTS) -> Priors:
    """The prior nets trained exactly as `cfg` says, but on the Table 1 world itself (every
    task one of its starts; no validation split, no achievability runs): a capacity bound.
    Where even these nets miss the thesis's pick, no better transfer would find it."""
    layouts = [map_layout(i) for i in range(starts)]
    cfg = replace(cfg, val_every=1, achievability_tasks=0)
    return train_priors(layouts, seed=seed, cfg=cfg, variants=("unsplit",)).priors["unsplit"]


def table2_report(priors: Priors, layout: Layout,
                  learned_records: Sequence[dict[str, Any]] = (),
                  in_world: Priors | None = None) -> Table2Report:
    """Score the priors, the ceiling, the floor and straight-line eq. (1) on `layout`
    against its [table2]; TDRL's learned H* too when `learned_records` (map records of
    `execute_map_run`) hold it, and `in_world` priors (`in_world_priors`) when given."""
    thesis = thesis_table2(layout)
    cands = table2_candidates(layout, split_corners=priors.split_corners)
    priors_e, oracle, nearest, straight = (table2_eval(s, cands, thesis, layout) for s in (
        prior_scores(priors, layout, cands), oracle_scores(cands), nearest_scores(cands),
        straight_line_scores(layout, cands)))
    mean, each = learned_scores(learned_records, cands)
    own = (None if in_world is None else
           table2_eval(prior_scores(in_world, layout, cands), cands, thesis, layout))
    return Table2Report(priors_e, oracle, nearest, straight, thesis,
                        None if mean is None else table2_eval(mean, cands, thesis, layout),
                        tuple(table2_eval(run, cands, thesis, layout) for run in each), own)


def table2_agreement(ours: dict[Cell, int], thesis: dict[Cell, int]) -> tuple[int, int]:
    """(cells where both agree, cells compared: the free cells of the thesis's table)."""
    same = sum(ours.get(cell) == label for cell, label in thesis.items())
    return same, len(thesis)
