"""Learning the priors from solved tasks (thesis §3.5; docs/ALGORITHM.md).

For every training task:

1. **Learn it** on the grid backend with flat Watkins Q(λ) (the `ql` agent) until its
   greedy path is near-optimal (ratio ≤ 1.1 for 5 episodes in a row) or an episode cap.
   Flat Q(λ) stands in for TDRL here: what the priors need is the *converged* values and
   paths of a solved task, and those do not depend on which learner solved it.
2. **Record the experienced-transition graph** of that learning run (every move executed)
   and the near-optimal trajectories: the greedy rollout of the learned Q from the task's
   start, plus shortest experienced paths to the gold from `extra_starts` other cells (the
   converged policy from there) so the priors see more than one corridor per map.
3. **Targets**, for every state s on those trajectories, with distances D by BFS over the
   experienced graph (equal to the map's BFS where the learner went, which after
   convergence is nearly everywhere):
   - H⁻ (p = 2): eq. (1) for every visible instance g, with D*(g,G) by the DP over all of
     the task's instances; stored as log H. Type-level entries (empty f_g) where no
     instance of the type is visible: the H of the nearest instance of that type.
   - Q⁻: the converged Q_g of the local reward, Q_g(s,a) = 1 − 0.01·(1 + D(s',g)) with s'
     the primitive's outcome (for G: steps until the successful grab). The nets predict
     y = 1 + D(s',g); an empty f_g means the nearest instance of the type (the type-level
     search table, and instances out of sight).
   - H⁻_a: eq. (1) with the primitive's outcome as the subgoal, one step away:
     h_a = (1 + S(s')^p) / S(s)^p, S = steps until success.
4. **Fit** one net per function on all tasks so far (thesis: retrain after every task; since
   the training tasks are solved by flat Q(λ), not by the priors, retraining after each
   task and once at the end give the same final nets, so we fit once). Tasks are split
   into training and validation tasks (`val_every`) to report honest fit quality.
5. **Achievability**: run TDRL with the fitted nets on some training tasks and keep the
   histograms of its own pursuits (what the dynamic achievability models), normalised to a
   fixed mass per kind so that a new task's own pursuits soon outweigh them.

Steps 1–2 are one job per task (`learn_tasks`), steps 3–5 one job per variant
(`train_variant`); `train_priors` runs them inline or on an executor's workers, with the
same sets bit for bit, and a training whose settings differ only after step 2 can start
from another's learned tasks (`LearnedTasks`).
"""

from __future__ import annotations

import math
import time
from collections import deque
from collections.abc import Callable, Iterable, Sequence
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np

from tdrl_mj.agents.qlearning import QLambdaAgent
from tdrl_mj.agents.tdrl.achievability import Achievability
from tdrl_mj.agents.tdrl.agent import TDRLAgent
from tdrl_mj.agents.tdrl.config import TDRLConfig
from tdrl_mj.agents.tdrl.priors import (
    Net,
    Priors,
    encode_instance,
    encode_state,
    fit_net,
    fit_quality,
)
from tdrl_mj.agents.tdrl.utility import dstar_powers, h_utility
from tdrl_mj.envs.backends import StepResult, World
from tdrl_mj.experiments.executor import Executor
from tdrl_mj.experiments.runner import DEFAULT_MAX_PRIMITIVES, start_run
from tdrl_mj.world.actions import NUM_ACTIONS, Action
from tdrl_mj.world.features import FeatureLayout, instance_feature, max_distance
from tdrl_mj.world.geometry import cell_center
from tdrl_mj.world.grid import GridWorld
from tdrl_mj.world.layout import Cell, Layout
from tdrl_mj.world.subgoals import SubgoalType, subgoal_types

INF = math.inf
GOLD = SubgoalType.GOLD.value
GOLD_SAMPLES = ("in_sight", "everywhere")
"""What the gold's priors (Q⁻_G, H⁻_a) may learn from: see `TrainConfig.gold_samples`."""


