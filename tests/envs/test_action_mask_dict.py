"""``ActionMaskDict``: the RLlib observation layout, checked without ray."""

from __future__ import annotations

import numpy as np
import pytest

from epizoo.envs.gossip import GossipEnv
from epizoo.wrappers import ActionMaskDict, flatten_observation


def test_observations_and_masks_match_the_env():
    raw = GossipEnv("laptop", action_mode="macro")
    env = ActionMaskDict(GossipEnv("laptop", action_mode="macro"))
    space = env.observation_space("robot_0")
    n = raw.action_space("robot_0").n
    assert set(space.spaces) == {"observations", "action_mask"}
    assert space["action_mask"].shape == (n,) and space["action_mask"].dtype == np.float32
    o_raw, _ = raw.reset(seed=7)
    o, _ = env.reset(seed=7)
    rng = np.random.default_rng(0)
    for _ in range(15):
        if not raw.agents:
            break
        actions = {}
        for a in raw.agents:
            assert space.contains(o[a])
            np.testing.assert_array_equal(o[a]["observations"], flatten_observation(o_raw[a]))
            np.testing.assert_array_equal(o[a]["action_mask"], o_raw[a]["action_mask"])
            actions[a] = int(rng.choice(np.flatnonzero(o[a]["action_mask"])))
        o_raw, *_, i_raw = raw.step(actions)
        o, _, _, _, infos = env.step(actions)
        assert all(infos[a]["duration"] == i_raw[a]["duration"] for a in infos)


def test_needs_macro_mode():
    with pytest.raises(ValueError, match="action_mode='macro'"):
        ActionMaskDict(GossipEnv("laptop", action_mode="primitive"))
