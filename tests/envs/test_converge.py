"""converge-v0 specifics: scenarios, dynamics, success, determinism, and the no-leak test."""

import subprocess
import sys
from pathlib import Path

import numpy as np
import pettingzoo
import pytest

import epizoo  # noqa: F401  (registers the ids)
from epizoo.envs.converge import ConvergeEnv
from epizoo.envs.converge_config import from_dict, make_converge_scenario
from tests.envs.rollout import feed_digest

ROOT = Path(__file__).resolve().parents[2]


def digest(preset: str, mode: str, seed: int, level: str = "measurements") -> str:
    import hashlib

    env = pettingzoo.make("parallel", "epizoo/converge-v0", scenario=preset, action_mode=mode,
                          observation_level=level)
    h = hashlib.sha256()
    obs, infos = env.reset(seed=seed)
    feed_digest(h, obs), feed_digest(h, infos), feed_digest(h, env.state())
    rng = np.random.default_rng(seed + 1)
    space = env.action_space("robot_0")
    while env.agents:
        if mode == "heading":
            acts = {a: rng.uniform(-1, 1, 2).astype(np.float32) for a in env.agents}
        else:
            acts = {a: int(rng.integers(space.n)) for a in env.agents}
        for part in env.step(acts):
            feed_digest(h, part)
        feed_digest(h, env.state())
    return h.hexdigest()


@pytest.mark.parametrize("mode", ["primitive", "goal", "heading"])
def test_same_seed_same_100_iterations(mode):
    assert digest("distinct", mode, 5) == digest("distinct", mode, 5)
    assert digest("distinct", mode, 5) != digest("distinct", mode, 6)


def test_same_seed_same_episode_across_processes():
    here = digest("rendezvous", "heading", 11, "posterior")
    code = ("from tests.envs.test_converge import digest; "
            "print(digest('rendezvous', 'heading', 11, 'posterior'))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         cwd=ROOT, check=True)
    assert out.stdout.strip() == here


def test_scenario_overrides_round_trip_and_errors():
    s = make_converge_scenario("distinct", n_robots=4, n_goals=4)
    assert from_dict(s.to_dict()) == s
    assert len(s.configurations()) == 24  # 4! injective assignments
    assert make_converge_scenario("rendezvous", n_goals=5).configurations()[4] == (4, 4, 4)
    with pytest.raises(TypeError, match="unknown converge scenario field"):
        make_converge_scenario("rendezvous", n_robot=3)
    with pytest.raises(ValueError, match=r"n_goals=2 < n_robots=3"):
        make_converge_scenario("distinct", n_goals=2)
    with pytest.raises(ValueError, match=r"sensors=\('sonar',"):
        make_converge_scenario("rendezvous", n_robots=1, sensors=("sonar",))
    with pytest.raises(ValueError, match="unknown converge scenario preset"):
        make_converge_scenario("nope")
    with pytest.raises(ValueError, match="action_mode='waypoint'"):
        ConvergeEnv(action_mode="waypoint")


def test_bad_actions_raise_naming_the_value():
    env = ConvergeEnv("rendezvous", action_mode="heading")
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"not a heading"):
        env.step({a: np.array([2.0, 0.0]) for a in env.agents})
    env = ConvergeEnv("rendezvous", action_mode="goal")
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"not in Discrete\(3\)"):
        env.step({a: 3 for a in env.agents})


def test_goal_macro_reaches_the_configuration_and_terminates():
    env = ConvergeEnv("split", action_mode="goal", goal_positions=((5.0, 5.0), (25.0, 25.0)),
                      start_positions=((10.0, 5.0), (25.0, 20.0), (20.0, 25.0)))
    env.reset(seed=0)
    # Configuration (0, 1, 1): robot 0 to goal 0, robots 1 and 2 to goal 1 -- 5 m each.
    for t in range(1, 10):  # noqa: B007 (read after the loop)
        _, rew, term, _, infos = env.step({"robot_0": 0, "robot_1": 1, "robot_2": 1})
        if any(term.values()):
            break
    # 1 m/s, success within 1.5 m: 5 m away takes ceil(3.5) = 4 iterations.
    assert t == 4 and infos["robot_0"]["occupied"] == 0 and infos["robot_0"]["success"] == 1.0
    assert rew["robot_0"] > 1.0 - 0.01 and env.agents == []


