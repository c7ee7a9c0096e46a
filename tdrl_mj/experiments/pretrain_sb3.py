"""Pretraining the `sb3_dqn` baseline on the training families, with TDRL's prior budget.

TDRL's priors are learned from solved training tasks (`training.train_priors`), spending a
known number of primitives (`Priors.meta["primitives"]`: flat Q(λ) learning of every task
plus TDRL's achievability episodes). The baseline gets the *same* tasks and the *same*
number of primitives: one SB3 DQN (`agents.sb3.model.DQNLearner`: one Q-network, one replay
buffer) learns on all of them, one episode per task in turn (round robin, so no task is
forgotten while the others are learned), on the grid backend through the one runner, with
ε falling linearly from `epsilon_start` to `epsilon_end` over `exploration_fraction` of the
budget. The budget is spent exactly: the last episode is cut at what remains.

Determinism: one Generator (`seed`) drives ε-greedy and replay sampling, the network is
initialised from `torch.manual_seed(seed)` inside `fork_rng`, torch runs on one thread with
`use_deterministic_algorithms(True)` (both restored afterwards): two pretrainings with the
same spec give bitwise-equal weights (`tests/test_sb3.py`).

Cache (`prepare_pretrained`): a model directory's manifest holds the spec and its hash; a
directory with the same spec is reused, one with another spec is refused (one line), an
empty or absent one is trained into.
"""

from __future__ import annotations

import contextlib
import time
from collections.abc import Callable, Iterator, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from tdrl_mj.agents.sb3.agent import SB3DQNAgent
from tdrl_mj.agents.sb3.config import DQNConfig
from tdrl_mj.agents.sb3.model import (
    ENCODING,
    DQNLearner,
    PretrainedError,
    PretrainedModel,
    observation_size,
    read_manifest,
    require_sb3,
    spec_hash,
)
from tdrl_mj.experiments.runner import start_run, task_info
from tdrl_mj.experiments.store import atomic_directory
from tdrl_mj.experiments.tasks import TRAIN_FAMILIES, make_tasks
from tdrl_mj.world.actions import NUM_ACTIONS
from tdrl_mj.world.features import FeatureLayout
from tdrl_mj.world.generate import DEFAULT_SIZE
from tdrl_mj.world.layout import Layout

METHOD = "sb3_dqn"


def _pretrain_dqn() -> DQNConfig:
    return DQNConfig(learning_rate=1e-3, batch_size=64, train_freq=16, learning_starts=1_000,
                     target_update_interval=2_000, buffer_size=200_000, epsilon0=1.0,
                     epsilon_decay=1.0, epsilon_min=0.05)


@dataclass(frozen=True)
class PretrainConfig:
    """How the baseline is pretrained; stored (with the tasks and budget) as the spec."""

    dqn: DQNConfig = field(default_factory=_pretrain_dqn)
    """SB3 DQN's settings during pretraining (its ε fields are unused: see below)."""
    net_arch: tuple[int, ...] = (64, 64)
    """Hidden layers of the Q-network (SB3's MlpPolicy default)."""
    epsilon_start: float = 1.0
    epsilon_end: float = 0.05
    exploration_fraction: float = 0.3
    """ε falls linearly from start to end over this fraction of the budget (SB3's
    schedule, per episode here), then stays at `epsilon_end`."""
    episode_cap: int = 1_000
    """Primitives per pretraining episode: a long first episode of one map would otherwise
    eat the budget of the others."""
    distance_scale: float = 24.0
    """Divisor of f(s) distances (TDRL's priors' value)."""

    def epsilon(self, spent: int, budget: int) -> float:
        """ε after `spent` of `budget` primitives."""
        span = max(1.0, self.exploration_fraction * budget)
        frac = min(1.0, spent / span)
        return self.epsilon_start + frac * (self.epsilon_end - self.epsilon_start)

    def to_dict(self) -> dict[str, Any]:
        data = asdict(self)
        data["net_arch"] = list(self.net_arch)
        return data


@dataclass
class PretrainResult:
    model: PretrainedModel
    seconds: float
    episodes: int


@contextlib.contextmanager
def deterministic_torch() -> Iterator[Any]:
    """One thread and deterministic algorithms for the block; both restored after."""
    torch, _ = require_sb3()
    threads = torch.get_num_threads()
    deterministic = torch.are_deterministic_algorithms_enabled()
    torch.set_num_threads(1)
    torch.use_deterministic_algorithms(True)
    try:
        yield torch
    finally:
        torch.use_deterministic_algorithms(deterministic)
        torch.set_num_threads(threads)


