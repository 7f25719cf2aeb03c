"""The SB3 path: flat-observation and mask-fallback wrappers, and train/sb3_ppo.py end to end."""

from __future__ import annotations

import csv
import importlib.util
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from pettingzoo.test import parallel_api_test
from pettingzoo.utils.wrappers import BaseParallelWrapper

from epizoo.envs.gossip import GossipEnv
from epizoo.envs.macros import CONTINUE, EXPLORE, HOME, MEET
from epizoo.policies import run_episode
from epizoo.wrappers import (
    EpisodeStatistics,
    FlattenObservation,
    MaskFallback,
    fallback_action,
    flatten_observation,
)

ROOT = Path(__file__).resolve().parents[2]
SCRIPT = ROOT / "train" / "sb3_ppo.py"

import stable_baselines3  # noqa: E402, F401  (the train extra: a missing one fails loudly)
import supersuit  # noqa: E402, F401


def laptop(**kw) -> GossipEnv:
    return GossipEnv("laptop", action_mode="macro", **kw)


class Spy(BaseParallelWrapper):
    """Records the actions that reach the wrapped env."""

    def step(self, actions):
        self.seen = dict(actions)
        return self.env.step(actions)


@pytest.mark.parametrize("stack", ["flat", "fallback", "stats"])
def test_wrappers_pass_parallel_api_test(stack):
    env = FlattenObservation(laptop(max_time=60.0))
    if stack != "flat":
        env = MaskFallback(env)
    if stack == "stats":
        env = EpisodeStatistics(env)
    parallel_api_test(env, num_cycles=200)


def test_flat_observation_has_the_documented_layout_and_the_env_mask_last():
    raw, flat = laptop(), FlattenObservation(laptop())
    s = raw.spec
    n, t, b = s.robots.n_robots, s.tasks.max_tasks, len(s.faults.hypotheses)
    h, w = raw.observation_space("robot_0")["map"].shape
    n_macros = raw.action_space("robot_0").n
    size = 8 + h * w + n * 5 + t * (7 + n) + n + n * b * 4 + n * 3 + n_macros
    assert size == 500  # laptop: the number in the epizoo.wrappers docstring
    space = flat.observation_space("robot_0")
    assert space.shape == (size,) and space.dtype == np.float32
    assert flat.observation_space("robot_1") is flat.observation_space("robot_1")
    assert list(flat.layout.blocks)[-1] == "action_mask"
    o_raw, _ = raw.reset(seed=4)
    o_flat, infos = flat.reset(seed=4)
    rng = np.random.default_rng(0)
    for _ in range(12):
        if not raw.agents:
            break
        for a in raw.agents:
            v = o_flat[a]
            assert v.shape == (size,) and v.dtype == np.float32 and space.contains(v)
            np.testing.assert_array_equal(v[-n_macros:], o_raw[a]["action_mask"])
            np.testing.assert_array_equal(infos[a]["action_mask"], o_raw[a]["action_mask"])
            np.testing.assert_array_equal(v, flatten_observation(o_raw[a]))
            for k, block in flat.layout.unflatten(v).items():
                np.testing.assert_array_equal(block, o_raw[a][k].astype(np.float32))
        acts = {a: int(rng.choice(np.flatnonzero(o_raw[a]["action_mask"]))) for a in raw.agents}
        o_raw, *_ = raw.step(acts)
        o_flat, _, _, _, infos = flat.step(acts)


def test_fallback_action_rules():
    mid = np.zeros(9, dtype=np.int8)
    mid[CONTINUE] = 1
    assert fallback_action(mid, 5) == (CONTINUE, True)
    assert fallback_action(mid, CONTINUE) == (CONTINUE, False)
    deciding = np.zeros(9, dtype=np.int8)
    deciding[[EXPLORE, HOME, MEET]] = 1
    assert fallback_action(deciding, CONTINUE) == (EXPLORE, True)
    assert fallback_action(deciding, np.int64(MEET)) == (MEET, False)
    deciding[EXPLORE] = 0
    assert fallback_action(deciding, 8) == (HOME, True)
    for bad in (9, -1, 1.5, [1, 2]):
        with pytest.raises(ValueError):
            fallback_action(deciding, bad)


