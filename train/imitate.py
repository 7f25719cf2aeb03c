"""Behaviour cloning (and DAgger) of a scripted macro planner into the MAPPO actor.

    python train/imitate.py --scenario laptop --teacher del --out-dir runs/bc_laptop
    python train/imitate.py --scenario laptop --dagger-rounds 2 --out-dir runs/dagger_laptop
    python train/mappo.py --preset laptop --init-actor runs/bc_laptop/bc.pt --critic-warmup 3

**Data.** The teacher (a scripted macro policy, default ``del``) plays
``--episodes`` episodes on training map seeds ``--seed-start`` … (never the
held-out evaluation seeds: an overlap is refused). At each of its robots'
decisions with more than one valid macro, one sample is kept: the robot's
*observation only* (flattened as the actor reads it), its ``action_mask`` and the
teacher's macro. The teacher may read its ``AgentView``; the student never does.

**Team sizes** (``--team-sizes 3 5 8`` with ``--override max_robots=8``): the
episodes of a round cycle through the sizes, all on the padded layout of
``max_robots`` (``epizoo.config.RobotSpec.max_robots``), so one actor learns every
size; ``eval.csv`` then has one block of rows per size. ``--workers W`` records a
round in W spawned processes (contiguous seed chunks, pooled in seed order: the data
does not depend on W; it needs this file run as a script).

**DAgger** (``--dagger-rounds R``). After round 0, each further round plays
``--dagger-episodes`` (default ``--episodes``) new episodes (new seeds) in which
the *student* (the current actor, greedy over the mask) drives with probability
``1 - beta`` per decision (``--dagger-beta``), while the teacher, run beside it on
the same observations and views, labels every decision. The data of all rounds is
pooled and the actor trained on for ``--epochs`` more epochs.

**Lookahead** (``--lookahead-from R``). From round R on, the labels come from the
teacher improved by one step of policy rollout (``train/lookahead.py``): each deciding
robot's candidate macros are scored by finishing the episode, in a copy of the true env,
with the teacher for everyone; the least mission time wins. That teacher is privileged
(the copies hold the true state); the student is not: it still reads its own
observation only.

**Model and loss.** The actor of ``train/mappo.py`` (``build_actor``: ``--arch``
``mlp`` or ``conv``, ``--hidden``, ``--layers``), cross-entropy of the masked logits
against the teacher's macro, by Adam (AdamW with ``--weight-decay``).
``--keep-best`` ends each round on the weights of its epoch of least validation loss
(early stopping; ``log.csv`` marks that epoch ``kept``), so the next round's student
and the checkpoint are that actor.
Every tenth round-0 episode (every eleventh when the number of team sizes shares a
factor with 10, so that every size is held out) is kept for a validation loss and
accuracy per epoch.

**Output** (``--out-dir``): ``data_round<r>.npz`` (written when a round is
recorded), ``bc.pt`` (after every epoch: a checkpoint in ``train/mappo.py``'s
format, so ``learned`` plays it and ``mappo.py --init-actor`` fine-tunes from it;
its ``imitation`` entry records the teacher and the training seeds), ``log.csv``,
and ``eval.csv`` (the greedy student against the teacher and baselines on held-out
seeds). **Resumable:** rerun the same command and it continues after the last
recorded round and the last finished epoch (the minibatch order of epoch e is
seeded from ``(seed, round, e)``), giving the run an uninterrupted one gives.
"""

from __future__ import annotations

import argparse
import csv
import dataclasses
import importlib.machinery
import importlib.util
import itertools
import math
import os
import sys
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

os.environ.setdefault("OMP_NUM_THREADS", "1")
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # run as a script from anywhere

import numpy as np  # noqa: E402
import torch  # noqa: E402
from torch import nn  # noqa: E402

from epizoo.config import parse_overrides  # noqa: E402
from epizoo.policies import base  # noqa: E402
from epizoo.policies.actor_nets import ARCHS, build_actor  # noqa: E402
from epizoo.policies.learned import load_checkpoint, save_atomic  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))  # train/lookahead.py beside this
import lookahead  # noqa: E402

torch.set_num_threads(1)


