"""GossipVectorEnv(lockstep=True): one dt of every env per frame, CONTINUE frames between
an env's decisions, and exactly the default env's episodes once those are left out."""

from __future__ import annotations

import copy
import pickle

import numpy as np
import pytest

from epizoo.envs.macros import CONTINUE
from epizoo.vector import GossipVectorEnv
from tests.vector.steps import step_alike

KW = dict(action_mode="macro", autoreset=True, max_time=45.0)


def chosen(obs: dict, info: dict) -> np.ndarray:
    """A deterministic policy of the observation alone: a valid macro per robot picked by
    the mission time, so lockstep and default runs choose alike at the same decision."""
    mask = obs["action_mask"].astype(bool)
    out = np.zeros(mask.shape[:2], dtype=np.int64)
    for e in range(mask.shape[0]):
        for i in range(mask.shape[1]):
            valid = np.flatnonzero(mask[e, i])
            out[e, i] = valid[(int(info["mission_time"][e, i] * 10) + 3 * i) % len(valid)]
    return out


def frames(venv: GossipVectorEnv, n: int, seed: int) -> list[list[tuple]]:
    """Each env's frames in which its step ended (all of them without lockstep), until
    every env has ``n``: (obs, reward, terminated, truncated, info) rows."""
    obs, info = venv.reset(seed=seed)
    out: list[list[tuple]] = [[] for _ in range(venv.num_envs)]
    while min(len(rows) for rows in out) < n:
        obs, reward, term, trunc, info = venv.step(chosen(obs, info))
        # A CONTINUE frame lasts 0 s (an autoreset row shows the next episode's first infos)
        ended_step = (info["duration"][:, 0] > 0) | term | trunc
        for e in np.flatnonzero(ended_step | ~np.bool_(venv.lockstep)):
            out[e].append(({k: v[e] for k, v in obs.items()}, reward[e], term[e], trunc[e],
                           {k: info[k][e] for k in info if not k.startswith("final")}))
    return [rows[:n] for rows in out]


def assert_same(a: tuple, b: tuple) -> None:
    for part_a, part_b in zip(a, b, strict=True):
        if isinstance(part_a, dict):
            assert part_a.keys() == part_b.keys()
            for k in part_a:
                np.testing.assert_array_equal(part_a[k], part_b[k], err_msg=k)
        else:
            assert part_a == part_b


def test_leaving_out_the_continue_frames_gives_the_default_episodes() -> None:
    plain = frames(GossipVectorEnv("laptop", 3, **KW), 40, seed=17)
    lock = frames(GossipVectorEnv("laptop", 3, lockstep=True, **KW), 40, seed=17)
    assert any(row[2] or row[3] for rows in plain for row in rows)  # resets are covered
    for rows_p, rows_l in zip(plain, lock, strict=True):
        for p, q in zip(rows_p, rows_l, strict=True):
            assert_same(p, q)


def test_a_continue_frame_shows_no_decision_no_reward_and_only_continue() -> None:
    venv = GossipVectorEnv("laptop", 4, lockstep=True, **KW)
    obs, info = venv.reset(seed=2)
    seen_continue = seen_decision = 0
    for _ in range(60):
        obs, reward, term, trunc, info = venv.step(chosen(obs, info))
        goes_on = (info["duration"][:, 0] == 0) & ~(term | trunc)
        for e in np.flatnonzero(goes_on):
            seen_continue += 1
            assert reward[e] == 0.0 and not term[e] and not trunc[e]
            assert not info["decision"][e].any()
            allowed = np.zeros_like(obs["action_mask"][e])
            allowed[:, CONTINUE] = 1
            np.testing.assert_array_equal(obs["action_mask"][e], allowed)
        for e in np.flatnonzero(~goes_on & ~(term | trunc)):
            seen_decision += 1
            assert info["decision"][e].any()  # the step ended: some robot decides
    assert seen_continue > seen_decision > 0


def test_an_env_in_a_continue_frame_refuses_a_new_macro() -> None:
    venv = GossipVectorEnv("laptop", 2, lockstep=True, **KW)
    obs, info = venv.reset(seed=4)
    for _ in range(50):
        obs, _, _, _, info = venv.step(chosen(obs, info))
        goes_on = np.flatnonzero(info["duration"][:, 0] == 0)
        if goes_on.size:
            break
    bad = chosen(obs, info)
    bad[goes_on[0], 0] = 1  # EXPLORE
    with pytest.raises(ValueError, match="macro 1 for robot_0 is not valid now"):
        venv.step(bad)


def test_lockstep_is_for_macro_mode_only() -> None:
    with pytest.raises(ValueError, match="lockstep=True with action_mode='primitive'"):
        GossipVectorEnv("laptop", 2, action_mode="primitive", lockstep=True)


def test_copies_mid_step_continue_every_envs_step() -> None:
    venv = GossipVectorEnv("laptop", 3, lockstep=True, **KW)
    obs, info = venv.reset(seed=9)
    for _ in range(7):
        obs, _, _, _, info = venv.step(chosen(obs, info))
    assert any(run is not None for run in venv._runs)  # some env is inside its step
    clones = [copy.deepcopy(venv), pickle.loads(pickle.dumps(venv))]
    for _ in range(25):
        expected = step_alike(venv, clones, chosen(obs, info))
        obs, info = expected[0], expected[4]


def test_a_reset_ends_the_step_going_on() -> None:
    venv = GossipVectorEnv("laptop", 2, lockstep=True, **KW)
    obs, info = venv.reset(seed=6)
    while True:
        obs, _, _, _, info = venv.step(chosen(obs, info))
        if (info["duration"][:, 0] == 0).all():
            break
    obs, info = venv.reset(mask=np.array([True, False]))
    assert venv._runs[0] is None and venv._runs[1] is not None
    assert info["decision"][0].all() and not info["decision"][1].any()
    venv.step(chosen(obs, info))  # env 0 starts its first step, env 1 goes on