@dataclass(frozen=True)
class TrainConfig:
    """How the priors are learned; stored in the manifest beside the nets."""

    hidden: int = 18
    """Hidden units per net (thesis: 1–18)."""
    epochs: int = 60
    """Passes over the training samples per net (minibatch Adam, cosine schedule)."""
    extra_starts: int = 16
    """Extra trajectory starts per task (shortest experienced paths to the gold)."""
    max_episodes: int = 200
    """Cap on flat Q(λ) episodes per training task."""
    max_primitives: int = DEFAULT_MAX_PRIMITIVES
    """Cap per learning episode."""
    near_optimal_ratio: float = 1.1
    near_optimal_window: int = 5
    val_every: int = 5
    """Every val_every-th task (by index) is a validation task: 20 % held out."""
    p: float = 2.0
    """Exponent of eq. (1) for the H⁻ targets."""
    center_weight: float = 4.0
    """Extra loss on the Q⁻ outputs minus their row mean (ranking of primitives)."""
    distance_scale: float = 24.0
    """Divisor of distances in the nets' input encoding (≈ a 17×17 map's diagonal)."""
    remembered_per_type: int = 3
    """Q⁻ samples per state and type for instances out of sight (the nearest few): the
    rows of a table whose instance the agent saw earlier but cannot see from here."""
    achievability_tasks: int = 12
    """Training tasks on which TDRL runs to collect achievability histograms."""
    achievability_episodes: int = 2
    achievability_mass: float = 20.0
    """Pseudo-pursuits per kind the saved histograms are normalised to."""
    achievability_max_primitives: int = 5_000
    gold_samples: str = "everywhere"
    """Which states teach Q⁻_G and H⁻_a, the gold's priors. ``everywhere``: every trajectory
    state, with the gold out of sight the type-level "search for the gold" entry (empty f_G),
    which knows where the gold is only as well as f(s) tells — the thesis's ∇ uses "the
    information about the partial policy towards the final goal type, which is not reliable
    when the goal is not in the perceptual range. This is done indirectly via priming the
    QGk function" (§4.3.1): a prior that exists there, unreliably. ``in_sight``: only states
    with the gold visible; out of sight there is no gold prior (Q_G rows start at 0, H⁻_a is
    0). Measured against each other by the reproduction (`repro_gold`)."""


# --------------------------------------------------------------------------- learning a task
@dataclass
class LearnedTask:
    """A solved training task: its world, what the learner experienced, its best paths."""

    layout: Layout
    edges: set[tuple[int, int]]
    trajectories: list[list[Cell]]
    episodes: int
    final_ratio: float
    primitives: int = 0
    """Primitives executed on this task: every learning episode plus the greedy rollout."""


class ExperiencedEdges:
    """An episode recorder (`runner.EpisodeRecorder`) that keeps every move executed, as
    (from, to) cell indices: the experienced-transition graph of a learning run."""

    def __init__(self, cols: int) -> None:
        self.cols = cols
        self.edges: set[tuple[int, int]] = set()
        self._cell: Cell = (0, 0)

    def begin_episode(self, world: World) -> None:
        self._cell = world.cell

    def before_primitive(self, agent: object, primitives: int, return_: float) -> None:
        pass

    def after_primitive(self, action: int, outcome: StepResult) -> bool:
        cell, cols = outcome.cell, self.cols
        if cell != self._cell:
            self.edges.add((self._cell[0] * cols + self._cell[1], cell[0] * cols + cell[1]))
            self._cell = cell
        return False

    def end_episode(self, record: object) -> None:
        pass


