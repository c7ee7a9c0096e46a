"""TDRL: hierarchical RL with automatic task decomposition and exploration shaping.

Importing this package registers the methods of TDRL_SPEC §11 with
`tdrl_mj.agents.registry`:

- ``tdrl``: everything (decomposition and shaping);
- ``tdrl_no_decomposition``: only the final goal is ever a subgoal; Q_G primed from Q⁻;
- ``tdrl_no_shaping``: decomposition with Q_g initialised to 0 and no H⁻_a bias;
- ``tdrl_split_corners``: convex and concave corners as separate types (split priors).

Every factory accepts `TDRLConfig` fields and the shared `QLambdaConfig` fields as keyword
options, and ``priors=DIR`` (default: the shipped set in `tdrl_mj/priors/default`).

Departures from TDRL_SPEC, each with the spec's form kept as an option:

- action temperature: the shared schedule × `action_temperature_factor` = 0.1 (spec: the
  same schedule as `ql`, factor 1.0). Q⁻-primed rows differ by 0.01 per step; at the flat
  schedule's temperature they are followed almost at random (measured on M1–M8: see
  `TDRLConfig.action_temperature_factor`).
- InvFreq recovery f2 = 0.01 (spec example 0.05): at 0.05, 72 capped episodes in 24 runs
  on M1–M8 and near-optimal in 6 of them, against 18 (see `TDRLConfig.f2`).
- reaching a non-target instance raises the commitment question (eq. 5 and achievability,
  thesis §3.7) instead of forcing a new decision (`on_other_instance='decide'` is the
  spec's literal list); eq. 5's switch candidates are the *newly encountered* instances.
- STD_g is the running STD of the H* values g was scored with (`std_source='h_plus'`: the
  spec's STD of H⁺, which exists only after the first success); `std_default` before two
  values exist.
- Q⁻ for an instance seen earlier but out of sight from s is evaluated on its remembered
  (distance, bearing) with the in-sight flag 0; the spec's empty f_g serves search entries.
- achievability r uses D0 = the Euclidean distance of f_g(s0) (what the agent perceives);
  a search entry has D0 = 0. Non-successful ends of every kind are censored updates.
- where an executed path to the gold is known, the gold and the instances on a shortest
  such path are scored by H* alone (`known_goal_exempt`, `known_path_exempt`), a pursuit of
  the gold is not interrupted by eq. 5 (`commit_to_known_goal`), and Conf is normalised so
  it can pass 1 − 1/window_factor (`conf_normalize`): all on, each measured on M1–M8 in
  `tdrl_mj.agents.tdrl.config`.
- achievability's open last bin has a Pareto tail, P(R > r) = lo / r beyond its lower edge
  (no option: with the spec's flat bin a pursuit past the last edge was never abandoned).
"""

from __future__ import annotations

from functools import partial
from typing import Any

from tdrl_mj.agents.registry import register_method
from tdrl_mj.agents.tdrl.agent import TDRLAgent
from tdrl_mj.agents.tdrl.config import TDRLConfig
from tdrl_mj.agents.tdrl.priors import Priors, PriorsError, resolve_priors

METHOD_FLAGS: dict[str, dict[str, bool]] = {
    "tdrl": {},
    "tdrl_no_decomposition": {"decomposition": False},
    "tdrl_no_shaping": {"shaping": False},
    "tdrl_split_corners": {"split_corners": True},
}
"""The ablations of TDRL_SPEC §11 as fixed config flags."""

_DESCRIPTIONS = {
    "tdrl": "TDRL: task decomposition + exploration shaping (TDRL_SPEC §§4-9)",
    "tdrl_no_decomposition": "TDRL with the final goal as the only subgoal (shaping alone)",
    "tdrl_no_shaping": "TDRL with Q_g initialised to 0 (decomposition alone)",
    "tdrl_split_corners": "TDRL with convex/concave corner types (thesis §4.3.2)",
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

__all__ = ["METHOD_FLAGS", "Priors", "PriorsError", "TDRLAgent", "TDRLConfig", "make_tdrl",
           "resolve_priors"]
