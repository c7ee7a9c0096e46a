"""Learners behind one interface (`base.Agent`): flat Q(λ) and TDRL (`agents.tdrl`), looked
up by method name in `registry`."""

from tdrl_mj.agents import tdrl  # noqa: F401  (registers the TDRL methods)
from tdrl_mj.agents.base import Agent, Observation, TaskInfo
from tdrl_mj.agents.qlearning import QLambdaAgent, QLambdaConfig, QLambdaTable
from tdrl_mj.agents.registry import known_methods, make_agent, register_method

__all__ = ["Agent", "Observation", "QLambdaAgent", "QLambdaConfig", "QLambdaTable", "TaskInfo",
           "known_methods", "make_agent", "register_method"]
