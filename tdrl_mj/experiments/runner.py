"""The one way an agent meets a world: build both, start the agent, run episodes, close.

`start_run` builds the world of a layout for a method (its `split_corners`), makes the agent
(or takes one) and calls `begin_task` with the run's own Generator: every caller that runs
an agent — the sweep's `run_task`, the value-map runs, the prior training's learning and
achievability runs, the video job, the benches — goes through it. `AgentRun.episode` is one
episode (`run_episode`, the hot loop: one primitive per iteration, nothing looked up by name
inside it), with optional hooks: a recorder that watches it (videos, the training's
experienced-transition graph) and, in `AgentRun.episodes`, a per-episode callback. A new
episode is `world.reset(start)`, which on the physics backend is a cheap state write, not a
model rebuild. A `RunRecord` is therefore a pure function of (task, method,
hyperparameters, episodes, backend, seed, max_primitives); only its wall times vary, and
`strip_timing` removes them for comparisons.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import MISSING, asdict, dataclass, field, fields, is_dataclass
from typing import Any, NamedTuple, Protocol

import numpy as np

from tdrl_mj.agents.base import Agent, Observation, TaskInfo
from tdrl_mj.agents.registry import make_agent, method_spec
from tdrl_mj.envs.backends import StepResult, World, make_world
from tdrl_mj.envs.reward import reward
from tdrl_mj.experiments.tasks import Task
from tdrl_mj.world.actions import NUM_ACTIONS
from tdrl_mj.world.features import instance_feature
from tdrl_mj.world.generate import DEFAULT_SIZE
from tdrl_mj.world.geometry import cell_center
from tdrl_mj.world.grid import GridWorld
from tdrl_mj.world.layout import Cell, Layout
from tdrl_mj.world.paths import optimal_primitives
from tdrl_mj.world.subgoals import subgoal_types

DEFAULT_MAX_PRIMITIVES = 20_000
"""Per-episode cap of runs, prior training and videos alike. A flat learner's first episode
on a 17×17 map takes up to ~160× the optimum (thesis Figure 16), i.e. a few thousand
primitives; the cap only stops a broken agent."""
TIMING_FIELDS = frozenset({"wall_time"})
"""Record fields that measure time and so differ between identical runs."""


@dataclass
class EpisodeRecord:
    """One episode: its cost relative to the shortest path (BFS + grab) and the agent's log."""

    primitives: int
    success: bool
    """The gold was grabbed before the `max_primitives` cap."""
    return_: float
    optimal: int
    ratio: float
    """primitives / optimal (relative path length, thesis Figures 14-16)."""
    wall_time: float
    log: dict[str, Any] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        return {"primitives": self.primitives, "success": self.success, "return": self.return_,
                "optimal": self.optimal, "ratio": self.ratio, "wall_time": self.wall_time,
                "log": _jsonable(self.log)}

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> EpisodeRecord:
        return cls(primitives=data["primitives"], success=data["success"],
                   return_=data["return"], optimal=data["optimal"], ratio=data["ratio"],
                   wall_time=data["wall_time"], log=dict(data.get("log", {})))


@dataclass
class RunRecord:
    """One run of one method on one task: every episode, and what is needed to redo it."""

    method: str
    task: Task
    agent_seed: int
    backend: str
    max_primitives: int
    optimal: int
    episodes: list[EpisodeRecord]
    agent_config: dict[str, Any]
    wall_time: float
    run_index: int | None = None
    provenance: dict[str, str] = field(default_factory=dict)
    """What besides its config decided the run (`agent_provenance`: the prior set's or the
    pretrained model's fingerprint); stored only when there is any."""

    @property
    def task_id(self) -> str:
        return self.task.id

    def to_dict(self) -> dict[str, Any]:
        return {"method": self.method, "task_id": self.task.id, "task": self.task.to_dict(),
                "run_index": self.run_index, "agent_seed": self.agent_seed,
                "backend": self.backend, "max_primitives": self.max_primitives,
                "optimal": self.optimal, "agent_config": _jsonable(self.agent_config),
                **({"provenance": dict(self.provenance)} if self.provenance else {}),
                "wall_time": self.wall_time,
                "episodes": [e.to_dict() for e in self.episodes]}

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> RunRecord:
        return cls(method=data["method"], task=Task.from_dict(data["task"]),
                   agent_seed=data["agent_seed"], backend=data["backend"],
                   max_primitives=data["max_primitives"], optimal=data["optimal"],
                   episodes=[EpisodeRecord.from_dict(e) for e in data["episodes"]],
                   agent_config=dict(data["agent_config"]), wall_time=data["wall_time"],
                   run_index=data.get("run_index"),
                   provenance=dict(data.get("provenance", {})))


