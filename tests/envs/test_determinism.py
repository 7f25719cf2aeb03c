"""Same seed, same episode, bit for bit — over 200 steps, in and across processes."""

import subprocess
import sys
from pathlib import Path

import numpy as np
import pettingzoo
import pytest

from epizoo.config import PRESETS
from tests.envs.rollout import rollout_digest

MODES = ("primitive", "waypoint")
ROOT = Path(__file__).resolve().parents[2]


@pytest.mark.parametrize("preset", sorted(PRESETS))
@pytest.mark.parametrize("mode", MODES)
def test_same_seed_same_200_steps(preset, mode):
    assert rollout_digest(preset, mode, seed=7) == rollout_digest(preset, mode, seed=7)


@pytest.mark.parametrize("mode", MODES)
def test_same_seed_same_episode_across_processes(mode):
    here = rollout_digest("hetero", mode, seed=11)
    out = subprocess.run([sys.executable, "-m", "tests.envs.rollout", "hetero", mode, "11"],
                         capture_output=True, text=True, cwd=ROOT, check=True)
    assert out.stdout.strip() == here


def test_different_seed_gives_a_different_map_and_episode():
    env = pettingzoo.make("parallel", "epizoo/gossip-v0", scenario="multi_task")
    env.reset(seed=1)
    a = env.world.occupancy.copy()
    env.reset(seed=2)
    assert not np.array_equal(a, env.world.occupancy)
    assert rollout_digest("multi_task", "primitive", 1) != rollout_digest("multi_task",
                                                                          "primitive", 2)


def test_reset_with_the_same_seed_replays_on_the_same_env_object():
    env = pettingzoo.make("parallel", "epizoo/gossip-v0", scenario="coverage", n_faults=2)
    runs = []
    for _ in range(2):
        env.reset(seed=5)
        traj = []
        for t in range(100):
            obs, *_ = env.step({a: (t * 7 + i) % 9 for i, a in enumerate(env.agents)})
            traj.append(np.concatenate([obs[a]["self"] for a in sorted(obs)]))
        runs.append(np.stack(traj))
    assert np.array_equal(runs[0], runs[1])


def test_unseeded_resets_continue_the_last_seeded_stream():
    def episodes():
        env = pettingzoo.make("parallel", "epizoo/gossip-v0", scenario="coverage")
        env.reset(seed=9)
        maps = []
        for _ in range(3):
            env.reset()
            maps.append(env.world.occupancy.copy())
        return maps

    a, b = episodes(), episodes()
    assert all(np.array_equal(x, y) for x, y in zip(a, b, strict=True))
    assert not np.array_equal(a[0], a[1])
