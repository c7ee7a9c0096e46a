"""`sb3_dqn`: stable-baselines3's DQN as an `Agent`, starting each run from a pretrained net.

Per run (`begin_task`): a fresh `DQNLearner` whose Q-network (and target) is the pretrained
one (`model.cached_model`), a fresh Adam and an empty replay buffer sampled with the run's
Generator. Per primitive: ε-greedy (one uniform draw from the run's Generator every step,
then one integer draw when exploring), the transition into the replay buffer, SB3's DQN
update every `train_freq` primitives, a target copy every `target_update_interval`.

The observation is the one TDRL learns over: the cell and f(s), encoded as TDRL's priors
encode f(s) (`model.ENCODING`). `state_dict` holds the Q-network and counters, not the
replay buffer or Adam's moments, so a restored agent continues with an empty buffer.

torch is limited to one thread when a run starts: the nets are tiny (intra-op threads only
cost), and a run's numbers must not depend on how many cores the machine has.
"""

from __future__ import annotations

from dataclasses import asdict
from typing import Any

import numpy as np

from tdrl_mj.agents.base import Observation, TaskInfo
from tdrl_mj.agents.sb3.config import DQNConfig
from tdrl_mj.agents.sb3.model import (
    DQNLearner,
    PretrainedModel,
    cached_model,
    encode_observation,
    observation_size,
    require_sb3,
)
from tdrl_mj.world.features import max_distance

ENCODING_MEMO = 50_000
"""Most encoded observations an agent keeps (`SB3DQNAgent._encode`). On the grid a cell's
f(s) never changes, so a run needs one entry per cell; on the physics f(s) follows the
base's pose and seldom repeats, and the memo is emptied whenever it fills."""


class SB3DQNAgent:
    """DQN over (cell, f(s)) with continued learning from a pretrained Q-network.

    `learner` shares one `DQNLearner` across tasks instead of making one per task (the
    pretraining: one network and one replay buffer over all training tasks); `pretrained`
    replaces the model directory of `config.model` (pretraining passes its own in-memory
    net). `epsilon_override`, when set, replaces the per-episode schedule (pretraining's
    schedule over its budget).
    """

    name = "sb3_dqn"
    needs_features = True

    def __init__(self, config: DQNConfig | None = None, *, learner: DQNLearner | None = None,
                 pretrained: PretrainedModel | None = None) -> None:
        self.config = config or DQNConfig()
        self.learner = learner
        self._shared = learner is not None
        self._pretrained = pretrained
        self.epsilon_override: float | None = None
        self.episode = 0
        self._rng: np.random.Generator | None = None
        self._shape = (0, 0)
        self._placeholder = 0.0
        self._scale = 24.0
        self._x: np.ndarray | None = None
        self._x_of: Observation | None = None
        self._encoded: dict[tuple[Any, ...], np.ndarray] = {}
        self._actions = 5
        self._epsilon = self.config.epsilon(0)
        self._steps = self._explored = 0

    # ----------------------------------------------------------------- protocol
    def begin_task(self, info: TaskInfo, rng: np.random.Generator) -> None:
        torch, _ = require_sb3()
        torch.set_num_threads(1)
        self._rng, self._shape, self.episode = rng, info.shape, 0
        self._actions = info.num_actions
        self._placeholder = max_distance(info.shape)
        if self._shared:
            return
        model = self._pretrained or cached_model(self.config.model)
        model.check_layout(info.feature_layout)
        self._scale = model.distance_scale
        slots = sum(n for _, n in model.feature_layout.get("slots", []))
        self.learner = DQNLearner(self.config, obs_dim=observation_size(2 * slots),
                                  num_actions=info.num_actions, net_arch=model.net_arch,
                                  rng=rng, weights=model.weights)

    def provenance(self) -> dict[str, str]:
        """The fingerprint of the pretrained model this agent starts from (its weights and
        layout): a model retrained in the same directory is another experiment. Nothing for a
        shared learner (the pretraining itself, which starts from no model)."""
        if self._shared:
            return {}
        model = self._pretrained or cached_model(self.config.model)
        return {"model": model.fingerprint()}

    def set_distance_scale(self, scale: float) -> None:
        """The f(s) distance divisor of a shared learner (pretraining: its own spec)."""
        self._scale = float(scale)

    def begin_episode(self, obs: Observation) -> None:
        self._require()
        self._epsilon = (self.config.epsilon(self.episode) if self.epsilon_override is None
                         else self.epsilon_override)
        self._steps = self._explored = 0
        self._x_of = None

    def act(self, obs: Observation) -> int:
        learner = self._require()
        if obs is not self._x_of:  # the observation `observe` just encoded is reused
            self._x, self._x_of = self._encode(obs), obs
        rng = self._rng
        if rng.random() < self._epsilon:
            self._explored += 1
            return int(rng.integers(self._actions))
        return learner.greedy(self._x)

    def observe(self, action: int, reward: float, next_obs: Observation,
                terminated: bool) -> None:
        x_next = self._encode(next_obs)
        self._require().add(self._x, action, reward, x_next, terminated)
        self._x, self._x_of = x_next, next_obs
        self._steps += 1

    def end_episode(self) -> dict[str, Any]:
        steps, learner = self._steps, self._require()
        self.episode += 1
        return {"epsilon": self._epsilon, "exploratory_actions": self._explored,
                "explore_fraction": self._explored / steps if steps else 0.0,
                "updates": learner.updates}

    def state_dict(self) -> dict[str, Any]:
        learner = self._require()
        return {"weights": learner.weights(), "episode": self.episode,
                "steps": learner.steps, "updates": learner.updates,
                "config": asdict(self.config)}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        if state["config"] != asdict(self.config):
            raise ValueError("state_dict was saved with another DQNConfig "
                             f"({state['config']} != {asdict(self.config)})")
        learner = self._require()
        learner.load_weights(state["weights"])
        learner.steps, learner.updates = int(state["steps"]), int(state["updates"])
        self.episode = int(state["episode"])

    # ----------------------------------------------------------------- helpers
    def _encode(self, obs: Observation) -> np.ndarray:
        """`encode_observation`, memoised on everything it reads (the cell; f(s)'s dtype,
        shape and bytes; the map's shape, the placeholder, the scale): ~35 µs a call
        against ~2 µs for a lookup, once per primitive. The arrays are read-only (the replay
        buffer copies them)."""
        if obs.features is None:
            return encode_observation(obs, self._shape, self._placeholder, self._scale)
        f = np.asarray(obs.features)
        key = (obs.cell, f.dtype.str, f.shape, f.tobytes(), self._shape, self._placeholder,
               self._scale)
        x = self._encoded.get(key)
        if x is None:
            if len(self._encoded) >= ENCODING_MEMO:
                self._encoded.clear()
            x = encode_observation(obs, self._shape, self._placeholder, self._scale)
            x.setflags(write=False)
            self._encoded[key] = x
        return x

    def _require(self) -> DQNLearner:
        if self.learner is None or self._rng is None:
            raise RuntimeError("call begin_task(info, rng) before using the agent")
        return self.learner
