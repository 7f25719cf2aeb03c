"""Training throughput of train/mappo.py: epizoo laptop vs MPE2 simple_spread, same MAPPO.

    python bench/train_throughput.py                 # 3 timed batches of 2000 frames per row
    python bench/train_throughput.py --quick         # 2 timed batches of 400 frames
    python bench/train_throughput.py --num-envs 1 8 32 --workers 1

For each number of collector workers it times, per batch, collection (torchrl
``Collector`` / ``MultiSyncCollector``) and the update (advantages plus the
PPO epochs of ``ClipPPOLoss``) separately, after one untimed warm-up batch,
for: epizoo through torchrl's ``PettingZooWrapper`` (one env per worker, the
trainer before ``GossipTorchEnv``), epizoo's native ``GossipTorchEnv`` with
each ``--num-envs`` E per worker (what ``train/mappo.py`` runs), and the reference.
The reference is the same MAPPO — same 2x128 actor MLP and state critic,
same loss, epochs and minibatch size — on MPE2 ``simple_spread_v3`` (3 agents,
discrete actions) through torchrl's ``PettingZooWrapper``. A frame is one
``env.step`` of the whole team (3 agents in both envs). The ``lockstep`` rows
(``GossipTorchEnv(lockstep=True)``, ``train/mappo.py --lockstep``) count only the
frames the update keeps (``mappo.lockstep_frames``: each decision with its step's
outcome), the frames of the other rows, without the CONTINUE frames between them.
The table gives each row's per-frame cost (collection + update) over
simple_spread's and the speedup of its frames/s over the wrapper row's, all
measured in the same run.
"""

from __future__ import annotations

import argparse
import os
import platform
import sys
import time
import warnings
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")
ROOT = Path(__file__).resolve().parents[1]
sys.path[:0] = [str(ROOT), str(ROOT / "train")]
warnings.filterwarnings("ignore")

import mappo  # noqa: E402  (train/mappo.py)
import torch  # noqa: E402

torch.set_num_threads(1)
# A lockstep frame is one dt; a default laptop frame (a macro step) lasts about 5.5 dt, so
# lockstep rows collect this many times the frames to keep about as many decision frames.
LOCKSTEP_MORE = 5


def spread_module():
    """MPE2's simple_spread: ``simple_spread_v3``, or ``_v4`` where mpe2 (>= 1.2) renamed it."""
    try:
        from mpe2 import simple_spread_v3 as spread
    except ImportError:
        from mpe2 import simple_spread_v4 as spread
    return spread


def make_spread():
    """MPE2 simple_spread, 3 agents, discrete actions, 25-step episodes, as a torchrl env."""
    torch.set_num_threads(1)
    from torchrl.envs.libs.pettingzoo import PettingZooWrapper

    warnings.filterwarnings("ignore")
    env = spread_module().parallel_env(N=3, max_cycles=25, continuous_actions=False)
    return PettingZooWrapper(env, return_state=True, categorical_actions=True)


def spread_models(env, args: mappo.Args):
    from tensordict.nn import TensorDictModule
    from torchrl.modules import ProbabilisticActor

    g = "agent"
    n_agents = len(env.group_map[g])
    obs_dim = env.observation_spec[g, "observation"].shape[-1]
    n_act = env.full_action_spec[g, "action"].space.n
    net = mappo.build_mlp(obs_dim, n_act, args.hidden, args.layers)
    actor = ProbabilisticActor(
        TensorDictModule(net, in_keys=[(g, "observation")], out_keys=[(g, "logits")]),
        in_keys={"logits": (g, "logits")}, out_keys=[(g, "action")],
        spec=env.full_action_spec[g, "action"], distribution_class=torch.distributions.Categorical,
        return_log_prob=True, log_prob_key=(g, "action_log_prob"))
    critic = TensorDictModule(
        mappo.StateCritic(env.observation_spec["state"].shape[-1], n_agents, args.hidden,
                          args.layers), in_keys=["state"], out_keys=[(g, "state_value")])
    return actor, critic


def spread_advantages(data, critic, args: mappo.Args) -> None:
    """Plain per-agent GAE (every frame is a decision), the same functional estimator."""
    from torchrl.objectives.value.functional import generalized_advantage_estimate

    g = "agent"
    with torch.no_grad():
        critic(data)
        critic(data["next"])
    nxt = data["next"]
    n = data[g, "state_value"].shape[-2]

    def per_agent(x):
        return x.unsqueeze(-2).expand(*x.shape[:-1], n, 1)

    def t_last(x):
        return x.transpose(-3, -2)

    adv, target = generalized_advantage_estimate(
        args.gamma, args.lmbda, t_last(data[g, "state_value"]), t_last(nxt[g, "state_value"]),
        t_last(nxt[g, "reward"]), t_last(per_agent(nxt["done"] | nxt["truncated"])),
        t_last(per_agent(nxt["terminated"])))
    adv = t_last(adv)
    data[g, "advantage"] = (adv - adv.mean()) / (adv.std() + 1e-8)
    data[g, "value_target"] = t_last(target)
    data[g, "decides"] = torch.ones(adv.shape[:-1], dtype=torch.bool)


def make_wrapped_laptop():
    """The laptop env as the trainer built it before ``GossipTorchEnv``: ``PettingZooWrapper``."""
    torch.set_num_threads(1)
    from torchrl.envs.libs.pettingzoo import PettingZooWrapper

    from epizoo.envs.gossip import GossipEnv

    warnings.filterwarnings("ignore")
    return PettingZooWrapper(GossipEnv("laptop", action_mode="macro", macro_max_time=30.0),
                             use_mask=True, return_state=True, categorical_actions=True)


