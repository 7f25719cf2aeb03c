"""MAPPO / IPPO over epizoo's macro-actions, on torchrl (one file, CleanRL style).

    python train/mappo.py --preset laptop               # the laptop recipe (2 CPU cores)
    python train/mappo.py --preset smoke --algo ippo    # a few hundred frames
    python train/mappo.py --resume runs/laptop/ckpt_000010.pt

**Env.** ``epizoo.vector.GossipTorchEnv``: ``--num-envs`` E macro-action
``GossipEnv`` s per collector worker in one native torchrl ``EnvBase``
(``batch_size=[E]``), in the very layout of torchrl's ``PettingZooWrapper``
(``use_mask=True``, ``return_state=True``; tested value for value): the bool
``action_mask``, the info dict (``decision``, ``duration``, ...) and ``state()``
at the root, but without the wrapper's per-agent conversions, and one policy
call for all E×N robots. (converge-v0 still goes through the wrapper, E = 1.)
All robots are one group ``"robot"``; one shared actor serves
every robot (parameter sharing) and a robot's capability kind is in its own
observation (``self``: is_ugv, is_uav), so UGVs and UAVs share it too.

**Model.** Actor: an MLP over the flattened observation (every Dict entry but
``action_mask``; :func:`epizoo.policies.learned.flatten_obs`), or with ``--arch conv``
a CNN over the robot's own map beside the other entries
(:mod:`epizoo.policies.actor_nets`), giving logits over the macros, sampled through
``MaskedCategorical`` with the env's ``action_mask``. Critic: MAPPO (default) reads
the true global ``state()`` plus the robot's one-hot index (a centralized critic, used
only in training);
``--algo ippo`` reads the robot's own flattened observation.

**Time-consistent advantages.** A frame is one ``env.step``, which runs until
*some* robot's macro ends and lasts ``duration`` simulated seconds (info).
The discount of a frame is ``gamma ** duration`` (gamma per simulated
second), and advantages are per robot and semi-Markov: between two decisions
of a robot its λ is 1 (the robot's value at frames where it only CONTINUEs
telescopes out), so its decision's advantage is the discounted reward up to
its next decision plus GAE(λ) from there. torchrl's ``GAE`` module takes a
``steps_to_next_obs`` key for the γ^duration part but a scalar λ only; the
per-frame, per-robot λ needs the functional
``torchrl.objectives.value.functional.generalized_advantage_estimate``,
which takes γ and λ as tensors, so advantages are computed here
(:func:`smdp_advantages`) and ``ClipPPOLoss`` uses them as given.

**Masks.** A robot mid-macro (its mask allows only CONTINUE; ``decision``
info 0) made no choice: ``ClipPPOLoss.loss_mask_key`` is the flag
``decision & alive`` so those frames add nothing to the actor, entropy or
critic losses, and advantages are normalized over decision frames only.

**Lockstep** (``--lockstep``). By default a frame lasts until some robot of
*that* env decides, so the E envs of a worker wait for the slowest each frame.
With ``--lockstep`` a frame is one ``dt`` of every env, and an env between two
decisions emits a CONTINUE frame (no robot decides, reward 0, duration 0:
``GossipVectorEnv``'s lockstep). Before GAE, :func:`lockstep_frames` turns a batch
back into the default run's frames (each decision with the outcome of the frame its
step ended at); a step still running at the batch's end is left out, so every env's
last kept frame bootstraps from the decision state its step ended in, as a default
batch's cut does. The advantages and value targets are then the default run's (tested).
``--frames-per-batch`` and ``--total-frames`` count collected frames, CONTINUE ones
included (``update_frames`` in the log counts the frames kept; ``fps`` counts the
collected ones, so it does not compare with a default run's).

**Exact resume.** Iteration ``i`` seeds torch (policy sampling, minibatch
order) and the collector's envs from ``(seed, i)`` and the collector resets
its envs at every iteration (``reset_at_each_iter``, the cut marked
``truncated`` so GAE bootstraps there). Iteration ``i`` is thus a function of
``(seed, i, weights, optimizer)`` alone; the checkpoint holds those (plus the
RNG states, the step counters, the log and ``Args``), so ``--resume``
replays the uninterrupted run bit for bit.

**converge-v0.** ``--env converge-v0`` trains on Ch. 6's no-communication
env instead (``action_mode="goal"``: one goal macro per robot per 1 s
iteration, an all-ones ``action_mask``; default scenario ``rendezvous``,
evaluated against ``aif_higher``, ``aif_first`` and ``nearest_goal``, and
played back by the ``learned_converge`` policy).

**Reward.** The env's team reward (time penalty, coverage, tasks, mission
bonus) times ``reward_scale``.
"""

from __future__ import annotations

import argparse
import csv
import dataclasses
import functools
import math
import os
import sys
import time
import warnings
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

os.environ.setdefault("OMP_NUM_THREADS", "1")
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # run as a script from anywhere
warnings.filterwarnings("ignore", message="PettingZoo in TorchRL is tested")
warnings.filterwarnings("ignore", message=".*C\\+\\+ extension.*|.*_torchrl.*")

import numpy as np  # noqa: E402
import torch  # noqa: E402
from tensordict import TensorDict  # noqa: E402
from tensordict.nn import TensorDictModule, TensorDictSequential  # noqa: E402
from torch import nn  # noqa: E402

from epizoo.config import parse_overrides  # noqa: E402
from epizoo.policies.actor_nets import ARCHS, arch_of, build_actor, build_mlp  # noqa: E402
from epizoo.policies.learned import (  # noqa: E402
    flatten_obs,
    load_checkpoint,
    recorded_train_seeds,
    save_atomic,
    training_record,
)

torch.set_num_threads(1)
GROUP = "robot"
OBS_EXCLUDE = ("action_mask",)
GOSSIP_ID, CONVERGE_ID = "epizoo/gossip-v0", "epizoo/converge-v0"
CONVERGE_ALIASES = (CONVERGE_ID, "converge-v0")
CONVERGE_BASELINES = ("aif_higher", "aif_first", "nearest_goal")


