"""epizoo.policies.actor_nets: the map CNN actor reads the robot's own map and cell, learns
by cloning, plays valid macros, fine-tunes in mappo.py, and every architecture mismatch is
refused by name."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch

import epizoo.policies.learned  # noqa: F401  (registers "learned")
from epizoo.core.sensing import FREE, OCCUPIED, UNKNOWN
from epizoo.policies import make_env, make_team, run_episode
from epizoo.policies.actor_nets import arch_of, build_actor
from epizoo.policies.learned import flatten_obs, load_checkpoint
from tests.train.test_imitate import _args as imitate_args
from tests.train.test_imitate import _mappo_smoke, imitate

pytestmark = pytest.mark.filterwarnings("ignore:PettingZoo in TorchRL is tested")


def _args(out: Path, **kw):
    """test_imitate's tiny laptop run, with the conv actor."""
    return imitate_args(out, **{"arch": "conv", **kw})


def _observations(steps: int = 25):
    """Observations of a macro ``laptop`` episode (random valid macros) with each robot's
    true position: ``(obs, position, cell size)`` per robot and step."""
    env = make_env("del", "laptop")
    obs, _ = env.reset(seed=4242)
    rng = np.random.default_rng(0)
    out = []
    for _ in range(steps):
        world = env.unwrapped.world
        out += [(obs[a], world.positions[i].copy(), world.cell_size)
                for i, a in enumerate(env.possible_agents) if a in obs]
        acts = {a: int(rng.choice(np.flatnonzero(obs[a]["action_mask"]))) for a in env.agents}
        obs, *_ = env.step(acts)
        if not env.agents:
            break
    return out


def test_the_map_channels_are_the_robots_own_map_and_its_own_cell():
    args = _args(Path("unused"))
    meta = imitate.student_meta(args)
    net = build_actor(meta)
    seen = 0
    for o, pos, cs in _observations():
        x = flatten_obs(o, meta["obs_keys"], meta["obs_shapes"]).unsqueeze(0)
        planes = net.planes(x)[0]
        known = torch.as_tensor(o["map"])
        for c, value in enumerate((UNKNOWN, FREE, OCCUPIED)):
            assert torch.equal(planes[c], (known == value).float())
        # The fourth channel marks one cell: the one the robot stands in (either one, on a
        # cell edge, where the float32 observation may round across it).
        assert planes[3].sum() == 1
        row, col = np.unravel_index(int(planes[3].argmax()), planes[3].shape)
        near = {(int((pos[1] + dy) // cs), int((pos[0] + dx) // cs))
                for dx in (-1e-5, 0, 1e-5) for dy in (-1e-5, 0, 1e-5)}
        assert (row, col) in near
        seen += 1
    assert seen > 20


def test_cloning_a_conv_actor_drives_the_loss_down_and_it_plays_only_valid_macros(tmp_path):
    ckpt = imitate.run(_args(tmp_path, dagger_rounds=1, episodes=4))
    saved = load_checkpoint(ckpt)
    assert arch_of(saved["policy"]) == "conv"
    rows = [r for r in saved["log"] if r["round"] == 0]
    assert rows[-1]["train_loss"] < 0.7 * rows[0]["train_loss"]
    with np.load(tmp_path / "data_round1.npz") as z:  # the conv student drove round 1
        assert len(z["action"]) > 0
    team = play_checking_masks(ckpt, seed=20_001)
    assert isinstance(team["robot_0"].net, type(build_actor(saved["policy"])))


def play_checking_masks(ckpt: Path, seed: int) -> dict:
    """Play a ``laptop`` episode with the checkpoint as ``learned``, asserting that every
    macro is valid under the robot's mask and chosen from its observation alone (no
    view); returns the team."""
    env = make_env("learned", "laptop")
    team = make_team("learned", env, checkpoint=str(ckpt))
    chosen = []

    def check(agent, obs, view, action):
        assert view is None
        assert obs["action_mask"][action] == 1
        chosen.append(action)

    run_episode(env, team, seed=seed, recorder=check)
    assert chosen
    return team


def test_an_unknown_architecture_is_refused_naming_the_allowed_ones():
    with pytest.raises(ValueError, match=r"actor architecture 'transformer'; allowed: "
                                         r"\['mlp', 'conv', 'mlp_kinds', 'conv_kinds'\]"):
        arch_of({"arch": "transformer"})
    assert arch_of({}) == "mlp"  # records from before ``arch`` existed
    problems = imitate.arg_problems(_args(Path("x"), arch="gnn"))
    allowed = "--arch 'gnn'; allowed: mlp, conv, mlp_kinds, conv_kinds"
    assert allowed in problems
    assert allowed in imitate.mappo.arg_problems(imitate.mappo.Args(arch="gnn"))


def test_a_map_less_layout_cannot_build_a_conv_actor():
    meta = {"obs_keys": ["self"], "obs_shapes": {"self": (8,)}, "obs_dim": 8,
            "n_actions": 3, "hidden": 8, "layers": 1, "arch": "conv"}
    with pytest.raises(ValueError, match="arch 'conv' needs a 2-D 'map' observation"):
        build_actor(meta)


def test_mappo_fine_tunes_a_conv_actor_and_refuses_it_into_an_mlp_run(tmp_path):
    bc = imitate.run(_args(tmp_path / "bc", epochs=1))
    run = _mappo_smoke(tmp_path / "mlp", "--init-actor", str(bc))
    assert run.returncode != 0
    assert "arch: 'conv' (checkpoint) vs 'mlp' (this run)" in run.stderr
    run = _mappo_smoke(tmp_path / "ft", "--init-actor", str(bc), "--arch", "conv",
                       "--critic-warmup", "1")
    assert run.returncode == 0, run.stdout + run.stderr
    final = load_checkpoint(tmp_path / "ft" / "final.pt")
    assert final["policy"]["arch"] == "conv"
    start = load_checkpoint(bc)["actor"]
    assert start.keys() == final["actor"].keys()
    assert any(not torch.equal(start[k], final["actor"][k]) for k in start)  # PPO moved it
