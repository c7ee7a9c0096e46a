"""Learners behind one interface (`base.Agent`): flat Q(λ), TDRL (`agents.tdrl`) and the
stable-baselines3 DQN baseline (`agents.sb3`, torch loaded only when it runs), looked up by
method name in `registry`."""

from tdrl_mj.agents import sb3, tdrl  # noqa: F401  (register the TDRL and SB3 methods)
from tdrl_mj.agents.base import Agent, Observation, TaskInfo
from tdrl_mj.agents.qlearning import QLambdaAgent, QLambdaConfig, QLambdaTable
from tdrl_mj.agents.registry import known_methods, make_agent, register_method

__all__ = ["Agent", "Observation", "QLambdaAgent", "QLambdaConfig", "QLambdaTable", "TaskInfo",
           "known_methods", "make_agent", "register_method"]
