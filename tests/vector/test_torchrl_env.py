"""GossipTorchEnv: specs, the PettingZooWrapper layout value for value, partial resets."""

from __future__ import annotations

import os

import pytest

if os.environ.get("CI"):  # CI installs the train extra: a missing torchrl must fail there
    import torchrl  # noqa: F401
torch = pytest.importorskip("torch")
pytest.importorskip("torchrl")

from torchrl.envs.libs.pettingzoo import PettingZooWrapper  # noqa: E402
from torchrl.envs.utils import check_env_specs  # noqa: E402

from epizoo.envs.gossip import GossipEnv  # noqa: E402
from epizoo.vector.torchrl_env import GROUP, GossipTorchEnv  # noqa: E402

pytestmark = pytest.mark.filterwarnings("ignore:PettingZoo in TorchRL is tested")
SMALL = dict(n_robots=3, width=20.0, height=20.0, n_obstacles=(2, 4), n_tasks=2, max_tasks=2,
             total_required_max=3)


@pytest.fixture(autouse=True)
def _one_thread(torch_one_thread):
    """Every test here runs with one torch thread (tests/conftest.py)."""


@pytest.mark.parametrize("mode", ["macro", "primitive", "waypoint"])
def test_specs_check(mode: str) -> None:
    env = GossipTorchEnv("multi_task", 3, action_mode=mode, seed=0, **SMALL)
    check_env_specs(env)
    assert env.batch_size == torch.Size([3])
    assert env.group_map == {GROUP: ["robot_0", "robot_1", "robot_2"]}


def leaves(td) -> dict:
    return {k: v for k, v in td.items(include_nested=True, leaves_only=True)}


def test_same_frames_as_the_pettingzoo_wrapper() -> None:
    """E = 1: every key the wrapper emits, the same values, through an episode's end and the
    reset after it (the actions are the native env's masked random draws)."""
    kw = dict(action_mode="macro", max_time=40.0, **SMALL)
    native = GossipTorchEnv("multi_task", 1, **kw)
    wrapped = PettingZooWrapper(GossipEnv("multi_task", **kw), use_mask=True, return_state=True,
                                categorical_actions=True)
    a, b = native.reset(seed=4)[0], wrapped.reset(seed=4)
    torch.manual_seed(0)
    ended = 0
    for _ in range(60):
        a = native.rand_action(a.unsqueeze(0))[0]
        b.set((GROUP, "action"), a[GROUP, "action"])
        out_a = native.step(a.unsqueeze(0))[0]
        out_b = wrapped.step(b)
        la, lb = leaves(out_a), leaves(out_b)
        assert set(la) == set(lb)
        for k in lb:
            assert la[k].dtype == lb[k].dtype, k
            torch.testing.assert_close(la[k], lb[k], rtol=0, atol=0, msg=str(k))
        if bool(out_b["next", "done"]):
            ended += 1
            a, b = native.reset()[0], wrapped.reset()
            for k, v in leaves(b).items():
                torch.testing.assert_close(leaves(a)[k], v, rtol=0, atol=0, msg=str(k))
        else:
            a, b = out_a["next"].clone(), out_b["next"].clone()
    assert ended >= 1


def test_a_done_env_is_reset_alone() -> None:
    env = GossipTorchEnv("laptop", 2, seed=1, max_time=30.0)
    data = env.rollout(80, break_when_any_done=False)
    t = data["robot", "info", "mission_time"][..., 0]  # [E, T]
    done = data["next", "done"][..., 0]
    assert done.any()
    e, k = map(int, done.nonzero()[0])
    if k + 1 < t.shape[1]:
        assert float(t[e, k + 1]) == 0.0  # env e starts over after its last frame ...
        other = 1 - e
        if not bool(done[other, k]):
            assert float(t[other, k + 1]) > float(t[other, k])  # ... the other runs on
    assert not bool(data["next", "robot", "mask"][e, k].any())  # the wrapper's last-frame mask


def test_set_seed_replays() -> None:
    a = GossipTorchEnv("laptop", 2, seed=9)
    b = GossipTorchEnv("laptop", 2, seed=9)
    torch.manual_seed(0)
    ra = a.rollout(15, break_when_any_done=False)
    torch.manual_seed(0)
    rb = b.rollout(15, break_when_any_done=False)
    for k, v in leaves(ra).items():
        torch.testing.assert_close(leaves(rb)[k], v, rtol=0, atol=0, msg=str(k))


@pytest.mark.parametrize("mode", ["macro", "primitive"])
def test_specs_check_padded_to_max_robots(mode: str) -> None:
    """One layout for every team size: a team of 2 laid out for 4 passes the spec check."""
    env = GossipTorchEnv("multi_task", 2, action_mode=mode, seed=0,
                         **{**SMALL, "n_robots": 2, "max_robots": 4})
    check_env_specs(env)
    obs = env.observation_spec[GROUP, "observation"]
    assert obs["team"].shape[-2:] == (4, 5) and obs["present"].shape[-1] == 4
    td = env.reset()
    assert td[GROUP, "observation", "present"][..., :2].all()
    assert not td[GROUP, "observation", "present"][..., 2:].any()
