"""train/lookahead.py: the rollout-improved teacher never scores worse than its base
teacher, labels only valid macros, and ``imitate.py --lookahead`` records with it."""

from __future__ import annotations

import copy

import numpy as np
import pytest

from epizoo.policies import make_env, make_team
from epizoo.policies.base import prepare_team
from epizoo.policies.learned import load_checkpoint
from tests.train.test_imitate import _args, _module, imitate

lookahead = _module("lookahead", "lookahead.py")
pytestmark = pytest.mark.filterwarnings("ignore:PettingZoo in TorchRL is tested")


def _first_choice(seed: int):
    """An env and its del team at the first step where a robot has a choice."""
    env = make_env("del", "laptop")
    team = make_team("del", env)
    prepare_team(env, team, seed)
    obs, infos = env.reset(seed=seed)
    for _ in range(200):
        if any(infos[a]["decision"] > 0 and obs[a]["action_mask"].sum() > 1
               for a in env.agents):
            return env, team, obs, infos
        obs, _, _, _, infos = env.step(lookahead.team_actions(env, team, obs, infos))
    raise AssertionError("no robot ever had a choice")


@pytest.mark.parametrize("seed", [45_100, 45_101])
def test_the_improved_joint_choice_scores_no_worse_than_the_base_teachers(seed):
    env, team, obs, infos = _first_choice(seed)
    snapshot = copy.deepcopy((env, team, obs, infos))
    acts, improved = lookahead.improved_actions(env, team, obs, infos)
    assert improved
    for a in improved:
        assert obs[a]["action_mask"][acts[a]] == 1
    base_score = lookahead.score(*copy.deepcopy(snapshot), {})
    new_score = lookahead.score(*copy.deepcopy(snapshot), {a: acts[a] for a in improved})
    assert new_score <= base_score
    # The team acted in env itself (its state follows the episode): the base macros.
    e2, t2, o2, i2 = copy.deepcopy(snapshot)
    base = lookahead.team_actions(e2, t2, o2, i2)
    assert {a: acts[a] for a in acts if a not in improved} == {
        a: base[a] for a in base if a not in improved}


def test_imitate_lookahead_records_valid_labels_and_says_so(tmp_path):
    args = _args(tmp_path, episodes=1, epochs=1, lookahead_from=0)
    ckpt = imitate.run(args)
    with np.load(tmp_path / "data_round0.npz") as z:
        assert len(z["action"]) > 0
        assert z["mask"][np.arange(len(z["action"])), z["action"]].all()
    assert load_checkpoint(ckpt)["imitation"]["lookahead_from"] == 0
