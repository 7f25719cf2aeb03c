"""train/imitate.py: behaviour cloning learns the teacher, DAgger relabels, runs resume
exactly, training seeds never overlap held-out ones, and mappo.py warm-starts from it."""

from __future__ import annotations

import importlib.util
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch

import epizoo.policies.learned  # noqa: F401  (registers "learned")
from epizoo.policies import make_env, make_team, run_episode
from epizoo.policies.learned import load_checkpoint

pytestmark = pytest.mark.filterwarnings("ignore:PettingZoo in TorchRL is tested")
ROOT = Path(__file__).resolve().parents[2]


def _module(name: str, file: str):
    if name in sys.modules:
        return sys.modules[name]
    spec = importlib.util.spec_from_file_location(name, ROOT / "train" / file)
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    spec.loader.exec_module(module)
    return module


imitate = _module("imitate_under_test", "imitate.py")


def _args(out: Path, **kw):
    base = dict(scenario="laptop", episodes=6, epochs=8, batch_size=32, hidden=32, layers=1,
                out_dir=str(out), eval_episodes=0)
    return imitate.ImitateArgs(**{**base, **kw})


def test_cloning_drives_the_loss_down_and_plays_only_valid_macros(tmp_path):
    args = _args(tmp_path)
    ckpt = imitate.run(args)
    rows = load_checkpoint(ckpt)["log"]
    assert [r["epoch"] for r in rows] == list(range(1, 9))
    assert rows[-1]["train_loss"] < 0.7 * rows[0]["train_loss"]
    with np.load(tmp_path / "data_round0.npz") as z:
        # Only decisions with a choice are kept; the label is always one the mask allows.
        assert (z["mask"].sum(axis=1) > 1).all()
        assert z["mask"][np.arange(len(z["action"])), z["action"]].all()
        assert set(z["seed"].tolist()) <= set(range(100_000, 100_006))
    env = make_env("learned", "laptop")
    team = make_team("learned", env, checkpoint=str(ckpt))
    chosen = []

    def check(agent, obs, view, action):
        assert view is None  # the student acts on its observation alone
        assert obs["action_mask"][action] == 1
        chosen.append(action)

    run_episode(env, team, seed=20_000, recorder=check)
    assert chosen


def test_the_student_reads_only_the_observation_the_teacher_sees_its_view(tmp_path):
    seen = []

    class Spy(imitate.Labeled):
        def act(self, obs, view):
            seen.append(view is not None)
            return super().act(obs, view)

    args = _args(tmp_path, episodes=1)
    meta = imitate.student_meta(args)
    env = make_env("del", "laptop", macro_max_time=args.macro_max_time)
    teachers = make_team("del", env)
    sink: list = []
    team = {a: Spy(a, env.spec, teachers[a], meta["obs_keys"], sink) for a in env.possible_agents}
    run_episode(env, team, seed=123_456)
    assert any(seen)  # the teacher got its AgentView at decisions
    x, _, _ = sink[0]
    assert x.shape == (meta["obs_dim"],)  # the sample is the flattened observation only


def test_dagger_rounds_record_student_driven_episodes_labelled_by_the_teacher(tmp_path):
    args = _args(tmp_path, episodes=4, epochs=2, dagger_rounds=1)
    imitate.run(args)
    with np.load(tmp_path / "data_round1.npz") as z:
        assert len(z["action"]) > 0
        assert set(z["seed"].tolist()) <= set(range(100_004, 100_008))
        assert z["mask"][np.arange(len(z["action"])), z["action"]].all()
    record = load_checkpoint(tmp_path / "bc.pt")["imitation"]
    assert record["train_seeds"] == [100_000, 100_008] and record["rounds"] == 2


def _interrupt(args, monkeypatch, at_epoch: int) -> None:
    """Run ``args`` until its ``at_epoch``-th training epoch (counted over all rounds) is
    interrupted, as Ctrl-C would, leaving the checkpoint of the epochs before it."""
    real = imitate.train_epoch
    calls = {"n": 0}

    def dies(*a, **kw):
        calls["n"] += 1
        if calls["n"] == at_epoch:
            raise KeyboardInterrupt
        return real(*a, **kw)

    monkeypatch.setattr(imitate, "train_epoch", dies)
    with pytest.raises(KeyboardInterrupt):
        imitate.run(args)
    monkeypatch.setattr(imitate, "train_epoch", real)


