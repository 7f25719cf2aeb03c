#!/usr/bin/env python
"""Exact single-env speedups (issue 13, item 1): this checkout against a base revision.

Runs the same workloads on a git revision (``--base``, checked out into a temporary
worktree) and on this working tree, each in a fresh subprocess with one thread,
interleaved (base, head, base, head, ...) so machine drift hits both alike, and prints
the best wall time of ``--repeats`` runs per side, the speedup base/head, and whether
both sides produced the same results: every workload hashes what it computed (each
step's observations and rewards, or each mission's metrics without wall-clock fields),
so "same" means the same episodes bit for bit.

Workloads: the env stepped with seeded random valid actions (primitive N = 3 and 5 with
beliefs on, primitive N = 8 with ``belief_model="rollout"``, macro on ``laptop``,
waypoint N = 5), and whole missions of ``heuristic`` on ``explore`` N = 5 (issue 13's
"≥ 5× faster, same results"), ``del`` and ``greedy_frontier`` on ``multi_task``.

    python bench/speedups.py --base 7a10af7             # the revision before the speedups
    python bench/speedups.py --base 7a10af7 --repeats 3 --only heuristic_explore5
"""

from __future__ import annotations

import os

os.environ["OMP_NUM_THREADS"] = "1"

import argparse  # noqa: E402
import hashlib  # noqa: E402
import json  # noqa: E402
import platform  # noqa: E402
import subprocess  # noqa: E402
import sys  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
WALL_CLOCK = ("decision_latency", "view_latency", "wall_time")
# name: (kind, preset, mode or policy, N, steps or seeds, env args)
WORKLOADS = {
    "primitive_mt3": ("env", "multi_task", "primitive", 3, 600, {}),
    "primitive_mt5": ("env", "multi_task", "primitive", 5, 600, {}),
    "primitive_mt8_rollout": ("env", "multi_task", "primitive", 8, 300,
                              {"belief_model": "rollout"}),
    "macro_laptop": ("env", "laptop", "macro", 3, 150, {}),
    "waypoint_mt5": ("env", "multi_task", "waypoint", 5, 300, {}),
    # issue 13's waypoint target: each target held 20 steps (the bench is single_env.py)
    "waypoint_mt5_held20": ("env", "multi_task", "waypoint", 5, 1500, {"hold": 20}),
    "heuristic_explore5": ("mission", "explore", "heuristic", 5, [20, 21], {}),
    "del_mt5": ("mission", "multi_task", "del", 5, [20, 21], {}),
    "greedy_frontier_mt5": ("mission", "multi_task", "greedy_frontier", 5, [20, 21], {}),
}


def _feed(h, x) -> None:
    import numpy as np

    if isinstance(x, dict):
        for k in sorted(x):
            if k not in WALL_CLOCK:
                h.update(str(k).encode())
                _feed(h, x[k])
    else:
        a = np.asarray(x, dtype=np.float64) if isinstance(x, list) else np.asarray(x)
        h.update(np.ascontiguousarray(a).tobytes())


def _env_workload(preset, mode, n, steps, args, h) -> None:
    import numpy as np
    import pettingzoo

    import epizoo  # noqa: F401

    args = dict(args)
    hold = args.pop("hold", 1)  # steps a waypoint is held
    env = pettingzoo.make("parallel", "epizoo/gossip-v0", scenario=preset, action_mode=mode,
                          n_robots=n, **args)
    obs, _ = env.reset(seed=0)
    rng = np.random.default_rng(0)
    space = env.action_space(env.possible_agents[0])
    episode = 0
    acts = {}
    for k in range(steps):
        if not env.agents:
            episode += 1
            obs, _ = env.reset(seed=episode)
        if mode == "macro":
            acts = {a: int(rng.choice(np.flatnonzero(obs[a]["action_mask"]))) for a in env.agents}
        elif mode == "primitive":
            acts = {a: int(rng.integers(space.n)) for a in env.agents}
        elif k % hold == 0 or set(acts) != set(env.agents):
            acts = {a: rng.uniform(space.low, space.high) for a in env.agents}
        obs, rew, *_ = env.step(acts)
        _feed(h, obs), _feed(h, rew)


def _mission_workload(preset, policy, n, seeds, args, h) -> None:
    from epizoo.policies import base

    for s in seeds:
        env = base.make_env(policy, preset, n_robots=n, **args)
        _feed(h, base.run_episode(env, base.make_team(policy, env), seed=s))


def worker(name: str) -> None:
    """Run one workload on the epizoo found first on sys.path; print seconds and digest."""
    import numpy  # noqa: F401  (imports are not timed)
    import pettingzoo  # noqa: F401

    import epizoo
    from epizoo.policies import base  # noqa: F401

    kind, preset, what, n, amount, args = WORKLOADS[name]
    h = hashlib.sha256()
    t = time.perf_counter()
    (_env_workload if kind == "env" else _mission_workload)(preset, what, n, amount, args, h)
    print(json.dumps({"seconds": time.perf_counter() - t, "digest": h.hexdigest(),
                      "epizoo": epizoo.__file__}))


def run_side(root: Path, name: str) -> dict:
    env = dict(os.environ, PYTHONPATH=str(root), OMP_NUM_THREADS="1")
    out = subprocess.run([sys.executable, __file__, "--worker", name], env=env, cwd=root,
                         capture_output=True, text=True, check=True)
    res = json.loads(out.stdout.strip().splitlines()[-1])
    if not res["epizoo"].startswith(str(root)):
        raise RuntimeError(f"{name}: imported {res['epizoo']}, expected a file under {root}")
    return res


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--base", help="git revision to compare against (e.g. 7a10af7)")
    ap.add_argument("--repeats", type=int, default=2)
    ap.add_argument("--only", help="comma-separated workload names", default=None)
    ap.add_argument("--worker", help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.worker:
        return worker(args.worker)
    if not args.base:
        ap.error("--base REV is required")
    names = args.only.split(",") if args.only else list(WORKLOADS)
    unknown = sorted(set(names) - set(WORKLOADS))
    if unknown:
        ap.error(f"unknown workload(s) {unknown}; allowed: {sorted(WORKLOADS)}")
    with tempfile.TemporaryDirectory() as tmp:
        base = Path(tmp) / "base"
        subprocess.run(["git", "worktree", "add", "--detach", "-q", str(base), args.base],
                       cwd=ROOT, check=True)
        try:
            head_rev = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=ROOT,
                                      capture_output=True, text=True).stdout.strip()
            print(f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} "
                  f"cores, Python {platform.python_version()}; OMP_NUM_THREADS=1")
            print(f"base: {args.base}; head: working tree at {head_rev}; best of "
                  f"{args.repeats}, interleaved, one subprocess per run\n")
            print("| workload | base s | head s | speedup | same results |")
            print("|---|---:|---:|---:|---|")
            for name in names:
                runs = {"base": [], "head": []}
                for _ in range(args.repeats):
                    for side, root in (("base", base), ("head", ROOT)):
                        runs[side].append(run_side(root, name))
                b = min(r["seconds"] for r in runs["base"])
                hd = min(r["seconds"] for r in runs["head"])
                same = len({r["digest"] for r in runs["base"] + runs["head"]}) == 1
                print(f"| {name} | {b:.2f} | {hd:.2f} | {b / hd:.2f}x | "
                      f"{'yes' if same else 'NO'} |", flush=True)
        finally:
            subprocess.run(["git", "worktree", "remove", "--force", str(base)], cwd=ROOT,
                           check=False)


if __name__ == "__main__":
    main()
