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
