"""train/mappo.py smoke runs (mappo, ippo), exact resume, and the learned policy it produces."""

from __future__ import annotations

import csv
import importlib.util
import math
import os
import subprocess
import sys
from pathlib import Path

import pytest
import torch  # the train extra: `make` installs it, so a missing one fails loudly
import torchrl  # noqa: F401

import epizoo.policies.learned  # noqa: E402, F401  (registers "learned")
from epizoo.policies import make_env, make_team, run_episode  # noqa: E402
from epizoo.policies.learned import LearnedPolicy  # noqa: E402

pytestmark = pytest.mark.filterwarnings("ignore:PettingZoo in TorchRL is tested")

ROOT = Path(__file__).resolve().parents[2]
SCRIPT = ROOT / "train" / "mappo.py"
# 3 iterations of 100 frames, a 1-layer 32-unit MLP, 2 epochs: a few seconds per run.
SMOKE = ["--preset", "smoke", "--frames-per-batch", "100", "--eval-episodes", "0",
         "--no-progress"]
TIMING = {"fps", "collect_s", "update_s"}


def _start(out: Path, *extra: str) -> subprocess.Popen:
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    return subprocess.Popen([sys.executable, str(SCRIPT), *SMOKE, "--out-dir", str(out), *extra],
                            cwd=ROOT, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                            text=True)


def _finish(proc: subprocess.Popen) -> str:
    out, _ = proc.communicate(timeout=120)
    assert proc.returncode == 0, out
    return out


def _rows(out: Path) -> list[dict[str, str]]:
    with (out / "log.csv").open() as f:
        return list(csv.DictReader(f))


@pytest.fixture(scope="module")
def runs(tmp_path_factory) -> dict[str, Path]:
    """straight: 3 iterations; part: 2 (checkpoint each); resumed: part + 1; lockstep: 3
    (these four with 2 batched envs); ippo: 3 (1 env)."""
    tmp = tmp_path_factory.mktemp("mappo")
    dirs = {k: tmp / k for k in ("straight", "part", "resumed", "ippo", "lockstep")}
    procs = [_start(dirs["straight"], "--total-frames", "300", "--num-envs", "2"),
             _start(dirs["part"], "--total-frames", "200", "--num-envs", "2")]
    _finish(procs[1])
    procs.append(_start(dirs["resumed"], "--resume", str(dirs["part"] / "ckpt_000002.pt"),
                        "--total-frames", "300"))
    procs.append(_start(dirs["ippo"], "--algo", "ippo", "--total-frames", "300"))
    procs.append(_start(dirs["lockstep"], "--total-frames", "300", "--num-envs", "2",
                        "--lockstep"))
    for p in (procs[0], procs[2], procs[3], procs[4]):
        _finish(p)
    return dirs


@pytest.mark.parametrize("run", ["straight", "ippo", "lockstep"])
def test_smoke_run_writes_checkpoints_and_csv(runs, run):
    out = runs[run]
    assert (out / "final.pt").exists() and (out / "ckpt_000003.pt").exists()
    assert (out / "curve.png").stat().st_size > 0
    rows = _rows(out)
    assert [int(r["iteration"]) for r in rows] == [1, 2, 3]
    assert int(rows[-1]["frames"]) == 300
    for r in rows:
        for k in ("loss", "loss_objective", "loss_critic", "entropy", "fps"):
            assert math.isfinite(float(r[k])), (k, r)
        assert 0.0 < float(r["decision_frac"]) <= 1.0
        # Without lockstep every frame has a decision; with it the CONTINUE frames go.
        kept = int(r["update_frames"])
        assert kept < 100 if run == "lockstep" else kept == 100
    ckpt = torch.load(out / "final.pt", weights_only=True)
    assert ckpt["iteration"] == 3 and ckpt["frames"] == 300
    assert ckpt["args"]["algo"] == ("ippo" if run == "ippo" else "mappo")
    assert {"actor", "optimizer", "loss_module", "policy", "torch_rng", "log"} <= set(ckpt)
    from epizoo.config import make_scenario

    assert ckpt["policy"]["scenario"] == make_scenario("laptop").to_dict()  # checked at load