# ---------------------------------------------------------------------------- config
@dataclass
class ScenarioConfig:
    """The env the team trains in (and is evaluated in, on held-out map seeds)."""

    preset: str = "laptop"
    """Scenario preset name (``epizoo.config``; converge-v0: ``epizoo.envs.converge_config``)."""
    env_id: str = "epizoo/gossip-v0"
    """Registered env id to train on (``--env``): gossip-v0 (macro mode) or converge-v0 (goal)."""
    overrides: dict[str, Any] = field(default_factory=dict)
    """Scenario fields to override, e.g. ``{"n_robots": 4}`` (``--override n_robots=4``)."""
    macro_max_time: float = 30.0
    """Seconds after which a running macro ends and its robot decides again."""


@dataclass
class Args:
    """Every knob of a run; ``--preset NAME`` picks a recipe of defaults from ``RECIPES``."""

    scenario: ScenarioConfig = field(default_factory=ScenarioConfig)
    """The training env."""
    algo: str = "mappo"
    """``mappo`` (critic on the global ``state()``) or ``ippo`` (critic on the own observation)."""
    seed: int = 0
    """Master seed: iteration i's envs, sampling and minibatches are seeded from (seed, i)."""
    total_frames: int = 60_000
    """Env steps (frames) to train for; rounded up to whole iterations."""
    frames_per_batch: int = 2_000
    """Frames collected per iteration (over all workers)."""
    epochs: int = 4
    """PPO epochs over each batch."""
    minibatch_size: int = 500
    """Frames per minibatch (each frame holds every robot)."""
    lr: float = 3e-4
    """Adam learning rate (actor and critic)."""
    gamma: float = 0.99
    """Discount per simulated second (a frame of duration d is discounted gamma**d)."""
    lmbda: float = 0.95
    """GAE λ between decisions (λ is 1 inside a running macro)."""
    clip_epsilon: float = 0.2
    """PPO ratio clip."""
    entropy_coeff: float = 0.01
    """Entropy bonus weight (decision frames only)."""
    critic_coeff: float = 0.5
    """Critic loss weight."""
    max_grad_norm: float = 1.0
    """Gradient norm clip."""
    hidden: int = 128
    """Units per hidden layer (actor and critic)."""
    layers: int = 2
    """Hidden layers (actor and critic)."""
    arch: str = "mlp"
    """Actor network (``epizoo.policies.actor_nets``): ``mlp`` over the flat observation,
    ``conv``, a CNN over the map beside the other keys, or either with one output head per
    robot kind (``mlp_kinds``, ``conv_kinds``); the critic is an MLP either way."""
    reward_scale: float = 1.0
    """Multiplies the env's team reward."""
    workers: int = 1
    """Collector processes; > 1 uses ``MultiSyncCollector`` (or that many Ray actors)."""
    num_envs: int = 1
    """Envs per collector worker, batched in one ``GossipTorchEnv`` (gossip-v0 only)."""
    lockstep: bool = False
    """Frames of one dt of every env (CONTINUE between decisions), regrouped before GAE."""
    collector: str = "sync"
    """``sync`` (torchrl ``Collector`` / ``MultiSyncCollector``) or ``ray`` (``RayCollector``)."""
    device: str = "cpu"
    """Device for the update (collection runs the policy on the CPU)."""
    checkpoint_every: int = 5
    """Write ``ckpt_<iteration>.pt`` every this many iterations (0: only the final one)."""
    out_dir: str = "runs/mappo"
    """Checkpoints, ``log.csv``, ``curve.png`` and ``eval.csv`` go here."""
    resume: str = ""
    """Checkpoint to continue from (its ``Args`` are used; CLI flags given override them)."""
    init_actor: str = ""
    """Checkpoint (``train/imitate.py``'s ``bc.pt``, or this script's) whose actor starts."""
    critic_warmup: int = 0
    """First iterations that train only the critic (fitting the returns of the initial actor)."""
    eval_episodes: int = 50
    """Held-out map seeds to evaluate on at the end (0: skip the evaluation)."""
    eval_seed: int = 10_000
    """First held-out map seed (training resets draw seeds from another stream)."""
    baselines: tuple[str, ...] = ("del", "greedy_frontier", "random")
    """Scripted policies evaluated on the same held-out seeds."""
    progress: bool = True
    """Print a progress line per iteration."""


RECIPES: dict[str, dict[str, Any]] = {
    # 2 CPU cores: 2 collector workers of 4 batched envs; 150k frames at ~130 frames/s
    # (~21 min; ~100 frames/s and ~25 min with one wrapped env per worker, same quality:
    # docs/results/laptop_batched). 40k frames already reach 100 % success on held-out seeds.
    "laptop": dict(total_frames=150_000, frames_per_batch=2_000, workers=2, num_envs=4, epochs=4,
                   minibatch_size=500, lr=3e-4, hidden=128, layers=2, out_dir="runs/laptop",
                   checkpoint_every=5),
    # CI smoke: a few hundred frames, no evaluation of the baselines.
    "smoke": dict(total_frames=300, frames_per_batch=100, epochs=2, minibatch_size=50,
                  hidden=32, layers=1, checkpoint_every=1, out_dir="runs/smoke",
                  eval_episodes=1, baselines=()),
}


