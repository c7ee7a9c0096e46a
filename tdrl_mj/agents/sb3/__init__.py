"""Deep-RL baselines from stable-baselines3 (SB3 2.9), behind the same `Agent` protocol.

Importing this package registers ``sb3_dqn`` with `tdrl_mj.agents.registry` and imports
neither torch nor SB3: those are loaded when such an agent starts a task
(`model.require_sb3`), so `import tdrl_mj` stays light and a missing SB3 is a one-line
`SB3MissingError` only for the runs that need it.

``sb3_dqn`` starts every run from a Q-network pretrained on the training families M1–M8
with the primitive budget TDRL's prior training spends (`tdrl-mj train-sb3`; the shipped
one in `tdrl_mj/priors/sb3_dqn`) and keeps learning on the run's own task. Options: the
`DQNConfig` fields, ``model=DIR`` among them. docs/BASELINES.md has the settings and results.
"""

from __future__ import annotations

import importlib.util
from typing import Any

from tdrl_mj.agents.registry import config_from_options, register_method
from tdrl_mj.agents.sb3.agent import SB3DQNAgent
from tdrl_mj.agents.sb3.config import DQNConfig
from tdrl_mj.agents.sb3.model import PretrainedError, PretrainedModel, SB3MissingError

SB3_METHODS: tuple[str, ...] = ("sb3_dqn",)


def sb3_available() -> bool:
    """Whether stable-baselines3 can be imported (checked without importing it)."""
    return importlib.util.find_spec("stable_baselines3") is not None


def make_sb3_dqn(**kwargs: Any) -> SB3DQNAgent:
    """A fresh `sb3_dqn` agent with `DQNConfig` options (`ValueError` naming unknown ones)."""
    return SB3DQNAgent(config_from_options(DQNConfig, "sb3_dqn", kwargs))


register_method("sb3_dqn", make_sb3_dqn, replace=True,
                description="stable-baselines3 DQN on (cell, f(s)), pretrained on M1-M8, "
                            "continued learning per run (docs/BASELINES.md)")

__all__ = ["SB3_METHODS", "DQNConfig", "PretrainedError", "PretrainedModel", "SB3DQNAgent",
           "SB3MissingError", "make_sb3_dqn", "sb3_available"]