def learn_task(layout: Layout, rng: np.random.Generator, cfg: TrainConfig) -> LearnedTask:
    """Solve `layout` with flat Q(λ) on the grid and record the experienced graph.

    The episodes run through the one runner, rewards from `envs.reward` (−0.01 a
    primitive, 0.99 for the grab: the values this loop always used, bit for bit); `rng`
    is the agent's stream and then picks the extra starts, as before.
    """
    run = start_run(layout, "ql", rng=rng, backend="grid")
    world, agent = run.world, run.agent
    assert isinstance(world, GridWorld) and isinstance(agent, QLambdaAgent)
    cols = layout.shape[1]
    recorder = ExperiencedEdges(cols)
    streak, ratio, episode, spent = 0, INF, 0, 0
    for episode in range(1, cfg.max_episodes + 1):  # noqa: B007 - used after the loop
        record = run.episode(max_primitives=cfg.max_primitives, recorder=recorder)
        ratio, spent = record.ratio, spent + record.primitives
        streak = streak + 1 if ratio <= cfg.near_optimal_ratio else 0
        if streak >= cfg.near_optimal_window:
            break
    edges = recorder.edges
    limit = 4 * run.optimal
    path = greedy_rollout(agent, world, layout.start, limit)
    spent += min(len(path), limit)  # a grab on step k leaves k cells; no grab: `limit` steps
    trajectories = [path] if path and path[-1] == layout.gold else []
    to_gold = reverse_bfs(edges, layout.gold[0] * cols + layout.gold[1], layout.shape)
    free = [c for c in layout.free_cells if math.isfinite(to_gold[c[0] * cols + c[1]])
            and c != layout.gold]
    if free and cfg.extra_starts:
        picks = rng.choice(len(free), size=min(cfg.extra_starts, len(free)), replace=False)
        for i in sorted(int(k) for k in picks):
            trajectories.append(descend(free[i], to_gold, world, cols))
    run.close()
    return LearnedTask(layout, edges, trajectories, episode, ratio, spent)


def greedy_rollout(agent: QLambdaAgent, world: GridWorld, start: Cell, limit: int
                   ) -> list[Cell]:
    """The learned greedy path from `start` (stops at the gold's grab or after `limit`)."""
    cell = world.reset(start)
    path = [cell]
    for _ in range(limit):
        action = agent.greedy_action(cell)
        out = world.step(action)
        if out.grabbed:
            return path
        cell = out.cell
        path.append(cell)
    return path


def descend(start: Cell, to_gold: list[float], world: GridWorld, cols: int) -> list[Cell]:
    """A shortest experienced path from `start` to the gold: step to any neighbour one
    closer (first in N, E, S, W order)."""
    path, cell = [start], start
    while to_gold[cell[0] * cols + cell[1]] > 0:
        here = to_gold[cell[0] * cols + cell[1]]
        for action in (Action.NORTH, Action.EAST, Action.SOUTH, Action.WEST):
            nxt = world.next_cell(cell, action)
            if to_gold[nxt[0] * cols + nxt[1]] == here - 1:
                cell = nxt
                break
        else:  # cannot happen on a BFS field; guards an infinite loop
            break
        path.append(cell)
    return path


def reverse_bfs(edges: Iterable[tuple[int, int]], target: int, shape: tuple[int, int]
                ) -> list[float]:
    """Fewest experienced moves from every cell index to `target`."""
    incoming: dict[int, list[int]] = {}
    for u, v in edges:
        incoming.setdefault(v, []).append(u)
    dist = [INF] * (shape[0] * shape[1])
    dist[target] = 0.0
    queue = deque([target])
    while queue:
        v = queue.popleft()
        for u in incoming.get(v, ()):
            if dist[u] == INF:
                dist[u] = dist[v] + 1.0
                queue.append(u)
    return dist


# --------------------------------------------------------------------------- samples
NET_NAMES_H = "h.{}"
NET_NAMES_Q = "q.{}"