def pretrain_spec(*, tasks: int, seed: int, budget: int, size: int = DEFAULT_SIZE,
                  families: Sequence[str] = TRAIN_FAMILIES,
                  cfg: PretrainConfig | None = None) -> dict[str, Any]:
    """Everything that decides a pretrained model (its cache key)."""
    if budget <= 0:
        raise ValueError(f"the pretraining budget must be positive, got {budget} primitives")
    return {"families": list(families), "tasks": int(tasks), "seed": int(seed),
            "size": int(size), "budget_primitives": int(budget),
            "config": (cfg or PretrainConfig()).to_dict(), "encoding": ENCODING}


def config_from_spec(spec: dict[str, Any]) -> PretrainConfig:
    data = dict(spec["config"])
    return PretrainConfig(**{**data, "dqn": DQNConfig(**data["dqn"]),
                             "net_arch": tuple(data["net_arch"])})


def pretrain(spec: dict[str, Any], *, progress: Callable[[int], None] | None = None
             ) -> PretrainResult:
    """Pretrain one model as `spec` says (see the module doc); `progress(primitives)` is
    called after every episode."""
    cfg = config_from_spec(spec)
    slots = make_tasks(spec["families"], spec["tasks"], spec["seed"])
    layouts = [s.task.layout(size=spec["size"]) for s in slots]
    budget = spec["budget_primitives"]
    began = time.perf_counter()
    with deterministic_torch():
        model, episodes = _learn(layouts, cfg, spec, budget, progress)
    return PretrainResult(model, time.perf_counter() - began, episodes)


def _learn(layouts: Sequence[Layout], cfg: PretrainConfig, spec: dict[str, Any], budget: int,
           progress: Callable[[int], None] | None) -> tuple[PretrainedModel, int]:
    rng = np.random.default_rng(spec["seed"])
    layout_desc = FeatureLayout.for_corners(False).describe()
    slots = sum(n for _, n in layout_desc["slots"])
    learner = DQNLearner(cfg.dqn, obs_dim=observation_size(2 * slots), num_actions=NUM_ACTIONS,
                         net_arch=cfg.net_arch, rng=rng, init_seed=spec["seed"])
    agent = SB3DQNAgent(cfg.dqn, learner=learner)
    agent.set_distance_scale(cfg.distance_scale)
    runs = [start_run(layout, METHOD, rng=rng, agent=agent) for layout in layouts]
    spent = episodes = successes = 0
    ratios: list[float] = [float("nan")] * len(runs)
    try:
        while spent < budget:
            k = episodes % len(runs)
            run = runs[k]
            agent.begin_task(task_info(run.world), rng)
            agent.epsilon_override = cfg.epsilon(spent, budget)
            record = run.episode(max_primitives=min(cfg.episode_cap, budget - spent))
            spent, episodes = spent + record.primitives, episodes + 1
            successes += record.success
            ratios[k] = record.ratio if record.success else float("nan")
            if progress is not None:
                progress(record.primitives)
    finally:
        for run in runs:
            run.close()
    last = [r for r in ratios if r == r]
    meta = {"primitives": spent, "episodes": episodes, "successes": successes,
            "gradient_steps": learner.updates,
            "last_round_success": len(last) / len(runs),
            "last_round_median_ratio": float(np.median(last)) if last else None}
    model = PretrainedModel(weights=learner.weights(), net_arch=cfg.net_arch,
                            feature_layout=layout_desc, distance_scale=cfg.distance_scale,
                            spec=spec, meta=meta)
    return model, episodes


# --------------------------------------------------------------------------- cache
def prepare_pretrained(root: Path, spec: dict[str, Any], *,
                       progress: Callable[[int], None] | None = None,
                       command: str | None = None) -> tuple[PretrainedModel, str]:
    """The model of `spec` in `root`: reused when its manifest has this spec, pretrained
    into `root` when `root` is absent or empty, else `PretrainedError` (one line)."""
    root = Path(root)
    if (root / "manifest.json").is_file():
        manifest = read_manifest(root)
        if manifest.get("spec_hash") != spec_hash(spec) or manifest.get("spec") != spec:
            raise PretrainedError(f"{root} holds an sb3 model pretrained with another spec "
                                  f"(hash {manifest.get('spec_hash')}, want "
                                  f"{spec_hash(spec)}); use another directory")
        return PretrainedModel.load(root), "cached (same spec, not retrained)"
    if root.exists() and any(root.iterdir()):
        raise PretrainedError(f"{root} is not empty and holds no sb3 model manifest "
                              "(use another directory)")
    result = pretrain(spec, progress=progress)
    result.model.meta["seconds"] = round(result.seconds, 1)
    if command is not None:
        result.model.meta["command"] = command
    with atomic_directory(root) as staging:   # a killed save leaves no half model
        result.model.save(staging)
    return PretrainedModel.load(root), f"pretrained now ({result.seconds:.0f} s)"