def _load_mappo():
    """``train/mappo.py`` as a module (the env, the policy record and the evaluation)."""
    if "epizoo_train_mappo" in sys.modules:
        return sys.modules["epizoo_train_mappo"]
    path = Path(__file__).resolve().with_name("mappo.py")
    spec = importlib.util.spec_from_file_location("epizoo_train_mappo", path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module
    spec.loader.exec_module(module)
    return module


mappo = _load_mappo()


@dataclass
class ImitateArgs:
    """Every knob of an imitation run."""

    scenario: str = "laptop"
    """Scenario preset of gossip-v0 (macro mode)."""
    overrides: dict[str, Any] = field(default_factory=dict)
    """Scenario field overrides (``--override n_robots=4``)."""
    macro_max_time: float = 30.0
    """Seconds after which a running macro ends (as in ``train/mappo.py``)."""
    teacher: str = "del"
    """Scripted macro policy to imitate (its scenario must be the student's: not ``ideal``)."""
    episodes: int = 1000
    """Teacher episodes recorded in round 0 (and per DAgger round, unless
    ``--dagger-episodes`` is given)."""
    seed_start: int = 100_000
    """First training map seed; each round uses the seeds right after the previous round's."""
    team_sizes: tuple[int, ...] = ()
    """Team sizes to record and evaluate, the episodes of a round cycling through them, for
    one actor of every size: needs ``--override max_robots=M`` with M >= each size (the
    padded layout). Empty: the scenario's own ``n_robots``."""
    workers: int = 1
    """Processes recording a round's episodes (contiguous seed chunks, pooled in seed
    order: the data does not depend on it)."""
    dagger_rounds: int = 0
    """DAgger rounds after round 0 (the student drives, the teacher labels)."""
    dagger_episodes: int = 0
    """Episodes recorded per DAgger round (0: ``--episodes``)."""
    dagger_beta: float = 0.0
    """Probability, per decision, that the teacher rather than the student drives."""
    lookahead_from: int = -1
    """First round labelled by the teacher improved by one step of policy rollout in
    copies of the true env (``train/lookahead.py``: a privileged teacher; the student
    still reads its own observation only); -1: none. About 45x the recording time on
    ``laptop``."""
    epochs: int = 30
    """Training epochs after each round."""
    batch_size: int = 256
    """Samples per minibatch."""
    lr: float = 1e-3
    """Adam learning rate."""
    weight_decay: float = 0.0
    """Decoupled weight decay per step (AdamW); 0: plain Adam."""
    class_weight_power: float = 0.0
    """Weight each training sample's loss by its label's frequency to the power ``-p``
    (label = macro action id, counted over the round's training set; 0: unweighted, 1:
    balanced, 0.5: inverse square root): rare labels (``TASK`` slots beside ``EXPLORE``)
    count more. The validation loss stays the plain mean."""
    keep_best: bool = False
    """End each round with the weights of its epoch of least validation loss (early
    stopping: the next round's student and the checkpoint are that epoch's actor), not the
    last epoch's."""
    hidden: int = 128
    """Units per hidden layer (the actor of ``train/mappo.py``)."""
    layers: int = 2
    """Hidden layers."""
    arch: str = "mlp"
    """Actor network (``epizoo.policies.actor_nets``): ``mlp`` or ``conv`` (a CNN over the
    map beside the other keys), or either with one output head per robot kind
    (``mlp_kinds``, ``conv_kinds``: the robot's own kind picks the head)."""
    seed: int = 0
    """Seed of the initial weights and the minibatch order."""
    out_dir: str = "runs/bc"
    """Data, ``bc.pt``, ``log.csv`` and ``eval.csv`` go here."""
    eval_episodes: int = 50
    """Held-out map seeds to evaluate the greedy student on (0: skip)."""
    eval_seed: int = 10_000
    """First held-out map seed."""
    baselines: tuple[str, ...] = ("del", "greedy_frontier")
    """Scripted policies evaluated on the same held-out seeds."""


def parse_args(argv: list[str] | None = None) -> ImitateArgs:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    docs = mappo._field_docs(ImitateArgs)
    for f in dataclasses.fields(ImitateArgs):
        flag = "--" + f.name.replace("_", "-")
        if f.name == "overrides":
            p.add_argument("--override", action="append", default=[], metavar="FIELD=VALUE",
                           help="scenario field override (repeatable), VALUE a Python literal")
        elif f.name == "baselines":
            p.add_argument(flag, nargs="*", default=list(f.default), help=docs.get(f.name))
        elif f.name == "team_sizes":
            p.add_argument(flag, nargs="*", type=int, default=[], help=docs.get(f.name))
        elif isinstance(f.default, bool):  # before int: a bool is an int
            p.add_argument(flag, action=argparse.BooleanOptionalAction, default=f.default,
                           help=f"{docs.get(f.name, '')} (default: {f.default})")
        else:
            p.add_argument(flag, type=type(f.default), default=f.default,
                           help=f"{docs.get(f.name, '')} (default: {f.default})")
    ns = p.parse_args(argv)
    overrides = parse_overrides(ns.override)
    values = {f.name: getattr(ns, f.name) for f in dataclasses.fields(ImitateArgs)
              if f.name != "overrides"}
    args = ImitateArgs(**{**values, "overrides": overrides,
                          "baselines": tuple(values["baselines"]),
                          "team_sizes": tuple(values["team_sizes"])})
    problems = arg_problems(args)
    if problems:
        p.error("\n  ".join(problems))
    return args


def arg_problems(args: ImitateArgs) -> list[str]:
    """Every invalid value, naming the flag, the value and what is allowed."""
    out = []
    for name, lo in (("episodes", 1), ("epochs", 0), ("batch_size", 1), ("hidden", 1),
                     ("layers", 0), ("dagger_rounds", 0), ("dagger_episodes", 0),
                     ("eval_episodes", 0),
                     ("workers", 1)):
        if getattr(args, name) < lo:
            out.append(f"--{name.replace('_', '-')} {getattr(args, name)!r}; allowed: >= {lo}")
    if args.arch not in ARCHS:
        out.append(f"--arch {args.arch!r}; allowed: {', '.join(ARCHS)}")
    if args.seed_start < 0:
        out.append(f"--seed-start {args.seed_start!r}; allowed: >= 0")
    if not -1 <= args.lookahead_from <= args.dagger_rounds:
        out.append(f"--lookahead-from {args.lookahead_from!r}; allowed: -1 (none) or a round "
                   f"0..{args.dagger_rounds} (--dagger-rounds)")
    if not (0.0 <= args.dagger_beta <= 1.0):
        out.append(f"--dagger-beta {args.dagger_beta!r}; allowed: 0 <= beta <= 1")
    if not (math.isfinite(args.lr) and args.lr > 0):
        out.append(f"--lr {args.lr!r}; allowed: a finite value > 0")
    if not (math.isfinite(args.weight_decay) and args.weight_decay >= 0):
        out.append(f"--weight-decay {args.weight_decay!r}; allowed: a finite value >= 0")
    if not (math.isfinite(args.class_weight_power) and 0 <= args.class_weight_power <= 1):
        out.append(f"--class-weight-power {args.class_weight_power!r}; allowed: 0 <= p <= 1")
    if not args.macro_max_time > 0:
        out.append(f"--macro-max-time {args.macro_max_time!r}; allowed: seconds > 0")
    macro = [n for n in base.names() if base.policy_class(n).action_mode == "macro"
             and not base.policy_class(n).scenario_overrides
             and base.policy_class(n).env_id == "epizoo/gossip-v0"
             and n not in ("learned", "sb3", "sb3_maskable")]
    if args.teacher not in macro:
        out.append(f"--teacher {args.teacher!r}; allowed: {macro} (macro policies that play "
                   "the student's own scenario)")
    unknown = [b for b in args.baselines if b not in base.names() or b in ("learned", "sb3")]
    if unknown:
        out.append(f"--baselines {unknown}: unknown; allowed: "
                   f"{[n for n in base.names() if n not in ('learned', 'sb3')]}")
    out += size_problems(args)
    train_seeds = train_seed_range(args)
    held = range(args.eval_seed, args.eval_seed + args.eval_episodes)
    if args.eval_episodes and mappo.seeds_overlap(train_seeds, held):
        out.append(f"training seeds {train_seeds.start}..{train_seeds.stop - 1} overlap the "
                   f"held-out seeds {held.start}..{held.stop - 1}; allowed: disjoint ranges "
                   "(move --seed-start or --eval-seed)")
    return out


def size_problems(args: ImitateArgs) -> list[str]:
    """``--team-sizes`` against the layout they share (``max_robots``) and the scenario."""
    if not args.team_sizes:
        return []
    from epizoo.config import make_scenario

    given = {k: v for k, v in args.overrides.items() if k != "n_robots"}
    top = given.get("max_robots")
    if top is None and len(set(args.team_sizes)) > 1:
        return [f"--team-sizes {list(args.team_sizes)} need one observation layout; allowed: "
                f"add --override max_robots=M with M >= {max(args.team_sizes)}"]
    out = []
    for n in sorted(set(args.team_sizes)):
        try:
            make_scenario(args.scenario, **{**given, "n_robots": n})
        except (TypeError, ValueError) as e:
            out.append(f"--team-sizes {n}: {e}")
    return out


def sizes(args: ImitateArgs) -> tuple[int, ...]:
    """The team sizes a run records (the scenario's own size if none are given)."""
    if args.team_sizes:
        return args.team_sizes
    from epizoo.config import make_scenario

    return (make_scenario(args.scenario, **args.overrides).robots.n_robots,)


def layout_overrides(args: ImitateArgs) -> dict[str, Any]:
    """The overrides the actor's layout is probed with: the largest team size when sizes
    are given (one layout serves all of them; unpadded, there is only one)."""
    if not args.team_sizes:
        return dict(args.overrides)
    return {**args.overrides, "n_robots": max(args.team_sizes)}


def validation_episodes(args: ImitateArgs) -> set[int]:
    """The round-0 seeds held out for validation: every tenth episode, or every s-th with s
    the first step >= 10 sharing no factor with the number of sizes (so each is held)."""
    step = next(k for k in itertools.count(10) if math.gcd(k, len(sizes(args))) == 1)
    return set(round_seeds(args, 0)[::step])


def train_seed_range(args: ImitateArgs) -> range:
    """Every map seed a run records on, all rounds."""
    return range(args.seed_start, round_seeds(args, args.dagger_rounds).stop)


def round_seeds(args: ImitateArgs, rnd: int) -> range:
    """The map seeds of round ``rnd``: ``--episodes`` for round 0, then ``--dagger-episodes``
    (default ``--episodes``) per DAgger round, consecutive."""
    per = args.dagger_episodes or args.episodes
    start = args.seed_start + (0 if rnd == 0 else args.episodes + (rnd - 1) * per)
    return range(start, start + (args.episodes if rnd == 0 else per))


# ---------------------------------------------------------------------------- data
def mappo_args(args: ImitateArgs, **fields: Any):
    """``train/mappo.py``'s ``Args`` for this run's scenario (plus ``fields``)."""
    scenario = mappo.ScenarioConfig(preset=args.scenario, overrides=layout_overrides(args),
                                    macro_max_time=args.macro_max_time)
    return mappo.Args(scenario=scenario, **fields)


def student_meta(args: ImitateArgs) -> dict[str, Any]:
    """The ``policy`` record ``train/mappo.py`` writes for this scenario and actor size."""
    margs = mappo_args(args, hidden=args.hidden, layers=args.layers, arch=args.arch)
    probe = mappo.env_fn(margs)()
    try:
        meta = mappo.policy_meta(probe, margs)
    finally:
        probe.close()
    if args.team_sizes:  # one padded layout, trained on these sizes (any size <= max fits)
        meta["team_sizes"] = list(args.team_sizes)
    return meta


def flat(obs: dict[str, np.ndarray], keys: list[str]) -> np.ndarray:
    """One robot's observation as the actor reads it (``flatten_obs``'s order), float32."""
    return np.concatenate([np.asarray(obs[k], dtype=np.float32).ravel() for k in keys])


class Labeled(base.Policy):
    """A teacher policy that records its own decisions, and (DAgger) lets a student drive.

    ``act`` always asks the teacher (so its internal state follows the episode);
    when the mask offers a choice, the sample ``(observation, mask, teacher macro)``
    is appended to ``sink``; the action returned is the teacher's, or with
    probability ``1 - beta`` the student's greedy masked argmax.
    """

    action_mode = "macro"

    def __init__(self, agent: str, spec: Any, teacher: base.Policy, keys: list[str],
                 sink: list, student: nn.Module | None = None, beta: float = 1.0) -> None:
        super().__init__(agent, spec)
        self.teacher, self.keys, self.sink = teacher, keys, sink
        self.student, self.beta = student, beta
        self.needs_view = teacher.needs_view

    def reset(self, seed: int | None = None) -> None:
        super().reset(seed)
        self.teacher.reset(seed)

    def act(self, obs: dict[str, np.ndarray], view: Any) -> int:
        label = int(self.teacher.act(obs, view))
        return keep_and_drive(self.sink, self.keys, obs, label, self.student, self.beta,
                              self.rng)


def keep_and_drive(sink: list, keys: list[str], obs: dict[str, np.ndarray], label: int,
                   student: nn.Module | None, beta: float, rng: np.random.Generator) -> int:
    """When the mask offers a choice, append ``(observation, mask, label)`` to ``sink``;
    return the macro to play: ``label``, or (DAgger) with probability ``1 - beta`` the
    student's greedy masked argmax."""
    mask = np.asarray(obs["action_mask"]).astype(bool)
    if mask.sum() <= 1:
        return label
    x = flat(obs, keys)
    sink.append((x, mask, label))
    if student is None or rng.random() < beta:
        return label
    with torch.no_grad():
        logits = student(torch.from_numpy(x)).numpy()
    return int(np.argmax(np.where(mask, logits, -np.inf)))


def record(args: ImitateArgs, meta: dict[str, Any], seeds: range,
           student: nn.Module | None, improved: bool = False) -> dict[str, np.ndarray]:
    """Play ``seeds`` with the teacher (or the student driving, DAgger) and keep its labels.

    With ``--workers W > 1`` the seeds are cut into W contiguous chunks played in
    parallel and pooled in seed order, so the data is the same for any W."""
    state = None if student is None else {k: v.clone() for k, v in student.state_dict().items()}
    k = min(args.workers, len(seeds))
    cuts = [seeds.start + len(seeds) * i // k for i in range(k + 1)]  # exact integers
    chunks = [(args, meta, range(a, b), seeds.start, state, improved)
              for a, b in zip(cuts, cuts[1:], strict=False)]
    if len(chunks) == 1:
        parts = [_record_chunk(*chunks[0])]
    elif _record_chunk.__module__ != "__main__" and importlib.machinery.PathFinder.find_spec(
            _record_chunk.__module__, sys.path) is None:
        raise ValueError(f"--workers {args.workers}: spawned workers re-import this file by its "
                         f"module name {_record_chunk.__module__!r}, which is not importable; "
                         "allowed: run train/imitate.py as a script, or --workers 1")
    else:
        import multiprocessing as mp
        from concurrent.futures import ProcessPoolExecutor

        # An executor, not a Pool: a worker that dies breaks it with an error (a Pool
        # would respawn it forever).
        with ProcessPoolExecutor(len(chunks), mp_context=mp.get_context("spawn")) as pool:
            parts = list(pool.map(_record_chunk, *zip(*chunks, strict=True)))
    return {k: np.concatenate([p[k] for p in parts]) for k in parts[0]}


def _record_chunk(args: ImitateArgs, meta: dict[str, Any], seeds: range, first: int,
                  student_state: dict | None, improved: bool = False
                  ) -> dict[str, np.ndarray]:
    """:func:`record` of one chunk of seeds (``first``: the round's first seed, which fixes
    each episode's team size: ``sizes[(seed - first) % len(sizes)]``)."""
    torch.set_num_threads(1)
    student = None
    if student_state is not None:
        student = build_actor(meta)
        student.load_state_dict(student_state)
        student.eval()
    team_sizes = sizes(args)
    sink: list = []
    ep_of, success, size_of = [], [], []
    teams = {}
    for s in seeds:
        n = team_sizes[(s - first) % len(team_sizes)]
        if n not in teams:
            env = base.make_env(args.teacher, args.scenario, macro_max_time=args.macro_max_time,
                                **{**args.overrides, "n_robots": n})
            teachers = base.make_team(args.teacher, env)
            teams[n] = env, teachers, {
                a: Labeled(a, env.spec, teachers[a], meta["obs_keys"], sink, student,
                           1.0 if student is None else args.dagger_beta)
                for a in env.possible_agents}
        env, teachers, team = teams[n]
        before = len(sink)
        if improved:  # labels from the rollout-improved teacher (train/lookahead.py)
            m = lookahead.play(env, teachers, s, _on_decision(
                sink, meta["obs_keys"], student, args.dagger_beta, np.random.default_rng([s, 1])))
        else:
            m = base.run_episode(env, team, seed=s)
        ep_of += [s] * (len(sink) - before)
        success.append(m["success"])
        size_of.append(n)
    x, mask, y = zip(*sink, strict=True) if sink else ((), (), ())
    return {"obs": np.asarray(x, dtype=np.float32).reshape(len(sink), meta["obs_dim"]),
            "mask": np.asarray(mask, dtype=bool).reshape(len(sink), meta["n_actions"]),
            "action": np.asarray(y, dtype=np.int64), "seed": np.asarray(ep_of, dtype=np.int64),
            "episode_success": np.asarray(success, dtype=bool),
            "episode_robots": np.asarray(size_of, dtype=np.int64)}


def _on_decision(sink: list, keys: list[str], student: nn.Module | None, beta: float,
                 rng: np.random.Generator):
    """``lookahead.play``'s ``on_decision(agent, obs, label)``: :func:`keep_and_drive`."""
    return lambda agent, obs, label: keep_and_drive(sink, keys, obs, label, student, beta, rng)


def save_npz(path: Path, data: dict[str, np.ndarray]) -> None:
    save_atomic(path, lambda f: np.savez_compressed(f, **data))


# ---------------------------------------------------------------------------- training
def masked_ce(net: nn.Module, x: torch.Tensor, mask: torch.Tensor, y: torch.Tensor,
              weight: torch.Tensor | None = None) -> tuple[torch.Tensor, torch.Tensor]:
    """(mean cross-entropy of the masked logits, accuracy of their argmax); ``weight``:
    per label, a weighted mean (``nn.functional.cross_entropy``'s)."""
    logits = net(x).masked_fill(~mask, -1e9)
    loss = nn.functional.cross_entropy(logits, y, weight=weight)
    return loss, (logits.argmax(-1) == y).float().mean()


def class_weights(y: torch.Tensor, n_actions: int, power: float) -> torch.Tensor | None:
    """(n_actions,) label weights ``frequency ** -power``, scaled so that the mean weight
    of the samples ``y`` is 1 (labels absent from ``y`` weigh 0); ``None`` for power 0."""
    if power == 0 or len(y) == 0:
        return None
    counts = torch.bincount(y, minlength=n_actions).double()
    w = torch.zeros_like(counts)
    present = counts > 0
    w[present] = counts[present] ** -power  # counts, not frequencies: the scaling below
    return (w * len(y) / (w * counts).sum()).float()


def epoch_seed(seed: int, rnd: int, epoch: int) -> int:
    return int(np.random.SeedSequence([seed, rnd, epoch]).generate_state(1)[0])


def train_epoch(net, optim, data: dict[str, torch.Tensor], args: ImitateArgs, rnd: int,
                epoch: int, weight: torch.Tensor | None = None) -> float:
    """One pass over ``data`` in minibatches; the mean training loss (``weight``: per
    label, :func:`class_weights`)."""
    g = torch.Generator().manual_seed(epoch_seed(args.seed, rnd, epoch))
    perm = torch.randperm(len(data["y"]), generator=g)
    total, n = 0.0, 0
    for idx in perm.split(args.batch_size):
        loss, _ = masked_ce(net, data["x"][idx], data["mask"][idx], data["y"][idx], weight)
        optim.zero_grad()
        loss.backward()
        optim.step()
        total += loss.item() * len(idx)
        n += len(idx)
    return total / max(n, 1)


def split(rounds: list[dict[str, np.ndarray]], held_seeds: set[int]) -> tuple[dict, dict]:
    """(training, validation) sets of the pooled rounds: the samples of the held-out
    episodes ``held_seeds`` validate, the rest train, each in recording order.

    Each set is filled round by round into one preallocated array per key, so memory
    holds the rounds and the two sets once (no pooled copy beside them: at 300,000
    samples of a padded ``multi_task`` observation each copy is ~3.4 GB).
    """
    held = sorted(held_seeds)
    vals = [np.isin(r["seed"], held) for r in rounds]

    def pick(sels: list[np.ndarray]) -> dict[str, torch.Tensor]:
        n = sum(int(s.sum()) for s in sels)
        out = {}
        for name, key in (("x", "obs"), ("mask", "mask"), ("y", "action")):
            first = rounds[0][key]
            buf = np.empty((n, *first.shape[1:]), dtype=first.dtype)
            at = 0
            for r, sel in zip(rounds, sels, strict=True):
                k = int(sel.sum())
                buf[at:at + k] = r[key][sel]
                at += k
            out[name] = torch.from_numpy(buf)
        return out
    return pick([~v for v in vals]), pick(vals)


def make_optimizer(net: nn.Module, args: ImitateArgs) -> torch.optim.Optimizer:
    """Adam, or AdamW when ``--weight-decay`` is set (so runs without it are unchanged)."""
    if args.weight_decay:
        return torch.optim.AdamW(net.parameters(), lr=args.lr, weight_decay=args.weight_decay)
    return torch.optim.Adam(net.parameters(), lr=args.lr)


def save_bc(path: Path, *, args: ImitateArgs, meta, net, optim, rnd: int, epoch: int,
            rows: list[dict[str, Any]], n_samples: int, best: dict | None = None) -> None:
    """The checkpoint after an epoch; ``best`` (``--keep-best``) is the round's epoch of
    least validation loss so far, its weights kept so that a resumed run restores them."""
    seeds = train_seed_range(args)
    state = {"args": asdict(args), "policy": meta, "actor": net.state_dict(),
             "optimizer": optim.state_dict(), "round": rnd, "epoch": epoch, "log": rows,
             "best": best,
             "imitation": {"teacher": args.teacher, "lookahead_from": args.lookahead_from,
                           "train_seeds": [seeds.start, seeds.stop],
                           "rounds": rnd + 1, "samples": n_samples}}
    save_atomic(path, lambda f: torch.save(state, f))


def same_run(record: dict[str, Any] | None) -> dict[str, Any] | None:
    """The arguments that define a run's results (``workers`` does not); fields added
    since a record was written take their defaults (what that run did)."""
    if record is None:
        return None
    full = {**asdict(ImitateArgs()), **record}
    return {k: v for k, v in full.items() if k != "workers"}


LOG_FIELDS = ["round", "epoch", "samples", "train_loss", "val_loss", "val_accuracy", "seconds",
              "kept"]


def better(best: dict | None, rnd: int, epoch: int, val_loss: float, net: nn.Module
           ) -> dict | None:
    """``best`` updated with this epoch if its validation loss is the round's least yet."""
    current = best if best is not None and best["round"] == rnd else None
    if not math.isfinite(val_loss) or (current and not val_loss < current["val_loss"]):
        return current
    return {"round": rnd, "epoch": epoch, "val_loss": val_loss,
            "actor": {k: v.detach().clone() for k, v in net.state_dict().items()}}


def keep(best: dict, rnd: int, net: nn.Module, rows: list[dict[str, Any]]) -> None:
    """End round ``rnd`` on its best epoch's weights, marking that epoch ``kept`` in the log."""
    net.load_state_dict(best["actor"])
    for row in rows:
        if row["round"] == rnd:
            row["kept"] = row["epoch"] == best["epoch"]


def run(args: ImitateArgs) -> Path:
    out = Path(args.out_dir)
    out.mkdir(parents=True, exist_ok=True)
    meta = student_meta(args)
    torch.manual_seed(args.seed)
    net = build_actor(meta)
    optim = make_optimizer(net, args)
    ckpt_path = out / "bc.pt"
    done_round, done_epoch, rows, best = 0, 0, [], None
    if ckpt_path.exists():  # resume: same args, continue after the last finished epoch
        ck = load_checkpoint(ckpt_path)
        if same_run(ck.get("args")) != same_run(asdict(args)):
            raise SystemExit(f"imitate.py: {ckpt_path} was written by a run with other "
                             f"arguments ({ck.get('args')}); use another --out-dir")
        net.load_state_dict(ck["actor"])
        optim.load_state_dict(ck["optimizer"])
        done_round, done_epoch, rows = ck["round"], ck["epoch"], list(ck["log"])
        best = ck.get("best")
        print(f"resuming after round {done_round}, epoch {done_epoch}", flush=True)
    rounds: list[dict[str, np.ndarray]] = []
    held = validation_episodes(args)
    for rnd in range(args.dagger_rounds + 1):
        path = out / f"data_round{rnd}.npz"
        seeds = round_seeds(args, rnd)
        if path.exists():
            with np.load(path) as z:
                rounds.append({k: z[k] for k in z.files})
        else:
            t = time.perf_counter()
            data = record(args, meta, seeds, None if rnd == 0 else net.eval(),
                          improved=0 <= args.lookahead_from <= rnd)
            save_npz(path, data)
            rounds.append(data)
            print(f"round {rnd}: {len(data['action'])} decisions from {len(seeds)} episodes "
                  f"(seeds {seeds.start}..{seeds.stop - 1}; {data['episode_success'].mean():.0%}"
                  f" succeeded) in {time.perf_counter() - t:.0f} s", flush=True)
        if rnd < done_round:
            continue  # trained before the interruption
        train_set = val_set = None  # free the last round's sets before building the new ones
        train_set, val_set = split(rounds, held)
        n_samples = sum(len(r["action"]) for r in rounds)
        first = done_epoch + 1 if rnd == done_round else 1
        weight = class_weights(train_set["y"], meta["n_actions"], args.class_weight_power)
        for epoch in range(first, args.epochs + 1):
            t = time.perf_counter()
            net.train()
            tl = train_epoch(net, optim, train_set, args, rnd, epoch, weight)
            net.eval()
            with torch.no_grad():
                vl, va = (masked_ce(net, val_set["x"], val_set["mask"], val_set["y"])
                          if len(val_set["y"]) else (torch.tensor(math.nan),) * 2)
            row = {"round": rnd, "epoch": epoch, "samples": len(train_set["y"]),
                   "train_loss": tl, "val_loss": float(vl), "val_accuracy": float(va),
                   "seconds": time.perf_counter() - t}
            rows.append(row)
            if args.keep_best:
                best = better(best, rnd, epoch, float(vl), net)
            save_bc(ckpt_path, args=args, meta=meta, net=net, optim=optim, rnd=rnd,
                    epoch=epoch, rows=rows, n_samples=n_samples, best=best)
            print(f"[round {rnd} epoch {epoch:>3}/{args.epochs}] train loss {tl:.4f} | "
                  f"val loss {float(vl):.4f} | val accuracy {float(va):.3f}", flush=True)
        if args.keep_best and best is not None and best["round"] == rnd:
            keep(best, rnd, net, rows)
            print(f"round {rnd}: kept epoch {best['epoch']} (val loss {best['val_loss']:.4f})",
                  flush=True)
            best = None  # the actor now holds those weights: no second copy to ship
            save_bc(ckpt_path, args=args, meta=meta, net=net, optim=optim, rnd=rnd,
                    epoch=args.epochs, rows=rows, n_samples=n_samples)
        done_round, done_epoch = rnd + 1, 0
        if args.epochs == 0:  # nothing trained: still leave a playable checkpoint
            save_bc(ckpt_path, args=args, meta=meta, net=net, optim=optim, rnd=rnd,
                    epoch=0, rows=rows, n_samples=n_samples)
    with (out / "log.csv").open("w", newline="") as f:
        w = csv.DictWriter(f, LOG_FIELDS)
        w.writeheader()
        w.writerows(rows)
    return ckpt_path


def evaluate(args: ImitateArgs, checkpoint: Path) -> list[dict[str, Any]]:
    """The greedy student against the baselines on held-out seeds (``train/mappo.py``'s),
    at each team size; ``eval.csv`` gets an ``n_robots`` column."""
    rows = []
    for n in sizes(args):
        overrides = {**args.overrides, "n_robots": n}
        margs = mappo_args(dataclasses.replace(args, overrides=overrides),
                           eval_episodes=args.eval_episodes, eval_seed=args.eval_seed,
                           baselines=args.baselines)
        print(f"\nteam of {n}:", flush=True)
        rows += [{"n_robots": n, **r}
                 for r in mappo.evaluate(margs, checkpoint, Path(args.out_dir))]
    with (Path(args.out_dir) / "eval.csv").open("w", newline="") as f:
        w = csv.DictWriter(f, list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    return rows


def main(argv: list[str] | None = None) -> None:
    args = parse_args(argv)
    ckpt = run(args)
    print(f"wrote {ckpt}", flush=True)
    if args.eval_episodes > 0:
        evaluate(args, ckpt)


if __name__ == "__main__":
    main()
