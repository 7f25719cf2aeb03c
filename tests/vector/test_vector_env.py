"""GossipVectorEnv: E envs in one batch play exactly the episodes E GossipEnvs play."""

from __future__ import annotations

import copy
import hashlib
import pickle
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from epizoo.envs.gossip import GossipEnv
from epizoo.vector import GossipVectorEnv
from tests.envs.rollout import feed_digest
from tests.vector.steps import step_alike

ROOT = Path(__file__).resolve().parents[2]
SMALL = dict(n_robots=3, width=20.0, height=20.0, n_obstacles=(2, 4), n_tasks=2, max_tasks=2,
             total_required_max=3, max_time=60.0)
MODES = ("primitive", "waypoint", "macro")


def single_step(env: GossipEnv, row: np.ndarray):
    """One GossipEnv.step with the vector env's action row, results as arrays."""
    acts = {a: row[i] for i, a in enumerate(env.possible_agents)}
    obs, rewards, terms, truncs, infos = env.step(acts)
    blocks = {k: np.stack([obs[a][k] for a in env.possible_agents]) for k in obs["robot_0"]}
    info = {k: np.array([infos[a][k] for a in env.possible_agents]) for k in infos["robot_0"]}
    return blocks, rewards["robot_0"], terms["robot_0"], truncs["robot_0"], info


def assert_rows_equal(batch: dict, e: int, single: dict) -> None:
    assert set(batch) == set(single)
    for k, v in single.items():
        np.testing.assert_array_equal(batch[k][e], v, err_msg=k)
        assert batch[k].dtype == np.asarray(v).dtype, k


@pytest.mark.parametrize("E", [1, 3])  # a vector env of one takes its env's own blocks
@pytest.mark.parametrize("mode", MODES)
def test_each_env_plays_the_single_envs_episode(mode: str, E: int) -> None:
    seed = 11
    venv = GossipVectorEnv("multi_task", E, action_mode=mode, **SMALL)
    singles = [GossipEnv("multi_task", action_mode=mode, **SMALL) for _ in range(E)]
    obs, info = venv.reset(seed=seed)
    for e, env in enumerate(singles):
        o, i = env.reset(seed=seed + e)  # Gymnasium's vector rule: env e gets seed + e
        assert_rows_equal(obs, e, {k: np.stack([o[a][k] for a in env.possible_agents])
                                   for k in o["robot_0"]})
        assert_rows_equal(info, e, {k: np.array([i[a][k] for a in env.possible_agents])
                                    for k in i["robot_0"]})
    rng = np.random.default_rng(0)
    for _ in range(25):
        actions = venv.sample_actions(rng)
        obs, reward, term, trunc, info = venv.step(actions)
        for e, env in enumerate(singles):
            blocks, r, te, tr, inf = single_step(env, actions[e])
            assert_rows_equal(obs, e, blocks)
            assert_rows_equal(info, e, inf)
            assert (reward[e], term[e], trunc[e]) == (r, te, tr)
        np.testing.assert_array_equal(venv.state(), np.stack([s.state() for s in singles]))
        if (term | trunc).any():
            break


def test_partial_reset_leaves_the_other_envs_running() -> None:
    venv = GossipVectorEnv("laptop", 2, action_mode="macro")
    twin = GossipVectorEnv("laptop", 2, action_mode="macro")
    venv.reset(seed=5), twin.reset(seed=5)
    rng_a, rng_b = np.random.default_rng(1), np.random.default_rng(1)
    for _ in range(4):
        venv.step(venv.sample_actions(rng_a)), twin.step(twin.sample_actions(rng_b))
    obs, info = venv.reset(mask=np.array([True, False]))
    assert info["mission_time"][0].max() == 0.0 and info["mission_time"][1].min() > 0.0
    fresh = GossipEnv("laptop", action_mode="macro")
    fresh.reset(seed=5)
    fresh_next, _ = fresh.reset()  # env 0's stream, continued without a seed
    np.testing.assert_array_equal(obs["map"][0], np.stack([fresh_next[a]["map"]
                                                           for a in fresh.possible_agents]))
    # env 1 was not touched: it keeps stepping exactly as its twin does
    for _ in range(3):
        a = venv.sample_actions(rng_a)
        b = twin.sample_actions(rng_b)
        a[1] = b[1]
        o1 = venv.step(a)[0]
        o2 = twin.step(b)[0]
        np.testing.assert_array_equal(o1["beliefs"][1], o2["beliefs"][1])