def strip_timing(record: dict[str, Any]) -> dict[str, Any]:
    """A record dict without its wall-time fields (at every level), for equality checks."""
    out: dict[str, Any] = {}
    for key, value in record.items():
        if key in TIMING_FIELDS:
            continue
        if isinstance(value, dict):
            value = strip_timing(value)
        elif isinstance(value, list):
            value = [strip_timing(v) if isinstance(v, dict) else v for v in value]
        out[key] = value
    return out


def _jsonable(value: Any) -> Any:
    """Plain JSON types for a log value (numpy scalars and arrays become Python ones)."""
    if isinstance(value, dict):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_jsonable(v) for v in value]
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, np.generic):
        return value.item()
    if is_dataclass(value) and not isinstance(value, type):
        return _jsonable(asdict(value))
    return value


# --------------------------------------------------------------------------- observations
def task_info(world: World) -> TaskInfo:
    """What an agent may know about `world` before acting (sizes and vocabularies only)."""
    split = world.split_corners
    return TaskInfo(shape=world.layout.shape, num_actions=NUM_ACTIONS,
                    feature_layout=world.feature_layout.describe(),
                    subgoal_types=tuple(t.value for t in subgoal_types(split)),
                    split_corners=split)


def observer(world: World, agent: Agent, *, per_cell: bool | None = None,
             skip_known: bool | None = None) -> Callable[[Cell], Observation]:
    """The function that turns the current cell into the agent's `Observation`.

    Flat agents get the cell alone; feature agents also get f(s), the visible instances and
    their (distance, bearing) from the cell's centre (the grid convention both backends use).

    On the physics (`per_cell` False: rays from the base's actual pose) an agent with a
    ``knows_cell(cell)`` that is True there gets the cell alone too (`skip_known`; default:
    on the physics when `per_cell` is not given, without sensor noise, whose draws would
    shift; `per_cell=False` alone is the full reference): TDRL reads f(s) only the first time it
    stands on a cell and keeps that view, so sensing again would be wasted — the rays and
    the feature vector are a fifth of a TDRL primitive's cost in MuJoCo. The world senses
    lazily and sensing writes derived quantities only, so the physics and the run are
    bitwise those of the full observation (tests/test_sweep.py compares them).
    """
    if not agent.needs_features:
        return Observation
    rows = world.layout.shape[0]
    centres = {s.id: cell_center(s.cell, rows) for s in world.subgoals}

    def observe(cell: Cell) -> Observation:
        visible = world.visible_subgoals()
        here = cell_center(cell, rows)
        return Observation(cell, world.features(), visible,
                           tuple(instance_feature(here, centres[s.id]) for s in visible))

    if skip_known is None:  # the default path on the physics, noise-free
        skip_known = (per_cell is None and not isinstance(world, GridWorld)
                      and getattr(world, "sensor_noise_std", 0.0) == 0.0)
    if per_cell is None:
        per_cell = isinstance(world, GridWorld)  # physics: rays from the base's actual pose
    if not per_cell:
        knows = getattr(agent, "knows_cell", None)
        if knows is None or not skip_known:
            return observe

        def observe_unknown(cell: Cell) -> Observation:
            return Observation(cell) if knows(cell) else observe(cell)

        return observe_unknown
    # The grid senses from the cell's centre, so an observation is a function of the cell
    # (for the task this observer serves, as `centres` already assumes): built once per cell
    # (`per_cell=False` builds every one afresh: the reference, tested equal).
    seen: dict[Cell, Observation] = {}

    def observe_cached(cell: Cell) -> Observation:
        obs = seen.get(cell)
        if obs is None:
            obs = seen[cell] = observe(cell)
        return obs

    return observe_cached


# --------------------------------------------------------------------------- recording
class EpisodeRecorder(Protocol):
    """Watches one episode for a video (`tdrl_mj.render.recorder`). It reads the world and
    the agent and never changes them, so a recorded episode is the unrecorded one."""

    def begin_episode(self, world: World) -> None:
        """The world has just been reset to the episode's start."""

    def before_primitive(self, agent: Agent, primitives: int, return_: float) -> None:
        """The agent has chosen; `primitives` are done so far, earning `return_`."""

    def after_primitive(self, action: int, outcome: StepResult) -> bool:
        """The primitive is done; True asks to end the episode here (a video's time cap)."""
        ...

    def end_episode(self, record: EpisodeRecord) -> None:
        """The episode is over (also called when the recorder ended it)."""


RecorderFactory = Callable[[int], "EpisodeRecorder | None"]
"""Episode index (0-based, within the run) → its recorder, or None to leave it unfilmed.
A factory with a ``close()`` has it called once the run's record is made."""


