#!/usr/bin/env python
"""``del`` vs ``greedy_frontier``, ``ideal`` and ``flock``: the issue-10 comparison table.

For every cell (``multi_task`` N = 3, 5, 8 and ``hetero`` N = 5 with 0/1/2
faults by default) and every seed, runs each policy on the same map and
prints, per cell: the median mission time of each policy, ``del`` /
``greedy_frontier`` (target <= 0.85), the share of seeds where ``del`` is
faster than ``greedy_frontier`` (target >= 75 %), ``del`` / ``ideal``
(target <= 1.25), the ordering ideal <= del < flock, and under ``del`` the
disconnected belief error (median / p90 of the distance from robot i's most
likely live particle of j to j's true position, pooled over the cell's
episodes) and the empathy error. A mission that times out counts with its
capped time (``max_time``) and is listed. Every number printed is measured.

    python bench/del_vs_greedy.py --seeds 2000-2014
    python bench/del_vs_greedy.py --cells multi_task/5 coverage/3 --policies del --seeds 2000-2004
    python bench/del_vs_greedy.py --belief --cells multi_task/5 coverage/3   # belief error only

Cells are ``preset/N``, ``preset/N/faults``, optionally followed by scenario
fields as ``/field=value`` (JSON value), e.g. ``multi_task/5/comm_radius=0``.
Episodes run in ``--workers`` processes (default 1: the machine is shared).
"""

from __future__ import annotations

import os

os.environ["OMP_NUM_THREADS"] = "1"

import argparse  # noqa: E402
import json  # noqa: E402
import platform  # noqa: E402
from concurrent.futures import ProcessPoolExecutor  # noqa: E402

import numpy as np  # noqa: E402

CELLS = ("multi_task/3", "multi_task/5", "multi_task/8",
         "hetero/5/0", "hetero/5/1", "hetero/5/2")
POLICIES = ("del", "greedy_frontier", "ideal", "flock")


def parse_cell(cell: str) -> tuple[str, dict]:
    parts = cell.split("/")
    extra = [p for p in parts[2:] if "=" in p]
    plain = [p for p in parts if "=" not in p]
    if len(plain) not in (2, 3):
        raise ValueError(f"cell {cell!r}; allowed: preset/N[/faults][/field=value...]")
    over: dict = {"n_robots": int(plain[1])}
    if len(plain) == 3:
        over["n_faults"] = int(plain[2])
    for kv in extra:
        k, v = kv.split("=", 1)
        over[k] = json.loads(v)
    return plain[0], over


def parse_seeds(text: str) -> list[int]:
    if "-" in text:
        lo, hi = (int(x) for x in text.split("-"))
        return list(range(lo, hi + 1))
    return [int(x) for x in text.split(",")]


def episode(job: tuple[str, str, int]) -> dict:
    from epizoo.policies import make_env, make_team, run_episode

    policy, cell, seed = job
    preset, over = parse_cell(cell)
    env = make_env(policy, preset, **over)
    probe = _BeliefProbe()
    m = run_episode(env, make_team(policy, env), seed=seed, on_step=probe)
    if "belief_error_samples" not in m:  # an older epizoo (e.g. main before issue 10)
        m["belief_error_samples"] = probe.samples
    keep = ("success", "mission_time", "coverage_time", "wall_time")
    out = {k: m[k] for k in keep}
    for k in ("belief_error_samples", "empathy_error_samples"):
        if k in m:
            out[k] = m[k]
    return {"job": job, **out}


class _BeliefProbe:
    """Belief error from the env's true state after every step, for versions without it."""

    def __init__(self) -> None:
        self.samples: list[float] = []

    def __call__(self, env) -> None:
        w, epi = env.world, getattr(env, "_epi", None)
        if epi is None or not epi.enabled:
            return
        p = epi.particles
        alive = p.alive()
        first = np.where(alive.any(-1), alive.argmax(-1), 0)  # (N, N)
        n = w.n_robots
        ii, jj = np.meshgrid(np.arange(n), np.arange(n), indexing="ij")
        est = p.belief[ii, jj, first]
        err = np.hypot(*(est - w.positions[None]).transpose(2, 0, 1))
        off = w.labels[:, None] != w.labels[None, :]
        self.samples += err[off].tolist()


