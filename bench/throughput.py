#!/usr/bin/env python
"""Step throughput of epizoo/gossip-v0, with MPE2 simple_spread_v3 as a baseline.

Measures env-steps/s and agent-steps/s (= env-steps/s x N) with random valid
primitive actions on the 50x50 m ``multi_task`` map, render off. Actions are
pre-generated with a seeded numpy Generator before timing, for both envs alike,
so action sampling is not measured; resets are timed whenever an episode ends
(``max_time`` is huge, so they are rare). Each measurement is the best of
``--repeats`` timed runs of ``--steps`` steps after a 100-step warm-up, timed
with ``time.perf_counter``.

Usage::

    python bench/throughput.py                # full run
    python bench/throughput.py --quick        # short run (used by tests)
    python bench/throughput.py --out bench.md # also write the report to a file
"""

from __future__ import annotations

import os

# Before numpy is imported: one BLAS/OpenMP thread, so numbers are per core.
os.environ["OMP_NUM_THREADS"] = "1"
os.environ.setdefault("PYGAME_HIDE_SUPPORT_PROMPT", "1")

import argparse  # noqa: E402
import platform  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from importlib import metadata  # noqa: E402

import numpy as np  # noqa: E402
import pettingzoo  # noqa: E402
from gymnasium import spaces  # noqa: E402

import epizoo  # noqa: E402, F401  (registers epizoo/gossip-v0)

try:
    from mpe2 import simple_spread_v3
except ImportError:  # optional baseline: pip install "epizoo[bench]"
    simple_spread_v3 = None

WARMUP_STEPS = 100
MAP_SIZE = 50.0
MAX_TIME = 1e6  # simulated seconds; float, and long enough that resets are rare

FULL_N = (2, 3, 5, 8, 16)
FULL_MPE2_N = (3, 8)
QUICK_N = (2, 5)
QUICK_MPE2_N = (3,)

TARGET_N5_ENV_STEPS = 2000.0
HEADER = "| N | epizoo env-steps/s | epizoo agent-steps/s | MPE2 agent-steps/s | ratio |"


# -- environments ---------------------------------------------------------------------
def make_epizoo(n: int):
    return pettingzoo.make("parallel", "epizoo/gossip-v0", scenario="multi_task", n_robots=n,
                           action_mode="primitive", width=MAP_SIZE, height=MAP_SIZE,
                           max_time=MAX_TIME, render_mode=None)


def make_mpe2(n: int):
    return simple_spread_v3.parallel_env(N=n, continuous_actions=False, max_cycles=10**9,
                                         render_mode=None)


# -- measurement ----------------------------------------------------------------------
def pregenerate(env, n_steps: int, rng: np.random.Generator) -> list[dict[str, int]]:
    """``n_steps`` joint actions, each a dict of valid Discrete actions for every agent."""
    agents = list(env.possible_agents)
    columns = []
    for agent in agents:
        space = env.action_space(agent)
        if not isinstance(space, spaces.Discrete):
            raise TypeError(f"{agent}: expected a Discrete action space, got {space}")
        lo = int(space.start)
        columns.append(rng.integers(lo, lo + int(space.n), size=n_steps))
    rows = np.stack(columns, axis=1).tolist()  # Python ints
    for agent, value in zip(agents, rows[0], strict=True):
        assert env.action_space(agent).contains(value), (agent, value)
    return [dict(zip(agents, row, strict=True)) for row in rows]


def run(env, actions: list[dict[str, int]], seed: int, episodes: list[int]) -> None:
    """Step through ``actions``, resetting (with a fresh seed) whenever an episode ends."""
    step = env.step
    for joint in actions:
        if not env.agents:
            episodes[0] += 1
            env.reset(seed=seed + episodes[0])
        step(joint)


def measure(make, n: int, steps: int, repeats: int, seed: int) -> dict[str, float]:
    """Best-of-``repeats`` env-steps/s and agent-steps/s for ``make(n)``."""
    env = make(n)
    rng = np.random.default_rng(seed)
    warmup = pregenerate(env, WARMUP_STEPS, rng)
    timed = [pregenerate(env, steps, rng) for _ in range(repeats)]
    episodes = [0]
    env.reset(seed=seed)
    run(env, warmup, seed, episodes)
    best = float("inf")
    for actions in timed:
        t0 = time.perf_counter()
        run(env, actions, seed, episodes)
        best = min(best, time.perf_counter() - t0)
    env.close()
    env_steps = steps / best
    return {"env": env_steps, "agent": env_steps * n, "resets": float(episodes[0])}


# -- report ---------------------------------------------------------------------------
def version(module_name: str) -> str:
    try:
        module = __import__(module_name)
    except ImportError:
        return "not installed"
    found = getattr(module, "__version__", None)
    if found is None:
        try:
            found = metadata.version(module_name)
        except metadata.PackageNotFoundError:
            found = "?"
    return str(found)


def processor() -> str:
    """``platform.processor()``, else the CPU model from /proc/cpuinfo (Linux), else ``?``."""
    name = platform.processor()
    if name:
        return name
    try:
        with open("/proc/cpuinfo", encoding="utf-8") as f:
            for line in f:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return "?"