# --------------------------------------------------------------------------- episodes
def run_episode(world: World, agent: Agent, *, max_primitives: int, optimal: int | None = None,
                start: Cell | None = None,
                observe_fn: Callable[[Cell], Observation] | None = None,
                recorder: EpisodeRecorder | None = None) -> EpisodeRecord:
    """One episode from `start` (the layout's start by default) until the grab or the cap.

    `optimal` (BFS moves + grab) is computed when not given; `run_task` passes it once per
    run, since it does not change between episodes. A `recorder` films the episode; it can
    end it early (only the `video` command asks that), otherwise nothing changes.
    """
    if max_primitives <= 0:
        raise ValueError(f"max_primitives must be positive, got {max_primitives}")
    start = world.layout.start if start is None else start
    if optimal is None:
        optimal = optimal_primitives(world.layout, start)
    make_obs = observe_fn or observer(world, agent)
    act, learn, step = agent.act, agent.observe, world.step
    step_reward, gold_reward = reward(False), reward(True)
    began = time.perf_counter()
    obs = make_obs(world.reset(start))
    if recorder is not None:
        recorder.begin_episode(world)
    agent.begin_episode(obs)
    total, steps, success = 0.0, 0, False
    while steps < max_primitives:
        action = act(obs)
        if recorder is not None:
            recorder.before_primitive(agent, steps, total)
        outcome = step(action)
        steps += 1
        grabbed = outcome.grabbed
        r = gold_reward if grabbed else step_reward
        total += r
        obs = make_obs(outcome.cell)
        learn(action, r, obs, grabbed)
        stop = recorder is not None and recorder.after_primitive(action, outcome)
        if grabbed:
            success = True
            break
        if stop:
            break
    log = agent.end_episode()
    record = EpisodeRecord(primitives=steps, success=success, return_=total, optimal=optimal,
                           ratio=steps / optimal, wall_time=time.perf_counter() - began,
                           log=log)
    if recorder is not None:
        recorder.end_episode(record)
    return record


@dataclass
class AgentRun:
    """One agent started on one world (`start_run`): what the episodes of a run share."""

    world: World
    agent: Agent
    optimal: int
    """BFS moves + the grab from the layout's start (the same for every episode)."""
    split_corners: bool
    """The method's world option, for a second world of the same run (`world_for`)."""
    _observers: dict[int, Callable[[Cell], Observation]] = field(default_factory=dict,
                                                                  repr=False)

    def world_for(self, backend: str, **backend_options: Any) -> World:
        """Another world of the same layout for this run's agent (a video trains on the
        grid and films the physics: agents see the same observations on both)."""
        return make_world(self.world.layout, backend, split_corners=self.split_corners,
                          **backend_options)

    def episode(self, *, max_primitives: int, recorder: EpisodeRecorder | None = None,
                world: World | None = None) -> EpisodeRecord:
        """One episode on this run's world (or on `world`, another of the same layout)."""
        world = self.world if world is None else world
        observe = self._observers.get(id(world))
        if observe is None:
            observe = self._observers[id(world)] = observer(world, self.agent)
        return run_episode(world, self.agent, max_primitives=max_primitives,
                           optimal=self.optimal, observe_fn=observe, recorder=recorder)

    def episodes(self, count: int, *, max_primitives: int,
                 recorders: RecorderFactory | None = None,
                 on_episode: Callable[[EpisodeRecord], None] | None = None
                 ) -> list[EpisodeRecord]:
        """`count` episodes; `recorders(k)` may film episode k, `on_episode` sees each."""
        records = []
        for k in range(count):
            record = self.episode(max_primitives=max_primitives,
                                  recorder=recorders(k) if recorders is not None else None)
            records.append(record)
            if on_episode is not None:
                on_episode(record)
        return records

    def agent_config(self, agent_kwargs: dict[str, Any]) -> dict[str, Any]:
        """The agent's full configuration when it has a dataclass one, else its options."""
        return agent_config(self.agent, agent_kwargs)

    def close(self) -> None:
        """Release the world's resources."""
        self.world.close()


def agent_config(agent: Agent, agent_kwargs: dict[str, Any]) -> dict[str, Any]:
    """What a record stores as its ``agent_config``: the agent's full configuration when it
    has a dataclass one (every default spelled out), else the options it was made with."""
    config = getattr(agent, "config", None)
    return asdict(config) if is_dataclass(config) else dict(agent_kwargs)


def agent_provenance(agent: Agent) -> dict[str, str]:
    """What a record stores as its ``provenance``: the agent's `provenance()` when it has
    one (TDRL: its prior set's fingerprint; sb3: its model's), else nothing."""
    provenance = getattr(agent, "provenance", None)
    return dict(provenance()) if callable(provenance) else {}