def test_an_interrupted_run_resumes_to_the_uninterrupted_weights(tmp_path, monkeypatch):
    whole = imitate.run(_args(tmp_path / "whole", epochs=4))
    _interrupt(_args(tmp_path / "cut", epochs=4), monkeypatch, at_epoch=3)
    assert load_checkpoint(tmp_path / "cut" / "bc.pt")["epoch"] == 2
    resumed = imitate.run(_args(tmp_path / "cut", epochs=4))
    a, b = load_checkpoint(whole)["actor"], load_checkpoint(resumed)["actor"]
    assert all(torch.equal(a[k], b[k]) for k in a)


def test_training_seeds_overlapping_held_out_ones_are_refused(tmp_path):
    bad = _args(tmp_path, seed_start=10_040, eval_episodes=50)
    problems = imitate.arg_problems(bad)
    assert any("overlap the held-out seeds 10000..10049" in p for p in problems), problems
    assert any("--teacher 'ideal'" in p for p in imitate.arg_problems(
        _args(tmp_path, teacher="ideal")))
    ckpt = imitate.run(_args(tmp_path, seed_start=10_000, epochs=1))  # eval off: allowed
    margs = imitate.mappo.Args(eval_episodes=5, eval_seed=10_003, baselines=())
    with pytest.raises(ValueError, match="overlap the held-out seeds 10003..10007"):
        imitate.mappo.evaluate(margs, ckpt, tmp_path)


def _mappo_smoke(out: Path, *extra: str) -> subprocess.CompletedProcess:
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    return subprocess.run([sys.executable, str(ROOT / "train" / "mappo.py"), "--preset", "smoke",
                           "--frames-per-batch", "100", "--eval-episodes", "0", "--no-progress",
                           "--out-dir", str(out), *extra], cwd=ROOT, env=env, text=True,
                          capture_output=True, timeout=300)


def test_mappo_starts_from_the_cloned_actor_and_critic_warmup_keeps_it(tmp_path):
    # smoke's actor is 32 units x 1 layer: clone one that fits.
    bc = imitate.run(_args(tmp_path / "bc", epochs=2))
    run = _mappo_smoke(tmp_path / "ft", "--init-actor", str(bc), "--critic-warmup", "3")
    assert run.returncode == 0, run.stdout + run.stderr
    final = load_checkpoint(tmp_path / "ft" / "final.pt")
    start = load_checkpoint(bc)["actor"]
    # Three iterations, all critic-only: the actor is the cloned one, bit for bit.
    assert all(torch.equal(start[k], final["actor"][k]) for k in start)
    assert final["policy"]["warm_start"]["imitation"]["teacher"] == "del"
    # With the warm-up over after one iteration, PPO moves the actor.
    run = _mappo_smoke(tmp_path / "ft1", "--init-actor", str(bc), "--critic-warmup", "1")
    assert run.returncode == 0, run.stdout + run.stderr
    moved = load_checkpoint(tmp_path / "ft1" / "final.pt")["actor"]
    assert any(not torch.equal(start[k], moved[k]) for k in start)


def test_mappo_refuses_an_actor_built_for_another_network(tmp_path):
    bc = imitate.run(_args(tmp_path / "bc", epochs=1, hidden=16))
    run = _mappo_smoke(tmp_path / "ft", "--init-actor", str(bc))
    assert run.returncode != 0
    assert "does not fit this run: hidden: 16 (checkpoint) vs 32 (this run)" in run.stderr


def test_one_actor_learns_several_team_sizes_and_plays_each(tmp_path):
    """--team-sizes: one padded layout (max_robots), episodes cycling through the sizes;
    the checkpoint plays every size up to max_robots and refuses another layout."""
    args = _args(tmp_path, episodes=4, epochs=2, team_sizes=(2, 3),
                 overrides={"max_robots": 4})
    ckpt = imitate.run(args)
    with np.load(tmp_path / "data_round0.npz") as z:
        assert z["episode_robots"].tolist() == [2, 3, 2, 3]
        # the layout is the same for both sizes: one flat width, 4 + 4 + 2 macros
        assert z["mask"].shape[1] == 4 + 4 + 2
    meta = load_checkpoint(ckpt)["policy"]
    assert meta["team_sizes"] == [2, 3]
    for n in (2, 3, 4):  # 4 was never recorded: the layout still fits it
        env = make_env("learned", "laptop", n_robots=n, max_robots=4)
        m = run_episode(env, make_team("learned", env, checkpoint=str(ckpt)), seed=20_000)
        assert m["decisions"] > 0
    env = make_env("learned", "laptop", n_robots=3, max_robots=5)
    with pytest.raises(ValueError, match=r"max_robots: 4 -> 5"):
        make_team("learned", env, checkpoint=str(ckpt))
    env = make_env("learned", "laptop", n_robots=3)
    with pytest.raises(ValueError, match=r"max_robots: 4 -> None"):
        make_team("learned", env, checkpoint=str(ckpt))


