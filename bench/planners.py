#!/usr/bin/env python
"""Decision cost of the scripted planners.

For the ``del`` planner on ``multi_task`` (N = 2, 5, 8, seeds 0..S-1):
per-decision latency (the time one ``policy.act`` call takes when the robot
must choose a macro, as measured by ``run_episode``), median and p95, with and
without building the robot's ``AgentView`` first (the env's cost); and the
real-time factor of a whole mission (simulated seconds / wall seconds,
including the env). For ``hetero`` (N = 4) the same, plus the GA's time per
allocation on the allocation problems the planner actually met.

Targets (issue 4): p95 under 50 ms per decision at N = 8 on 2 cores; a
5-robot mission at least 10x faster than real time.

``--mtsp``: the Ch. 5 replanners (``mcts``, ``mtsp_epistemic``,
``mtsp_backtrack``) at 5 robots x 50 tasks (``mtsp_150``), 1 and 2 faults,
seeds 0..S-1: decision latency (every step is a decision in waypoint mode)
median, p95 and max, with every robot's first call reported apart (its
median: the first robot computes the centralized plan, the others reuse the
per-process memo, so the median is ~0 and the plan's time shows in no
column). Target (issue 11): ``mcts`` p95 <= 1 s with its default budget.

    python bench/planners.py            # seeds 0-4
    python bench/planners.py --quick    # one seed (used by tests)
    python bench/planners.py --mtsp --seeds 3
"""

from __future__ import annotations

import os

os.environ["OMP_NUM_THREADS"] = "1"

import argparse  # noqa: E402
import platform  # noqa: E402
import time  # noqa: E402

import numpy as np  # noqa: E402

from epizoo.policies import allocation, del_planner, make_env, make_team, run_episode  # noqa: E402


def machine() -> str:
    return (f"{platform.processor() or platform.machine()}, {os.cpu_count()} cores, "
            f"Python {platform.python_version()}, numpy {np.__version__}")


def decision_row(preset: str, n: int, seeds: range) -> tuple[str, list[float], list[float]]:
    lat, total, rtf, ok = [], [], [], 0
    for s in seeds:
        env = make_env("del", preset, n_robots=n)
        m = run_episode(env, make_team("del", env), seed=s)
        lat += m["decision_latency"]
        total += [a + b for a, b in zip(m["decision_latency"], m["view_latency"], strict=True)]
        rtf.append(m["mission_time"] / m["wall_time"])
        ok += m["success"]
    ms, with_view = np.array(lat) * 1e3, np.array(total) * 1e3
    row = (f"| {preset} | {n} | {len(ms)} | {np.median(ms):.2f} | {np.percentile(ms, 95):.2f} "
           f"| {ms.max():.1f} | {np.median(with_view):.2f} | {np.percentile(with_view, 95):.2f} "
           f"| {np.median(rtf):.0f}x | {ok}/{len(seeds)} |")
    return row, with_view.tolist(), rtf


class _TimedGA:
    """Wraps ``allocation.ga_allocate`` to time every call the planner makes."""

    def __init__(self) -> None:
        self.times: list[float] = []
        self._inner = allocation.ga_allocate

    def __call__(self, *args, **kwargs):
        t0 = time.perf_counter()
        out = self._inner(*args, **kwargs)
        self.times.append(time.perf_counter() - t0)
        return out


def mtsp_rows(seeds: range) -> None:
    print("\n| policy | faults | decisions | median ms | p95 ms | max ms (after the plan) | "
          "first-call median s | success |")
    print("|---|---:|---:|---:|---:|---:|---:|---:|")
    p95 = {}
    for name in ("mcts", "mtsp_epistemic", "mtsp_backtrack"):
        for faults in (1, 2):
            lat, first, ok = [], [], 0
            for s in seeds:
                env = make_env(name, "mtsp_150", n_robots=5, n_faults=faults)
                m = run_episode(env, make_team(name, env), seed=s)
                both = [a + b for a, b in zip(m["decision_latency"], m["view_latency"],
                                              strict=True)]
                n = env.spec.robots.n_robots
                first += both[:n]  # every robot's first call plans the mission
                lat += both[n:]
                ok += m["success"]
            ms = np.array(lat) * 1e3
            p95[(name, faults)] = float(np.percentile(ms, 95))
            print(f"| {name} | {faults} | {len(ms)} | {np.median(ms):.2f} | "
                  f"{np.percentile(ms, 95):.2f} | {ms.max():.1f} | {np.median(first):.2f} | "
                  f"{ok}/{len(seeds)} |", flush=True)
    worst = max(p95[("mcts", f)] for f in (1, 2))
    print(f"- mcts p95 decision latency at 5 x 50 <= 1000 ms: "
          f"{'PASS' if worst <= 1000 else 'FAIL'} ({worst:.2f} ms)")


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--seeds", type=int, default=5)
    p.add_argument("--quick", action="store_true", help="one seed, N = 2 and 5 only")
    p.add_argument("--mtsp", action="store_true", help="only the Ch. 5 replanners at 5 x 50")
    args = p.parse_args(argv)
    if args.mtsp:
        print(f"machine: {machine()}")
        mtsp_rows(range(args.seeds))
        return
    seeds = range(1 if args.quick else args.seeds)
    sizes = (2, 5) if args.quick else (2, 5, 8)
    print(f"machine: {machine()}")
    print("\n| preset | N | decisions | median ms | p95 ms | max ms | median ms +view | "
          "p95 ms +view | real-time factor | success |")
    print("|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|")
    p95 = {}
    rtfs: list[float] = []
    for n in sizes:
        row, ms, rtf = decision_row("multi_task", n, seeds)
        p95[n] = float(np.percentile(ms, 95))
        rtfs = rtf if n == 5 else rtfs
        print(row)
    timed = _TimedGA()
    del_planner.alloc.ga_allocate = timed
    try:
        row, _, _ = decision_row("hetero", 4, seeds)
    finally:
        del_planner.alloc.ga_allocate = timed._inner
    print(row)
    ga = np.array(timed.times) * 1e3
    if len(ga):
        print(f"\nGA per allocation (hetero N=4): {len(ga)} calls, median {np.median(ga):.2f} ms, "
              f"p95 {np.percentile(ga, 95):.2f} ms")
    else:
        print("\nGA per allocation (hetero N=4): no allocation was needed")
    n_top = max(sizes)
    verdict = "PASS" if p95[n_top] < 50.0 else "FAIL"
    print(f"- N={n_top}: p95 decision latency (with the view) < 50 ms: {verdict} "
          f"({p95[n_top]:.2f} ms)")
    print(f"- multi_task N=5 real-time factor >= 10x: {'PASS' if min(rtfs) >= 10 else 'FAIL'} "
          f"(median {np.median(rtfs):.0f}x, worst {min(rtfs):.0f}x)")


if __name__ == "__main__":
    main()