def parse_args(argv: list[str] | None = None) -> tuple[Args, set[str]]:
    """``Args`` from a recipe and CLI flags; also the set of fields the CLI set."""
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--preset", choices=sorted(RECIPES), help="a named recipe of defaults")
    p.add_argument("--scenario", dest="scenario_preset",
                   help="scenario preset (epizoo.config; default: laptop)")
    p.add_argument("--override", action="append", default=[], metavar="FIELD=VALUE",
                   help="scenario field override (repeatable), VALUE a Python literal")
    p.add_argument("--macro-max-time", type=float,
                   help="seconds after which a running macro ends (default: 30.0)")
    p.add_argument("--env", dest="env_id", choices=sorted({*CONVERGE_ALIASES, GOSSIP_ID}),
                   help="env id to train on (default epizoo/gossip-v0)")
    for f in dataclasses.fields(Args):
        if f.name == "scenario":
            continue
        flag = "--" + f.name.replace("_", "-")
        doc = _field_docs().get(f.name, "")
        default = f.default if f.default is not dataclasses.MISSING else None
        shown = " ".join(default) if isinstance(default, tuple) else default
        doc = f"{doc} (default: {shown!s}; a --preset may set another)".replace("%", "%%")
        if f.type in ("bool",):
            p.add_argument(flag, action=argparse.BooleanOptionalAction, help=doc)
        elif f.name == "baselines":
            p.add_argument(flag, nargs="*", help=doc)
        else:
            typ = {"int": int, "float": float, "str": str}[f.type]
            p.add_argument(flag, type=typ, help=doc)
    ns = p.parse_args(argv)
    values = dict(RECIPES[ns.preset]) if ns.preset else {}
    given = {k for k, v in vars(ns).items() if v not in (None, [])} - {"preset"}
    for f in dataclasses.fields(Args):
        v = getattr(ns, f.name, None)
        if f.name != "scenario" and v is not None:
            values[f.name] = tuple(v) if f.name == "baselines" else v
    args = Args(**values)
    if ns.env_id in CONVERGE_ALIASES:
        args.scenario.env_id = CONVERGE_ID
        args.scenario.preset = "rendezvous"
        if "baselines" not in given:
            args.baselines = CONVERGE_BASELINES
    if ns.scenario_preset:
        args.scenario.preset = ns.scenario_preset
    if ns.macro_max_time is not None:
        args.scenario.macro_max_time = ns.macro_max_time
    args.scenario.overrides.update(parse_overrides(ns.override))
    problems = arg_problems(args)
    if problems:  # every one at once, before anything is built
        p.error("\n  ".join(problems))
    return args, given


# Numeric flags: (low, high, low inclusive); None = unbounded. Checked before anything runs.
ARG_RANGES: dict[str, tuple[float | None, float | None, bool]] = {
    "total_frames": (1, None, True), "frames_per_batch": (1, None, True),
    "epochs": (1, None, True), "minibatch_size": (1, None, True), "workers": (1, None, True),
    "num_envs": (1, None, True),
    "hidden": (1, None, True), "layers": (0, None, True), "eval_episodes": (0, None, True),
    "checkpoint_every": (0, None, True), "critic_warmup": (0, None, True),
    "lr": (0, None, False), "gamma": (0, 1, False),
    "lmbda": (0, 1, True), "clip_epsilon": (0, None, False), "entropy_coeff": (0, None, True),
    "critic_coeff": (0, None, True), "max_grad_norm": (0, None, False),
    "reward_scale": (None, None, True),
}


def arg_problems(args: Args) -> list[str]:
    """Every invalid flag value of ``args``, each naming the flag, the value and what is allowed."""
    out = []
    for name, (lo, hi, inclusive) in ARG_RANGES.items():
        v = getattr(args, name)
        ok = math.isfinite(v) and (lo is None or (v >= lo if inclusive else v > lo)) \
            and (hi is None or v <= hi)
        if not ok:
            low = "" if lo is None else f" {lo} {'<=' if inclusive else '<'}"
            high = "" if hi is None else f" <= {hi}"
            bounds = f" with{low} value{high}" if lo is not None or hi is not None else ""
            out.append(f"--{name.replace('_', '-')} {v!r}; allowed: a finite value{bounds}")
    if args.algo not in ("mappo", "ippo"):
        out.append(f"--algo {args.algo!r}; allowed: mappo, ippo")
    if args.arch not in ARCHS:
        out.append(f"--arch {args.arch!r}; allowed: {', '.join(ARCHS)}")
    if args.collector not in ("sync", "ray"):
        out.append(f"--collector {args.collector!r}; allowed: sync, ray")
    envs = args.workers * args.num_envs
    if envs >= 1 and args.frames_per_batch % envs:
        out.append(f"--frames-per-batch {args.frames_per_batch} is not a multiple of "
                   f"--workers {args.workers} x --num-envs {args.num_envs}; allowed: a multiple")
    if args.lockstep and args.scenario.env_id == CONVERGE_ID:
        out.append(f"--lockstep with --env {CONVERGE_ID}; allowed: gossip-v0 only")
    if args.num_envs != 1 and args.scenario.env_id == CONVERGE_ID:
        out.append(f"--num-envs {args.num_envs} with --env {CONVERGE_ID}; allowed: 1 "
                   "(converge-v0 has no batched env yet)")
    if args.init_actor and not Path(args.init_actor).is_file():
        out.append(f"--init-actor {args.init_actor!r}: no such file; allowed: a checkpoint of "
                   "train/imitate.py or train/mappo.py")
    if not args.scenario.macro_max_time > 0:
        out.append(f"--macro-max-time {args.scenario.macro_max_time!r}; allowed: seconds > 0")
    from epizoo.policies import names

    unknown = [b for b in args.baselines if b not in names() or b in ("learned", "sb3")]
    if unknown:
        allowed = [n for n in names() if n not in ("learned", "sb3")]
        out.append(f"--baselines {unknown}: unknown; allowed: {allowed}")
    try:
        device = torch.device(args.device)
    except RuntimeError as e:
        out.append(f"--device {args.device!r}: {e}; allowed: cpu, cuda[:i] (with CUDA)")
    else:
        if device.type == "cuda" and not torch.cuda.is_available():
            out.append(f"--device {args.device!r}, but CUDA is not available here; "
                       "allowed: cpu")
    from epizoo.registration import env_api

    try:  # the presets of the env it trains on (gossip-v0 or converge-v0)
        env_api(args.scenario.env_id).make_scenario(args.scenario.preset,
                                                    **args.scenario.overrides)
    except (TypeError, ValueError) as e:
        out.append(f"--scenario {args.scenario.preset!r} with --override "
                   f"{args.scenario.overrides}: {e}")
    return out


@functools.cache
def _field_docs(cls: type | None = None) -> dict[str, str]:
    """Field docstrings (the string literal under each field) of dataclass ``cls``
    (default ``Args``) for ``--help``; ``train/imitate.py`` reads its own through this."""
    import inspect

    src = iter(inspect.getsource(Args if cls is None else cls).splitlines())
    docs, last = {}, None
    for line in src:
        s = line.strip()
        if ":" in s and not s.startswith(('"', "#")) and "=" in s:
            last = s.split(":")[0]
        elif s.startswith('"""') and last:
            parts = [s]
            while not (parts[-1].endswith('"""') and len("".join(parts)) > 3):
                parts.append(next(src).strip())  # a docstring over several lines: all of it
            docs[last] = " ".join(parts).strip('"').strip()
            last = None
    return docs


