"""PettingZoo's own checkers, over every registered id, preset and action mode."""

import pickle

import numpy as np
import pettingzoo
import pytest
from pettingzoo.test import api_test, parallel_api_test, render_test

import epizoo  # noqa: F401  (registers the ids)
from epizoo.config import PRESETS
from epizoo.envs.converge_config import PRESETS as CONVERGE_PRESETS
from epizoo.registration import ENV_IDS

# Per id: its presets, the action modes a random agent can drive, and a short-episode override.
SUITES = {
    "epizoo/gossip-v0": (sorted(PRESETS), ("primitive", "waypoint"), "max_time"),
    "epizoo/converge-v0": (sorted(CONVERGE_PRESETS), ("primitive", "goal", "heading"),
                           "max_iterations"),
}
CASES = [(i, p, m) for i in ENV_IDS for p in SUITES[i][0] for m in SUITES[i][1]]
PRESET_CASES = [(i, p) for i in ENV_IDS for p in SUITES[i][0]]


def short(env_id, seconds):
    """Keyword that caps an episode at about ``seconds`` (1 s iterations in converge-v0)."""
    return {SUITES[env_id][2]: seconds if SUITES[env_id][2] == "max_time" else int(seconds)}


def make(env_id, preset, mode, **kw):
    return pettingzoo.make("parallel", env_id, scenario=preset, action_mode=mode, **kw)


def test_every_registered_id_has_a_suite():
    assert set(SUITES) == set(ENV_IDS)


@pytest.mark.parametrize("env_id, preset, mode", CASES)
def test_parallel_api(env_id, preset, mode):
    parallel_api_test(make(env_id, preset, mode, **short(env_id, 60.0)), num_cycles=200)


@pytest.mark.parametrize("env_id, preset, mode", CASES)
def test_aec_api(env_id, preset, mode):
    env = pettingzoo.make("aec", env_id, scenario=preset, action_mode=mode,
                          **short(env_id, 30.0))
    api_test(env, num_cycles=60)


@pytest.mark.parametrize("env_id, preset", PRESET_CASES)
def test_render_rgb_array_headless(env_id, preset):
    def env_fn(render_mode=None):  # PettingZoo's render_test drives the AEC form
        return pettingzoo.make("aec", env_id, scenario=preset, render_mode=render_mode,
                               max_cycles=3)

    render_test(env_fn)
    env = make(env_id, preset, SUITES[env_id][1][0], render_mode="rgb_array")
    env.reset(seed=0)
    frame = env.render()
    assert frame.dtype == np.uint8 and frame.ndim == 3 and frame.shape[2] == 3


@pytest.mark.parametrize("env_id, preset, mode", CASES)
def test_max_cycles_truncates_everyone_at_once(env_id, preset, mode):
    env = make(env_id, preset, mode, max_cycles=4)
    env.reset(seed=0)
    for step in range(1, 10):
        _, _, term, trunc, _ = env.step({a: env.action_space(a).sample() for a in env.agents})
        if step < 4:
            assert env.agents and not any(trunc.values())
        else:
            assert all(trunc.values()) and not any(term.values()) and env.agents == []
            break
    assert step == 4
    aec = pettingzoo.make("aec", env_id, scenario=preset, action_mode=mode, max_cycles=4)
    aec.reset(seed=0)
    counts = dict.fromkeys(aec.possible_agents, 0)
    for agent in aec.agent_iter():
        counts[agent] += 1
        done = aec.terminations[agent] or aec.truncations[agent]
        aec.step(None if done else aec.action_space(agent).sample())
    assert set(counts.values()) == {5}  # 4 actions + the final done step


@pytest.mark.parametrize("env_id, preset, mode", CASES)
def test_pickle_round_trip_gives_the_same_episode(env_id, preset, mode):
    env = make(env_id, preset, mode)
    clone = pickle.loads(pickle.dumps(env))
    a, _ = env.reset(seed=3)
    b, _ = clone.reset(seed=3)
    for agent in a:
        for key in a[agent]:
            assert np.array_equal(a[agent][key], b[agent][key])
    assert clone.spec == env.spec and clone.action_mode == env.action_mode


def test_time_truncation_at_max_time():
    env = make("epizoo/gossip-v0", "coverage", "primitive", max_time=5.0, dt=0.5)
    env.reset(seed=0)
    for step in range(1, 100):  # noqa: B007 (read after the loop)
        _, _, _, trunc, infos = env.step({a: 0 for a in env.agents})
        if any(trunc.values()):
            break
    assert step == 10 and infos["robot_0"]["mission_time"] == pytest.approx(5.0)


def test_registered_for_both_apis():
    for env_id in ENV_IDS:
        assert env_id in pettingzoo.parallel_registry and env_id in pettingzoo.aec_registry


def test_spaces_are_the_same_object_every_call():
    env = make("epizoo/gossip-v0", "hetero", "waypoint")
    for a in env.possible_agents:
        assert env.observation_space(a) is env.observation_space(a)
        assert env.action_space(a) is env.action_space(a)
    assert env.observation_space("robot_0") is env.observation_space("robot_1")


def test_no_graphics_imported_without_render_mode():
    import subprocess
    import sys

    code = ("import sys, epizoo, pettingzoo; e = pettingzoo.make('parallel', 'epizoo/gossip-v0');"
            "e.reset(seed=0); e.step({a: 1 for a in e.agents});"
            "mods = ('pygame', 'matplotlib', 'PIL', 'epizoo.render');"
            "bad = [m for m in mods if m in sys.modules];"
            "print(bad); sys.exit(1 if bad else 0)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert out.returncode == 0, out.stdout + out.stderr


def test_module_exports_parallel_aec_and_raw_forms():
    from pettingzoo.utils.wrappers import OrderEnforcingWrapper

    from epizoo.envs import gossip

    assert isinstance(gossip.env(), OrderEnforcingWrapper)
    assert not isinstance(gossip.raw_env(), OrderEnforcingWrapper)
    assert isinstance(gossip.parallel_env(), gossip.GossipEnv)