@dataclass
class Samples:
    """Training samples per net name: inputs, targets and the task index of each."""

    x: dict[str, list[np.ndarray]] = field(default_factory=dict)
    y: dict[str, list[np.ndarray]] = field(default_factory=dict)
    task: dict[str, list[int]] = field(default_factory=dict)

    def add(self, name: str, x: np.ndarray, y: np.ndarray, task: int) -> None:
        self.x.setdefault(name, []).append(np.asarray(x, dtype=np.float64))
        self.y.setdefault(name, []).append(np.atleast_1d(np.asarray(y, dtype=np.float64)))
        self.task.setdefault(name, []).append(task)

    def arrays(self, name: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        return (np.vstack(self.x[name]), np.vstack(self.y[name]),
                np.asarray(self.task[name], dtype=np.int64))

    def names(self) -> list[str]:
        return sorted(self.x)


def subgoal_kinds(split_corners: bool) -> list[str]:
    """The subgoal types other than the gold: those with an H⁻ net of their own."""
    return [t.value for t in subgoal_types(split_corners) if t is not SubgoalType.GOLD]


def task_samples(learned: LearnedTask, split_corners: bool, task_index: int,
                 samples: Samples, cfg: TrainConfig) -> None:
    """Add the H⁻, Q⁻ and H⁻_a targets of one solved task (see the module doc)."""
    layout = learned.layout
    world = GridWorld(layout, split_corners=split_corners,
                      feature_layout=FeatureLayout.for_corners(split_corners))
    rows, cols = layout.shape
    index = lambda c: c[0] * cols + c[1]  # noqa: E731 - a one-line local helper
    placeholder = max_distance(layout.shape)
    scale, p = cfg.distance_scale, cfg.p
    instances = world.subgoals
    rev = {sg.id: reverse_bfs(learned.edges, index(sg.cell), layout.shape) for sg in instances}
    gold = next(sg for sg in instances if sg.kind is SubgoalType.GOLD)
    to_gold = rev[gold.id]

    def success_steps(i: int) -> float:  # moves to the gold plus the grab
        return to_gold[i] + 1.0

    n = len(instances)
    dist = np.full((n, n), INF)
    for a, ga in enumerate(instances):
        for b, gb in enumerate(instances):
            dist[a, b] = 0.0 if a == b else (
                success_steps(index(ga.cell)) if gb is gold else rev[gb.id][index(ga.cell)])
    dstar = dict(zip((sg.id for sg in instances),
                     dstar_powers(dist, instances.index(gold), p), strict=True))
    kinds = subgoal_kinds(split_corners)
    by_kind = {k: [sg for sg in instances if sg.kind.value == k] for k in kinds}
    empty = encode_instance(None, scale)
    states = sorted({c for path in learned.trajectories for c in path})
    for cell in states:
        s = index(cell)
        if not math.isfinite(to_gold[s]):
            continue
        state_enc = encode_state(world.features(cell), placeholder, scale)
        here = cell_center(cell, rows)
        outcomes = [index(world.next_cell(cell, a)) for a in range(NUM_ACTIONS)]
        visible = [sg for sg in world.visible_subgoals(cell) if sg.cell != cell]
        pairs = {sg.id: instance_feature(here, cell_center(sg.cell, rows)) for sg in visible}
        s_G = success_steps(s)
        for kind in kinds:
            seen = [sg for sg in visible if sg.kind.value == kind]
            for sg in seen:
                d = rev[sg.id]
                h = h_utility(d[s], dstar[sg.id], s_G, p)
                x = np.concatenate([state_enc, encode_instance(pairs[sg.id], scale)])
                if h > 0.0:
                    samples.add(NET_NAMES_H.format(kind), x, math.log(h), task_index)
                y = [1.0 + d[o] for o in outcomes]
                if all(math.isfinite(v) for v in y):
                    samples.add(NET_NAMES_Q.format(kind), x, np.array(y), task_index)
            members = by_kind[kind]
            if not members:
                continue
            hidden = sorted((sg for sg in members if sg.cell != cell and sg not in seen),
                            key=lambda g: (instance_feature(here, cell_center(g.cell, rows))[0],
                                           g.id))[:cfg.remembered_per_type]
            for sg in hidden:
                y = [1.0 + rev[sg.id][o] for o in outcomes]
                if all(math.isfinite(v) for v in y):
                    pair = instance_feature(here, cell_center(sg.cell, rows))
                    x = np.concatenate([state_enc, encode_instance(pair, scale,
                                                                   in_sight=False)])
                    samples.add(NET_NAMES_Q.format(kind), x, np.array(y), task_index)
            x = np.concatenate([state_enc, empty])
            y = [1.0 + min(rev[sg.id][o] for sg in members) for o in outcomes]
            if all(math.isfinite(v) for v in y):
                samples.add(NET_NAMES_Q.format(kind), x, np.array(y), task_index)
            if not seen:
                reachable = [sg for sg in members if math.isfinite(rev[sg.id][s])
                             and sg.cell != cell]
                if reachable:
                    near = min(reachable, key=lambda g: (rev[g.id][s], g.id))
                    h = h_utility(rev[near.id][s], dstar[near.id], s_G, p)
                    if h > 0.0:
                        samples.add(NET_NAMES_H.format(kind), x, math.log(h), task_index)
        gold_pair = instance_feature(here, cell_center(gold.cell, rows))
        in_sight = world.is_visible(cell, instances.index(gold))
        after = [0.0 if (a == Action.GRAB and cell == gold.cell) else success_steps(o)
                 for a, o in enumerate(outcomes)]
        if not in_sight and cfg.gold_samples == "in_sight":
            continue  # in_sight: the gold's priors learn nothing out of its sight
        if all(math.isfinite(v) for v in after):
            y = np.array([1.0 + v if v > 0 else 1.0 for v in after])
            codes = ([encode_instance(gold_pair, scale)] if in_sight else
                     [encode_instance(None, scale),
                      encode_instance(gold_pair, scale, in_sight=False)])
            for code in codes:
                samples.add(NET_NAMES_Q.format(GOLD), np.concatenate([state_enc, code]), y,
                            task_index)
            h_a = [math.log(s_G ** p / (1.0 + v ** p)) for v in after]
            samples.add("ha", state_enc, np.array(h_a), task_index)


# --------------------------------------------------------------------------- fitting
def fit_all(samples: Samples, cfg: TrainConfig, seed: int, *,
            progress: Callable[[Iterable[str]], Iterable[str]] | None = None
            ) -> dict[str, Net]:
    """One net per sample set, trained on the training tasks, scored on both splits."""
    nets: dict[str, Net] = {}
    names = samples.names()
    for k, name in enumerate(progress(names) if progress else names):
        x, y, task = samples.arrays(name)
        val = (task % cfg.val_every) == cfg.val_every - 1 if cfg.val_every > 1 else (
            np.zeros(len(task), dtype=bool))
        if val.all():
            val = np.zeros(len(task), dtype=bool)
        center = cfg.center_weight if name.startswith("q.") else 0.0
        net = fit_net(x[~val], y[~val], hidden=cfg.hidden, seed=seed * 1000 + k,
                      epochs=cfg.epochs, center_weight=center)
        train_q, val_q = fit_quality(net, x[~val], y[~val]), fit_quality(net, x[val], y[val])
        net.fit = {"train_mse": train_q["mse"], "train_r2": train_q["r2"],
                   "val_mse": val_q["mse"], "val_r2": val_q["r2"],
                   "n_train": train_q["n"], "n_val": val_q["n"]}
        if name.startswith("q."):
            net.fit["val_rank_accuracy"] = rank_accuracy(net, x[val], y[val])
        nets[name] = net
    return nets


def heldout_fit(nets: dict[str, Net], samples: Samples) -> None:
    """Score every net on samples of families it never saw: the transfer priors exist for
    (validation tasks of the training families say how well a net fits its own kind of map,
    not whether it carries over). Adds ``heldout_mse``, ``heldout_r2`` and ``n_heldout``
    (Q⁻ nets: ``heldout_rank_accuracy``) to each net's fit; the nets are not changed."""
    known = set(samples.names())
    empty = (np.zeros((0, 1)), np.zeros((0, 1)), np.zeros(0, dtype=np.int64))
    for name, net in nets.items():
        x, y, _ = samples.arrays(name) if name in known else empty
        quality = fit_quality(net, x, y)
        net.fit.update(heldout_mse=quality["mse"], heldout_r2=quality["r2"],
                       n_heldout=quality["n"])
        if name.startswith("q."):
            net.fit["heldout_rank_accuracy"] = rank_accuracy(net, x, y)


def rank_accuracy(net: Net, x: np.ndarray, y: np.ndarray) -> float:
    """Fraction of states where the net's best primitive is one of the truly best: what
    exploration shaping relies on."""
    if len(x) == 0:
        return float("nan")
    pred = net(x)
    best = y.min(axis=1, keepdims=True)
    chosen = pred.argmin(axis=1)
    return float(np.mean(y[np.arange(len(y)), chosen] <= best[:, 0]))


def collect_achievability(priors: Priors, layouts: Sequence[Layout], cfg: TrainConfig,
                          seed: int, *, split_corners: bool,
                          progress: Callable[[Iterable[Any]], Iterable[Any]] | None = None,
                          spent: list[int] | None = None) -> Achievability:
    """Run TDRL with `priors` on `layouts` and return the histograms of its pursuits;
    the primitives its episodes executed are appended to `spent` when given."""
    method = "tdrl_split_corners" if split_corners else "tdrl"
    priors.achievability = Achievability()
    items = list(enumerate(layouts))
    for i, layout in progress(items) if progress else items:
        agent = TDRLAgent(TDRLConfig(split_corners=split_corners), priors=priors)
        run = start_run(layout, method, rng=np.random.default_rng([seed, i]), agent=agent)
        records = run.episodes(cfg.achievability_episodes,
                               max_primitives=cfg.achievability_max_primitives)
        run.close()
        if spent is not None:
            spent.append(sum(r.primitives for r in records))
        priors.achievability = agent.achievability.copy()
    return priors.achievability.normalized(cfg.achievability_mass)


# --------------------------------------------------------------------------- pipeline
LEARNING_FIELDS = ("max_episodes", "max_primitives", "near_optimal_ratio",
                   "near_optimal_window", "extra_starts")
"""The `TrainConfig` fields `learn_task` reads: two trainings that agree on these (and on
tasks and seed) learn the same tasks, whatever they do with them afterwards."""


def learning_settings(cfg: TrainConfig) -> tuple[Any, ...]:
    """The values of `LEARNING_FIELDS` in `cfg`."""
    return tuple(getattr(cfg, name) for name in LEARNING_FIELDS)


@dataclass(frozen=True)
class LearnedTasks:
    """Steps 1–2 of the pipeline for a whole training: the solved training tasks and the
    solved held-out tasks, with what decided them. A prior set that differs from another
    only in how samples become nets (`TrainConfig.gold_samples`, the variants) can start
    from the other's `LearnedTasks` instead of learning every task again (`train_priors`'
    `learned`); `serves` says whether it may."""

    tasks: list[LearnedTask]
    heldout: list[LearnedTask]
    seed: int
    learning: tuple[Any, ...]
    """`learning_settings` of the config they were learned with."""

    def serves(self, layouts: Sequence[Layout], heldout: Sequence[Layout], seed: int,
               cfg: TrainConfig) -> bool:
        return (self.seed == seed and self.learning == learning_settings(cfg)
                and [t.layout for t in self.tasks] == list(layouts)
                and [t.layout for t in self.heldout] == list(heldout))


def _learn_job(job: tuple[int, Layout, tuple[int, ...], TrainConfig]) -> LearnedTask:
    """One task of `learn_tasks` (a top-level function: an executor pickles it)."""
    _, layout, key, cfg = job
    return learn_task(layout, np.random.default_rng(list(key)), cfg)


def learn_tasks(layouts: Sequence[Layout], heldout: Sequence[Layout], *, seed: int,
                cfg: TrainConfig, executor: Executor | None = None,
                progress: Callable[..., Any] | None = None) -> LearnedTasks:
    """Learn every training task (stream [seed, i]) and held-out task (stream [seed, i, 1]),
    on `executor`'s workers or inline: each task is a pure function of its layout, stream
    and config, so the result is the same either way, bit for bit."""
    jobs = [(i, layout, (seed, i), cfg) for i, layout in enumerate(layouts)]
    jobs += [(len(jobs) + i, layout, (seed, i, 1), cfg) for i, layout in enumerate(heldout)]
    done = (executor.imap(_learn_job, jobs) if executor is not None
            else ((job, _learn_job(job)) for job in jobs))
    bar = progress or (lambda it, **_: it)
    solved = {job[0]: task for job, task in bar(done, total=len(jobs), desc="learn tasks",
                                                  unit="task")}
    ordered = [solved[i] for i in range(len(jobs))]
    return LearnedTasks(ordered[:len(layouts)], ordered[len(layouts):], seed,
                        learning_settings(cfg))


@dataclass(frozen=True)
class VariantJob:
    """Steps 3–5 for one variant: everything `train_variant` needs, picklable."""

    variant: str
    learned: LearnedTasks
    cfg: TrainConfig
    meta: dict[str, Any]


def expected_nets(split_corners: bool) -> list[str]:
    """The nets a prior set needs: H⁻ and Q⁻ per subgoal type (the gold has Q⁻ only, its
    H is 1 by eq. 1) and H⁻_a. The agent asks for each of them."""
    kinds = subgoal_kinds(split_corners)
    return [*(NET_NAMES_H.format(k) for k in kinds), *(NET_NAMES_Q.format(k) for k in kinds),
            NET_NAMES_Q.format(SubgoalType.GOLD.value), "ha"]


def train_variant(job: VariantJob, progress: Callable[..., Any] | None = None
                  ) -> tuple[Priors, int]:
    """One variant's prior set from the learned tasks: samples, nets, held-out scores,
    achievability. Returns the set and the primitives its achievability runs executed."""
    import torch

    bar = progress or (lambda it, **_: it)
    variant, learned, cfg, seed = job.variant, job.learned.tasks, job.cfg, job.learned.seed
    split = variant == "split"
    samples = Samples()
    for i, task in enumerate(learned):
        task_samples(task, split, i, samples, cfg)
    nets = fit_all(samples, cfg, seed,
                   progress=lambda names: bar(names, desc=f"fit {variant}", unit="net"))
    missing = [name for name in expected_nets(split) if name not in nets]
    if missing:
        raise ValueError(f"the {len(learned)} training tasks gave no samples for the "
                         f"{variant} prior net(s) {', '.join(missing)} (no such subgoal was "
                         "ever visible on their trajectories); train on more tasks")
    if job.learned.heldout:
        held_samples = Samples()
        for i, task in enumerate(job.learned.heldout):
            task_samples(task, split, i, held_samples, cfg)
        heldout_fit(nets, held_samples)
    priors = Priors(feature_layout=FeatureLayout.for_corners(split).describe(),
                    types=tuple(t.value for t in subgoal_types(split)), split_corners=split,
                    nets=nets, achievability=Achievability(),
                    distance_scale=cfg.distance_scale, p_prior=cfg.p,
                    gold_samples=cfg.gold_samples,
                    meta={**job.meta, "train_config": asdict(cfg), "tasks": len(learned),
                          "seed": seed, "torch_version": torch.__version__,
                          "samples": {n: len(samples.task[n]) for n in samples.names()},
                          "mean_learn_episodes": float(np.mean([t.episodes
                                                                for t in learned]))})
    k = min(cfg.achievability_tasks, len(learned))
    spent: list[int] = []
    priors.achievability = collect_achievability(
        priors, [t.layout for t in learned[:k]], cfg, seed, split_corners=split,
        progress=lambda items: bar(items, desc=f"achievability {variant}", unit="task"),
        spent=spent)
    return priors, sum(spent)


@dataclass
class TrainResult:
    priors: dict[str, Priors]
    seconds: float
    tasks: LearnedTasks
    """The learned training and held-out tasks, for a training that may share them."""

    @property
    def learned(self) -> list[LearnedTask]:
        """The solved training tasks."""
        return self.tasks.tasks


def train_priors(layouts: Sequence[Layout], *, seed: int, cfg: TrainConfig | None = None,
                 variants: Sequence[str] = ("unsplit", "split"),
                 meta: dict[str, Any] | None = None,
                 progress: Callable[..., Any] | None = None,
                 heldout: Sequence[Layout] = (), executor: Executor | None = None,
                 learned: LearnedTasks | None = None) -> TrainResult:
    """The whole pipeline over `layouts` (training tasks, start and gold placed).

    `heldout`: tasks of families kept out of training, learned and sampled the same way
    only to score the finished nets on them (`heldout_fit`); they change neither the nets,
    nor the achievability, nor the primitive budget (`meta['primitives']`).

    `executor`: where the tasks are learned and the variants trained (one job per task,
    then one per variant; a single variant is trained in place, with a progress bar per
    net, as everything is when `executor` is None). The
    prior sets are bitwise the same either way (every job is a pure function of its
    inputs, and the nets train single-threaded). `learned`: the tasks another training
    with the same tasks, seed and `LEARNING_FIELDS` learned (`TrainResult.tasks`),
    instead of learning them again; `ValueError` if they are not those.
    """
    cfg = cfg or TrainConfig()
    if cfg.gold_samples not in GOLD_SAMPLES:
        raise ValueError(f"gold_samples must be one of {', '.join(GOLD_SAMPLES)}, "
                         f"got {cfg.gold_samples!r}")
    if learned is not None and not learned.serves(layouts, heldout, seed, cfg):
        raise ValueError("the learned tasks given were learned for other tasks, seed or "
                         f"learning settings ({', '.join(LEARNING_FIELDS)})")
    began = time.perf_counter()
    if learned is None:
        learned = learn_tasks(layouts, heldout, seed=seed, cfg=cfg, executor=executor,
                              progress=progress)
    jobs = [VariantJob(variant, learned, cfg, dict(meta or {})) for variant in variants]
    if executor is None or len(jobs) == 1:
        trained = [train_variant(job, progress) for job in jobs]
    else:
        bar = progress or (lambda it, **_: it)
        finished = {job.variant: result for job, result in
                    bar(executor.imap(train_variant, jobs), total=len(jobs),
                        desc="fit and achievability", unit="variant")}
        trained = [finished[job.variant] for job in jobs]
    out = {job.variant: priors for job, (priors, _) in zip(jobs, trained, strict=True)}
    count = primitive_count(learned.tasks, {job.variant: spent for job, (_, spent)
                                            in zip(jobs, trained, strict=True)})
    for priors in out.values():
        priors.meta["primitives"] = count["primitives"]
        priors.meta["primitives_detail"] = count
        if learned.heldout:   # spent on scoring only: not part of the budget above
            priors.meta["heldout_tasks"] = len(learned.heldout)
            priors.meta["heldout_primitives"] = sum(t.primitives for t in learned.heldout)
    return TrainResult(out, time.perf_counter() - began, learned)


def primitive_count(learned: Sequence[LearnedTask], achievability: dict[str, int]
                    ) -> dict[str, Any]:
    """What a prior training executed, in primitives: the flat Q(λ) learning of every task
    (with its greedy rollout) and TDRL's achievability episodes of each variant trained.
    The total is the budget a baseline pretrained on the same tasks may spend (`sb3_dqn`)."""
    learning = sum(t.primitives for t in learned)
    return {"primitives": learning + sum(achievability.values()), "learning": learning,
            "achievability": dict(achievability)}


FIT_COLUMNS = (("net", None), ("n train", "n_train"), ("n val", "n_val"),
               ("n held-out", "n_heldout"), ("train MSE", "train_mse"), ("val MSE", "val_mse"),
               ("held-out MSE", "heldout_mse"), ("train R²", "train_r2"), ("val R²", "val_r2"),
               ("held-out R²", "heldout_r2"), ("val rank acc", "val_rank_accuracy"),
               ("held-out rank acc", "heldout_rank_accuracy"))
"""The fit table's columns and the `Net.fit` keys behind them: val = validation tasks of
the training families, held-out = tasks of families never trained on."""


def _fit_cell(key: str, value: Any) -> str:
    if value is None:
        return ""
    if key.startswith("n_"):
        return str(value)
    return f"{value:.4g}" if key.endswith("mse") else f"{value:.3f}"


def fit_rows(priors: Priors, labels: Sequence[str] | None = None) -> list[tuple[str, ...]]:
    """One row per net under `FIT_COLUMNS`, or those of them named in `labels` (columns no
    net has are left out)."""
    wanted = [(label, k) for label, k in FIT_COLUMNS[1:] if labels is None or label in labels]
    keys = [k for _, k in wanted if any(k in net.fit for net in priors.nets.values())]
    head = ("net", *(label for label, k in wanted if k in keys))
    return [head, *((name, *(_fit_cell(k, net.fit.get(k)) for k in keys))
                    for name, net in sorted(priors.nets.items()))]


def format_fit(priors: Priors) -> str:
    """The fit-quality table printed by `train-priors`."""
    rows = fit_rows(priors)
    head = rows[0]
    widths = [max(len(r[i]) for r in rows) for i in range(len(head))]
    return "\n".join("  ".join(c.ljust(w) for c, w in zip(r, widths, strict=True)).rstrip()
                     for r in rows)