# ---------------------------------------------------------------------------- env
def make_env(preset: str, overrides: dict[str, Any], macro_max_time: float,
             env_id: str = GOSSIP_ID, num_envs: int = 1, lockstep: bool = False):
    """The torchrl env of one collector worker: ``num_envs`` macro-action GossipEnvs in a
    ``GossipTorchEnv`` (``lockstep``: one ``dt`` per frame), or converge-v0 in ``goal``
    mode through ``PettingZooWrapper`` (top level: picklable for workers)."""
    torch.set_num_threads(1)
    if env_id == CONVERGE_ID:
        from torchrl.envs.libs.pettingzoo import PettingZooWrapper

        from epizoo.envs.converge import ConvergeEnv

        warnings.filterwarnings("ignore", message="PettingZoo in TorchRL is tested")
        pz = ConvergeEnv(preset, action_mode="goal", **overrides)
        return PettingZooWrapper(pz, use_mask=True, return_state=True, categorical_actions=True)
    from epizoo.vector.torchrl_env import GossipTorchEnv

    return GossipTorchEnv(preset, num_envs, action_mode="macro", macro_max_time=macro_max_time,
                          lockstep=lockstep, **overrides)


def env_fn(args: Args):
    s = args.scenario
    return functools.partial(make_env, s.preset, dict(s.overrides), s.macro_max_time, s.env_id,
                             args.num_envs, args.lockstep)


def env_scenario(env):
    """The resolved scenario a training env plays (native batched env or wrapped one)."""
    return env.scenario_spec if hasattr(env, "scenario_spec") else env._env.spec


def episode_cap(spec) -> float:
    """Simulated seconds after which an episode of ``spec`` is truncated."""
    if hasattr(spec, "arena"):  # converge-v0
        return spec.arena.max_iterations * spec.arena.dt
    return spec.world.max_time


# ---------------------------------------------------------------------------- model
class FlattenObs(nn.Module):
    """The Dict observation entries (``[..., n_agents, *shape]``) -> ``[..., n_agents, D]``."""

    def __init__(self, keys: list[str], shapes: dict[str, tuple[int, ...]]) -> None:
        super().__init__()
        self.keys, self.shapes = keys, shapes

    def forward(self, *xs: torch.Tensor) -> torch.Tensor:
        return flatten_obs(dict(zip(self.keys, xs, strict=True)), self.keys, self.shapes)


class StateCritic(nn.Module):
    """MAPPO critic: MLP over ``[state, one-hot(agent)]`` -> one value per agent."""

    def __init__(self, state_dim: int, n_agents: int, hidden: int, layers: int) -> None:
        super().__init__()
        self.n_agents = n_agents
        self.mlp = build_mlp(state_dim + n_agents, 1, hidden, layers)

    def forward(self, state: torch.Tensor) -> torch.Tensor:
        eye = torch.eye(self.n_agents, dtype=state.dtype, device=state.device)
        s = state.unsqueeze(-2).expand(*state.shape[:-1], self.n_agents, state.shape[-1])
        return self.mlp(torch.cat([s, eye.expand(*state.shape[:-1], -1, -1)], dim=-1))


def policy_meta(env, args: Args) -> dict[str, Any]:
    """What ``LearnedPolicy`` needs to rebuild the actor and check its env (in every checkpoint).

    ``scenario`` (the resolved ``Scenario.to_dict()``), ``obs_shapes`` and
    ``n_actions`` are compared when the checkpoint is loaded and first acts.
    """
    obs_spec = env.observation_spec[GROUP, "observation"]
    keys = sorted(k for k in obs_spec.keys() if k not in OBS_EXCLUDE)
    n_agents = len(env.group_map[GROUP])
    lead = len(env.batch_size) + 1  # drop the env and agent dims
    shapes = {k: tuple(obs_spec[k].shape[lead:]) for k in keys}
    n_actions = int(env.full_action_spec[GROUP, "action"].space.n)
    record = training_record(env_scenario(env), shapes, n_actions)
    return {"obs_keys": keys, "obs_shapes": shapes,
            "obs_dim": int(sum(math.prod(s) for s in shapes.values())),
            "n_actions": n_actions, "scenario": record["scenario"],
            "n_agents": n_agents, "hidden": args.hidden, "layers": args.layers,
            "arch": args.arch, "state_dim": int(env.observation_spec["state"].shape[-1])}


def build_models(meta: dict[str, Any], args: Args, action_spec):
    """(actor: ProbabilisticActor with MaskedCategorical, critic, raw actor MLP)."""
    from torchrl.modules import MaskedCategorical, ProbabilisticActor

    keys = meta["obs_keys"]
    flatten = TensorDictModule(FlattenObs(keys, meta["obs_shapes"]),
                               in_keys=[(GROUP, "observation", k) for k in keys],
                               out_keys=[(GROUP, "flat_obs")])
    actor_mlp = build_actor(meta)
    logits = TensorDictModule(actor_mlp, in_keys=[(GROUP, "flat_obs")],
                              out_keys=[(GROUP, "logits")])
    actor = ProbabilisticActor(
        TensorDictSequential(flatten, logits),
        in_keys={"logits": (GROUP, "logits"), "mask": (GROUP, "action_mask")},
        out_keys=[(GROUP, "action")], spec=action_spec, distribution_class=MaskedCategorical,
        return_log_prob=True, log_prob_key=(GROUP, "action_log_prob"))
    if args.algo == "mappo":
        critic = TensorDictModule(StateCritic(meta["state_dim"], meta["n_agents"], args.hidden,
                                              args.layers),
                                  in_keys=["state"], out_keys=[(GROUP, "state_value")])
    else:
        critic = TensorDictSequential(
            flatten, TensorDictModule(build_mlp(meta["obs_dim"], 1, args.hidden, args.layers),
                                      in_keys=[(GROUP, "flat_obs")],
                                      out_keys=[(GROUP, "state_value")]))
    return actor, critic, actor_mlp


