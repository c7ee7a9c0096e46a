"""Gymnasium registration of the two environment ids (and the dm_env adapter's home).

Registration happens on ``import tdrl_mj`` (`tdrl_mj/__init__.py` calls `register_envs`), or
through the ``"tdrl_mj:tdrl_mj/Foraging-v0"`` form of the id, with which `gymnasium.make`
imports the package first (what vector-env workers need). Gymnasium 1.x loads no plugin
entry points, so there is no plugin registration.
"""

from __future__ import annotations

from typing import Any

ENV_IDS = {
    "tdrl_mj/Foraging-v0": "physics",
    "tdrl_mj/ForagingGrid-v0": "grid",
}


def registered_kwargs(backend: str) -> dict[str, Any]:
    """The kwargs an id is registered with, in full so that ``spec.kwargs`` shows them. The
    budget is the spec's ``max_episode_steps`` (Gymnasium's `TimeLimit`), so the env's own
    ``max_primitives`` is None: one truncation, at the same primitive as before."""
    from tdrl_mj.envs.foraging import DEFAULT_FAMILY

    return {"backend": backend, "family": DEFAULT_FAMILY, "size": 17, "max_primitives": None,
            "split_corners": False}


def register_envs() -> None:
    """Register the ids with Gymnasium (idempotent)."""
    import gymnasium

    from tdrl_mj.envs.foraging import DEFAULT_MAX_PRIMITIVES

    for env_id, backend in ENV_IDS.items():
        if env_id not in gymnasium.registry:
            gymnasium.register(id=env_id, entry_point="tdrl_mj.envs.foraging:ForagingEnv",
                               kwargs=registered_kwargs(backend),
                               max_episode_steps=DEFAULT_MAX_PRIMITIVES)
