"""Method names → agent factories, the one place the harness and the CLI look methods up.

A method is a name, a factory taking keyword hyperparameters, and the world options it needs
(`split_corners` for `tdrl_split_corners`). `ql` is registered here; the TDRL methods of
thesis §4.11 (`tdrl`, `tdrl_no_decomposition`, `tdrl_no_shaping`, `tdrl_split_corners`)
register themselves when `tdrl_mj.agents.tdrl` is imported, which `tdrl_mj/agents/__init__.py`
does: any import of this module runs that first, so every method is known by the first
lookup. The registry itself imports nothing above `base` and `qlearning`.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, fields
from typing import Any, TypeVar

from tdrl_mj.agents.base import Agent
from tdrl_mj.agents.qlearning import QLambdaAgent, QLambdaConfig


@dataclass(frozen=True)
class MethodSpec:
    """A registered method."""

    name: str
    factory: Callable[..., Agent]
    """Called with the method's keyword hyperparameters; returns a fresh agent."""
    split_corners: bool = False
    """World option: convex and concave corners as separate subgoal types."""
    description: str = ""


_METHODS: dict[str, MethodSpec] = {}
C = TypeVar("C")


def register_method(name: str, factory: Callable[..., Agent], *, split_corners: bool = False,
                    description: str = "", replace: bool = False) -> None:
    """Make `name` available to `make_agent`, the runner and the CLI."""
    if name in _METHODS and not replace:
        raise ValueError(f"method {name!r} is already registered (pass replace=True)")
    _METHODS[name] = MethodSpec(name, factory, split_corners, description)


def known_methods() -> tuple[str, ...]:
    """Registered method names, sorted."""
    return tuple(sorted(_METHODS))


def method_spec(method: str) -> MethodSpec:
    """The spec of `method`; ValueError listing the known methods otherwise."""
    spec = _METHODS.get(method)
    if spec is None:
        raise ValueError(f"unknown method {method!r} (known: {', '.join(known_methods())})")
    return spec


def make_agent(method: str, **kwargs: Any) -> Agent:
    """A fresh agent of `method` with hyperparameters `kwargs` (defaults when empty)."""
    return method_spec(method).factory(**kwargs)


def config_from_options(config_cls: type[C], method: str, options: dict[str, Any]) -> C:
    """`config_cls(**options)`, or a ValueError naming the unknown options and the known
    ones (a method's factory takes its config's fields as keyword options)."""
    allowed = {f.name for f in fields(config_cls)}
    unknown = sorted(set(options) - allowed)
    if unknown:
        raise ValueError(f"unknown {method} option(s) {', '.join(unknown)} "
                         f"(use {', '.join(sorted(allowed))})")
    return config_cls(**options)


def _make_ql(**kwargs: Any) -> QLambdaAgent:
    return QLambdaAgent(config_from_options(QLambdaConfig, "ql", kwargs))


register_method("ql", _make_ql, description="flat Watkins Q(λ) on cells (thesis §4.11)")
