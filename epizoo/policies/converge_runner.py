"""The team runner for ``epizoo/converge-v0`` (called by :func:`epizoo.policies.run_episode`)."""

from __future__ import annotations

import math
import time
from typing import Any


def run_converge_episode(env: Any, policies: dict[str, Any], seed: int,
                         max_time: float | None = None, recorder: Any = None,
                         on_step: Any = None) -> dict[str, Any]:
    """Run one converge-v0 episode; each policy gets only its own ``(obs, None)``.

    Metrics: ``success``, ``mission_time`` (s when the episode ended),
    ``convergence_time`` (s at success, ``nan`` otherwise), ``occupied`` (index
    in 𝒢, −1 if none), ``config_distance`` (m, at the end), ``distance``
    (team metres), ``decisions``, ``steps``, ``decision_latency`` (s per
    ``act``), ``view_latency`` (0.0 per decision: the env has no views), ``wall_time``.
    """
    from epizoo.policies.base import prepare_team

    spec = env.spec
    cap = spec.arena.max_iterations * spec.arena.dt
    if max_time is not None:
        if not max_time > 0:
            raise ValueError(f"max_time={max_time!r}; allowed: seconds > 0")
        cap = min(cap, max_time)
    agents = prepare_team(env, policies, seed)
    t_wall = time.perf_counter()
    obs, infos = env.reset(seed=seed)
    info, steps, latency = infos[agents[0]], 0, []
    while env.agents and info["mission_time"] < cap - 1e-9:
        actions = {}
        for a in env.agents:
            t0 = time.perf_counter()
            actions[a] = policies[a].act(obs[a], None)
            latency.append(time.perf_counter() - t0)
            if recorder is not None:
                recorder(a, obs[a], None, actions[a])
        obs, _, _, _, infos = env.step(actions)
        steps += 1
        if on_step is not None:
            on_step(env)
        info = infos[agents[0]]
    success = bool(info["success"])
    return {
        "success": success,
        "mission_time": float(info["mission_time"]),
        "convergence_time": float(info["mission_time"]) if success else math.nan,
        "occupied": int(info["occupied"]),
        "config_distance": float(info["config_distance"]),
        "distance": float(sum(infos[a]["distance"] for a in agents)),
        "decisions": len(latency),
        "steps": steps,
        "decision_latency": latency,
        "view_latency": [0.0] * len(latency),
        "wall_time": time.perf_counter() - t_wall,
    }
