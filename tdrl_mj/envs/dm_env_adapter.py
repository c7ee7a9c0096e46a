"""A `dm_env.Environment` over the same foraging task, for dm-control-style code.

It wraps `ForagingEnv` rather than re-implementing the task, so rewards, termination and
observations are the Gymnasium env's by construction: FIRST on reset, MID per primitive,
LAST on the grab (discount 0) or at the primitive budget (discount 1, a truncation).
"""

from __future__ import annotations

from typing import Any

import dm_env
import numpy as np
from dm_env import specs

from tdrl_mj.envs.foraging import ForagingEnv


class ForagingDmEnv(dm_env.Environment):
    """dm_env view of `ForagingEnv`; `reset_options` are passed to every reset."""

    def __init__(self, *, seed: int | None = None, reset_options: dict[str, Any] | None = None,
                 **env_kwargs: Any) -> None:
        self._env = ForagingEnv(**env_kwargs)
        self._seed = seed
        self._reset_options = reset_options
        self._needs_reset = True

    @property
    def gym_env(self) -> ForagingEnv:
        return self._env

    def reset(self) -> dm_env.TimeStep:
        obs, _ = self._env.reset(seed=self._seed, options=self._reset_options)
        self._seed = None  # seed once; later episodes continue the env's RNG stream
        self._needs_reset = False
        return dm_env.restart(obs)

    def step(self, action) -> dm_env.TimeStep:
        if self._needs_reset:
            return self.reset()
        obs, reward, terminated, truncated, _ = self._env.step(int(action))
        if terminated:
            self._needs_reset = True
            return dm_env.termination(reward, obs)
        if truncated:
            self._needs_reset = True
            return dm_env.truncation(reward, obs)
        return dm_env.transition(reward, obs)

    def observation_spec(self) -> dict[str, specs.Array]:
        space = self._env.observation_space
        cell = space["cell"]
        return {
            "cell": specs.BoundedArray((2,), np.int64, np.zeros(2, np.int64),
                                       cell.nvec - 1, name="cell"),
            "features": specs.BoundedArray(space["features"].shape, np.float32,
                                           space["features"].low, space["features"].high,
                                           name="features"),
            "scan": specs.BoundedArray(space["scan"].shape, np.float32, space["scan"].low,
                                       space["scan"].high, name="scan"),
        }

    def action_spec(self) -> specs.DiscreteArray:
        return specs.DiscreteArray(int(self._env.action_space.n), name="primitive")

    def reward_spec(self) -> specs.Array:
        return specs.Array((), np.float64, name="reward")

    def close(self) -> None:
        self._env.close()
