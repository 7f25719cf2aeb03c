"""The Ch. 5 mTSP GA vs OR-Tools routing: makespan ratio and seconds per plan (issue 11).

    python bench/mtsp_ga.py [--instances 20] [--ortools-seconds 10] [--cache FILE]

Instances: 3 robots x 30 tasks on 90x90 m and 5 robots x 50 tasks on 150x150 m
(the seed's task densities, L1509), tasks and per-robot start and end depots
uniform, instance seeds 1000.. (never used while tuning the GA, which was tuned
on seeds 0-2). Reference: OR-Tools routing with per-vehicle start/end depots,
arc cost = distance and a global span cost on the distance dimension (min
longest route), PATH_CHEAPEST_ARC then GUIDED_LOCAL_SEARCH for
``--ortools-seconds``. Both makespans are in metres (equal speeds). The GA runs
with its defaults; its time is wall and process-CPU seconds of ``ga_plan`` in
this process (one core). Needs the ``ref`` extra (``pip install ortools``).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import time
from pathlib import Path

import numpy as np

from epizoo.policies.mtsp_ga import Instance, ga_plan, makespan

SIZES = ((3, 30, 90.0), (5, 50, 150.0))


def instance(n: int, m: int, side: float, seed: int) -> Instance:
    rng = np.random.default_rng(seed)
    tasks = rng.uniform(0, side, (m, 2))
    starts, ends = rng.uniform(0, side, (n, 2)), rng.uniform(0, side, (n, 2))
    return Instance.euclidean(starts, ends, tasks)


def ortools_makespan(inst: Instance, seconds: float) -> float:
    """OR-Tools' min-max route length for ``inst`` (metres)."""
    from ortools.constraint_solver import pywrapcp, routing_enums_pb2

    m, n = inst.n_tasks, inst.n_robots
    scale = 1000.0  # OR-Tools wants integer arc costs: millimetres
    dist = np.rint(inst.dist * scale).astype(np.int64)
    manager = pywrapcp.RoutingIndexManager(m + 2 * n, n, [m + r for r in range(n)],
                                           [m + n + r for r in range(n)])
    routing = pywrapcp.RoutingModel(manager)

    def arc(i: int, j: int) -> int:
        return int(dist[manager.IndexToNode(i), manager.IndexToNode(j)])

    cb = routing.RegisterTransitCallback(arc)
    routing.SetArcCostEvaluatorOfAllVehicles(cb)
    routing.AddDimension(cb, 0, int(dist.sum()), True, "distance")
    routing.GetDimensionOrDie("distance").SetGlobalSpanCostCoefficient(100)
    params = pywrapcp.DefaultRoutingSearchParameters()
    params.first_solution_strategy = routing_enums_pb2.FirstSolutionStrategy.PATH_CHEAPEST_ARC
    params.local_search_metaheuristic = (
        routing_enums_pb2.LocalSearchMetaheuristic.GUIDED_LOCAL_SEARCH)
    params.time_limit.FromSeconds(int(seconds))
    sol = routing.SolveWithParameters(params)
    if sol is None:
        raise RuntimeError("OR-Tools found no solution")
    routes = []
    for r in range(n):
        idx, route = routing.Start(r), []
        while not routing.IsEnd(idx):
            node = manager.IndexToNode(idx)
            if node < m:
                route.append(node)
            idx = sol.Value(routing.NextVar(idx))
        routes.append(route)
    return makespan(inst, routes)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--instances", type=int, default=20)
    ap.add_argument("--first-seed", type=int, default=1000)
    ap.add_argument("--ortools-seconds", type=float, default=10.0)
    ap.add_argument("--cache", type=Path, default=None,
                    help="JSON file remembering OR-Tools makespans between runs")
    args = ap.parse_args()
    cache = json.loads(args.cache.read_text()) if args.cache and args.cache.exists() else {}
    print(f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cores "
          f"(shared), python {platform.python_version()}")
    print(f"{'size':>6} {'seed':>5} {'GA Q':>8} {'OR Q':>8} {'ratio':>6} {'GA wall s':>9} "
          f"{'GA cpu s':>8}")
    summary = []
    for n, m, side in SIZES:
        ratios, walls, cpus = [], [], []
        for seed in range(args.first_seed, args.first_seed + args.instances):
            inst = instance(n, m, side, seed)
            key = f"{n}x{m}:{seed}:{args.ortools_seconds}"
            if key not in cache:
                cache[key] = ortools_makespan(inst, args.ortools_seconds)
                if args.cache:
                    args.cache.write_text(json.dumps(cache, indent=1))
            w0, c0 = time.perf_counter(), time.process_time()
            res = ga_plan(inst, np.random.default_rng(seed))
            wall, cpu = time.perf_counter() - w0, time.process_time() - c0
            ratio = res.makespan / cache[key]
            ratios.append(ratio)
            walls.append(wall)
            cpus.append(cpu)
            print(f"{n}x{m:<4} {seed:>5} {res.makespan:8.1f} {cache[key]:8.1f} {ratio:6.3f} "
                  f"{wall:9.2f} {cpu:8.2f}", flush=True)
        summary.append((f"{n}x{m}", np.median(ratios), np.max(ratios), np.median(walls),
                        np.max(walls), np.median(cpus), np.max(cpus)))
    print("\nsize   median ratio  max ratio  median wall s  max wall s  median cpu s  max cpu s"
          "   (bar: median ratio <= 1.05, <= 5 s per plan)")
    for row in summary:
        print(f"{row[0]:<6} {row[1]:12.3f} {row[2]:10.3f} {row[3]:14.2f} {row[4]:11.2f} "
              f"{row[5]:13.2f} {row[6]:10.2f}")


if __name__ == "__main__":
    main()
