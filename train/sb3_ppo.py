"""SB3 PPO with parameter sharing on ``epizoo/gossip-v0`` (macro mode), for comparison with torchrl.

    OMP_NUM_THREADS=1 python train/sb3_ppo.py --scenario laptop --total-timesteps 200000 \\
        --out-dir runs/sb3_ppo

Pipeline: ``GossipEnv(preset, action_mode="macro")`` -> ``FlattenObservation``
(one float32 vector, ``action_mask`` last) -> ``MaskFallback`` -> ``EpisodeStatistics``
-> SuperSuit ``pettingzoo_env_to_vec_env_v1`` (every robot is one vector
slot, so one ``MlpPolicy`` is shared by all robots) -> ``concat_vec_envs_v1(...,
base_class="stable_baselines3")`` (``--n-envs`` copies of the team) -> ``PPO("MlpPolicy")``.

``--algo maskable`` trains sb3-contrib's ``MaskablePPO`` instead: the same
pipeline plus :class:`ObservationMasks`, which hands MaskablePPO each slot's
``action_mask`` (the last ``n_macros`` entries of the flat observation), so it
samples only valid macros; mid-macro steps (only ``CONTINUE`` valid) then have
log-probability 0 and add nothing to the policy gradient. It plays as the
registered policy ``sb3_maskable``.

Invalid macros with ``--algo ppo``: SB3's ``PPO`` samples from all ``n_macros``
logits and does not enforce masks. A sampled action the mask forbids is
replaced by ``epizoo.wrappers.fallback_action`` (``CONTINUE`` mid-macro, else
``EXPLORE`` if valid, else ``HOME``), counted in ``infos["invalid_actions"]``
and the CSV, and not penalized. PPO's loss still
uses the log-probability of the *sampled* action; mid-macro steps (only
``CONTINUE`` valid) therefore add zero-mean noise to the policy gradient,
unlike ``train/mappo.py``, which drops them from the loss. Discounting is per
env step (one decision epoch of variable duration), not per simulated second.

Outputs in ``--out-dir``: ``model.zip`` (SB3; written atomically; SB3 unpickles parts of it
on load, so load only model.zip files you trust), ``episodes.csv`` (one row per team
episode: ``timesteps, episode, return, length, mission_time, success,
coverage, tasks_done, invalid_actions``), ``eval.csv`` (held-out seeds).
At the end the policy plays ``--eval-seeds`` held-out map seeds (from
``--eval-seed-start``, default 10000; training maps come from seeds
``seed + i`` and the envs' own streams) through ``epizoo.policies.run_episode``
with :class:`SB3Policy`, printing success rate and median mission time.

The trained model plays as the registered policy ``sb3``
(:class:`epizoo.policies.learned.SB3Policy`, parameter ``path``; SB3 is imported
only when one is built); ``load_sb3_team(path, env)`` shares one loaded model
across a team.
"""

from __future__ import annotations

import argparse
import csv
import os
import statistics
import time
from pathlib import Path
from typing import Any

os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np  # noqa: E402
import torch  # noqa: E402

from epizoo.envs.gossip import GossipEnv  # noqa: E402
from epizoo.policies.base import run_episode  # noqa: E402
from epizoo.policies.learned import (  # noqa: E402
    SB3_META_ATTR,
    SB3Policy,
    _load_model,
    save_atomic,
    training_record,
)
from epizoo.wrappers import (  # noqa: E402
    EpisodeStatistics,
    FlattenObservation,
    MaskFallback,
)

CSV_FIELDS = ("timesteps", "episode", "return", "length", "mission_time", "success",
              "coverage", "tasks_done", "invalid_actions")


# -- env ----------------------------------------------------------------------------------
def make_env(preset: str, **env_kwargs: Any):
    """The wrapped ParallelEnv SB3 trains on (flat obs, mask fallback, episode stats)."""
    return EpisodeStatistics(MaskFallback(FlattenObservation(
        GossipEnv(preset, action_mode="macro", **env_kwargs))))


def make_vec_env(preset: str, n_envs: int, seed: int):
    """``n_envs`` team copies as one SB3 VecEnv of ``n_envs * n_robots`` slots (shared policy)."""
    import supersuit as ss

    env = make_env(preset)
    venv = ss.pettingzoo_env_to_vec_env_v1(env)
    venv = ss.concat_vec_envs_v1(venv, n_envs, num_cpus=0, base_class="stable_baselines3")
    # SuperSuit's VecEnv has no seed() (so PPO gets no seed=; main() seeds torch itself):
    # seed each copy here (copy i maps from seed + i); PPO.learn's reset() continues the streams.
    venv.venv.reset(seed=seed)
    return venv, len(env.possible_agents)


