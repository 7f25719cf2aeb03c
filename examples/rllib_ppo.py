"""RLlib PPO (new API stack) on ``epizoo/gossip-v0`` macro mode, with action masking.

    make rllib                                   # own venv, one training iteration
    .venv-rllib/bin/python examples/rllib_ppo.py --preset laptop --iterations 5

Needs ``pip install -e ".[rllib]"`` (ray[rllib] 2.61.0, which pins
gymnasium 1.2.2; epizoo, pettingzoo and that gymnasium install together in
one environment). The pipeline:

- ``GossipEnv(preset, action_mode="macro")`` -> :class:`epizoo.wrappers.ActionMaskDict`
  (``{"observations": flat vector, "action_mask": 0/1}`` per robot) -> RLlib's
  ``ParallelPettingZooEnv``;
- one shared policy (``"shared"``) for every robot, RLlib's example
  ``ActionMaskingTorchRLModule`` (PPO's default MLP encoder on the flat vector;
  masked logits get ``log(0)``, so only valid macros are sampled);
- ``disable_env_checking=True``: RLlib's env pre-check steps with
  ``action_space.sample()``, ignoring the mask, and the env raises
  ``ValueError`` on a masked macro. For the same reason a finished training
  iteration proves no masked macro was taken: one would have raised.

Discounting: this example does NOT discount by gamma^duration. RLlib's PPO
discounts once per ``step()`` (one decision epoch, of variable simulated
length ``infos[agent]["duration"]``), and its GAE connector has no per-step
discount; ``train/mappo.py`` (torchrl) is the trainer that does semi-Markov
gamma^duration discounting. Mid-macro steps (only ``CONTINUE`` valid) have
log-probability 0 under the mask and add nothing to the policy gradient.
"""

from __future__ import annotations

import argparse
import os
import time

os.environ.setdefault("OMP_NUM_THREADS", "1")

import ray  # noqa: E402
from ray.rllib.algorithms.ppo import PPOConfig  # noqa: E402
from ray.rllib.core.rl_module.multi_rl_module import MultiRLModuleSpec  # noqa: E402
from ray.rllib.core.rl_module.rl_module import RLModuleSpec  # noqa: E402
from ray.rllib.env.wrappers.pettingzoo_env import ParallelPettingZooEnv  # noqa: E402
from ray.rllib.examples.rl_modules.classes.action_masking_rlm import (  # noqa: E402
    ActionMaskingTorchRLModule,
)
from ray.tune.registry import register_env  # noqa: E402

from epizoo.envs.gossip import GossipEnv  # noqa: E402
from epizoo.wrappers import ActionMaskDict  # noqa: E402

ENV_NAME = "epizoo_gossip_macro"


def make_env(config: dict) -> ParallelPettingZooEnv:
    """The RLlib multi-agent env for ``config`` (``preset``, optional ``overrides``)."""
    env = GossipEnv(config.get("preset", "laptop"), action_mode="macro",
                    **config.get("overrides", {}))
    return ParallelPettingZooEnv(ActionMaskDict(env))


def build_config(args: argparse.Namespace) -> PPOConfig:
    """PPO on the new API stack: one shared masked policy for all robots."""
    spec = RLModuleSpec(module_class=ActionMaskingTorchRLModule,
                        model_config={"head_fcnet_hiddens": [128, 128],
                                      "fcnet_hiddens": [128, 128]})
    return (PPOConfig()
            .environment(ENV_NAME, env_config={"preset": args.preset},
                         disable_env_checking=True)
            .multi_agent(policies={"shared"},
                         policy_mapping_fn=lambda agent_id, episode, **kw: "shared")
            .rl_module(rl_module_spec=MultiRLModuleSpec(rl_module_specs={"shared": spec}))
            .env_runners(num_env_runners=0)
            .learners(num_learners=0)
            .training(train_batch_size_per_learner=args.batch, minibatch_size=args.minibatch,
                      num_epochs=args.epochs, gamma=args.gamma, lr=args.lr)
            .debugging(seed=args.seed))


def main(argv: list[str] | None = None) -> list[dict]:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0],
                                formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    p.add_argument("--preset", default="laptop", help="scenario preset (epizoo.config)")
    p.add_argument("--iterations", type=int, default=1, help="PPO training iterations")
    p.add_argument("--batch", type=int, default=1000, help="env steps per iteration")
    p.add_argument("--minibatch", type=int, default=250, help="PPO minibatch size")
    p.add_argument("--epochs", type=int, default=5, help="PPO epochs per iteration")
    p.add_argument("--gamma", type=float, default=0.99, help="discount per env step")
    p.add_argument("--lr", type=float, default=3e-4, help="learning rate")
    p.add_argument("--seed", type=int, default=0, help="RLlib seed")
    args = p.parse_args(argv)
    for name in ("iterations", "batch", "minibatch", "epochs"):
        if getattr(args, name) < 1:
            p.error(f"--{name} {getattr(args, name)}; allowed: an int >= 1")
    if not 0.0 <= args.gamma <= 1.0:
        p.error(f"--gamma {args.gamma}; allowed: 0..1")

    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    register_env(ENV_NAME, make_env)
    algo = build_config(args).build_algo()
    results = []
    try:
        for i in range(args.iterations):
            t0 = time.perf_counter()
            r = algo.train()
            runners = r.get("env_runners", {})
            print(f"iteration {i + 1}: {time.perf_counter() - t0:.1f} s, "
                  f"env steps sampled {runners.get('num_env_steps_sampled_lifetime')}, "
                  f"episodes {runners.get('num_episodes_lifetime')}, "
                  f"episode return mean {runners.get('episode_return_mean')}, "
                  "no masked macro taken (the env raises on one)", flush=True)
            results.append(r)
    finally:
        algo.stop()
        ray.shutdown()
    return results


if __name__ == "__main__":
    main()
