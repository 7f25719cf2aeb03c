"""Macro-action mode: masks, asynchronous decisions, a scripted mission, durations."""

import numpy as np
import pettingzoo
import pytest
from pettingzoo.test import parallel_api_test

from epizoo.config import PRESETS
from epizoo.envs.macros import CONTINUE, EXPLORE, HOME
from tests.envs.rollout import rollout_digest


def macro_env(**kw):
    return pettingzoo.make("parallel", "epizoo/gossip-v0", action_mode="macro", **kw)


@pytest.mark.parametrize("preset", sorted(PRESETS))
def test_parallel_api_in_macro_mode(preset):
    parallel_api_test(macro_env(scenario=preset, max_time=90.0), num_cycles=100)


@pytest.mark.parametrize("preset", ["multi_task", "hetero"])
@pytest.mark.parametrize("belief_order", [1, 2])
def test_macro_mode_is_deterministic(preset, belief_order):
    a = rollout_digest(preset, "macro", seed=3, steps=80, belief_order=belief_order)
    assert a == rollout_digest(preset, "macro", seed=3, steps=80, belief_order=belief_order)


@pytest.mark.parametrize("preset", ["coverage", "multi_task", "hetero", "mtsp"])
def test_masks_are_never_empty_and_running_macros_allow_only_continue(preset):
    env = macro_env(scenario=preset, max_time=300.0)
    obs, infos = env.reset(seed=1)
    rng = np.random.default_rng(1)
    saw_running = False
    while env.agents:
        acts = {}
        for a in env.agents:
            mask = obs[a]["action_mask"]
            assert mask.any()
            if infos[a]["decision"]:
                assert not mask[CONTINUE]
            else:
                assert mask.tolist() == [1] + [0] * (len(mask) - 1)
                saw_running = True
            acts[a] = int(rng.choice(np.flatnonzero(mask)))
        obs, _, _, _, infos = env.step(acts)
        assert any(i["decision"] for i in infos.values()) or not env.agents
    assert saw_running


def test_an_invalid_macro_is_rejected_naming_the_allowed_ones():
    env = macro_env(scenario="multi_task")
    obs, _ = env.reset(seed=0)
    acts = {a: EXPLORE for a in env.agents}
    acts["robot_0"] = CONTINUE  # nothing runs yet: CONTINUE is not valid
    with pytest.raises(ValueError, match=r"robot_0.*allowed.*EXPLORE"):
        env.step(acts)
    acts["robot_0"] = 4  # GOSSIP(0): to myself
    with pytest.raises(ValueError, match=r"macro 4 for robot_0 is not valid"):
        env.step(acts)


STRIP = ("H" + "." * 21, "." * 22, "." * 20 + "T.", "." * 22)


def test_scripted_explore_task_home_completes_a_mission_and_durations_add_up():
    env = macro_env(scenario="multi_task", layout=STRIP, n_robots=1, required_robots=(1, 1),
                    total_required_max=None, max_tasks=1, work=2.0, noise_std=0.1,
                    sensing_radius=4.0, max_time=300.0)
    obs, infos = env.reset(seed=0)
    n_fixed = 4 + 1  # CONTINUE, EXPLORE, HOME, MEET, GOSSIP(0)
    chosen, total, success = [], 0.0, False
    for _ in range(200):
        mask = obs["robot_0"]["action_mask"]
        if not infos["robot_0"]["decision"]:
            a = CONTINUE
        elif mask[n_fixed]:
            a = n_fixed  # TASK(0)
        elif mask[EXPLORE]:
            a = EXPLORE
        else:
            a = HOME
        if a != CONTINUE and (not chosen or chosen[-1] != a):
            chosen.append(a)
        obs, _, term, trunc, infos = env.step({"robot_0": a})
        total += infos["robot_0"]["duration"]
        if term["robot_0"] or trunc["robot_0"]:
            success = term["robot_0"]
            break
    assert success, infos["robot_0"]
    assert chosen[0] == EXPLORE and n_fixed in chosen and chosen[-1] == HOME
    assert chosen.index(EXPLORE) < chosen.index(n_fixed) < len(chosen) - 1
    assert total == pytest.approx(infos["robot_0"]["mission_time"])


