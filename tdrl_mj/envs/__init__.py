"""Gymnasium registration of the two environment ids (and the dm_env adapter's home)."""

from __future__ import annotations

ENV_IDS = {
    "tdrl_mj/Foraging-v0": {"backend": "physics"},
    "tdrl_mj/ForagingGrid-v0": {"backend": "grid"},
}


def register_envs() -> None:
    """Register the ids with Gymnasium (idempotent; also run as a gymnasium plugin)."""
    import gymnasium

    for env_id, kwargs in ENV_IDS.items():
        if env_id not in gymnasium.registry:
            gymnasium.register(id=env_id, entry_point="tdrl_mj.envs.foraging:ForagingEnv",
                               kwargs=dict(kwargs))