# ---------------------------------------------------------------------------- advantages
def lockstep_frames(data: TensorDict) -> TensorDict:
    """The default run's frames of a ``--lockstep`` batch ``[*B, T]``, as one ``[1, F]``
    sequence: for each frame at which some robot of an env decides, its root entries
    (observation, action, masks) with the ``"next"`` entries (reward, duration, the next
    observation, done) of the frame at which that env's step ended (``duration > 0``;
    a CONTINUE frame has 0). The CONTINUE frames go, and so does a step still running at
    the batch's end (its decision frame has no outcome yet); each env's last kept frame
    is marked ``truncated``, so GAE bootstraps there from the decision state its step
    ended in, as a default batch does at its cut, and never chains across envs.
    """
    rows = data.reshape(-1, data.shape[-1])  # [R, T]: one row per env (and worker)
    t = rows.shape[-1]
    deciding = (rows[GROUP, "info", "decision"] > 0).any(-1)  # [R, T]
    ended = (rows["next", GROUP, "info", "duration"] > 0).any(-1)  # [R, T] a step ends
    starts, stops, last = [], [], []
    for r in range(rows.shape[0]):  # indices only: the frames are gathered once below
        begin = torch.nonzero(deciding[r]).flatten()
        ends_at = torch.nonzero(ended[r]).flatten()
        # Each decision's step ends at the first ended frame at or after it (steps of one
        # env do not overlap); a decision after the last end has no outcome in the batch.
        k = torch.searchsorted(ends_at, begin)
        keep = k < len(ends_at)
        if keep.any():
            starts.append(r * t + begin[keep])
            stops.append(r * t + ends_at[k[keep]])
            last.append(len(stops[-1]))
    if not starts:
        raise ValueError(f"a --lockstep batch of {t} frames per env ended no "
                         "macro step: raise --frames-per-batch")
    flat = rows.reshape(-1)
    out = flat[torch.cat(starts)]  # (indexing with a tensor gathers: a new TensorDict)
    out["next"] = flat[torch.cat(stops)]["next"]
    cut = torch.zeros(out.shape[0], dtype=torch.bool)
    cut[torch.tensor(last).cumsum(0) - 1] = True  # each env's last kept frame
    nxt = out["next"]
    for prefix in ((), (GROUP,)):
        for key in ("truncated", "done"):
            flag = nxt[(*prefix, key)]
            flag |= cut.reshape(-1, *([1] * (flag.ndim - 1)))
    return out.unsqueeze(0)


def smdp_advantages(data: TensorDict, critic, args: Args) -> None:
    """Per-robot semi-Markov GAE with γ**duration; writes advantage, value_target, decides.

    ``data`` is ``[*B, T]`` (B: workers). Frame t's discount is
    ``gamma ** duration_t``; λ_t (between t and t+1) is ``lmbda`` if the robot
    decides at t+1 and 1 if it only CONTINUEs there.
    """
    from torchrl.objectives.value.functional import generalized_advantage_estimate

    with torch.no_grad():
        critic(data)
        critic(data["next"])
    nxt = data["next"]
    value = data[GROUP, "state_value"]  # [*B, T, N, 1]
    next_value = nxt[GROUP, "state_value"]
    n = value.shape[-2]

    def per_agent(x: torch.Tensor) -> torch.Tensor:  # root [*B, T, 1] -> [*B, T, N, 1]
        return x.unsqueeze(-2).expand(*x.shape[:-1], n, 1)

    done = per_agent(nxt["done"] | nxt["truncated"])
    terminated = per_agent(nxt["terminated"])
    reward = nxt[GROUP, "reward"] * args.reward_scale
    gamma = args.gamma ** nxt[GROUP, "info", "duration"].unsqueeze(-1)
    next_decides = nxt[GROUP, "info", "decision"].unsqueeze(-1) > 0
    lmbda = torch.where(next_decides, torch.full_like(gamma, args.lmbda), torch.ones_like(gamma))

    def t_last(x: torch.Tensor) -> torch.Tensor:  # [*B, T, N, 1] <-> [*B, N, T, 1]
        return x.transpose(-3, -2)

    adv, target = generalized_advantage_estimate(
        t_last(gamma), t_last(lmbda), t_last(value), t_last(next_value), t_last(reward),
        t_last(done), t_last(terminated))
    adv, target = t_last(adv), t_last(target)
    decides = (data[GROUP, "info", "decision"] > 0) & data[GROUP, "mask"]  # [*B, T, N]
    d = decides.unsqueeze(-1)
    mean = adv[d].mean()
    std = adv[d].std() if d.sum() > 1 else torch.ones(())
    data[GROUP, "advantage"] = torch.where(d, (adv - mean) / (std + 1e-8), torch.zeros_like(adv))
    data[GROUP, "value_target"] = target
    data[GROUP, "decides"] = decides


def episode_stats(data: TensorDict, max_time: float, reward_scale: float) -> dict[str, float]:
    """Return, mission time and success of the episodes that *ended* in this batch.

    These are the training (sampled) policy's episodes; one cut by the end of
    the batch is not counted, so with short batches long failures are missed:
    compare with the greedy evaluation (:func:`evaluate`), not as its equal.
    """
    nxt = data["next"]
    reward = nxt[GROUP, "reward"][..., 0, 0].reshape(-1, nxt.shape[-1])  # [B, T]
    done = nxt["done"][..., 0].reshape(reward.shape)
    info = nxt[GROUP, "info"]
    mtime = info["mission_time"][..., 0].reshape(reward.shape)
    success = info["success"][..., 0].reshape(reward.shape)
    ended = done & ((success > 0) | (mtime >= max_time - 1e-6))
    returns, times, wins = [], [], []
    for b in range(reward.shape[0]):
        acc = 0.0
        for t in range(reward.shape[1]):
            acc += float(reward[b, t])
            if done[b, t]:
                if ended[b, t]:
                    returns.append(acc * reward_scale)
                    times.append(float(mtime[b, t]))
                    wins.append(float(success[b, t]))
                acc = 0.0
    if not returns:
        return {"episodes": 0, "return": math.nan, "mission_time": math.nan, "success": math.nan}
    return {"episodes": len(returns), "return": float(np.mean(returns)),
            "mission_time": float(np.median(times)), "success": float(np.mean(wins))}


