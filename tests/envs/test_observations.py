"""Observations live in their spaces at every step; declared shapes equal actual ones."""

import pettingzoo
import pytest

from epizoo.config import PRESETS


@pytest.mark.parametrize("preset", sorted(PRESETS))
@pytest.mark.parametrize("mode", ["primitive", "waypoint"])
@pytest.mark.parametrize("map_view", ["full", "crop"])
def test_every_observation_is_in_its_space(preset, mode, map_view):
    env = pettingzoo.make("parallel", "epizoo/gossip-v0", scenario=preset, action_mode=mode,
                          map_view=map_view, max_cycles=150)
    obs, _ = env.reset(seed=0)
    steps = 0
    while True:
        for agent, o in obs.items():
            space = env.observation_space(agent)
            assert set(o) == set(space.spaces)
            for key, value in o.items():
                assert value.shape == space[key].shape, (key, value.shape)
                assert value.dtype == space[key].dtype
            assert space.contains(o), agent
        state = env.state()
        assert state.shape == env.state_space.shape and env.state_space.contains(state)
        if not env.agents:
            break
        obs, *_ = env.step({a: env.action_space(a).sample() for a in env.agents})
        steps += 1
    assert steps == 150


def test_crop_view_is_egocentric_and_reads_outside_as_occupied():
    env = pettingzoo.make("parallel", "epizoo/gossip-v0", scenario="multi_task",
                          map_view="crop", crop_cells=11)
    obs, _ = env.reset(seed=0)
    crop = obs["robot_0"]["map"]
    assert crop.shape == (11, 11)
    r, c = (env.world.positions[0, ::-1] // env.world.cell_size).astype(int)
    assert crop[5, 5] == env.world.known[0, r, c]
    # Home is at the map's corner: the crop's top-left reaches outside the map.
    assert crop[0, 0] == 1.0


def test_observation_reflects_only_own_knowledge_of_tasks():
    env = pettingzoo.make("parallel", "epizoo/gossip-v0", scenario="multi_task")
    obs, _ = env.reset(seed=0)
    for i, agent in enumerate(env.agents):
        assert obs[agent]["tasks"][:, 5].sum() == env.world.task_known[i].sum()


def test_intent_is_each_robots_own_record_of_its_teammates_plans_and_macros():
    """``observe_intent``: row i, column j is the end of the plan i knows for j (relative to
    i), whether i knows one, and the family of the macro i knows j ran; in its space."""
    import numpy as np

    from epizoo.envs.macros import MacroIds
    from epizoo.envs.observations import INTENT_FIELDS
    from epizoo.policies import make_team
    from epizoo.policies.base import prepare_team

    env = pettingzoo.make("parallel", "epizoo/gossip-v0", scenario="multi_task",
                          action_mode="macro", observe_intent=True, comm_radius=8.0)
    team = make_team("del", env)
    prepare_team(env, team, 11)
    obs, infos = env.reset(seed=11)
    ids = MacroIds.for_scenario(env.spec)
    kb = env._epi.knowledge
    extent = np.array(env.world.occupancy.shape[::-1]) * env.world.cell_size
    families = seen_plans = 0
    for _ in range(40):
        if not env.agents:
            break
        for i, a in enumerate(env.possible_agents):
            row = obs[a]["intent"]
            assert env.observation_space(a)["intent"].contains(row)
            for j in range(env.world.n_robots):
                pid = kb.kb_plan[i, j]
                assert row[j, 2] == (pid != -1)
                if pid != -1:
                    end = kb.plans.points(int(pid))[-1]
                    want = np.clip((end - env.world.positions[i]) / extent, -1, 1)
                    np.testing.assert_allclose(row[j, :2], want, atol=1e-6)
                    seen_plans += i != j
                macro = int(kb.kb_macro[i, j])
                hot = row[j, 3:]
                if macro == 0:
                    assert not hot.any()
                else:
                    family = ids.decode(macro)[0].lower()
                    assert hot[INTENT_FIELDS.index(family) - 3] == 1 and hot.sum() == 1
                    families += 1
        acts = {a: int(team[a].act(obs[a], env.agent_view(a) if infos[a]["decision"] else None))
                for a in env.agents}
        obs, _, _, _, infos = env.step(acts)
    assert seen_plans and families  # teammates' plans and macros were read, not just zeros


def test_intent_needs_the_epistemic_layer():
    with pytest.raises(ValueError, match="observe_intent=True.*belief_order"):
        pettingzoo.make("parallel", "epizoo/gossip-v0", scenario="laptop",
                        observe_intent=True, belief_order=0)