def test_resume_continues_exactly(runs):
    straight, resumed = _rows(runs["straight"]), _rows(runs["resumed"])
    assert len(resumed) == len(straight) == 3
    # The resumed run's next iteration equals the uninterrupted run's, float for float.
    last, last_resumed = straight[-1], resumed[-1]
    assert float(last_resumed["loss"]) == float(last["loss"])
    for k in last:
        if k not in TIMING:
            assert last_resumed[k] == last[k], k
    a = torch.load(runs["straight"] / "final.pt", weights_only=True)["actor"]
    b = torch.load(runs["resumed"] / "final.pt", weights_only=True)["actor"]
    assert all(torch.equal(a[k], b[k]) for k in a)


def test_learned_policy_plays_an_episode_with_valid_actions(runs):
    ckpt = runs["straight"] / "final.pt"
    env = make_env("learned", "laptop")
    team = make_team("learned", env, checkpoint=str(ckpt))
    checked = []

    def recorder(agent, obs, view, action):
        assert view is None  # needs_view is False
        assert obs["action_mask"][action] == 1
        checked.append(action)

    metrics = run_episode(env, team, seed=10_000, max_time=60.0, recorder=recorder)
    assert checked and metrics["decisions"] > 0
    policy = LearnedPolicy.load(ckpt, "robot_1", env.spec)
    obs, _ = env.reset(seed=3)
    assert policy.act(obs["robot_1"], None) == team["robot_1"].act(obs["robot_1"], None)


def test_learned_policy_needs_a_checkpoint():
    env = make_env("learned", "laptop")
    with pytest.raises(ValueError, match="checkpoint"):
        make_team("learned", env)


def test_the_masked_actor_only_samples_valid_macros():
    # Seeded before the models are built: unseeded, the actor's initial weights differed
    # from run to run, and some draws picked HOME for everyone at every decision (robots
    # at home then all wait out macro_max_time together and decide at every frame). That
    # was the "fails in some test orders" flake. Sampled, as a collector samples.
    from torchrl.envs.utils import ExplorationType, set_exploration_type

    spec = importlib.util.spec_from_file_location("mappo_under_test", SCRIPT)
    mappo = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = mappo  # dataclasses look their module up there
    spec.loader.exec_module(mappo)
    torch.manual_seed(0)
    args = mappo.Args(hidden=16, layers=1)
    env = mappo.env_fn(args)()
    meta = mappo.policy_meta(env, args)
    actor, _, _ = mappo.build_models(meta, args, env.full_action_spec["robot", "action"])
    torch.manual_seed(0)
    env.set_seed(0)
    with torch.no_grad(), set_exploration_type(ExplorationType.RANDOM):
        td = env.rollout(60, actor, break_when_any_done=False)
    action, mask = td["robot", "action"], td["robot", "action_mask"]
    assert mask.gather(-1, action.unsqueeze(-1)).all()
    deciding = td["robot", "info", "decision"] > 0
    assert (~deciding).any() and (action[~deciding] == 0).all()  # mid-macro: CONTINUE only
    assert len(set(action[deciding].tolist())) > 2  # it samples among the valid macros
    assert torch.isfinite(td["robot", "action_log_prob"]).all()


def test_ray_collector_smoke(tmp_path):
    out = tmp_path / "ray"
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    proc = subprocess.run([sys.executable, str(SCRIPT), *SMOKE, "--collector", "ray",
                           "--workers", "1", "--out-dir", str(out)],
                          cwd=ROOT, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                          text=True, timeout=240)
    assert proc.returncode == 0, proc.stdout[-4000:]
    assert (out / "final.pt").exists()
    assert [r["frames"] for r in _rows(out)] == ["100", "200", "300"]


def test_the_evaluation_says_it_plays_the_greedy_policy(runs, capsys):
    spec = importlib.util.spec_from_file_location("mappo_eval_test", SCRIPT)
    mappo = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = mappo
    spec.loader.exec_module(mappo)
    args = mappo.Args(eval_episodes=1, baselines=())
    rows = mappo.evaluate(args, runs["straight"] / "final.pt", runs["straight"])
    assert rows[0]["policy"] == "learned" and rows[0]["episodes"] == 1
    assert "greedy, argmax" in capsys.readouterr().out