def run(kind: str, workers: int, frames: int, batches: int, minibatch: int,
        num_envs: int = 1) -> dict:
    """Collection and update frames/s of one row, and its total ms per frame. A lockstep
    row collects ``LOCKSTEP_MORE`` x the frames and counts only the frames it keeps
    (those with a decision: the frames of the other rows)."""
    from torchrl.collectors import Collector, MultiSyncCollector

    torch.manual_seed(0)
    lockstep = kind == "lockstep"
    if lockstep:
        frames *= LOCKSTEP_MORE
    args = mappo.Args(workers=workers, frames_per_batch=frames, minibatch_size=minibatch,
                      eval_episodes=0, num_envs=num_envs, lockstep=lockstep)
    if kind in ("native", "wrapper", "lockstep"):
        fn = make_wrapped_laptop if kind == "wrapper" else mappo.env_fn(args)
        probe = fn()
        meta = mappo.policy_meta(probe, args)
        actor, critic, _ = mappo.build_models(meta, args, probe.full_action_spec["robot", "action"])
        loss = mappo.make_loss(actor, critic, args)

        def advantages(d):
            mappo.smdp_advantages(d, critic, args)
    else:
        fn = make_spread
        probe = fn()
        actor, critic = spread_models(probe, args)
        loss = mappo.make_loss(actor, critic, args, group="agent")

        def advantages(d):
            spread_advantages(d, critic, args)
    probe.close()
    optim = torch.optim.Adam(loss.parameters(), lr=args.lr)
    common = dict(frames_per_batch=frames, total_frames=-1, reset_at_each_iter=False,
                  auto_register_policy_transforms=False)
    collector = (Collector(fn(), actor, **common) if workers == 1 else
                 MultiSyncCollector([fn] * workers, actor, cat_results="stack", **common))
    it = iter(collector)
    collect_s = update_s = 0.0
    n = 0
    for b in range(batches + 1):  # batch 0 warms up
        t0 = time.perf_counter()
        data = next(it)
        t1 = time.perf_counter()
        if data.ndim == 1:
            data = data.unsqueeze(0)
        if lockstep:  # as train/mappo.py does: back to the default run's frames before GAE
            data = mappo.lockstep_frames(mappo.repair_done(data))
        advantages(data)
        flat = data.reshape(-1)
        mappo.ppo_update(loss, optim, flat, args)
        collector.update_policy_weights_()
        t2 = time.perf_counter()
        if b:
            collect_s += t1 - t0
            update_s += t2 - t1
            n += flat.shape[0]
    collector.shutdown()
    return {"collect_fps": n / collect_s, "update_fps": n / update_s,
            "cost_ms": 1e3 * (collect_s + update_s) / n}


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--quick", action="store_true", help="short run (CI smoke)")
    p.add_argument("--workers", type=int, nargs="*", default=[1, 2])
    p.add_argument("--num-envs", type=int, nargs="*", default=[1, 8],
                   help="envs per worker in the native GossipTorchEnv rows")
    p.add_argument("--lockstep-envs", type=int, nargs="*", default=[8, 40],
                   help="envs per worker in the GossipTorchEnv(lockstep=True) rows")
    ns = p.parse_args()
    frames, batches, minibatch = (400, 2, 100) if ns.quick else (2000, 3, 500)
    # A collector's batch is split evenly over its workers' envs.
    for flag, sizes, per in (("--num-envs", ns.num_envs, frames),
                             ("--lockstep-envs", ns.lockstep_envs, frames * LOCKSTEP_MORE)):
        bad = [e for e in sizes if e < 1 or any(per % (e * w) for w in ns.workers)]
        if bad:
            p.error(f"{flag} {bad}: workers x envs must divide the {per} frames of a batch "
                    f"(workers {ns.workers})")
    print(f"machine: {platform.machine()} {platform.processor() or ''}, "
          f"{os.cpu_count()} CPUs, Python {platform.python_version()}, torch {torch.__version__}"
          f", 1 torch thread per process; {batches} batches of {frames} frames per row; "
          f"reference {spread_module().__name__}")
    print("\n| workers | env | collect frames/s | update frames/s | total ms/frame "
          "| / simple_spread | speedup vs wrapper |")
    print("|---|---|---|---|---|---|---|")
    for w in ns.workers:
        spread = run("spread", w, frames, batches, minibatch)
        wrapper = run("wrapper", w, frames, batches, minibatch)
        rows = [("epizoo laptop, PettingZooWrapper", wrapper)]
        rows += [(f"epizoo laptop, GossipTorchEnv E={e}",
                  run("native", w, frames, batches, minibatch, e)) for e in ns.num_envs]
        rows += [(f"epizoo laptop, GossipTorchEnv E={e} lockstep",
                  run("lockstep", w, frames, batches, minibatch, e)) for e in ns.lockstep_envs]
        rows.append(("simple_spread", spread))
        for name, r in rows:
            print(f"| {w} | {name} | {r['collect_fps']:.1f} | {r['update_fps']:.1f} | "
                  f"{r['cost_ms']:.2f} | {r['cost_ms'] / spread['cost_ms']:.2f} | "
                  f"{wrapper['cost_ms'] / r['cost_ms']:.2f}× |", flush=True)


if __name__ == "__main__":
    main()