def test_team_sizes_need_a_padded_layout_named_in_the_error():
    problems = imitate.arg_problems(_args(Path("x"), team_sizes=(3, 5)))
    assert any("max_robots=M with M >= 5" in p for p in problems)
    problems = imitate.arg_problems(_args(Path("x"), team_sizes=(3, 6),
                                          overrides={"max_robots": 5}))
    assert any("--team-sizes 6: max_robots=5 is below n_robots=6" in p for p in problems)


def test_parallel_recording_gives_the_same_data(tmp_path):
    """--workers 2 (spawned processes, seed chunks) records exactly what one process does."""
    flags = ["--scenario", "laptop", "--episodes", "4", "--epochs", "0", "--eval-episodes",
             "0", "--hidden", "32", "--layers", "1"]
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    for w in (1, 2):
        subprocess.run([sys.executable, str(ROOT / "train" / "imitate.py"), *flags,
                        "--workers", str(w), "--out-dir", str(tmp_path / f"w{w}")],
                       check=True, env=env, capture_output=True, timeout=600)
    with np.load(tmp_path / "w1" / "data_round0.npz") as a, \
            np.load(tmp_path / "w2" / "data_round0.npz") as b:
        assert a.files == b.files
        for k in a.files:
            assert np.array_equal(a[k], b[k]), k


def test_a_study_refuses_held_out_seeds_the_checkpoint_was_trained_on(tmp_path):
    """The benchmark harness reads the checkpoint's recorded training seeds (item 4)."""
    from eval.study import StudyError, parse_study

    ckpt = imitate.run(_args(tmp_path, episodes=2, epochs=0))  # seeds 100000, 100001

    def study(seeds):
        return {"name": "t", "scenario": "laptop", "seeds": seeds,
                "policies": [{"name": "learned", "params": {"checkpoint": str(ckpt)}}, "del"]}

    with pytest.raises(StudyError, match=r"'learned' was trained on map seeds 100000..100001, "
                                         r"and the study's episode seeds .*\[100001\]"):
        parse_study(study([5, 100001]))
    assert parse_study(study([5, 100002])).seeds == [5, 100002]


def test_dagger_rounds_can_be_smaller_than_round_zero():
    args = _args(Path("x"), episodes=10, dagger_rounds=2, dagger_episodes=3)
    assert [imitate.round_seeds(args, r) for r in range(3)] == [
        range(100_000, 100_010), range(100_010, 100_013), range(100_013, 100_016)]
    assert imitate.train_seed_range(args) == range(100_000, 100_016)
    same = _args(Path("x"), episodes=10, dagger_rounds=1)  # 0: rounds as big as round 0
    assert imitate.round_seeds(same, 1) == range(100_010, 100_020)


def test_parallel_recording_from_an_unimportable_module_is_refused_with_the_reason(tmp_path):
    args = _args(tmp_path, episodes=2, workers=2)  # loaded by path: workers cannot import it
    with pytest.raises(ValueError, match=r"not importable; allowed: run train/imitate.py as a "
                                         r"script, or --workers 1"):
        imitate.record(args, imitate.student_meta(args), range(100_000, 100_002), None)


def _val_loss(args, ckpt: Path) -> float:
    """The validation loss of a checkpoint's actor, recomputed from the recorded rounds."""
    from epizoo.policies.actor_nets import build_actor

    ck = load_checkpoint(ckpt)
    net = build_actor(ck["policy"])
    net.load_state_dict(ck["actor"])
    rounds = []
    for path in sorted(Path(args.out_dir).glob("data_round*.npz")):
        with np.load(path) as z:
            rounds.append({k: z[k] for k in ("obs", "mask", "action", "seed")})
    _, val = imitate.split(rounds, imitate.validation_episodes(args))
    with torch.no_grad():
        return float(imitate.masked_ce(net.eval(), val["x"], val["mask"], val["y"])[0])


def test_keep_best_ends_each_round_on_its_least_validation_loss(tmp_path):
    args = _args(tmp_path, episodes=4, dagger_rounds=1, epochs=5, lr=3e-3, keep_best=True,
                 weight_decay=0.01)
    ckpt = imitate.run(args)
    ck = load_checkpoint(ckpt)
    assert ck["optimizer"]["param_groups"][0]["weight_decay"] == 0.01
    assert ck["best"] is None  # the actor itself holds the kept weights
    for rnd in (0, 1):
        rows = [r for r in ck["log"] if r["round"] == rnd]
        kept = [r for r in rows if r["kept"]]
        assert len(kept) == 1
        assert kept[0]["val_loss"] == min(r["val_loss"] for r in rows)
    # The checkpoint's actor is the kept epoch's: its validation loss is that row's.
    assert _val_loss(args, ckpt) == pytest.approx(kept[0]["val_loss"], rel=1e-5)