def run_to_end(venv: GossipVectorEnv, rng: np.random.Generator, limit: int = 400):
    for _ in range(limit):
        out = venv.step(venv.sample_actions(rng))
        if (out[2] | out[3]).any():
            return out
    raise AssertionError("no episode ended")


def test_autoreset_starts_the_next_episode_and_keeps_the_last_frame() -> None:
    kw = dict(action_mode="macro", max_time=40.0)
    auto = GossipVectorEnv("laptop", 2, autoreset=True, **kw)
    auto.reset(seed=3)
    obs, _, term, trunc, info = run_to_end(auto, np.random.default_rng(2))
    ended = term | trunc
    e = int(np.flatnonzero(ended)[0])
    assert info["final_info"]["mission_time"][e].min() >= 40.0 - 1e-9 or term[e]
    assert info["mission_time"][e].max() == 0.0  # the returned row is the new episode's
    fresh = GossipEnv("laptop", **kw)
    fresh.reset(seed=3 + e)
    first, _ = fresh.reset()
    np.testing.assert_array_equal(obs["map"][e], np.stack([first[a]["map"]
                                                           for a in fresh.possible_agents]))
    for k in (~ended).nonzero()[0]:
        np.testing.assert_array_equal(info["final_obs"]["map"][k], obs["map"][k])
    auto.step(auto.sample_actions(np.random.default_rng(0)))  # no reset needed


def test_stepping_an_ended_env_without_autoreset_raises() -> None:
    venv = GossipVectorEnv("laptop", 2, action_mode="macro", max_time=40.0)
    venv.reset(seed=3)
    rng = np.random.default_rng(2)
    _, _, term, trunc, _ = run_to_end(venv, rng)
    ended = np.flatnonzero(term | trunc).tolist()
    with pytest.raises(RuntimeError, match=str(ended)):
        venv.step(venv.sample_actions(rng))
    venv.reset(mask=term | trunc)
    venv.step(venv.sample_actions(rng))


@pytest.mark.parametrize("kwargs, match", [
    (dict(num_envs=0), "num_envs=0"),
    (dict(num_envs=2.5), "num_envs=2.5"),
    (dict(num_envs=True), "num_envs=True"),
    (dict(num_envs=2, render_mode="human"), "render_mode='human'"),
])
def test_bad_construction_names_the_value(kwargs, match) -> None:
    with pytest.raises(ValueError, match=match):
        GossipVectorEnv("laptop", **kwargs)


def test_bad_calls_name_the_problem() -> None:
    venv = GossipVectorEnv("laptop", 2, action_mode="macro")
    with pytest.raises(RuntimeError, match="never reset"):
        venv.step(np.zeros((2, 3), dtype=int))
    with pytest.raises(ValueError, match="never reset"):
        venv.reset(mask=np.array([True, False]))
    venv.reset(seed=0)
    with pytest.raises(ValueError, match=r"expected \(2, 3, ...\)"):
        venv.step(np.zeros((3, 3), dtype=int))
    with pytest.raises(ValueError, match="one row per robot"):
        venv.step(np.zeros((2, 2), dtype=int))
    with pytest.raises(ValueError, match="macro 0 for robot_0 is not valid now"):
        venv.step(np.zeros((2, 3), dtype=int))  # CONTINUE while everyone must decide
    with pytest.raises(ValueError, match=r"mask has shape \(3,\)"):
        venv.reset(mask=np.ones(3, dtype=bool))
    with pytest.raises(ValueError, match=r"seed=\[1\]"):
        venv.reset(seed=[1])
    prim = GossipVectorEnv("laptop", 1, action_mode="primitive")
    prim.reset(seed=0)
    with pytest.raises(ValueError, match="not in Discrete"):
        prim.step(np.full((1, 3), 9))
    with pytest.raises(ValueError, match="macro mode only"):
        prim.action_masks()
    with pytest.raises(ValueError, match="not in Discrete"):
        prim.step(np.array([[0, -1, 2]]))
    way = GossipVectorEnv("laptop", 2, action_mode="waypoint")
    way.reset(seed=0)
    for bad in (np.nan, -1.0, 1e6):
        acts = np.full((2, 3, 2), 5.0)
        acts[1, 2, 0] = bad
        with pytest.raises(ValueError, match="robot_2 is not a waypoint in the map"):
            way.step(acts)


