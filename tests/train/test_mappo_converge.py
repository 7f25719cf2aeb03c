"""train/mappo.py --env converge-v0: a smoke run, and the learned_converge policy it produces."""

from __future__ import annotations

import csv
import os
import subprocess
import sys
from pathlib import Path

import pytest
import torch  # noqa: F401  (the train extra)

from epizoo.policies import make_env, make_team, run_episode

pytestmark = pytest.mark.filterwarnings("ignore:PettingZoo in TorchRL is tested")
ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def trained(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("mappo_converge")
    cmd = [sys.executable, str(ROOT / "train" / "mappo.py"), "--env", "converge-v0",
           "--preset", "smoke", "--total-frames", "200", "--frames-per-batch", "100",
           "--override", "n_robots=2", "--eval-episodes", "2", "--baselines", "nearest_goal",
           "--no-progress", "--out-dir", str(out)]
    proc = subprocess.run(cmd, cwd=ROOT, env={**os.environ, "OMP_NUM_THREADS": "1"},
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    return out


def test_trains_on_converge_and_evaluates_against_its_baselines(trained):
    with (trained / "log.csv").open() as f:
        rows = list(csv.DictReader(f))
    assert [int(r["iteration"]) for r in rows] == [1, 2] and int(rows[-1]["frames"]) == 200
    ckpt = torch.load(trained / "final.pt", weights_only=False)
    assert ckpt["args"]["scenario"]["env_id"] == "epizoo/converge-v0"
    assert ckpt["policy"]["n_actions"] == 3 and ckpt["policy"]["n_agents"] == 2
    with (trained / "eval.csv").open() as f:
        assert [r["policy"] for r in csv.DictReader(f)] == ["learned_converge", "nearest_goal"]


def test_learned_converge_plays_an_episode(trained):
    env = make_env("learned_converge", "rendezvous", n_robots=2)
    team = make_team("learned_converge", env, checkpoint=str(trained / "final.pt"))
    actions = []
    m = run_episode(env, team, seed=10_001,
                    recorder=lambda a, obs, view, act: actions.append(act))
    assert actions and all(isinstance(x, int) and 0 <= x < 3 for x in actions)
    assert m["steps"] >= 1
