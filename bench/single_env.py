#!/usr/bin/env python
"""Issue 13's single-env targets, measured side by side in one process.

- primitive mode, beliefs on (``belief_order=1``), N = 3 and N = 5: agent-steps/s
  against MPE2 ``simple_spread`` (parallel API, discrete actions) at the same N
  (targets: >= 0.8x at N = 3, >= 1.2x at N = 5);
- waypoint mode against primitive mode at N = 5, each robot's waypoint drawn
  uniformly over the map and held for 20 steps (target: >= 0.5x the env-steps/s).

Every env is stepped through actions drawn before timing (seeded), on the 50 x 50 m
``multi_task`` map. The timed rounds are interleaved: round r steps every env of a
row once, for ``--steps`` steps each, in an order rotated each round, so drift of the
machine (this box is shared) hits all alike; each figure is the best round. Episodes
never end (``max_time`` is huge; MPE2's ``max_cycles`` likewise).

    python bench/single_env.py                  # 7 rounds of 400 steps
    python bench/single_env.py --rounds 3 --steps 100
"""

from __future__ import annotations

import os

os.environ["OMP_NUM_THREADS"] = "1"  # before numpy: one thread, numbers per core
os.environ.setdefault("PYGAME_HIDE_SUPPORT_PROMPT", "1")

import argparse  # noqa: E402
import platform  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from collections.abc import Callable  # noqa: E402

import numpy as np  # noqa: E402
import pettingzoo  # noqa: E402

import epizoo  # noqa: E402, F401  (registers epizoo/gossip-v0)

try:
    from mpe2 import simple_spread_v3
except ImportError:  # mpe2 >= 1.2 renamed it; optional: pip install "epizoo[bench]"
    try:
        from mpe2 import simple_spread_v4 as simple_spread_v3
    except ImportError:
        simple_spread_v3 = None

MAP = 50.0
HOLD = 20  # steps a waypoint is held
TARGETS = {"primitive N=3 / MPE2": 0.8, "primitive N=5 / MPE2": 1.2,
           "waypoint / primitive N=5": 0.5}


def epizoo_env(n: int, mode: str):
    return pettingzoo.make("parallel", "epizoo/gossip-v0", scenario="multi_task", n_robots=n,
                           action_mode=mode, width=MAP, height=MAP, max_time=1e6,
                           belief_order=1)


def mpe2_env(n: int):
    return simple_spread_v3.parallel_env(N=n, continuous_actions=False, max_cycles=10**9)


def actions_for(env, steps: int, rng: np.random.Generator, hold: int = 1) -> list[dict]:
    """``steps`` joint actions; Box spaces draw a new point every ``hold`` steps."""
    agents = list(env.possible_agents)
    out, current = [], {}
    for k in range(steps):
        if k % hold == 0:
            for a in agents:
                space = env.action_space(a)
                if hasattr(space, "n"):
                    current[a] = int(space.start) + int(rng.integers(space.n))
                else:
                    current[a] = rng.uniform(space.low, space.high).astype(space.dtype)
        out.append(dict(current))
    return out


def race(makers: dict[str, Callable[[], tuple[object, int]]], steps: int, rounds: int,
         seed: int) -> dict[str, float]:
    """Best env-steps/s of each env over ``rounds`` interleaved rounds."""
    envs, plans = {}, {}
    for key, make in makers.items():
        env, hold = make()
        env.reset(seed=seed)
        rng = np.random.default_rng(seed)
        plans[key] = [actions_for(env, steps, rng, hold) for _ in range(rounds + 1)]
        for joint in plans[key][0]:  # warm-up round, not timed
            env.step(joint)
        envs[key] = env
    best = dict.fromkeys(envs, float("inf"))
    keys = list(envs)
    for r in range(rounds):
        for key in keys[r % len(keys):] + keys[:r % len(keys)]:
            env, todo = envs[key], plans[key][r + 1]
            t0 = time.perf_counter()
            for joint in todo:
                env.step(joint)
            best[key] = min(best[key], time.perf_counter() - t0)
    return {k: steps / v for k, v in best.items()}


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--steps", type=int, default=400, help="steps per env per round")
    p.add_argument("--rounds", type=int, default=7, help="timed rounds (best kept)")
    p.add_argument("--seed", type=int, default=0)
    args = p.parse_args(argv)
    if args.steps < 1 or args.rounds < 1:
        p.error("--steps and --rounds must be >= 1")
    if simple_spread_v3 is None:
        print("mpe2 is not installed (pip install 'epizoo[bench]'): the MPE2 rows are skipped",
              file=sys.stderr)
    print(f"machine: {platform.machine()}, {os.cpu_count()} cores, Python "
          f"{platform.python_version()}, numpy {np.__version__}; OMP_NUM_THREADS=1; "
          f"best of {args.rounds} interleaved rounds of {args.steps} steps\n")
    ratios: dict[str, float] = {}
    rows = []
    for n in (3, 5):
        makers = {"epizoo primitive": lambda n=n: (epizoo_env(n, "primitive"), 1)}
        if simple_spread_v3 is not None:
            makers["MPE2 simple_spread"] = lambda n=n: (mpe2_env(n), 1)
        if n == 5:
            makers["epizoo waypoint (held 20)"] = lambda: (epizoo_env(5, "waypoint"), HOLD)
        rates = race(makers, args.steps, args.rounds, args.seed)
        for key, r in rates.items():
            rows.append(f"| {key} | {n} | {r:.1f} | {r * n:.1f} |")
        if "MPE2 simple_spread" in rates:
            ratios[f"primitive N={n} / MPE2"] = (rates["epizoo primitive"]
                                                 / rates["MPE2 simple_spread"])
        if n == 5:
            ratios["waypoint / primitive N=5"] = (rates["epizoo waypoint (held 20)"]
                                                  / rates["epizoo primitive"])
    print("| env | N | env-steps/s | agent-steps/s |\n|---|---:|---:|---:|")
    print("\n".join(rows))
    print("\n| target | measured | needed | |\n|---|---:|---:|---|")
    for name, need in TARGETS.items():
        got = ratios.get(name)
        verdict = "not measured" if got is None else ("PASS" if got >= need else "FAIL")
        print(f"| {name} | {'' if got is None else f'{got:.2f}'} | >= {need} | {verdict} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