def _row(c: str, by: dict, policies: list[str], seeds: list[int], belief_only: bool) -> str:
    med = {q: float(np.median([by[q, s]["mission_time"] for s in seeds])) for q in policies}
    row = f"| {c} | " + " | ".join(f"{med[q]:.1f}" for q in policies)
    if not belief_only and {"del", "greedy_frontier"} <= set(policies):
        faster = sum(by["del", s]["mission_time"] < by["greedy_frontier", s]["mission_time"]
                     for s in seeds)
        ratio_i = med["del"] / med["ideal"] if "ideal" in med else float("nan")
        order = "ideal" in med and "flock" in med and med["ideal"] <= med["del"] < med["flock"]
        row += (f" | {med['del'] / med['greedy_frontier']:.3f} | {faster}/{len(seeds)}"
                f" | {ratio_i:.3f} | {'yes' if order else 'NO'}")
    # Belief error is del's (nan when del was not run).
    be = [x for s in seeds for x in by.get(("del", s), {}).get("belief_error_samples", [])]
    ee = [x for s in seeds for x in by.get(("del", s), {}).get("empathy_error_samples", [])]
    fails = [f"{q}:{s}" for q in policies for s in seeds if not by[q, s]["success"]]
    return (row + f" | {_pct(be, 50):.2f} / {_pct(be, 90):.2f} | {_pct(ee, 50):.2f} / "
            f"{_pct(ee, 90):.2f} | {' '.join(fails) or '-'} |")


def _pct(x: list[float], q: float) -> float:
    return float(np.percentile(x, q)) if len(x) else float("nan")


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--cells", nargs="+", default=list(CELLS))
    p.add_argument("--policies", nargs="+", default=list(POLICIES))
    p.add_argument("--seeds", default="2000-2014", help="a-b range or comma list")
    p.add_argument("--workers", type=int, default=1)
    p.add_argument("--belief", action="store_true", help="belief/empathy error of del only")
    p.add_argument("--json", help="also write every episode's numbers to this file")
    args = p.parse_args(argv)
    seeds = parse_seeds(args.seeds)
    policies = ["del"] if args.belief else args.policies
    print(f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cores, "
          f"Python {platform.python_version()}, numpy {np.__version__}; seeds {args.seeds}")
    head = "| cell | " + " | ".join(f"{q} median s" for q in policies)
    if not args.belief and {"del", "greedy_frontier"} <= set(policies):  # as _row has them
        head += " | del/greedy | del faster | del/ideal | ideal<=del<flock"
    head += " | belief err med / p90 m | empathy err med / p90 m | timeouts |"
    print("\n" + head)
    print("|" + "---|" * (head.count("|") - 1), flush=True)
    pool = ProcessPoolExecutor(args.workers) if args.workers > 1 else None
    results = []
    try:
        for c in args.cells:  # cell by cell, so a long run prints as it goes
            jobs = [(pol, c, s) for pol in policies for s in seeds]
            done = (list(pool.map(episode, jobs, chunksize=1)) if pool
                    else [episode(j) for j in jobs])
            results += done
            print(_row(c, {(r["job"][0], r["job"][2]): r for r in done}, policies, seeds,
                       args.belief), flush=True)
    finally:
        if pool is not None:  # joined here, not raced by interpreter exit
            pool.shutdown()
    if args.json:
        with open(args.json, "w") as f:
            json.dump([{k: v for k, v in r.items() if not k.endswith("_samples")}
                       for r in results], f, indent=1)


if __name__ == "__main__":
    main()
