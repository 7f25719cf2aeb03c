"""The one list of epizoo environment ids, registered with PettingZoo on import."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from importlib import import_module
from typing import Any

ENV_IDS: dict[str, str] = {
    "epizoo/gossip-v0": "epizoo.envs.gossip",
    "epizoo/converge-v0": "epizoo.envs.converge",
}
"""Registry id -> module exporting ``parallel_env`` and ``env`` (AEC)."""


SCENARIO_MODULES: dict[str, str] = {
    "epizoo/gossip-v0": "epizoo.config",
    "epizoo/converge-v0": "epizoo.envs.converge_config",
}
"""Registry id -> module of its scenario specs (``PRESETS``, ``from_dict`` and a maker)."""
_ENV_CLASSES = {"epizoo/gossip-v0": "GossipEnv", "epizoo/converge-v0": "ConvergeEnv"}
_MAKERS = {"epizoo/gossip-v0": "make_scenario", "epizoo/converge-v0": "make_converge_scenario"}


@dataclass(frozen=True)
class EnvAPI:
    """What the harness and the policy helpers need of one env id."""

    env_id: str
    env_class: type
    make_scenario: Callable[..., Any]
    from_dict: Callable[[dict], Any]
    presets: dict[str, Any]


def env_api(env_id: str) -> EnvAPI:
    """The env class, scenario maker, ``from_dict`` and presets of ``env_id``."""
    if env_id not in ENV_IDS:
        raise ValueError(f"unknown env id {env_id!r}; allowed: {sorted(ENV_IDS)}")
    envs, specs = import_module(ENV_IDS[env_id]), import_module(SCENARIO_MODULES[env_id])
    return EnvAPI(env_id, getattr(envs, _ENV_CLASSES[env_id]), getattr(specs, _MAKERS[env_id]),
                  specs.from_dict, specs.PRESETS)


def register_envs() -> None:
    """Register every id for both the ``"parallel"`` and ``"aec"`` APIs (idempotent)."""
    import pettingzoo

    for env_id, module in ENV_IDS.items():
        for env_type, attr in (("parallel", "parallel_env"), ("aec", "env")):
            registry = (pettingzoo.parallel_registry if env_type == "parallel"
                        else pettingzoo.aec_registry)
            if env_id not in registry:
                pettingzoo.register(env_type, env_id, entry_point=f"{module}:{attr}")