class ExpectedRun(NamedTuple):
    """What a run of a method would store now (`expected_run`), in stored form."""

    config: dict[str, Any]
    """Its ``agent_config``."""
    provenance: dict[str, str]
    """Its ``provenance``."""
    before: dict[str, Any]
    """What a record lacking a later-added field ran with (`fields_before`)."""


def expected_run(method: str, agent_kwargs: dict[str, Any]) -> ExpectedRun:
    """What a run of `method` with `agent_kwargs` would store now, without running it:
    building an agent is cheap, and its provenance loads the prior set or model once per
    process. A resumed sweep compares it with its records' (`ResultsStore.unfinished`), so
    neither a changed default nor a retrained prior set is mixed with runs made before."""
    agent = make_agent(method, **agent_kwargs)
    return ExpectedRun(_jsonable(agent_config(agent, agent_kwargs)), agent_provenance(agent),
                       _jsonable(fields_before(type(getattr(agent, "config", None)))))


def fields_before(config_type: type) -> dict[str, Any]:
    """What a record made before a field of the dataclass `config_type` existed ran with,
    field by field (nested configs as dicts): the field's default — a field is added with
    the default that keeps the behaviour of before — unless the class's ``BEFORE_FIELDS``
    says otherwise, for a field whose default changed it. So a record lacking a field
    matches a run that leaves it at its default, and not one of a method that sets it
    (a departure added to `tdrl_plus`): that record is of another configuration. Not a
    dataclass: nothing is known."""
    if not is_dataclass(config_type):
        return {}
    out: dict[str, Any] = {}
    for f in fields(config_type):
        if f.default is not MISSING:
            out[f.name] = f.default
        elif f.default_factory is not MISSING:
            value = f.default_factory()
            out[f.name] = asdict(value) if is_dataclass(value) else value
    out.update(getattr(config_type, "BEFORE_FIELDS", {}))
    return out


def start_run(layout: Layout, method: str, *, rng: np.random.Generator | int,
              backend: str = "grid", agent_kwargs: dict[str, Any] | None = None,
              backend_options: dict[str, Any] | None = None,
              agent: Agent | None = None) -> AgentRun:
    """Build `method`'s world for `layout`, make its agent and start it on the task.

    `rng` is the run's Generator (or the seed of a fresh one); `agent` replaces the method's
    factory when the caller holds a ready agent (the prior training's TDRL, whose priors
    are not on disk yet); the world is still the method's.
    """
    spec = method_spec(method)
    world = make_world(layout, backend, split_corners=spec.split_corners,
                       **(backend_options or {}))
    if agent is None:
        agent = make_agent(method, **(agent_kwargs or {}))
    generator = rng if isinstance(rng, np.random.Generator) else np.random.default_rng(rng)
    agent.begin_task(task_info(world), generator)
    return AgentRun(world, agent, optimal_primitives(layout), spec.split_corners)


def run_task(task: Task, method: str, *, episodes: int, backend: str = "grid", seed: int,
             max_primitives: int = DEFAULT_MAX_PRIMITIVES,
             agent_kwargs: dict[str, Any] | None = None, size: int = DEFAULT_SIZE,
             run_index: int | None = None, backend_options: dict[str, Any] | None = None,
             on_episode: Callable[[EpisodeRecord], None] | None = None,
             recorders: RecorderFactory | None = None) -> RunRecord:
    """`episodes` episodes of a fresh `method` agent on `task`; the agent's RNG is seeded
    with `seed` (paired across methods by `make_tasks`). `recorders(k)` may film episode k
    (`--video-every`); the record is the same with or without them."""
    if episodes <= 0:
        raise ValueError(f"episodes must be positive, got {episodes}")
    began = time.perf_counter()
    run = start_run(task.layout(size=size), method, rng=seed, backend=backend,
                    agent_kwargs=agent_kwargs, backend_options=backend_options)
    provenance = agent_provenance(run.agent)  # what it starts from, before it learns
    records = run.episodes(episodes, max_primitives=max_primitives, recorders=recorders,
                           on_episode=on_episode)
    agent_config = run.agent_config(agent_kwargs or {})
    run.close()
    record = RunRecord(method=method, task=task, agent_seed=int(seed), backend=backend,
                       max_primitives=max_primitives, optimal=run.optimal, episodes=records,
                       agent_config=agent_config, wall_time=time.perf_counter() - began,
                       run_index=run_index, provenance=provenance)
    _close(recorders)  # videos are rendered now, outside the run's own timing
    return record


def _close(recorders: RecorderFactory | None) -> None:
    """Finish a recorder factory that has a ``close()`` (it renders its videos then)."""
    close = getattr(recorders, "close", None)
    if callable(close):
        close()