# ---------------------------------------------------------------------------- collector
def make_collector(args: Args, actor):
    """torchrl ``Collector`` (1 worker), ``MultiSyncCollector`` (K) or ``RayCollector``."""
    from torchrl.collectors import Collector, MultiSyncCollector

    common = dict(frames_per_batch=args.frames_per_batch, total_frames=-1,
                  reset_at_each_iter=True, set_truncated=True,
                  auto_register_policy_transforms=False)
    if args.collector == "ray":
        from torchrl.collectors.distributed import RayCollector  # imports ray lazily

        # RayCollector overwrites collector_kwargs' reset_at_each_iter with its own
        # argument (default False); without the reset, set_seed() re-seeds (resets) the
        # remote env but the collector keeps the stale action_mask -> invalid macros.
        # RayCollector has no endless mode: total_frames=-1 would stop its iterator at
        # once (it loops while collected < total_frames).
        return RayCollector([env_fn(args)] * args.workers, actor, sync=True,
                            reset_at_each_iter=True,
                            collector_kwargs=dict(set_truncated=True,
                                                  auto_register_policy_transforms=False),
                            frames_per_batch=args.frames_per_batch, total_frames=2**62,
                            ray_init_config={"num_cpus": args.workers,
                                             "include_dashboard": False})
    if args.workers == 1:
        return Collector(env_fn(args)(), actor, **common)
    return MultiSyncCollector([env_fn(args)] * args.workers, actor, cat_results="stack",
                              **common)


def repair_done(data: TensorDict) -> TensorDict:
    """Set every ``("next", ..., "done")`` to ``terminated | truncated``, as the env defines it.

    With several collector workers (``MultiSyncCollector``), torchrl 0.15's
    ``set_truncated`` rebinds the worker's ``done`` leaf to a new tensor
    (``done | truncated``) instead of writing into the shared buffer, so from the
    third batch on the main process reads a stale ``done`` (the one of an earlier
    batch) while ``terminated`` and ``truncated`` are right. GAE then cut
    trajectories at the wrong frames and ``episode_stats`` missed most episodes
    (``tests/train/test_collector_done.py``). ``terminated | truncated`` is exact:
    the env's done is that, and ``set_truncated`` marks the batch's last frame
    ``truncated`` itself.
    """
    nxt = data["next"]
    for prefix in ((), (GROUP,)):
        nxt[(*prefix, "done")] = nxt[(*prefix, "terminated")] | nxt[(*prefix, "truncated")]
    return data


def iteration_seed(seed: int, iteration: int) -> int:
    return int(np.random.SeedSequence([seed, iteration]).generate_state(1)[0])


# ---------------------------------------------------------------------------- logging
LOG_FIELDS = ["iteration", "frames", "update_frames", "episodes", "return", "mission_time",
              "success", "entropy", "loss_objective", "loss_critic", "loss_entropy", "loss",
              "decision_frac", "fps", "collect_s", "update_s"]


class Logger:
    """CSV (always) and TensorBoard (if ``tensorboard`` is importable) scalars."""

    def __init__(self, out: Path, rows: list[dict[str, Any]]) -> None:
        self.path = out / "log.csv"
        self.rows = list(rows)
        with self.path.open("w", newline="") as f:
            w = csv.DictWriter(f, LOG_FIELDS)
            w.writeheader()
            w.writerows(self.rows)
        try:
            from torch.utils.tensorboard import SummaryWriter

            self.tb = SummaryWriter(str(out / "tb"))
        except ImportError:
            self.tb = None

    def log(self, row: dict[str, Any]) -> None:
        self.rows.append(row)
        with self.path.open("a", newline="") as f:
            csv.DictWriter(f, LOG_FIELDS).writerow({k: repr(v) if isinstance(v, float) else v
                                                    for k, v in row.items()})
        if self.tb is not None:
            for k, v in row.items():
                if k not in ("iteration", "frames"):
                    self.tb.add_scalar(k, v, row["frames"])

    def close(self) -> None:
        if self.tb is not None:
            self.tb.close()


