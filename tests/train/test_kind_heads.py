"""epizoo.policies.kind_heads: a ``*_kinds`` actor plays the head of the robot's own kind,
read from its own observation, learns by cloning and plays valid macros."""

from __future__ import annotations

from pathlib import Path

import pytest
import torch

import epizoo.policies.learned  # noqa: F401  (registers "learned")
from epizoo.config import KINDS
from epizoo.policies import make_env
from epizoo.policies.actor_nets import build_actor
from epizoo.policies.learned import flatten_obs, load_checkpoint
from tests.train.test_actor_nets import play_checking_masks
from tests.train.test_imitate import _args as imitate_args
from tests.train.test_imitate import imitate

pytestmark = pytest.mark.filterwarnings("ignore:PettingZoo in TorchRL is tested")


@pytest.mark.parametrize("arch", ["mlp_kinds", "conv_kinds"])
def test_each_robot_plays_the_head_of_its_own_kind(arch):
    meta = imitate.student_meta(imitate_args(Path("unused"), scenario="hetero", arch=arch))
    torch.manual_seed(0)
    net = build_actor(meta).eval()
    env = make_env("del", "hetero")
    obs, _ = env.reset(seed=4243)
    kinds = env.unwrapped.world.kinds
    assert len(set(kinds.tolist())) == len(KINDS)  # both kinds play
    n = meta["n_actions"]
    with torch.no_grad():
        for i, agent in enumerate(env.possible_agents):
            x = flatten_obs(obs[agent], meta["obs_keys"], meta["obs_shapes"]).unsqueeze(0)
            heads = net.trunk(x).reshape(len(KINDS), n)
            assert torch.equal(net(x)[0], heads[int(kinds[i])])
            assert not torch.equal(heads[0], heads[1])  # the heads differ: the kind decides


def test_a_kinds_actor_learns_by_cloning_and_plays_only_valid_macros(tmp_path):
    ckpt = imitate.run(imitate_args(tmp_path, arch="mlp_kinds", episodes=6, epochs=6,
                                    lr=3e-3))
    saved = load_checkpoint(ckpt)
    assert saved["policy"]["arch"] == "mlp_kinds"
    losses = [row["train_loss"] for row in saved["log"]]
    assert losses[-1] < losses[0]
    play_checking_masks(ckpt, seed=20_002)


def test_a_layout_without_the_self_key_cannot_build_a_kinds_actor():
    meta = {"obs_keys": ["team"], "obs_shapes": {"team": (3, 5)}, "obs_dim": 15,
            "n_actions": 3, "hidden": 8, "layers": 1, "arch": "mlp_kinds"}
    with pytest.raises(ValueError, match="arch 'mlp_kinds' needs the 'self' key"):
        build_actor(meta)
