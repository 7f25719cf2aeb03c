"""A seeded multi-step rollout digested to one hash (used in and across processes)."""

from __future__ import annotations

import hashlib
import sys

import numpy as np
import pettingzoo

import epizoo  # noqa: F401


def feed_digest(h, x) -> None:
    """Hash ``x`` (nested dicts by sorted key; arrays with dtype and shape) into ``h``."""
    if isinstance(x, dict):
        for k in sorted(x):
            h.update(str(k).encode())
            feed_digest(h, x[k])
    else:
        a = np.asarray(x)
        if a.dtype == object:  # its bytes would be pointers: a different digest every run
            raise TypeError(f"feed_digest cannot hash {type(x).__name__} of objects; "
                            "feed its parts one by one")
        h.update(str(a.dtype).encode() + str(a.shape).encode())
        h.update(np.ascontiguousarray(a).tobytes())


def rollout_digest(preset: str, mode: str, seed: int, steps: int = 200,
                   belief_order: int = 1, **env_args) -> str:
    """sha256 over reset obs/infos, then every step's obs, rewards, dones, infos, state.

    ``env_args`` go to the env as they are (``belief_model``, scenario fields ...).
    """
    env = pettingzoo.make("parallel", "epizoo/gossip-v0", scenario=preset, action_mode=mode,
                          belief_order=belief_order, **env_args)
    h = hashlib.sha256()
    obs, infos = env.reset(seed=seed)
    feed_digest(h, obs), feed_digest(h, infos), feed_digest(h, env.state())
    rng = np.random.default_rng(seed + 1000)
    space = env.action_space(env.possible_agents[0])
    for _ in range(steps):
        if not env.agents:
            break
        if mode == "macro":  # uniform over the valid macros
            acts = {a: int(rng.choice(np.flatnonzero(obs[a]["action_mask"])))
                    for a in env.agents}
        elif mode == "primitive":
            acts = {a: int(rng.integers(space.n)) for a in env.agents}
        else:
            acts = {a: rng.uniform(space.low, space.high) for a in env.agents}
        out = env.step(acts)
        obs = out[0]
        for part in out:
            feed_digest(h, part)
        feed_digest(h, env.state())
    return h.hexdigest()


if __name__ == "__main__":
    print(rollout_digest(sys.argv[1], sys.argv[2], int(sys.argv[3])))
