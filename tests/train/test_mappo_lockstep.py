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


def decision_rows(td, lockstep: bool) -> list[list[int]]:
    """Each env's frames at which its robots chose (every frame without lockstep)."""
    if not lockstep:
        return [list(range(td.shape[1]))] * td.shape[0]
    any_decides = (td[GROUP, "info", "decision"] > 0).any(-1)  # [E, T]
    return [torch.nonzero(row).flatten().tolist() for row in any_decides]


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
    data = {}
    for name, env, frames in (("plain", plain, 40), ("lock", lock, 400)):
        td = env.rollout(frames, chosen, break_when_any_done=False)
        mappo.smdp_advantages(td, critic, args)
        data[name] = td
    assert bool(data["plain"]["next", "done"].any())  # an episode ends and starts over
    cont = ~(data["lock"][GROUP, "decides"].any(-1))
    assert cont.float().mean() > 0.5  # most lockstep frames are CONTINUE frames
    for e in range(2):
        p_rows = decision_rows(data["plain"], False)[e]
        l_rows = decision_rows(data["lock"], True)[e]
        # Up to the last episode end of the default run: GAE reads no frame past an end,
        # and neither run's cut (each bootstraps at its own last frame) reaches back there.
        ends = torch.nonzero(data["plain"]["next", "done"][e, :, 0]).flatten()
        assert len(ends) and len(l_rows) > int(ends[-1]) + 1
        k = int(ends[-1]) + 1
        assert k >= 10
        p, q = data["plain"][e, p_rows[:k]], data["lock"][e, l_rows[:k]]
        for key in (("action",), ("decides",), ("observation", "map"), ("info", "duration")):
            torch.testing.assert_close(q[(GROUP, *key)], p[(GROUP, *key)], rtol=0, atol=0)
        torch.testing.assert_close(q[GROUP, "value_target"], p[GROUP, "value_target"],
                                   rtol=1e-5, atol=1e-5)
