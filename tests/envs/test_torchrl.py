"""TorchRL's PettingZooWrapper over the macro-action env: specs, masks, a masked random rollout."""

from __future__ import annotations

import os

import pytest

# importorskip only keeps this module from crashing on a machine without the ``train`` extra
# (torch, torchrl, tensordict). CI installs that extra and must run these tests, not skip
# them: under CI a missing torchrl is an ImportError, so a dropped install step fails loudly.
if os.environ.get("CI"):
    import torchrl  # noqa: F401
torch = pytest.importorskip("torch")
pytest.importorskip("tensordict")
pytest.importorskip("torchrl")

import pettingzoo  # noqa: E402
from tensordict.nn import TensorDictModule  # noqa: E402
from torchrl.data import Categorical  # noqa: E402
from torchrl.envs.libs.pettingzoo import PettingZooWrapper  # noqa: E402
from torchrl.envs.utils import check_env_specs  # noqa: E402
from torchrl.modules import MaskedCategorical, ProbabilisticActor  # noqa: E402

import epizoo  # noqa: E402, F401

pytestmark = pytest.mark.filterwarnings("ignore:PettingZoo in TorchRL is tested")

N_ROBOTS = 3
SMALL = dict(scenario="multi_task", n_robots=N_ROBOTS, width=20.0, height=20.0,
             n_obstacles=(2, 4), n_tasks=2, max_tasks=2, total_required_max=3)
OBS_KEYS = {"self", "map", "team", "tasks", "links", "beliefs", "empathy"}
INFO_KEYS = {"coverage", "tasks_done", "tasks_total", "mission_time", "success", "duration",
             "distance", "contacts", "refuted", "decision"}
ROBOTS = [f"robot_{i}" for i in range(N_ROBOTS)]


@pytest.fixture(autouse=True)
def _one_thread(torch_one_thread):
    """Every test here runs with one torch thread (tests/conftest.py)."""


def make_env(max_time: float = 120.0):
    pz_env = pettingzoo.make("parallel", "epizoo/gossip-v0", action_mode="macro",
                             max_time=max_time, **SMALL)
    # A ParallelEnv is stepped with every agent at once; use_mask adds the per-agent "mask"
    # (all False once the episode ended and the env emptied ``agents``).
    env = PettingZooWrapper(pz_env, use_mask=True, return_state=True, seed=0)
    return pz_env, env


def uniform_masked_policy(env) -> ProbabilisticActor:
    """Uniform over the actions the mask allows: flat logits through MaskedCategorical."""
    logits = TensorDictModule(lambda mask: torch.zeros(mask.shape),
                              in_keys=[("robot", "action_mask")], out_keys=[("robot", "logits")])
    return ProbabilisticActor(
        logits, in_keys={"logits": ("robot", "logits"), "mask": ("robot", "action_mask")},
        out_keys=[("robot", "action")], distribution_class=MaskedCategorical,
        spec=env.full_action_spec)


def test_wrapper_groups_robots_and_its_specs_match_the_data():
    pz_env, env = make_env()
    n_macros = pz_env.action_space("robot_0").n
    # robot_<int> agents share one group, stacked along dim 0 in agent order.
    assert env.group_map == {"robot": ROBOTS}

    action = env.full_action_spec["robot", "action"]
    assert isinstance(action, Categorical)
    assert action.space.n == n_macros and action.shape == (N_ROBOTS,)

    # The Dict's "action_mask" is lifted out of the observation into a bool spec of its own.
    obs = env.observation_spec["robot"]
    assert set(obs["observation"].keys()) == OBS_KEYS
    assert obs["action_mask"].dtype == torch.bool
    assert obs["action_mask"].shape == (N_ROBOTS, n_macros)
    assert obs["mask"].shape == (N_ROBOTS,)
    # Infos (flat float dicts) are inferred into the observation spec from a reset.
    assert set(obs["info"].keys()) == INFO_KEYS
    assert env.observation_spec["state"].shape == pz_env.state_space.shape

    check_env_specs(env, seed=0, break_when_any_done="both")


def test_a_forbidden_action_raises_through_the_wrapper():
    _, env = make_env()
    td = env.reset(seed=0)
    assert td["robot", "action_mask"].any(-1).all()
    # After a reset every robot must decide, so CONTINUE (0) is masked out.
    assert not td["robot", "action_mask"][:, 0].any()
    td["robot", "action"] = torch.zeros(N_ROBOTS, dtype=torch.int64)
    with pytest.raises(ValueError):
        env.step(td)


def test_200_frames_of_a_uniform_masked_policy_across_resets():
    # max_time is short so that episodes end (and the wrapper resets) inside the 200 frames.
    _, env = make_env(max_time=30.0)
    policy = uniform_masked_policy(env)
    torch.manual_seed(0)
    td = env.rollout(200, policy, auto_reset=False, tensordict=env.reset(seed=0),
                     break_when_any_done=False)
    assert td.batch_size == (200,)

    # Every action was allowed by the mask it was chosen under (the env would also have
    # raised ValueError on a forbidden one).
    action, mask = td["robot", "action"], td["robot", "action_mask"]
    assert action.shape == (200, N_ROBOTS)
    assert mask.gather(-1, action.unsqueeze(-1)).all()
    # Mid-macro robots may only CONTINUE; deciding robots may not.
    deciding = td["robot", "info", "decision"] == 1.0
    continue_only = torch.zeros(mask.shape[-1], dtype=torch.bool)
    continue_only[0] = True
    assert (~deciding).any(), "no robot was ever mid-macro: the CONTINUE path is untested"
    assert (mask[~deciding] == continue_only).all()
    assert not mask[deciding][:, 0].any()
    assert td["robot", "mask"].all()  # every robot is alive on every frame it acts

    reward = td["next", "robot", "reward"]
    assert reward.shape == (200, N_ROBOTS, 1) and reward.dtype == torch.float32
    assert torch.isfinite(reward).all()
    assert (reward == reward[:, :1]).all()  # one team reward

    # All robots end together; after an end the next frame is a fresh episode.
    done = td["next", "done"].squeeze(-1)
    agent_done = td["next", "robot", "done"].squeeze(-1)
    assert (agent_done == done.unsqueeze(-1)).all()
    assert done.any(), "no episode ended: the reset path is untested"
    ends = done[:-1].nonzero().squeeze(-1)
    assert (td["robot", "info", "mission_time"][ends + 1] == 0.0).all()
    assert deciding[ends + 1].all()
    assert not td["next", "robot", "mask"][done].any()


def test_a_padded_env_passes_the_wrappers_spec_check():
    """max_robots: a team of 3 laid out for 5 (issue 14, item 2) through PettingZooWrapper."""
    pz_env = pettingzoo.make("parallel", "epizoo/gossip-v0", action_mode="macro",
                             max_time=120.0, **{**SMALL, "max_robots": 5})
    env = PettingZooWrapper(pz_env, use_mask=True, return_state=True, seed=0)
    obs = env.observation_spec["robot", "observation"]
    assert obs["present"].shape == (N_ROBOTS, 5) and obs["links"].shape == (N_ROBOTS, 5)
    assert env.full_action_spec["robot", "action"].space.n == 4 + 5 + SMALL["max_tasks"]
    check_env_specs(env, seed=0, break_when_any_done="both")
