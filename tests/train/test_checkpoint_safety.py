"""Checkpoints load without running code, a kill mid-save leaves no truncated file, and a
corrupted one is refused by name (issue 15, item 1)."""

from __future__ import annotations

import importlib.util
import pathlib
import sys
from pathlib import Path

import pytest
import torch

import epizoo.policies.learned  # noqa: F401  (registers "learned")
from epizoo.policies import make_env, make_team
from epizoo.policies.learned import LearnedPolicy, load_checkpoint, save_atomic

ROOT = Path(__file__).resolve().parents[2]
SHIPPED = ROOT / "docs" / "results" / "laptop" / "final.pt"


class Payload:
    """Unpickling this creates a file: the stand-in for arbitrary code."""

    def __init__(self, marker: Path) -> None:
        self.marker = marker

    def __reduce__(self):
        return (pathlib.Path.touch, (pathlib.Path(self.marker),))


def _mappo():
    spec = importlib.util.spec_from_file_location("mappo_ckpt_test", ROOT / "train" / "mappo.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module
    spec.loader.exec_module(module)
    return module


def test_a_pickled_payload_in_a_checkpoint_never_runs(tmp_path):
    good = torch.load(SHIPPED, weights_only=True)
    marker = tmp_path / "pwned"
    evil = tmp_path / "evil.pt"
    torch.save({**good, "extra": Payload(marker)}, evil)
    env = make_env("learned", "laptop")
    with pytest.raises(ValueError, match="cannot be loaded safely"):
        make_team("learned", env, checkpoint=str(evil))
    assert not marker.exists()


def test_the_shipped_checkpoint_loads_weights_only():
    env = make_env("learned", "laptop")
    team = make_team("learned", env, checkpoint=str(SHIPPED))
    obs, _ = env.reset(seed=1000)
    assert obs["robot_0"]["action_mask"][team["robot_0"].act(obs["robot_0"], None)] == 1


@pytest.mark.parametrize("damage", ["truncated", "garbage", "empty", "missing", "not_ours"])
def test_a_damaged_checkpoint_is_refused_by_name(tmp_path, damage):
    bad = tmp_path / "bad.pt"
    data = SHIPPED.read_bytes()
    if damage == "truncated":
        bad.write_bytes(data[: len(data) // 2])
    elif damage == "garbage":
        bad.write_bytes(bytes(range(256)) * 10)
    elif damage == "empty":
        bad.write_bytes(b"")
    elif damage == "not_ours":
        torch.save({"weights": torch.zeros(3)}, bad)
    with pytest.raises(ValueError, match=r"checkpoint '.*bad\.pt'"):
        LearnedPolicy("robot_0", make_env("learned", "laptop").spec, checkpoint=str(bad))


def test_save_atomic_keeps_the_old_file_when_the_writer_dies(tmp_path):
    path = tmp_path / "ckpt.pt"
    path.write_bytes(b"old")

    def dies_midway(f):
        f.write(b"half a checkpoint")
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        save_atomic(path, dies_midway)
    assert path.read_bytes() == b"old"
    assert [p.name for p in tmp_path.iterdir()] == ["ckpt.pt"]  # no temporary left


def test_the_trainer_saves_through_a_temporary_file(tmp_path, monkeypatch):
    mappo = _mappo()
    path = tmp_path / "final.pt"
    path.write_bytes(b"previous")
    real_save = torch.save

    def killed(obj, f, *a, **kw):
        real_save({"partial": torch.zeros(1)}, f)
        raise KeyboardInterrupt  # the kill arrives mid-save

    monkeypatch.setattr(mappo.torch, "save", killed)
    net = torch.nn.Linear(2, 2)
    with pytest.raises(KeyboardInterrupt):
        mappo.save_checkpoint(path, args=mappo.Args(), meta={}, actor_mlp=net, loss_module=net,
                              optim=torch.optim.Adam(net.parameters()), iteration=1, frames=1,
                              rows=[])
    assert path.read_bytes() == b"previous"


def test_resume_from_a_corrupted_checkpoint_exits_with_its_name(tmp_path):
    bad = tmp_path / "ckpt_000001.pt"
    bad.write_bytes(SHIPPED.read_bytes()[:1000])
    with pytest.raises(SystemExit, match=r"--resume: checkpoint .*ckpt_000001\.pt"):
        _mappo().main(["--preset", "smoke", "--resume", str(bad), "--out-dir",
                       str(tmp_path / "out")])


def test_load_checkpoint_reads_the_shipped_file():
    ckpt = load_checkpoint(SHIPPED)
    assert ckpt["policy"]["n_agents"] == 3 and "actor" in ckpt


def test_a_checkpoint_refuses_another_scenario_naming_both():
    # item 7: the shipped checkpoint (which predates the stored record) falls back to its args.
    env = make_env("learned", "laptop", n_obstacles=(0, 0))
    with pytest.raises(ValueError, match=r"scenario 'laptop'.*n_obstacles: \[2, 5\] -> \[0, 0\]"):
        make_team("learned", env, checkpoint=str(SHIPPED))


def test_a_checkpoint_refuses_observations_of_another_shape():
    env = make_env("learned", "laptop", belief_order=2)  # adds `beliefs2`, same scenario
    team = make_team("learned", env, checkpoint=str(SHIPPED))
    obs, _ = env.reset(seed=1000)
    with pytest.raises(ValueError, match=r"trained on observations .* this env gives .*beliefs2"):
        team["robot_0"].act(obs["robot_0"], None)
