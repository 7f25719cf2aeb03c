"""The one list of epizoo environment ids, registered with PettingZoo on import."""

from __future__ import annotations

ENV_IDS: dict[str, str] = {
    "epizoo/gossip-v0": "epizoo.envs.gossip",
}
"""Registry id -> module exporting ``parallel_env`` and ``env`` (AEC)."""


def register_envs() -> None:
    """Register every id for both the ``"parallel"`` and ``"aec"`` APIs (idempotent)."""
    import pettingzoo

    for env_id, module in ENV_IDS.items():
        for env_type, attr in (("parallel", "parallel_env"), ("aec", "env")):
            registry = (pettingzoo.parallel_registry if env_type == "parallel"
                        else pettingzoo.aec_registry)
            if env_id not in registry:
                pettingzoo.register(env_type, env_id, entry_point=f"{module}:{attr}")
