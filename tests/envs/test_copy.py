"""``copy.deepcopy`` and ``pickle`` of a running env continue it bit for bit (issue 15, item 5)."""

from __future__ import annotations

import copy
import pickle

import numpy as np
import pytest

from epizoo.envs.gossip import GossipEnv


def _actions(env: GossipEnv, rng: np.random.Generator, obs) -> dict:
    out = {}
    for a in env.agents:
        if env.action_mode == "macro":
            out[a] = int(rng.choice(np.flatnonzero(obs[a]["action_mask"])))
        elif env.action_mode == "primitive":
            out[a] = int(rng.integers(env.action_space(a).n))
        else:
            out[a] = rng.uniform(1.0, env.spec.world.width - 1.0, size=2)
    return out


def _play(env: GossipEnv, obs, seed: int, n: int) -> list:
    """n steps of random valid actions from `seed`; every output, for comparison."""
    rng = np.random.default_rng(seed)
    trace = []
    for _ in range(n):
        if not env.agents:
            break
        obs, rew, term, trunc, info = env.step(_actions(env, rng, obs))
        trace.append((obs, rew, term, trunc, info, env.state(), env.world.positions.copy()))
    return trace


def _same(a, b) -> None:
    if isinstance(a, dict):
        assert a.keys() == b.keys()
        for k in a:
            _same(a[k], b[k])
    elif isinstance(a, (list, tuple)):
        assert len(a) == len(b)
        for x, y in zip(a, b, strict=True):
            _same(x, y)
    else:
        np.testing.assert_array_equal(a, b)


@pytest.mark.parametrize("mode", ["macro", "waypoint", "primitive"])
@pytest.mark.parametrize("how", ["deepcopy", "pickle"])
def test_a_copy_continues_the_episode_bit_for_bit(mode, how):
    env = GossipEnv("laptop", action_mode=mode, n_faults=1)
    obs, _ = env.reset(seed=1003)
    warm = _play(env, obs, seed=1, n=15)  # mid-episode: macros running, beliefs spread
    obs = warm[-1][0]
    clone = copy.deepcopy(env) if how == "deepcopy" else pickle.loads(pickle.dumps(env))
    assert clone.world.time == env.world.time > 0 and clone.agents == env.agents
    _same(clone.state(), env.state())
    ahead = _play(env, obs, seed=2, n=25)
    again = _play(clone, obs, seed=2, n=25)
    assert len(ahead) == len(again) > 0
    _same(ahead, again)


def test_a_copy_is_independent_of_the_original():
    env = GossipEnv("laptop", action_mode="macro")
    obs, _ = env.reset(seed=1004)
    clone = copy.deepcopy(env)
    _play(env, obs, seed=3, n=10)
    assert clone.world.time == 0.0 and env.world.time > 0.0