def observation_masks(venv, n_actions: int):
    """``venv`` with ``action_masks()`` for MaskablePPO, read from the flat observations."""
    from stable_baselines3.common.vec_env import VecEnvWrapper

    class ObservationMasks(VecEnvWrapper):
        """Masks = the last ``n_actions`` entries of each slot's latest observation
        (``FlattenObservation`` puts ``action_mask`` last); after an auto-reset that is
        the new episode's first observation, which is the one the next action is for."""

        def __init__(self, venv) -> None:
            super().__init__(venv)
            self._obs = None

        def reset(self):
            self._obs = self.venv.reset()
            return self._obs

        def step_wait(self):
            obs, rewards, dones, infos = self.venv.step_wait()
            self._obs = obs
            return obs, rewards, dones, infos

        def action_masks(self):
            return np.asarray(self._obs)[:, -n_actions:] > 0.5

        def has_attr(self, attr_name: str) -> bool:
            return attr_name == "action_masks" or self.venv.has_attr(attr_name)

        def env_method(self, method_name: str, *args, indices=None, **kwargs):
            if method_name == "action_masks":
                return list(self.action_masks())
            return self.venv.env_method(method_name, *args, indices=indices, **kwargs)

    return ObservationMasks(venv)


# -- the policy adapter ------------------------------------------------------------------------


def load_sb3_policy(path: str | os.PathLike, agent: str = "robot_0", spec=None,
                    preset: str = "laptop") -> SB3Policy:
    """One robot's :class:`SB3Policy` from a saved model (``spec`` defaults to ``preset``'s)."""
    from epizoo.config import make_scenario

    return SB3Policy(agent, make_scenario(preset) if spec is None else spec, path=str(path))


def load_sb3_team(path: str | os.PathLike, env) -> dict[str, SB3Policy]:
    """An :class:`SB3Policy` per robot of ``env``, all sharing one loaded model."""
    model = _load_model(path)
    return {a: SB3Policy(a, env.spec, model=model) for a in env.possible_agents}


# -- logging -------------------------------------------------------------------------------------
def episode_logger(path: Path, n_agents: int):
    """An SB3 callback writing one CSV row per finished team episode (from ``infos["episode"]``)."""
    from stable_baselines3.common.callbacks import BaseCallback

    class EpisodeCSV(BaseCallback):
        def _on_training_start(self) -> None:
            self.file = open(path, "w", newline="")  # closed in _on_training_end
            self.writer = csv.writer(self.file)
            self.writer.writerow(CSV_FIELDS)
            self.episodes = 0

        def _on_step(self) -> bool:
            infos = self.locals["infos"]
            for slot in range(0, len(infos), n_agents):  # the team's first robot only
                ep = infos[slot].get("episode")
                if ep is None:
                    continue
                team = infos[slot:slot + n_agents]
                invalid = sum(i["episode"].get("invalid_actions", 0.0) for i in team
                              if "episode" in i)
                self.episodes += 1
                self.writer.writerow([self.num_timesteps, self.episodes, f"{ep['r']:.6g}",
                                      ep["l"], ep.get("mission_time", float("nan")),
                                      int(ep.get("success", 0.0)), f"{ep.get('coverage', 0):.4f}",
                                      int(ep.get("tasks_done", 0)), int(invalid)])
            return True

        def _on_rollout_end(self) -> None:
            self.file.flush()

        def _on_training_end(self) -> None:
            self.file.close()

    return EpisodeCSV()


# -- evaluation ---------------------------------------------------------------------------------
def evaluate(model_path: Path, preset: str, seeds: list[int], out: Path | None = None,
             algo: str = "ppo"):
    """Play ``seeds`` with :class:`SB3Policy` (``algo="maskable"``: ``sb3_maskable``); return
    (and optionally write) per-seed metrics."""
    env = GossipEnv(preset, action_mode="macro")
    if algo == "maskable":
        from epizoo.policies import make_team

        team = make_team("sb3_maskable", env, path=str(model_path))
    else:
        team = load_sb3_team(model_path, env)
    rows = []
    for s in seeds:
        m = run_episode(env, team, seed=s)
        rows.append({"seed": s, "success": int(m["success"]), "mission_time": m["mission_time"],
                     "coverage": m["coverage"], "tasks_done": m["tasks_done"],
                     "decisions": m["decisions"],
                     "invalid_actions": sum(p.invalid_actions for p in team.values())})
    if out is not None and rows:
        with open(out, "w", newline="") as f:
            w = csv.DictWriter(f, fieldnames=list(rows[0]))
            w.writeheader()
            w.writerows(rows)
    return rows


def summarize(rows: list[dict]) -> str:
    """Success rate and median mission time (all episodes, and successful ones)."""
    if not rows:
        return "no evaluation episodes"
    times = [r["mission_time"] for r in rows]
    ok = [r["mission_time"] for r in rows if r["success"]]
    med_ok = f"{statistics.median(ok):.1f} s" if ok else "n/a"
    return (f"eval on {len(rows)} held-out seeds: success rate {len(ok) / len(rows):.0%}, "
            f"median mission time {statistics.median(times):.1f} s (successful: {med_ok}), "
            f"invalid actions {sum(r['invalid_actions'] for r in rows)}")