def test_invalid_actions_never_reach_the_env_and_are_counted():
    env = MaskFallback(spy := Spy(FlattenObservation(laptop())))
    n_macros = env.action_space("robot_0").n
    rng = np.random.default_rng(0)
    for seed in (0, 1):
        obs, infos = env.reset(seed=seed)
        assert all(i["invalid_actions"] == 0 for i in infos.values())
        fed, steps = dict.fromkeys(env.possible_agents, 0), 0
        while env.agents:
            masks = {a: obs[a][-n_macros:] > 0.5 for a in env.agents}
            acts = {a: int(rng.choice(np.flatnonzero(~m))) for a, m in masks.items()}
            obs, _, _, _, infos = env.step(acts)  # a masked action would raise ValueError
            steps += 1
            for a, m in masks.items():
                fed[a] += 1
                assert m[spy.seen[a]] and spy.seen[a] == fallback_action(m, acts[a])[0]
                assert infos[a]["invalid_action"] == 1.0
                assert infos[a]["invalid_actions"] == fed[a]
            assert steps < 500
        assert steps > 1  # the episode ended (terminated or truncated), every agent at once


def test_valid_actions_pass_through_unchanged():
    env = MaskFallback(spy := Spy(FlattenObservation(laptop())))
    n_macros = env.action_space("robot_0").n
    rng = np.random.default_rng(1)
    obs, _ = env.reset(seed=2)
    while env.agents:
        acts = {a: int(rng.choice(np.flatnonzero(obs[a][-n_macros:]))) for a in env.agents}
        obs, _, _, _, infos = env.step(acts)
        assert spy.seen == acts
        assert all(infos[a]["invalid_actions"] == 0 for a in infos)


def test_episode_statistics_report_the_last_step():
    env = EpisodeStatistics(MaskFallback(FlattenObservation(laptop())))
    env.reset(seed=3)
    total, infos = 0.0, {}
    while env.agents:
        _, rewards, _, _, infos = env.step(dict.fromkeys(env.agents, CONTINUE))
        total += rewards["robot_0"]
    ep = infos["robot_0"]["episode"]
    assert ep["r"] == pytest.approx(total)
    assert ep["mission_time"] == infos["robot_0"]["mission_time"] > 0
    assert ep["success"] == infos["robot_0"]["success"]