def plot_curve(rows: list[dict[str, Any]], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    frames = [r["frames"] for r in rows]
    fig, axes = plt.subplots(1, 3, figsize=(12, 3.2))
    for ax, key, label in zip(axes, ("return", "mission_time", "success"),
                              ("episode return", "median mission time (s)", "success rate"),
                              strict=True):
        ax.plot(frames, [r[key] for r in rows])
        ax.set_xlabel("frames")
        ax.set_title(label)
        ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


# ---------------------------------------------------------------------------- checkpoint
def save_checkpoint(path: Path, *, args: Args, meta, actor_mlp, loss_module, optim,
                    iteration: int, frames: int, rows) -> None:
    """Write a checkpoint atomically (a temporary file renamed: a kill never truncates one)."""
    state = {"args": asdict(args), "policy": meta, "actor": actor_mlp.state_dict(),
             "loss_module": loss_module.state_dict(), "optimizer": optim.state_dict(),
             "iteration": iteration, "frames": frames, "log": rows,
             # Iteration i re-seeds everything from (seed, i); these are kept for the record.
             "torch_rng": torch.get_rng_state()}
    save_atomic(path, lambda f: torch.save(state, f))


def warm_start(actor_mlp: nn.Module, meta: dict[str, Any], path: str) -> dict[str, Any]:
    """Load the actor of checkpoint ``path`` into ``actor_mlp``; return what to record of it.

    Refuses (``ValueError`` naming both) a checkpoint whose actor was built for other
    observations, macros, network sizes or another scenario.
    """
    from epizoo.policies.learned import scenario_differences, trained_padded

    ckpt = load_checkpoint(path)
    theirs = ckpt["policy"]
    padded = trained_padded(theirs.get("scenario", {}))
    keys = ("obs_keys", "obs_shapes", "n_actions", *(() if padded else ("n_agents",)),
            "hidden", "layers")  # a padded (max_robots) actor fits every team size
    diff = [f"{k}: {theirs.get(k)!r} (checkpoint) vs {meta[k]!r} (this run)"
            for k in keys if _plain(theirs.get(k)) != _plain(meta[k])]
    if arch_of(theirs) != arch_of(meta):
        diff.append(f"arch: {arch_of(theirs)!r} (checkpoint) vs {arch_of(meta)!r} (this run)")
    if "scenario" in theirs:
        diff += [f"scenario {d}" for d in scenario_differences(theirs["scenario"],
                                                              meta["scenario"])]
    if diff:
        raise ValueError(f"--init-actor {path!r} does not fit this run: " + "; ".join(diff))
    actor_mlp.load_state_dict(ckpt["actor"])
    return {"from": str(path), **({"imitation": ckpt["imitation"]} if "imitation" in ckpt
                                  else {})}


def _plain(x):
    """Tuples and lists alike (a checkpoint stores shapes as one or the other)."""
    if isinstance(x, dict):
        return {k: _plain(v) for k, v in x.items()}
    return [_plain(v) for v in x] if isinstance(x, (list, tuple)) else x


def args_from_checkpoint(path: str, argv: list[str] | None) -> Args:
    """The checkpoint's ``Args``, with the CLI flags that were given on top."""
    ckpt = load_checkpoint(path)
    saved = dict(ckpt["args"])
    scen = ScenarioConfig(**saved.pop("scenario"))
    saved["baselines"] = tuple(saved["baselines"])
    args = Args(scenario=scen, **saved)
    cli, given = parse_args(argv)
    for name in given:
        if name in {f.name for f in dataclasses.fields(Args)}:
            setattr(args, name, getattr(cli, name))
    if {"scenario_preset", "override", "macro_max_time", "env_id"} & given:
        args.scenario = cli.scenario
    return args


# ---------------------------------------------------------------------------- evaluation
def seeds_overlap(a: range, b: range) -> bool:
    """Whether two seed ranges share a seed."""
    return max(a.start, b.start) < min(a.stop, b.stop)


def evaluate(args: Args, checkpoint: Path, out: Path) -> list[dict[str, Any]]:
    """Learned policy vs scripted baselines on held-out map seeds (``run_episode``).

    ``learned`` plays greedily (the argmax macro), while training samples from
    the masked distribution; the two can differ a lot early on: after the smoke
    recipe (300 frames) the sampled policy finished every episode it ended
    (log "success 1.00") while the greedy one chose MEET at every decision and
    timed out (0 %). Both numbers were right; the log now says "sampled".
    """
    import epizoo.policies.learned  # noqa: F401  (registers "learned")
    from epizoo.policies import make_env as make_policy_env
    from epizoo.policies import make_team, run_episode

    s = args.scenario
    seeds = range(args.eval_seed, args.eval_seed + args.eval_episodes)
    used = recorded_train_seeds(load_checkpoint(checkpoint))
    if used is not None and seeds_overlap(used, seeds):
        raise ValueError(f"checkpoint {str(checkpoint)!r} was trained on map seeds "
                         f"{used.start}..{used.stop - 1}, which overlap the held-out seeds "
                         f"{seeds.start}..{seeds.stop - 1}; allowed: disjoint (--eval-seed)")
    rows = []
    learned = "learned_converge" if s.env_id == CONVERGE_ID else "learned"
    env_args = {} if s.env_id == CONVERGE_ID else {"macro_max_time": s.macro_max_time}
    for name in (learned, *args.baselines):
        env = make_policy_env(name, s.preset, **env_args, **s.overrides)
        params = {"checkpoint": str(checkpoint)} if name == learned else {}
        team = make_team(name, env, **params)
        ms = [run_episode(env, team, seed=sd) for sd in seeds]
        rows.append({"policy": name, "episodes": len(ms),
                     "success_rate": float(np.mean([m["success"] for m in ms])),
                     "median_mission_time": float(np.median([m["mission_time"] for m in ms]))})
    with (out / "eval.csv").open("w", newline="") as f:
        w = csv.DictWriter(f, list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    print(f"\nheld-out map seeds {seeds.start}..{seeds.stop - 1} (learned: the greedy, argmax "
          "policy; the training log's success is the sampled policy's):")
    print("| policy | success | median mission time (s) |\n|---|---|---|")
    for r in rows:
        print(f"| {r['policy']} | {r['success_rate']:.0%} | {r['median_mission_time']:.1f} |")
    return rows


# ---------------------------------------------------------------------------- training
def progress_line(iteration: int, n_iters: int, frames: int, rate: float, eta: float,
                  stats: dict[str, float], entropy: float, loss: float) -> str:
    """One iteration's progress; return, time and success are the *sampled* policy's
    episodes that ended in the batch (``episode_stats``), not the greedy evaluation's."""
    return (f"[{iteration:>4}/{n_iters}] frames {frames:>7} | {rate:6.0f} frames/s | "
            f"ETA {eta / 60:5.1f} min | return {stats['return']:+.3f} | "
            f"time {stats['mission_time']:6.1f} s | "
            f"sampled success {stats['success']:.2f} ({stats['episodes']} ended) | "
            f"entropy {entropy:.3f} | loss {loss:+.4f}")


def ppo_update(loss, optim, flat: TensorDict, args: Args, critic_only: bool = False
               ) -> dict[str, float]:
    """``args.epochs`` passes of shuffled minibatches; mean losses over the minibatches.

    ``critic_only`` (the ``--critic-warmup`` iterations) steps on the critic loss alone,
    so a warm-started actor keeps collecting while the critic learns its returns."""
    sums = {k: 0.0 for k in ("loss_objective", "loss_critic", "loss_entropy", "loss")}
    n_mb = 0
    for _ in range(args.epochs):
        perm = torch.randperm(flat.shape[0], device=flat.device)
        for idx in perm.split(args.minibatch_size):
            out_td = loss(flat[idx])
            total = out_td["loss_critic"] if critic_only else (
                out_td["loss_objective"] + out_td["loss_critic"] + out_td["loss_entropy"])
            optim.zero_grad()
            total.backward()
            nn.utils.clip_grad_norm_(loss.parameters(), args.max_grad_norm)
            optim.step()
            for k in ("loss_objective", "loss_critic", "loss_entropy"):
                sums[k] += out_td[k].item()
            sums["loss"] += total.item()
            n_mb += 1
    return {k: v / n_mb for k, v in sums.items()}


def make_loss(actor, critic, args: Args, group: str = GROUP):
    """``ClipPPOLoss`` over the group's keys; frames where ``decides`` is False add nothing."""
    from torchrl.objectives import ClipPPOLoss

    loss = ClipPPOLoss(actor, critic, clip_epsilon=args.clip_epsilon,
                       entropy_coeff=args.entropy_coeff, critic_coeff=args.critic_coeff,
                       loss_critic_type="l2", normalize_advantage=False)
    loss.set_keys(action=(group, "action"), sample_log_prob=(group, "action_log_prob"),
                  value=(group, "state_value"), advantage=(group, "advantage"),
                  value_target=(group, "value_target"), reward=(group, "reward"),
                  done=(group, "done"), terminated=(group, "terminated"))
    loss.loss_mask_key = (group, "decides")  # mid-macro frames and dead robots: no loss
    return loss


def train(args: Args) -> Path:
    torch.set_num_threads(1)
    out = Path(args.out_dir)
    out.mkdir(parents=True, exist_ok=True)
    device = torch.device(args.device)
    torch.manual_seed(args.seed)  # the initial weights
    probe = env_fn(args)()
    meta = policy_meta(probe, args)
    actor, critic, actor_mlp = build_models(meta, args, probe.full_action_spec[GROUP, "action"])
    max_time = episode_cap(env_scenario(probe))
    probe.close()
    if args.init_actor and not args.resume:  # a resumed run's weights are its checkpoint's
        try:
            meta["warm_start"] = warm_start(actor_mlp, meta, args.init_actor)
        except ValueError as e:
            sys.exit(f"mappo.py: {e}")

    loss = make_loss(actor, critic, args)
    optim = torch.optim.Adam(loss.parameters(), lr=args.lr)

    start_iter, frames, rows = 0, 0, []
    if args.resume:
        ckpt = load_checkpoint(args.resume)
        loss.load_state_dict(ckpt["loss_module"])
        optim.load_state_dict(ckpt["optimizer"])
        start_iter, frames, rows = ckpt["iteration"], ckpt["frames"], ckpt["log"]
        torch.set_rng_state(ckpt["torch_rng"])
    n_iters = math.ceil(args.total_frames / args.frames_per_batch)
    logger = Logger(out, rows)

    collector = make_collector(args, actor)
    collector.update_policy_weights_()
    batches = iter(collector)
    loss.to(device)
    t_start, frames_start = time.perf_counter(), frames
    print(f"training {args.algo} on {args.scenario.preset} ({meta['n_agents']} robots, "
          f"{meta['n_actions']} macros, obs {meta['obs_dim']}, state {meta['state_dim']}): "
          f"iterations {start_iter + 1}..{n_iters}, {args.workers} worker(s), "
          f"collector {args.collector}, device {device}", flush=True)
    iteration = start_iter
    for iteration in range(start_iter + 1, n_iters + 1):
        it_seed = iteration_seed(args.seed, iteration)
        torch.manual_seed(it_seed)
        collector.set_seed(it_seed)
        t0 = time.perf_counter()
        data = next(batches)
        t1 = time.perf_counter()
        if data.ndim == 1:
            data = data.unsqueeze(0)
        repair_done(data)
        stats = episode_stats(data, max_time, args.reward_scale)
        collected = data.numel()
        if args.lockstep:  # the default run's frames: CONTINUE frames and the cut step go
            data = lockstep_frames(data)
        smdp_advantages(data, critic, args)
        flat = data.reshape(-1).to(device)
        torch.manual_seed(it_seed + 1)
        sums = ppo_update(loss, optim, flat, args, critic_only=iteration <= args.critic_warmup)
        collector.update_policy_weights_()
        with torch.no_grad():
            dec = flat[GROUP, "decides"]
            dist = actor.get_dist(flat[dec.any(-1)])
            ent = dist.entropy()
            d = flat[dec.any(-1)][GROUP, "decides"]
            entropy = float(ent[d].mean()) if d.any() else math.nan
        t2 = time.perf_counter()
        batch_frames = collected
        frames += batch_frames
        row = {"iteration": iteration, "frames": frames, **stats, "entropy": entropy,
               **sums, "update_frames": int(flat.shape[0]),
               "decision_frac": float(flat[GROUP, "decides"].float().mean()),
               "fps": batch_frames / (t2 - t0), "collect_s": t1 - t0, "update_s": t2 - t1}
        logger.log(row)
        if args.progress:
            rate = (frames - frames_start) / (time.perf_counter() - t_start)
            eta = (n_iters * args.frames_per_batch - frames) / max(rate, 1e-9)
            print(progress_line(iteration, n_iters, frames, rate, eta, stats, entropy,
                                row["loss"]), flush=True)
        if args.checkpoint_every and iteration % args.checkpoint_every == 0:
            save_checkpoint(out / f"ckpt_{iteration:06d}.pt", args=args, meta=meta,
                            actor_mlp=actor_mlp, loss_module=loss, optim=optim,
                            iteration=iteration, frames=frames, rows=logger.rows)
    collector.shutdown()
    logger.close()
    final = out / "final.pt"
    save_checkpoint(final, args=args, meta=meta, actor_mlp=actor_mlp, loss_module=loss,
                    optim=optim, iteration=iteration, frames=frames, rows=logger.rows)
    if logger.rows:
        plot_curve(logger.rows, out / "curve.png")
    print(f"wrote {final}, {logger.path}, {out / 'curve.png'}", flush=True)
    return final


def main(argv: list[str] | None = None) -> None:
    argv = sys.argv[1:] if argv is None else argv
    args, _ = parse_args(argv)
    if args.resume:
        resume = args.resume
        try:
            args = args_from_checkpoint(resume, argv)
        except ValueError as e:
            sys.exit(f"mappo.py: --resume: {e}")
        args.resume = resume
    final = train(args)
    if args.eval_episodes > 0:
        evaluate(args, final, Path(args.out_dir))


if __name__ == "__main__":
    main()