def test_speed_is_capped_at_max_speed():
    env = ConvergeEnv("rendezvous", action_mode="heading")
    env.reset(seed=3)
    before = env.positions.copy()
    env.step({a: np.array([1.0, 1.0], np.float32) for a in env.agents})
    moved = np.linalg.norm(env.positions - before, axis=1)
    assert np.all(moved <= 1.0 + 1e-9) and np.any(moved > 0.99)


def test_sensors_are_drawn_per_episode_and_shape_the_measurement():
    env = ConvergeEnv("rendezvous", n_robots=5)
    kinds = set()
    for seed in range(10):
        obs, _ = env.reset(seed=seed)
        for i, a in enumerate(env.possible_agents):
            m = obs[a]["measurements"]
            is_range = env.sensors[i] == 1
            assert obs[a]["self"][2] == float(is_range)
            assert np.all(m[i] == 0)
            others = np.delete(m, i, axis=0)
            assert np.all(others[:, 3] == float(is_range))
            assert np.all((others[:, 0] > 0) == is_range)
            np.testing.assert_allclose(np.hypot(others[:, 1], others[:, 2]), 1.0, atol=1e-5)
        kinds.add(tuple(env.sensors))
    assert len(kinds) > 1


def test_range_measurement_matches_the_true_distance_within_the_noise():
    env = ConvergeEnv("rendezvous", n_robots=2, sensors=("range", "bearing"),
                      start_positions=((5.0, 5.0), (17.0, 10.0)))
    ranges, bearings = [], []
    for seed in range(200):
        obs, _ = env.reset(seed=seed)
        m = obs["robot_0"]["measurements"][1]
        ranges.append(m[0] * np.hypot(30, 30))
        bearings.append(np.arctan2(m[2], m[1]))
    assert abs(np.mean(ranges) - 13.0) < 0.15 and abs(np.std(ranges) - np.sqrt(0.5)) < 0.1
    true_b = np.arctan2(5.0, 12.0)
    assert abs(np.mean(bearings) - true_b) < 0.05 and abs(np.std(bearings) - np.sqrt(0.1)) < 0.04


@pytest.mark.parametrize("level", ["measurements", "posterior"])
def test_no_leak_a_teammates_true_state_reaches_me_only_through_my_sensor(level):
    """Freeze robot 0's reading of robot 1, move robot 1 elsewhere: robot 0 sees no difference."""
    frozen = np.array([0.3, 0.6, 0.8, 1.0])

    def patched(env):
        real = env.sense

        def sense(i, j):
            return frozen.copy() if (i, j) == (0, 1) else real(i, j)

        env.sense = sense
        return env

    a = patched(ConvergeEnv("rendezvous", action_mode="heading", observation_level=level,
                            sensors=("range", "range", "bearing")))
    b = patched(ConvergeEnv("rendezvous", action_mode="heading", observation_level=level,
                            sensors=("range", "range", "bearing")))
    oa, _ = a.reset(seed=4)
    ob, _ = b.reset(seed=4)
    b.positions[1] = [29.0, 29.0]  # robot 1's true state differs, robot 0's reading of it not
    rng = np.random.default_rng(0)
    differs_for_2 = False
    for _ in range(15):
        acts = {ag: rng.uniform(-1, 1, 2).astype(np.float32) for ag in a.agents}
        oa, *_ = a.step(acts)
        ob, *_ = b.step(acts)
        for key in oa["robot_0"]:
            np.testing.assert_array_equal(oa["robot_0"][key], ob["robot_0"][key], err_msg=key)
        differs_for_2 |= not np.array_equal(oa["robot_2"]["measurements"],
                                            ob["robot_2"]["measurements"])
    assert differs_for_2  # the control: robot 2's own sensor does see robot 1 moved


@pytest.mark.parametrize("preset", ["rendezvous", "distinct", "split"])
@pytest.mark.parametrize("mode", ["primitive", "goal", "heading"])
def test_pettingzoo_seed_test(preset, mode):
    from pettingzoo.test import parallel_seed_test

    def env_fn():
        return ConvergeEnv(preset, action_mode=mode, observation_level="posterior")

    parallel_seed_test(env_fn, num_cycles=50)
