"""TDRL: hierarchical RL with automatic task decomposition and exploration shaping.

Importing this package registers the TDRL methods with `tdrl_mj.agents.registry`:

- ``tdrl``: the thesis's algorithm (decomposition and shaping), `TDRLConfig`'s defaults;
- ``tdrl_no_decomposition``: only the final goal is ever a subgoal; Q_G primed from Q⁻;
- ``tdrl_no_shaping``: decomposition with Q_g initialised to 0 and no H⁻_a bias;
- ``tdrl_split_corners``: convex and concave corners as separate types (split priors);
- ``tdrl_plus``: ``tdrl`` with every departure of `config.DEPARTURES` on (our improvements),
  its versions of the three ablations (``tdrl_plus_no_decomposition``, ...), and
  ``tdrl_plus_without_<departure>``, the same less that one departure (what it buys).

Every factory accepts `TDRLConfig` fields and the shared `QLambdaConfig` fields as keyword
options, and ``priors=DIR`` (default: the shipped set in `tdrl_mj/priors/default`).
`docs/ALGORITHM.md` gives the algorithm equation by equation with the thesis passage behind
each rule, the readings that correct the earlier reconstruction, and the departures.
"""

from __future__ import annotations

from functools import partial
from typing import Any

from tdrl_mj.agents.registry import register_method
from tdrl_mj.agents.tdrl.agent import TDRLAgent
from tdrl_mj.agents.tdrl.config import DEPARTURES, TDRLConfig, plus_options
from tdrl_mj.agents.tdrl.priors import Priors, PriorsError, resolve_priors

PLUS = "tdrl_plus"


def plus_ablation(departure: str) -> str:
    """The method name of `tdrl_plus` less one departure."""
    return f"{PLUS}_without_{departure}"


METHOD_FLAGS: dict[str, dict[str, Any]] = {
    "tdrl": {},
    "tdrl_no_decomposition": {"decomposition": False},
    "tdrl_no_shaping": {"shaping": False},
    "tdrl_split_corners": {"split_corners": True},
    PLUS: plus_options(),
    f"{PLUS}_no_decomposition": {**plus_options(), "decomposition": False},
    f"{PLUS}_no_shaping": {**plus_options(), "shaping": False},
    f"{PLUS}_split_corners": {**plus_options(), "split_corners": True},
    **{plus_ablation(name): plus_options(without=name) for name in DEPARTURES},
}
"""Each method as fixed config values: the thesis's ablations (§4.3.1, §4.3.2), and
`tdrl_plus` with its one-departure-less ablations."""

_DESCRIPTIONS = {
    "tdrl": "TDRL: task decomposition + exploration shaping (docs/ALGORITHM.md)",
    "tdrl_no_decomposition": "TDRL with the final goal as the only subgoal (shaping alone)",
    "tdrl_no_shaping": "TDRL with Q_g initialised to 0 (decomposition alone)",
    "tdrl_split_corners": "TDRL with convex/concave corner types (thesis §4.3.2)",
    PLUS: f"TDRL with our departures ({', '.join(DEPARTURES)}; docs/ALGORITHM.md)",
    f"{PLUS}_no_decomposition": "tdrl_plus with the final goal as the only subgoal",
    f"{PLUS}_no_shaping": "tdrl_plus with Q_g initialised to 0",
    f"{PLUS}_split_corners": "tdrl_plus with convex/concave corner types",
    **{plus_ablation(name): f"tdrl_plus without the departure {name!r}" for name in DEPARTURES},
}


def make_tdrl(method: str, **kwargs: Any) -> TDRLAgent:
    """A fresh agent of one of the TDRL methods; the method's flags cannot be overridden."""
    flags = METHOD_FLAGS[method]
    clash = sorted(k for k in flags if k in kwargs and kwargs[k] != flags[k])
    if clash:
        raise ValueError(f"method {method} fixes {', '.join(clash)}; pick another method")
    return TDRLAgent.from_kwargs(name=method, **{**kwargs, **flags})


for _method, _flags in METHOD_FLAGS.items():
    register_method(_method, partial(make_tdrl, _method),
                    split_corners=_flags.get("split_corners", False),
                    description=_DESCRIPTIONS[_method], replace=True)

__all__ = ["DEPARTURES", "METHOD_FLAGS", "PLUS", "Priors", "PriorsError", "TDRLAgent",
           "TDRLConfig", "make_tdrl", "plus_ablation", "resolve_priors"]