def vector_digest(seed: int, mode: str = "macro", steps: int = 30) -> str:
    venv = GossipVectorEnv("laptop", 3, action_mode=mode, autoreset=True, max_time=50.0)
    h = hashlib.sha256()
    obs, info = venv.reset(seed=seed)
    feed_digest(h, obs), feed_digest(h, info)
    rng = np.random.default_rng(seed)
    for _ in range(steps):
        obs, reward, term, trunc, info = venv.step(venv.sample_actions(rng))
        for part in (obs, reward, term, trunc, {k: v for k, v in info.items()
                                                 if not k.startswith("final")}):
            feed_digest(h, part)
        feed_digest(h, venv.state())
    return h.hexdigest()


def test_same_seed_same_batch_across_processes() -> None:
    code = (f"import sys; sys.path.insert(0, {str(ROOT)!r}); "
            "from tests.vector.test_vector_env import vector_digest; print(vector_digest(7))")
    other = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                           check=True, cwd=ROOT).stdout.strip()
    assert other == vector_digest(7)
    assert vector_digest(8) != other


def test_array_infos_are_copies_of_the_worlds_counters() -> None:
    env = GossipEnv("laptop", action_mode="primitive")
    env.reset_arrays(seed=0)
    _, _, _, _, info = env.step_arrays(np.full(3, 1))
    before = env.world.distance.copy()
    info["distance"][:] = -1.0
    np.testing.assert_array_equal(env.world.distance, before)


@pytest.mark.parametrize(("mode", "extra"), [
    ("primitive", dict(belief_order=2, max_robots=5)),
    ("macro", dict(map_view="crop", crop_cells=7, max_robots=4)),
    ("macro", dict(observe_intent=True, max_robots=4)),
    ("waypoint", dict(observation_level="oracle", belief_order=2)),
    ("primitive", dict(belief_order=0)),
])
def test_batched_observations_equal_the_single_envs_in_every_layout(mode, extra) -> None:
    """The vector env builds all E observations at once (epizoo.envs.frame.Frame): the
    same blocks as each env's own, with padding, second-order beliefs, cropped maps,
    the oracle ablation and no beliefs at all."""
    E, seed = 3, 5
    venv = GossipVectorEnv("multi_task", E, action_mode=mode, **SMALL, **extra)
    singles = [GossipEnv("multi_task", action_mode=mode, **SMALL, **extra) for _ in range(E)]
    venv.reset(seed=seed)
    for e, env in enumerate(singles):
        env.reset(seed=seed + e)
    rng = np.random.default_rng(3)
    for _ in range(12):
        actions = venv.sample_actions(rng)
        obs, _, term, trunc, _ = venv.step(actions)
        for e, env in enumerate(singles):
            assert_rows_equal(obs, e, single_step(env, actions[e])[0])
        if (term | trunc).any():
            break


@pytest.mark.parametrize("mode", ["primitive", "macro"])
def test_copies_mid_episode_continue_every_envs_episode(mode: str) -> None:
    """deepcopy and pickle of a vector env mid-episode step on exactly as the original
    (the copy stacks its envs' worlds into a batch of its own)."""
    venv = GossipVectorEnv("multi_task", 3, action_mode=mode, autoreset=True, **SMALL)
    venv.reset(seed=21)
    rng = np.random.default_rng(4)
    for _ in range(6):
        venv.step(venv.sample_actions(rng))
    clones = [copy.deepcopy(venv), pickle.loads(pickle.dumps(venv))]
    for _ in range(15):
        step_alike(venv, clones, venv.sample_actions(rng))
    for clone in clones:  # each copy steps its own worlds, not the original's
        assert all(env.world._batch is clone._batch for env in clone.envs)
        assert clone.envs[0].world is not venv.envs[0].world


@pytest.mark.parametrize(("scenario", "kw"), [
    ("multi_task", dict(n_robots=3, max_robots=5, max_time=40.0)),  # padded robot rows
    ("hetero", dict(n_faults=1, fault_window=(0.0, 0.1), max_time=40.0)),
])
def test_the_batched_critic_state_is_each_envs_own(scenario, kw) -> None:
    venv = GossipVectorEnv(scenario, 3, action_mode="macro", autoreset=True, **kw)
    venv.reset(seed=21)
    rng = np.random.default_rng(2)
    resets = 0
    for _ in range(40):
        _, _, term, trunc, _ = venv.step(venv.sample_actions(rng))
        resets += int((term | trunc).sum())
        state = venv.state()
        own = np.stack([env.state() for env in venv.envs])  # each world's own state()
        assert state.dtype == own.dtype == np.float32
        np.testing.assert_array_equal(state, own)
    assert resets > 0  # rows of new episodes are read too