def fmt(x: float | None) -> str:
    return "" if x is None else f"{x:.1f}"


def report(ep: dict[int, dict], mp: dict[int, dict], args, mpe2_note: str | None) -> str:
    machine = processor()
    lines = [
        "## epizoo throughput",
        "",
        f"epizoo/gossip-v0, scenario=multi_task, {MAP_SIZE:g}x{MAP_SIZE:g} m, primitive actions, "
        f"render off; best of {args.repeats} x {args.steps} steps after {WARMUP_STEPS} warm-up "
        f"steps; OMP_NUM_THREADS={os.environ['OMP_NUM_THREADS']}"
        + (" (--quick)" if args.quick else ""),
        "",
        f"- machine: {machine} / {platform.machine()}, cpu_count={os.cpu_count()}, "
        f"Python {platform.python_version()} ({platform.python_implementation()})",
        f"- versions: epizoo {version('epizoo')}, pettingzoo {version('pettingzoo')}, "
        f"numpy {version('numpy')}, mpe2 {version('mpe2')}",
        "- MPE2 baseline: simple_spread_v3.parallel_env(N, continuous_actions=False, "
        "max_cycles=10**9)" if mpe2_note is None else f"- MPE2 baseline: {mpe2_note}",
        "",
        HEADER,
        "|---:|---:|---:|---:|---:|",
    ]
    for n in sorted(set(ep) | set(mp)):
        e, m = ep.get(n), mp.get(n)
        ratio = f"{e['agent'] / m['agent']:.2f}" if e and m else ""
        lines.append(f"| {n} | {fmt(e and e['env'])} | {fmt(e and e['agent'])} | "
                     f"{fmt(m and m['agent'])} | {ratio} |")
    lines += ["", "Targets:"]
    if 5 in ep:
        ok = ep[5]["env"] >= TARGET_N5_ENV_STEPS
        lines.append(f"- N=5 env-steps/s >= {TARGET_N5_ENV_STEPS:.0f}: "
                     f"{'PASS' if ok else 'FAIL'} ({ep[5]['env']:.1f})")
    else:
        lines.append(f"- N=5 env-steps/s >= {TARGET_N5_ENV_STEPS:.0f}: not measured")
    if 8 in ep and 8 in mp:
        ok = ep[8]["agent"] >= mp[8]["agent"]
        lines.append(f"- N=8 agent-steps/s epizoo >= MPE2: {'PASS' if ok else 'FAIL'} "
                     f"({ep[8]['agent']:.1f} vs {mp[8]['agent']:.1f}, "
                     f"ratio {ep[8]['agent'] / mp[8]['agent']:.2f})")
    else:
        lines.append("- N=8 agent-steps/s epizoo >= MPE2: not measured")
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--quick", action="store_true",
                        help="short run: N in (2, 5), 200 steps, 1 repeat, MPE2 at N=3 only")
    parser.add_argument("--steps", type=int, default=None,
                        help="timed steps per repeat (default 2000; 200 with --quick)")
    parser.add_argument("--repeats", type=int, default=None,
                        help="timed runs per measurement, best kept (default 3; 1 with --quick)")
    parser.add_argument("--seed", type=int, default=0, help="seed for actions and resets")
    parser.add_argument("--out", default=None, help="also write the markdown report here")
    args = parser.parse_args(argv)
    if args.steps is None:
        args.steps = 200 if args.quick else 2000
    if args.repeats is None:
        args.repeats = 1 if args.quick else 3
    if args.steps < 1 or args.repeats < 1:
        parser.error("--steps and --repeats must be >= 1")
    ns = QUICK_N if args.quick else FULL_N
    mpe2_ns = QUICK_MPE2_N if args.quick else FULL_MPE2_N

    ep: dict[int, dict] = {}
    for n in ns:
        ep[n] = measure(make_epizoo, n, args.steps, args.repeats, args.seed)
        print(f"epizoo N={n}: {ep[n]['env']:.1f} env-steps/s, {ep[n]['agent']:.1f} "
              f"agent-steps/s ({ep[n]['resets']:.0f} resets)", file=sys.stderr, flush=True)

    mp: dict[int, dict] = {}
    mpe2_note = None
    if simple_spread_v3 is None:
        mpe2_note = "skipped (mpe2 not installed; pip install 'epizoo[bench]')"
        print(f"MPE2 baseline {mpe2_note}")
    else:
        for n in mpe2_ns:
            mp[n] = measure(make_mpe2, n, args.steps, args.repeats, args.seed)
            print(f"MPE2 N={n}: {mp[n]['env']:.1f} env-steps/s, {mp[n]['agent']:.1f} "
                  f"agent-steps/s ({mp[n]['resets']:.0f} resets)", file=sys.stderr, flush=True)
        for n in mpe2_ns:
            if n in ep:
                print(f"ratio epizoo/MPE2 agent-steps/s at N={n}: "
                      f"{ep[n]['agent'] / mp[n]['agent']:.2f}")
            else:
                print(f"ratio epizoo/MPE2 at N={n}: epizoo not measured at this N")

    text = report(ep, mp, args, mpe2_note)
    print()
    print(text, end="")
    if args.out:
        with open(args.out, "w", encoding="utf-8") as f:
            f.write(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
