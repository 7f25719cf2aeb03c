"""``max_robots``: observations, masks, action ids and state padded for one policy of many sizes.

The padded env must play the very episode of the unpadded one (the same actions,
GOSSIP/TASK ids shifted past the padding), and its observation must be the
unpadded observation plus zero rows (task requirements divided by ``max_robots``
instead of ``n_robots``). So the padded observation is a function of the
unpadded one alone, and the information-flow tests of the unpadded env cover it.
"""

import numpy as np
import pettingzoo
import pytest
from pettingzoo.test import parallel_api_test

import epizoo  # noqa: F401  (registers the ids)
from epizoo.envs.observations import TASK_FIELDS
from epizoo.policies import base

N, M = 3, 5
SMALL = dict(scenario="multi_task", n_robots=N, width=24.0, height=24.0, n_obstacles=(2, 4),
             n_tasks=2, max_tasks=3, total_required_max=3, comm_radius=8.0)
FIXED = 4


def make(mode: str, max_robots: int | None, **kw):
    extra = {} if max_robots is None else {"max_robots": max_robots}
    return pettingzoo.make("parallel", "epizoo/gossip-v0", action_mode=mode, **SMALL,
                           **extra, **kw)


def unpad(obs: dict[str, np.ndarray], n: int, m: int, told: bool) -> dict[str, np.ndarray]:
    """The unpadded observation a padded one holds; asserts the padding is zero."""
    out = {}
    for key, v in obs.items():
        if key in ("team", "links", "beliefs", "empathy"):
            assert not v[n:].any(), key
            out[key] = v[:n]
        elif key == "beliefs2":
            assert not v[n:].any() and not v[:, n:].any()
            out[key] = v[:n, :n]
        elif key == "tasks":
            cols = len(TASK_FIELDS) + (n if told else 0)
            assert not v[:, cols:].any()
            t = v[:, :cols].copy()
            t[:, 2:4] *= np.float32(m / n)  # requirements per kind, / max_robots here
            out[key] = t
        elif key == "action_mask":
            assert not v[FIXED + n:FIXED + m].any()  # GOSSIP to absent robots: never valid
            out[key] = np.concatenate([v[:FIXED + n], v[FIXED + m:]])
        elif key == "present":
            assert v.tolist() == [1.0] * n + [0.0] * (m - n)
        else:
            out[key] = v
    return out


def assert_obs_match(padded, plain, n, m, told) -> None:
    for a in plain:
        got = unpad(padded[a], n, m, told)
        assert "present" in padded[a] and set(got) == set(plain[a])
        for key, v in plain[a].items():
            if key == "tasks":
                np.testing.assert_allclose(got[key], v, rtol=1e-6, atol=1e-7)
            else:
                assert np.array_equal(got[key], v), (a, key)


def to_padded(action, mode: str, n: int, m: int):
    """The padded env's id of an unpadded macro id (TASK ids move past the padding)."""
    if mode == "macro" and action >= FIXED + n:
        return action + (m - n)
    return action


@pytest.mark.parametrize("mode, belief_order", [("primitive", 1), ("waypoint", 2),
                                                ("macro", 1), ("macro", 2)])
def test_a_padded_env_plays_the_same_episode_with_zero_rows(mode, belief_order):
    plain, padded = make(mode, None, belief_order=belief_order), make(mode, M,
                                                                      belief_order=belief_order)
    oa, _ = plain.reset(seed=4)
    ob, _ = padded.reset(seed=4)
    rng = np.random.default_rng(0)
    steps, acts = 0, {}
    while plain.agents and steps < 150:
        assert_obs_match(ob, oa, N, M, told=True)
        assert np.array_equal(padded.state()[:6 * N], plain.state()[:6 * N])
        assert not padded.state()[6 * N:6 * M].any()
        if mode == "macro":
            acts = {a: int(rng.choice(np.flatnonzero(oa[a]["action_mask"]))) for a in oa}
        elif mode == "primitive" or steps % 10 == 0:  # waypoint targets held 10 steps
            acts = {a: plain.action_space(a).sample() for a in oa}
        oa, ra, ta, ua, ia = plain.step(acts)
        ob, rb, tb, ub, ib = padded.step({a: to_padded(v, mode, N, M) for a, v in acts.items()})
        assert (ra, ta, ua, ia) == (rb, tb, ub, ib)
        steps += 1
    assert steps > 5


def test_spaces_are_laid_out_for_max_robots():
    env = make("macro", M, belief_order=2)
    space = env.observation_space("robot_0")
    assert space["team"].shape == (M, 5) and space["links"].shape == (M,)
    assert space["beliefs"].shape[0] == M and space["beliefs2"].shape[:2] == (M, M)
    assert space["tasks"].shape == (3, len(TASK_FIELDS) + M)
    assert space["present"].shape == (M,)
    assert env.action_space("robot_0").n == FIXED + M + 3
    assert env.state_space.shape[0] == make("macro", None).state_space.shape[0] + 6 * (M - N)
    # the same team size and max_robots = n_robots: the same shapes, plus `present`
    same = make("macro", N).observation_space("robot_0")
    plain = make("macro", None).observation_space("robot_0")
    assert set(same) == set(plain) | {"present"}
    assert all(same[k].shape == plain[k].shape for k in plain)


def test_one_layout_for_every_team_size():
    spaces = [pettingzoo.make("parallel", "epizoo/gossip-v0", scenario="multi_task",
                              n_robots=n, max_robots=8, action_mode="macro")
              for n in (3, 5, 8)]
    first = spaces[0].observation_space("robot_0")
    for env in spaces[1:]:
        assert env.observation_space("robot_0") == first
        assert env.action_space("robot_0") == spaces[0].action_space("robot_0")
        assert env.state_space == spaces[0].state_space


def test_gossip_to_an_absent_robot_is_refused_by_name():
    env = make("macro", M)
    env.reset(seed=0)
    absent = FIXED + N  # GOSSIP(3): robot_3 is not in this team of 3
    with pytest.raises(ValueError, match=r"macro 7 for robot_0 is not valid now \(GOSSIP\(3\): "
                                         r"robot_3 is absent \(a padding row of max_robots=5, "
                                         r"n_robots=3\)\); allowed"):
        env.step({a: absent for a in env.agents})


def test_max_robots_below_the_team_is_refused_by_name():
    with pytest.raises(ValueError, match=r"max_robots=2 is below n_robots=3"):
        make("macro", 2)


@pytest.mark.parametrize("mode", ["primitive", "macro"])
def test_padded_env_passes_the_pettingzoo_parallel_api_test(mode):
    parallel_api_test(make(mode, M, max_time=40.0), num_cycles=100)


@pytest.mark.parametrize("name", ["del", "greedy_frontier"])
def test_scripted_planners_play_the_same_episode_padded(name):
    results = []
    for extra in ({}, {"max_robots": 6}):
        env = base.make_env(name, **SMALL, **extra)
        m = base.run_episode(env, base.make_team(name, env), seed=11)
        results.append((m["success"], m["mission_time"], m["distance"], m["decisions"]))
    assert results[0] == results[1]