def test_an_interrupted_keep_best_run_resumes_to_the_uninterrupted_weights(tmp_path,
                                                                          monkeypatch):
    kw = dict(episodes=4, dagger_rounds=1, epochs=5, lr=3e-3, keep_best=True)
    whole = imitate.run(_args(tmp_path / "whole", **kw))
    # in round one, after its first epochs, a best one among them
    _interrupt(_args(tmp_path / "cut", **kw), monkeypatch, at_epoch=9)
    assert load_checkpoint(tmp_path / "cut" / "bc.pt")["best"] is not None
    resumed = imitate.run(_args(tmp_path / "cut", **kw))
    a, b = load_checkpoint(whole), load_checkpoint(resumed)
    assert all(torch.equal(a["actor"][k], b["actor"][k]) for k in a["actor"])
    assert [r["kept"] for r in a["log"]] == [r["kept"] for r in b["log"]]
    assert not a["log"][-1]["kept"]  # the restored epoch was not the last one


def test_a_negative_weight_decay_is_refused_naming_it():
    problems = imitate.arg_problems(_args(Path("x"), weight_decay=-0.1))
    assert any("--weight-decay -0.1" in p for p in problems)


def test_split_fills_round_by_round_what_splitting_the_pooled_rounds_gives():
    rng = np.random.default_rng(3)
    rounds = [{"obs": rng.random((n, 6), dtype=np.float32), "mask": rng.random((n, 4)) < 0.5,
               "action": rng.integers(0, 4, n), "seed": rng.integers(0, 5, n)}
              for n in (7, 0, 11)]
    held = {1, 3}
    train, val = imitate.split(rounds, held)
    pooled = {k: np.concatenate([r[k] for r in rounds]) for k in rounds[0]}
    is_val = np.isin(pooled["seed"], sorted(held))
    for got, sel in ((train, ~is_val), (val, is_val)):
        for name, key in (("x", "obs"), ("mask", "mask"), ("y", "action")):
            assert got[name].dtype == torch.from_numpy(pooled[key]).dtype
            np.testing.assert_array_equal(got[name].numpy(), pooled[key][sel])


def test_class_weights_follow_the_label_frequency_and_average_one_per_sample():
    y = torch.tensor([0, 0, 0, 1, 2, 2])
    assert imitate.class_weights(y, 5, 0.0) is None
    balanced = imitate.class_weights(y, 5, 1.0)
    counts = torch.bincount(y, minlength=5).float()
    assert torch.allclose(balanced[:3] * counts[:3], torch.full((3,), 2.0))  # each label alike
    assert balanced[3:].tolist() == [0.0, 0.0]  # absent labels
    soft = imitate.class_weights(y, 5, 0.5)
    assert soft[1] / soft[0] == pytest.approx(3 ** 0.5, rel=1e-6)
    for w in (balanced, soft):
        assert w[y].mean().item() == pytest.approx(1.0, rel=1e-6)


def test_class_weights_change_training_but_the_logged_validation_loss_is_the_plain_mean(
        tmp_path):
    kw = dict(episodes=4, epochs=2, lr=3e-3)
    plain = torch.load(imitate.run(_args(tmp_path / "plain", **kw)), weights_only=False)
    args = _args(tmp_path / "weighted", class_weight_power=1.0, **kw)
    ck = torch.load(imitate.run(args), weights_only=False)
    assert any(not torch.equal(plain["actor"][k], ck["actor"][k]) for k in ck["actor"])
    with np.load(tmp_path / "weighted" / "data_round0.npz") as z:
        rounds = [{k: z[k] for k in z.files}]
    _, val = imitate.split(rounds, imitate.validation_episodes(args))
    net = imitate.build_actor(ck["policy"])
    net.load_state_dict(ck["actor"])
    with torch.no_grad():
        loss, _ = imitate.masked_ce(net.eval(), val["x"], val["mask"], val["y"])
    assert float(loss) == pytest.approx(ck["log"][-1]["val_loss"], rel=1e-6)


def test_a_class_weight_power_outside_0_to_1_is_refused_naming_it():
    problems = imitate.arg_problems(_args(Path("x"), class_weight_power=2.0))
    assert any("--class-weight-power 2.0" in p and "0 <= p <= 1" in p for p in problems)
