#!/usr/bin/env python
"""Issue 13's single-env targets, measured side by side in one process.

- primitive mode, beliefs on (``belief_order=1``), N = 3 and N = 5: agent-steps/s
  against MPE2 ``simple_spread`` (parallel API, discrete actions) at the same N
  (targets: >= 0.8x at N = 3, >= 1.2x at N = 5);
- waypoint mode against primitive mode at N = 5, each robot's waypoint drawn
  uniformly over the map and held for 20 steps (target: >= 0.5x the env-steps/s).

Every env is stepped through actions drawn before timing (seeded), on the 50 x 50 m
``multi_task`` map. Within a timed round the envs of a row take turns, ``--chunk``
steps each (20 by default: one held waypoint), in an order rotated each round, until
each has stepped ``--steps``; so a burst of load on this shared box hits every env of
the row alike, and each env's round time is the sum of its turns. A rate is the median
over the rounds, and a ratio the median of the rounds' own ratios (their range is
printed beside it). Rounds follow one another in the same episodes, so each round
steps new states. Episodes never end (``max_time`` is huge; MPE2's ``max_cycles``
likewise).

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
         seed: int, chunk: int = HOLD) -> dict[str, list[float]]:
    """Env-steps/s of each env in each of ``rounds`` rounds, the envs taking turns of
    ``chunk`` steps within a round (a warm-up round first, not timed)."""
    envs, plans = {}, {}
    for key, make in makers.items():
        env, hold = make()
        env.reset(seed=seed)
        rng = np.random.default_rng(seed)
        plans[key] = [actions_for(env, steps, rng, hold) for _ in range(rounds + 1)]
        for joint in plans[key][0]:  # warm-up round, not timed
            env.step(joint)
        envs[key] = env
    rates: dict[str, list[float]] = {key: [] for key in envs}
    keys = list(envs)
    for r in range(rounds):
        spent = dict.fromkeys(keys, 0.0)
        order = keys[r % len(keys):] + keys[:r % len(keys)]
        for start in range(0, steps, chunk):
            for key in order:
                env, todo = envs[key], plans[key][r + 1][start:start + chunk]
                t0 = time.perf_counter()
                for joint in todo:
                    env.step(joint)
                spent[key] += time.perf_counter() - t0
        for key in keys:
            rates[key].append(steps / spent[key])
    return rates


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--steps", type=int, default=400, help="steps per env per round")
    p.add_argument("--rounds", type=int, default=7, help="timed rounds (medians reported)")
    p.add_argument("--chunk", type=int, default=HOLD,
                   help="steps an env takes per turn within a round")
    p.add_argument("--seed", type=int, default=0)
    args = p.parse_args(argv)
    if args.steps < 1 or args.rounds < 1 or args.chunk < 1:
        p.error(f"--steps, --rounds and --chunk must be >= 1 (got {args.steps}, "
                f"{args.rounds}, {args.chunk})")
    if simple_spread_v3 is None:
        print("mpe2 is not installed (pip install 'epizoo[bench]'): the MPE2 rows are skipped",
              file=sys.stderr)
    print(f"machine: {platform.machine()}, {os.cpu_count()} cores, Python "
          f"{platform.python_version()}, numpy {np.__version__}; OMP_NUM_THREADS=1; "
          f"medians of {args.rounds} rounds of {args.steps} steps, the envs of a row taking "
          f"turns of {args.chunk} steps\n")
    ratios: dict[str, list[float]] = {}
    rows = []
    for n in (3, 5):
        makers = {"epizoo primitive": lambda n=n: (epizoo_env(n, "primitive"), 1)}
        if simple_spread_v3 is not None:
            makers["MPE2 simple_spread"] = lambda n=n: (mpe2_env(n), 1)
        if n == 5:
            makers["epizoo waypoint (held 20)"] = lambda: (epizoo_env(5, "waypoint"), HOLD)
        rates = race(makers, args.steps, args.rounds, args.seed, args.chunk)
        for key, per_round in rates.items():
            r = float(np.median(per_round))
            rows.append(f"| {key} | {n} | {r:.1f} | {r * n:.1f} |")
        if "MPE2 simple_spread" in rates:
            ratios[f"primitive N={n} / MPE2"] = [
                a / b for a, b in zip(rates["epizoo primitive"], rates["MPE2 simple_spread"],
                                      strict=True)]
        if n == 5:
            ratios["waypoint / primitive N=5"] = [
                a / b for a, b in zip(rates["epizoo waypoint (held 20)"],
                                      rates["epizoo primitive"], strict=True)]
    print("| env | N | env-steps/s | agent-steps/s |\n|---|---:|---:|---:|")
    print("\n".join(rows))
    print("\n| target | measured (median) | rounds' range | needed | |\n"
          "|---|---:|---:|---:|---|")
    for name, need in TARGETS.items():
        per_round = ratios.get(name)
        if per_round is None:
            print(f"| {name} | | | >= {need} | not measured |")
            continue
        got = float(np.median(per_round))
        verdict = "PASS" if got >= need else "FAIL"
        print(f"| {name} | {got:.3f} | {min(per_round):.2f}-{max(per_round):.2f} | "
              f">= {need} | {verdict} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