def test_one_step_can_span_several_dt_until_someone_must_decide():
    env = macro_env(scenario="coverage", max_time=300.0)
    obs, _ = env.reset(seed=0)
    obs, _, _, _, infos = env.step({a: EXPLORE for a in env.agents})
    durations = [infos["robot_0"]["duration"]]
    for _ in range(20):
        if not env.agents:
            break
        acts = {a: CONTINUE if not infos[a]["decision"]
                else EXPLORE if obs[a]["action_mask"][EXPLORE] else HOME for a in env.agents}
        obs, _, _, _, infos = env.step(acts)
        durations.append(infos["robot_0"]["duration"])
    assert max(durations) > env.unwrapped.spec.world.dt


def test_explore_is_offered_exactly_when_the_robot_sees_a_frontier():
    from epizoo.core.planning import frontier_points

    env = macro_env(scenario="coverage", max_time=200.0)
    obs, infos = env.reset(seed=2)
    rng = np.random.default_rng(2)
    while env.agents:
        for i, a in enumerate(env.agents):
            if infos[a]["decision"]:
                has = len(frontier_points(env.world.known[i], env.world.cell_size)) > 0
                assert bool(obs[a]["action_mask"][EXPLORE]) == has
        acts = {a: int(rng.choice(np.flatnonzero(obs[a]["action_mask"]))) for a in env.agents}
        obs, _, _, _, infos = env.step(acts)


def test_macro_ids_encode_and_decode_every_action() -> None:
    from epizoo.envs.macros import MACROS, MacroIds, macro_names

    ids = MacroIds(n_robots=3, max_tasks=2)
    assert ids.n_macros == 9 == len(macro_names(3, 2))
    decoded = [ids.decode(a) for a in range(ids.n_macros)]
    assert decoded == [("CONTINUE", 0), ("EXPLORE", 0), ("HOME", 0), ("MEET", 0),
                       ("GOSSIP", 0), ("GOSSIP", 1), ("GOSSIP", 2), ("TASK", 0), ("TASK", 1)]
    assert [ids.gossip(j) for j in range(3)] == [4, 5, 6] and ids.task(1) == 8
    assert {family for family, _ in decoded} == set(MACROS)  # every family has a handler
    for bad in (-1, 9):
        with pytest.raises(ValueError, match=f"macro {bad}; allowed: 0..8"):
            ids.decode(bad)


def test_explore_ends_when_its_robot_comes_to_believe_the_mission_needs_no_more_exploring():
    # The env's mission_believed_done event, spied on during a del episode: each time it
    # fires for a robot, that robot must decide at once, and its own view shows why (every
    # task of the mission known done, the coverage target believed reached); del then
    # heads home. It is edge-triggered: it never fires twice in a row for one robot.
    from epizoo import policies

    env = policies.make_env("del", "multi_task", n_robots=3)
    u = env.unwrapped
    spied, fired = u._mission_believed_done, {}

    def spy(w, *rest):
        out = spied(w, *rest)
        for i in np.flatnonzero(out):
            fired.setdefault(round(w.time, 6), set()).add(int(i))
        return out

    u._mission_believed_done = spy
    target = u.spec.world.coverage_target
    seen = []

    def recorder(agent, obs, view, action):
        i = env.possible_agents.index(agent)
        if i in fired.get(round(u.world.time, 6), ()):
            seen.append(i)
            assert obs["action_mask"][CONTINUE] == 0  # the robot decides now
            assert len(view.tasks) == u.spec.task_count()
            assert all(t.progress >= 1.0 for t in view.tasks)
            assert view.believed_coverage >= target - 1e-12
            assert action == HOME

    policies.run_episode(env, policies.make_team("del", env), seed=17004, recorder=recorder)
    assert seen, "the event never fired: the test checks nothing"
    assert len(seen) == sum(len(v) for v in fired.values())
