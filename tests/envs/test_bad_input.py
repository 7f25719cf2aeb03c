"""Bad input raises ValueError naming the value and what is allowed; nothing is clipped."""

import numpy as np
import pettingzoo
import pytest


def make(mode="primitive", **kw):
    env = pettingzoo.make("parallel", "epizoo/gossip-v0", scenario="multi_task",
                          action_mode=mode, **kw)
    env.reset(seed=0)
    return env


@pytest.mark.parametrize("bad", [9, -1, 2.5, "3", None, np.array([1, 2]), True])
def test_primitive_action_outside_the_space(bad):
    env = make()
    acts = {a: 0 for a in env.agents}
    acts["robot_1"] = bad
    with pytest.raises(ValueError, match=r"robot_1.*allowed: an integer 0\.\.8"):
        env.step(acts)


@pytest.mark.parametrize("bad", [[-0.1, 3.0], [3.0, 50.5], [1.0], [np.nan, 1.0], "here"])
def test_waypoint_outside_the_map(bad):
    env = make("waypoint")
    acts = {a: np.array([3.0, 3.0]) for a in env.agents}
    acts["robot_0"] = bad
    with pytest.raises(ValueError, match=r"robot_0.*allowed: \(x, y\)"):
        env.step(acts)


def test_waypoint_accepts_float64_and_lists():
    env = make("waypoint")
    env.step({a: ([3.0, 4.0] if i % 2 else np.array([5.0, 5.0])) for i, a in
              enumerate(env.agents)})


def test_unknown_agent_and_missing_agent():
    env = make()
    with pytest.raises(ValueError, match=r"unknown agent.*robot_9.*allowed"):
        env.step({**{a: 0 for a in env.agents}, "robot_9": 0})
    with pytest.raises(ValueError, match=r"no action for active agent.*robot_2"):
        env.step({a: 0 for a in env.agents if a != "robot_2"})


def test_actions_for_finished_agents_are_ignored_then_step_needs_reset():
    env = make(max_cycles=1)
    acts = {a: 0 for a in env.possible_agents}
    env.step(acts)
    assert env.agents == []
    with pytest.raises(RuntimeError, match="reset"):
        env.step(acts)


@pytest.mark.parametrize("kw, match", [
    (dict(action_mode="teleport"), "action_mode.*allowed"),
    (dict(render_mode="ascii"), "render_mode.*allowed"),
    (dict(max_cycles=0), "max_cycles"),
    (dict(required_robots=(6, 6)), "required_robots"),
    (dict(layout=("...", "...", "..#")), "home"),
])
def test_bad_constructor_arguments(kw, match):
    with pytest.raises(ValueError, match=match):
        pettingzoo.make("parallel", "epizoo/gossip-v0", scenario="multi_task", **kw)


def test_unknown_scenario_keyword_is_a_type_error():
    with pytest.raises(TypeError, match="allowed"):
        pettingzoo.make("parallel", "epizoo/gossip-v0", n_robtos=3)


@pytest.mark.parametrize("call", ["state", "agent_view", "step"])
def test_state_view_and_step_before_reset_raise_alike(call):
    env = pettingzoo.make("parallel", "epizoo/gossip-v0", scenario="laptop")
    args = {"state": (), "agent_view": ("robot_0",), "step": ({},)}[call]
    with pytest.raises(RuntimeError, match=rf"{call}\(\) called before reset\(\)"):
        getattr(env, call)(*args)


def test_spaces_of_an_unknown_agent_name_it_and_the_allowed_ones():
    env = make()
    for method in (env.action_space, env.observation_space):
        with pytest.raises(ValueError, match=r"unknown agent 'robot_9'.*allowed.*robot_0"):
            method("robot_9")


@pytest.mark.parametrize("bad", [[1.0], [1.0, 2.0, 3.0], [[1.0, 2.0]], 3.0])
def test_a_waypoint_of_the_wrong_shape_says_the_expected_shape(bad):
    env = make("waypoint")
    acts = {a: np.array([3.0, 3.0]) for a in env.agents}
    acts["robot_0"] = bad
    with pytest.raises(ValueError, match=r"robot_0 has shape .*expected shape \(2,\)"):
        env.step(acts)


@pytest.mark.parametrize("kw", [dict(max_cycles="3"), dict(max_cycles=2.5), dict(belief_order=True),
                                dict(belief_order=1.0), dict(macro_max_time=float("nan")),
                                dict(macro_max_time="30")])
def test_env_arguments_of_the_wrong_type_are_refused_by_name(kw):
    (name, value), = kw.items()
    with pytest.raises(ValueError, match=rf"{name}=.*allowed"):
        pettingzoo.make("parallel", "epizoo/gossip-v0", scenario="laptop", action_mode="macro",
                        **kw)


def test_a_tiny_dt_in_macro_mode_is_refused_up_front():
    with pytest.raises(ValueError, match=r"macro_max_time / dt = 30.0 / 0.0001.*allowed"):
        pettingzoo.make("parallel", "epizoo/gossip-v0", scenario="laptop", action_mode="macro",
                        dt=1e-4)
