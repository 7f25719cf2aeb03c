"""train/mappo.py --lockstep: CONTINUE frames leave every decision's advantage as it is."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import pytest
import torch
from torchrl.envs.utils import check_env_specs

from epizoo.vector.torchrl_env import GROUP, GossipTorchEnv

ROOT = Path(__file__).resolve().parents[2]
KW = dict(max_time=45.0, seed=3)


@pytest.fixture(autouse=True)
def _one_thread(torch_one_thread):
    """Every test here runs with one torch thread (tests/conftest.py)."""


def _mappo():
    spec = importlib.util.spec_from_file_location("mappo_lockstep_test",
                                                  ROOT / "train" / "mappo.py")
    mappo = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = mappo  # dataclasses look their module up there
    spec.loader.exec_module(mappo)
    return mappo


def chosen(td):
    """A deterministic policy of each robot's own frame: a valid macro picked by the
    mission time, so both envs choose alike at the same decision."""
    mask = td[GROUP, "action_mask"]
    t = (td[GROUP, "info", "mission_time"] * 10).long()
    n_valid = mask.sum(-1)
    pick = (t + 3 * torch.arange(mask.shape[-2])) % n_valid
    rank = mask.long().cumsum(-1) - 1  # the rank of each valid id among the valid ones
    td[GROUP, "action"] = ((rank == pick[..., None]) & mask).long().argmax(-1)
    return td


def test_the_lockstep_env_passes_the_spec_check() -> None:
    env = GossipTorchEnv("laptop", 2, lockstep=True, **KW)
    check_env_specs(env)


def test_lockstep_gives_the_default_runs_decisions_and_value_targets() -> None:
    mappo = _mappo()
    args = mappo.Args(hidden=16, layers=1)
    plain = GossipTorchEnv("laptop", 2, **KW)
    lock = GossipTorchEnv("laptop", 2, lockstep=True, **KW)
    meta = mappo.policy_meta(plain, args)
    torch.manual_seed(0)
    _, critic, _ = mappo.build_models(meta, args, plain.full_action_spec[GROUP, "action"])
    plain_td = plain.rollout(40, chosen, break_when_any_done=False)
    lock_td = lock.rollout(400, chosen, break_when_any_done=False)
    assert bool(plain_td["next", "done"].any())  # an episode ends and starts over
    cont = ~(lock_td[GROUP, "info", "decision"] > 0).any(-1)
    assert cont.float().mean() > 0.5  # most lockstep frames are CONTINUE frames
    mappo.smdp_advantages(plain_td, critic, args)
    for e in range(2):
        # One env's kept frames: each decision with its step's outcome.
        q = mappo.lockstep_frames(lock_td[e:e + 1])
        mappo.smdp_advantages(q, critic, args)
        assert q.shape[0] == 1 and bool(q[GROUP, "decides"].any(-1).all())
        q = q[0]
        # Up to the last episode end of the default run: GAE reads no frame past an end,
        # and neither run's cut (each bootstraps at its own last frame) reaches back there.
        ends = torch.nonzero(plain_td["next", "done"][e, :, 0]).flatten()
        k = int(ends[-1]) + 1
        assert len(ends) and q.shape[0] > k >= 10
        p, q = plain_td[e, :k], q[:k]
        for key in (("action",), ("decides",), ("observation", "map")):
            torch.testing.assert_close(q[(GROUP, *key)], p[(GROUP, *key)], rtol=0, atol=0)
        for key in (("reward",), ("info", "duration"), ("observation", "map")):
            torch.testing.assert_close(q["next", (GROUP, *key)], p["next", (GROUP, *key)],
                                       rtol=0, atol=0)
        torch.testing.assert_close(q[GROUP, "value_target"], p[GROUP, "value_target"],
                                   rtol=1e-5, atol=1e-5)


def test_lockstep_frames_leave_out_a_step_the_batch_cut() -> None:
    mappo = _mappo()
    lock = GossipTorchEnv("laptop", 1, lockstep=True, **KW)
    td = lock.rollout(23, chosen, break_when_any_done=False)
    q = mappo.lockstep_frames(td)[0]
    deciding = torch.nonzero((td[0][GROUP, "info", "decision"] > 0).any(-1)).flatten()
    ended = torch.nonzero((td[0]["next", GROUP, "info", "duration"] > 0).any(-1)).flatten()
    complete = [int(d) for d in deciding if (ended >= d).any()]
    assert 0 < len(complete) == q.shape[0]
    # every kept frame's outcome is a step's, and only the last is marked cut
    assert bool((q["next", GROUP, "info", "duration"] > 0).all())
    assert q["next", "truncated"][:, 0].tolist() == [False] * (len(complete) - 1) + [True]
    # a batch in which no step ends keeps nothing: the error says what to change
    d, e = next((int(d), int(ended[ended >= d][0])) for d in deciding
                if (ended > d).any() and int(ended[ended >= d][0]) > d)
    with pytest.raises(ValueError, match="--frames-per-batch"):
        mappo.lockstep_frames(td[:, d:e])