@pytest.fixture(scope="module")
def trained(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("sb3")
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    cmd = [sys.executable, str(SCRIPT), "--preset", "laptop", "--total-timesteps", "300",
           "--n-envs", "1", "--seed", "0", "--eval-seeds", "1", "--out", str(out)]
    proc = subprocess.run(cmd, cwd=ROOT, env=env, capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-4000:]
    assert "success rate" in proc.stdout
    return out


def test_script_runs_end_to_end(trained):
    assert (trained / "model.zip").stat().st_size > 0
    with open(trained / "episodes.csv") as f:
        rows = list(csv.DictReader(f))
    assert rows, "no episode finished in 300 timesteps"
    assert set(rows[0]) >= {"timesteps", "return", "mission_time", "success", "invalid_actions"}
    assert all(float(r["mission_time"]) > 0 for r in rows)
    assert (trained / "eval.csv").exists()


def _script():
    spec = importlib.util.spec_from_file_location("sb3_ppo_under_test", SCRIPT)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_saved_model_plays_an_episode_with_valid_actions_only(trained):
    import torch

    torch.set_num_threads(1)
    script = _script()
    env = laptop()
    team = script.load_sb3_team(trained / "model.zip", env)
    assert all(p.model is team["robot_0"].model for p in team.values())  # one shared model
    seen = []

    def check(agent, obs, view, action):
        assert view is None  # SB3Policy.needs_view is False
        assert obs["action_mask"][action], (agent, action)
        seen.append(action)

    m = run_episode(env, team, seed=10_000, recorder=check)
    assert m["steps"] > 0 and len(seen) >= m["steps"] * len(env.possible_agents)
    one = script.load_sb3_policy(trained / "model.zip", "robot_1", env.spec)
    obs, _ = env.reset(seed=10_001)
    assert obs["robot_1"]["action_mask"][one.act(obs["robot_1"], None)]


def test_a_new_model_records_its_scenario_and_refuses_another(trained):
    from epizoo.config import make_scenario
    from epizoo.policies.learned import SB3_META_ATTR, SB3Policy, _load_model

    model = _load_model(trained / "model.zip")
    record = getattr(model, SB3_META_ATTR)
    assert record["scenario"] == make_scenario("laptop").to_dict()
    assert record["n_actions"] == laptop().action_space("robot_0").n
    other = make_scenario("laptop", n_obstacles=(0, 0))
    with pytest.raises(ValueError, match=r"n_obstacles: \[2, 5\] -> \[0, 0\]"):
        SB3Policy("robot_0", other, path=str(trained / "model.zip"))
    crop = GossipEnv("laptop", action_mode="macro", belief_order=2)  # another observation
    policy = SB3Policy("robot_0", crop.spec, path=str(trained / "model.zip"))
    obs, _ = crop.reset(seed=1)
    with pytest.raises(ValueError, match=r"trained on observations .*beliefs2"):
        policy.act(obs["robot_0"], None)


def test_the_shipped_model_still_loads_and_checks_its_spaces():
    from epizoo.policies import learned
    from epizoo.policies.learned import SB3Policy

    learned._MODELS.clear()  # a model loaded earlier in this process has warned already
    path = str(ROOT / "docs" / "results" / "laptop_sb3" / "model.zip")
    with pytest.warns(UserWarning, match="records no training scenario"):
        policy = SB3Policy("robot_0", laptop().spec, path=path)
    env = laptop()
    obs, _ = env.reset(seed=1000)
    assert obs["robot_0"]["action_mask"][policy.act(obs["robot_0"], None)]
    bigger = GossipEnv("laptop", action_mode="macro", n_robots=4)
    p4 = SB3Policy("robot_0", bigger.spec, path=path)
    obs, _ = bigger.reset(seed=1000)
    with pytest.raises(ValueError, match=r"flat observations of shape \(\d+,\) with 9 macros"):
        p4.act(obs["robot_0"], None)


@pytest.fixture(scope="module")
def trained_maskable(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("maskable")
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    cmd = [sys.executable, str(SCRIPT), "--algo", "maskable", "--preset", "laptop",
           "--total-timesteps", "300", "--n-envs", "1", "--seed", "0", "--eval-seeds", "1",
           "--out", str(out)]
    proc = subprocess.run(cmd, cwd=ROOT, env=env, capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-4000:]
    return out


def test_maskable_ppo_never_samples_a_forbidden_macro(trained_maskable):
    # The fallback wrapper is still in the pipeline and counts replacements: with
    # MaskablePPO reading the masks, there are none, in training or in evaluation.
    with open(trained_maskable / "episodes.csv") as f:
        rows = list(csv.DictReader(f))
    assert rows and all(int(r["invalid_actions"]) == 0 for r in rows)
    with open(trained_maskable / "eval.csv") as f:
        assert all(int(r["invalid_actions"]) == 0 for r in csv.DictReader(f))


def test_maskable_model_plays_as_sb3_maskable_with_valid_actions(trained_maskable):
    from epizoo.policies import make_team

    env = laptop()
    team = make_team("sb3_maskable", env, path=str(trained_maskable / "model.zip"))
    checked = []

    def check(agent, obs, view, action):
        assert obs["action_mask"][action], (agent, action)
        checked.append(action)

    m = run_episode(env, team, seed=10_002, recorder=check)
    assert checked and m["steps"] > 0
    assert sum(p.invalid_actions for p in team.values()) == 0