# -- main ----------------------------------------------------------------------------------------
def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    # The same flag names as train/mappo.py: --scenario (preset name) and --out-dir;
    # the older --preset / --out still work (hidden).
    p.add_argument("--scenario", dest="preset", default="laptop",
                   help="scenario preset (epizoo.config)")
    p.add_argument("--preset", dest="preset", default=argparse.SUPPRESS, help=argparse.SUPPRESS)
    p.add_argument("--algo", choices=("ppo", "maskable"), default="ppo",
                   help="SB3 PPO with the mask fallback, or sb3-contrib MaskablePPO")
    p.add_argument("--total-timesteps", type=int, default=200_000,
                   help="SB3 timesteps (one per robot per env step)")
    p.add_argument("--seed", type=int, default=0,
                   help="torch/SB3 seed; env copy i maps from seed+i")
    p.add_argument("--n-envs", type=int, default=4, help="team copies (vector slots = n_envs*N)")
    p.add_argument("--out-dir", dest="out", type=Path, default=Path("runs/sb3_ppo"),
                   help="output directory")
    p.add_argument("--out", dest="out", type=Path, default=argparse.SUPPRESS,
                   help=argparse.SUPPRESS)
    p.add_argument("--eval-seeds", type=int, default=50, help="held-out evaluation episodes")
    p.add_argument("--eval-seed-start", type=int, default=10_000,
                   help="first held-out map seed (training never resets with these)")
    p.add_argument("--n-steps", type=int, default=128, help="PPO rollout steps per vector slot")
    p.add_argument("--batch-size", type=int, default=256, help="PPO minibatch size")
    p.add_argument("--n-epochs", type=int, default=10, help="PPO epochs per rollout")
    p.add_argument("--learning-rate", type=float, default=3e-4, help="Adam learning rate")
    p.add_argument("--gamma", type=float, default=0.99, help="discount per env step")
    p.add_argument("--gae-lambda", type=float, default=0.95, help="GAE lambda")
    p.add_argument("--ent-coef", type=float, default=0.01, help="entropy bonus")
    p.add_argument("--net-arch", default="128,128", help="hidden sizes of actor and critic")
    p.add_argument("--verbose", type=int, default=0, help="SB3 verbosity (0, 1)")
    return p.parse_args(argv)


def main(argv: list[str] | None = None) -> list[dict]:
    """Train, save ``model.zip`` and ``episodes.csv`` in ``--out``, evaluate on held-out seeds."""
    args = parse_args(argv)
    torch.set_num_threads(1)
    from stable_baselines3 import PPO
    from stable_baselines3.common.utils import set_random_seed

    algo_cls = PPO
    if args.algo == "maskable":
        from sb3_contrib import MaskablePPO

        algo_cls = MaskablePPO

    set_random_seed(args.seed)  # torch, numpy, random: network init and action sampling
    args.out.mkdir(parents=True, exist_ok=True)
    venv, n_agents = make_vec_env(args.preset, args.n_envs, args.seed)
    if args.algo == "maskable":
        venv = observation_masks(venv, int(venv.action_space.n))
    n_steps = max(2, min(args.n_steps, args.total_timesteps // venv.num_envs))
    batch = min(args.batch_size, n_steps * venv.num_envs)
    model = algo_cls("MlpPolicy", venv, n_steps=n_steps, batch_size=batch, n_epochs=args.n_epochs,
                learning_rate=args.learning_rate, gamma=args.gamma, gae_lambda=args.gae_lambda,
                ent_coef=args.ent_coef, device="cpu", verbose=args.verbose,
                policy_kwargs={"net_arch": [int(h) for h in args.net_arch.split(",") if h]})
    t0 = time.perf_counter()
    model.learn(args.total_timesteps, callback=episode_logger(args.out / "episodes.csv", n_agents))
    elapsed = time.perf_counter() - t0
    model_path = args.out / "model.zip"
    probe = GossipEnv(args.preset, action_mode="macro")
    obs_space = probe.observation_space(probe.possible_agents[0])
    setattr(model, SB3_META_ATTR, training_record(  # JSON inside model.zip, checked at load
        probe.spec, {k: sp.shape for k, sp in obs_space.spaces.items() if k != "action_mask"},
        probe.action_space(probe.possible_agents[0]).n))
    save_atomic(model_path, model.save)  # a kill mid-save leaves no truncated model.zip
    venv.close()
    print(f"trained {model.num_timesteps} timesteps in {elapsed:.1f} s "
          f"({model.num_timesteps / max(elapsed, 1e-9):.0f} steps/s); saved {model_path}")
    seeds = list(range(args.eval_seed_start, args.eval_seed_start + args.eval_seeds))
    rows = evaluate(model_path, args.preset, seeds, args.out / "eval.csv", algo=args.algo)
    print(summarize(rows))
    return rows


if __name__ == "__main__":
    main()
