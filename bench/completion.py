#!/usr/bin/env python
"""Mission completion grid and the sanity ordering of the scripted planners (issue 4).

``grid``: ``del`` on coverage, single_task, multi_task and hetero (0, 1, 2
faults), N in {2, 3, 5, 8}, seeds 0-4, must finish every mission (all tasks
done, coverage complete, all home) before ``max_time``; ``heuristic`` must
finish ``explore`` at the same sizes and seeds. ``order``: median mission
time on multi_task, N = 5, seeds 0-9, for ideal, del, flock and
greedy_frontier (expected: ideal <= del < flock and del < greedy_frontier).

Episodes run in worker processes (``--workers``, default all cores); results
are printed as markdown tables with the machine. Every number is measured.

    python bench/completion.py grid
    python bench/completion.py order
    python bench/completion.py grid --policy del --presets hetero --sizes 2 3
    python bench/completion.py grid --presets coverage/1 coverage/2 --sizes 2 3   # issue 10
    python bench/completion.py grid --presets multi_task/comm0 --sizes 5          # r_c = 0
    python bench/completion.py mtsp --policy mcts    # issue 11: the four mTSP settings,
                                                     # N 2-5, 0-2 faults (< N), seeds 0-4
"""

from __future__ import annotations

import os

os.environ["OMP_NUM_THREADS"] = "1"

import argparse  # noqa: E402
import platform  # noqa: E402
from concurrent.futures import ProcessPoolExecutor  # noqa: E402

import numpy as np  # noqa: E402

GRID = {"coverage": {}, "single_task": {}, "multi_task": {},
        "hetero/0": {"n_faults": 0}, "hetero/1": {"n_faults": 1}, "hetero/2": {"n_faults": 2}}
# Issue 10's harder cells, run with --presets (not in the default grid): faulted
# coverage (disconnected robots must meet again) and no communication at all.
EXTRA = {"coverage/1": {"n_faults": 1}, "coverage/2": {"n_faults": 2},
         "multi_task/comm0": {"comm_radius": 0.0}}


def episode(job: tuple[str, str, dict, int]) -> dict:
    from epizoo.policies import make_env, make_team, run_episode

    name, preset, overrides, seed = job
    try:
        env = make_env(name, preset.split("/")[0], **overrides)
        m = run_episode(env, make_team(name, env), seed=seed)
    except Exception as e:  # a crash is a failed mission, reported with its error
        return {"job": job, "success": False, "mission_time": float("nan"), "error": repr(e)}
    m.pop("decision_latency")
    return {"job": job, **m}


def run_jobs(jobs: list, workers: int) -> list[dict]:
    with ProcessPoolExecutor(workers) as pool:
        return list(pool.map(episode, jobs, chunksize=1))


MTSP_GRID = {f"{p}/{f}": {"n_faults": f} for p in ("mtsp_30a", "mtsp_30b", "mtsp_90", "mtsp_150")
             for f in (0, 1, 2)}


def grid(args) -> None:
    default = MTSP_GRID if args.what == "mtsp" else GRID  # the cells run without --presets
    table = default if args.what == "mtsp" else {**GRID, **EXTRA}
    presets = args.presets or (["explore"] if args.policy == "heuristic" else list(default))
    from epizoo.config import PRESETS

    unknown = [p for p in presets if p.split("/")[0] not in PRESETS]
    if unknown:
        raise SystemExit(f"unknown presets {unknown}; allowed: {sorted(table)} or any preset name")
    jobs = [(args.policy, p, {**table.get(p, {}), **_fit(p, n), "n_robots": n}, s)
            for p in presets for n in args.sizes
            for s in range(args.seed_start, args.seed_start + args.seeds)
            # mTSP faults may stop robots: with every robot stopped no one could find them.
            if args.what != "mtsp" or table[p]["n_faults"] < n]
    results = run_jobs(jobs, args.workers)
    print("| policy | preset | N | success | median mission s | max mission s | failures |")
    print("|---|---|---:|---:|---:|---:|---|")
    for p in presets:
        for n in args.sizes:
            rs = [r for r in results if r["job"][1] == p and r["job"][2]["n_robots"] == n]
            ok = [r for r in rs if r["success"]]
            times = [r["mission_time"] for r in ok]
            fails = "; ".join(f"seed {r['job'][3]}: {(r.get('error') or _why(r))[:80]}"
                              for r in rs if not r["success"])
            med = f"{np.median(times):.1f}" if times else "-"
            mx = f"{max(times):.1f}" if times else "-"
            print(f"| {args.policy} | {p} | {n} | {len(ok)}/{len(rs)} | {med} | {mx} | "
                  f"{fails} |")
    total = sum(r["success"] for r in results)
    print(f"\n{args.policy}: {total}/{len(results)} missions finished")


def _fit(preset: str, n: int) -> dict:
    """single_task's task needs 2-3 robots: with a team of 2 it needs both."""
    return {"required_robots": (2, min(3, n))} if preset == "single_task" else {}


def _why(r: dict) -> str:
    return (f"t={r['mission_time']:.0f} s, coverage {r['coverage']:.3f}, tasks "
            f"{r['tasks_done']}/{r['tasks_total']}")


def order(args) -> None:
    names = ("ideal", "del", "flock", "greedy_frontier")
    jobs = [(name, "multi_task", {"n_robots": 5}, s) for name in names
            for s in range(args.seed_start, args.seed_start + args.seeds)]
    results = run_jobs(jobs, args.workers)
    med = {}
    print("| policy | median mission s | mean | IQR | success |")
    print("|---|---:|---:|---:|---:|")
    for name in names:
        t = np.array([r["mission_time"] for r in results if r["job"][0] == name])
        ok = sum(r["success"] for r in results if r["job"][0] == name)
        med[name] = float(np.median(t))
        q1, q3 = np.percentile(t, [25, 75])
        print(f"| {name} | {med[name]:.1f} | {t.mean():.1f} | {q3 - q1:.1f} | {ok}/{len(t)} |")
    checks = {"ideal <= del": med["ideal"] <= med["del"], "del < flock": med["del"] < med["flock"],
              "del < greedy_frontier": med["del"] < med["greedy_frontier"]}
    for k, v in checks.items():
        print(f"- {k}: {'PASS' if v else 'FAIL'}")


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("what", choices=("grid", "order", "mtsp"))
    p.add_argument("--policy", default="del")
    p.add_argument("--presets", nargs="*")
    p.add_argument("--sizes", type=int, nargs="*", default=None)
    p.add_argument("--seeds", type=int, default=None, help="episodes per cell")
    p.add_argument("--seed-start", type=int, default=0,
                   help="first episode seed (fresh seeds for an acceptance run)")
    p.add_argument("--workers", type=int, default=os.cpu_count())
    args = p.parse_args(argv)
    if args.seeds is None:
        args.seeds = 10 if args.what == "order" else 5
    if args.sizes is None:
        args.sizes = [2, 3, 4, 5] if args.what == "mtsp" else [2, 3, 5, 8]
    print(f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cores; "
          f"seeds {args.seed_start}-{args.seed_start + args.seeds - 1}")
    order(args) if args.what == "order" else grid(args)


if __name__ == "__main__":
    main()
