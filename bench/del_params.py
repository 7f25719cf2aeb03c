#!/usr/bin/env python
"""``del`` parameter variants on the same maps, paired: what a rule change is worth.

Runs ``del`` with every variant (a JSON object of planner parameters; ``{}`` is the
defaults) on every seed of every cell, and prints one row per cell and variant: the
median mission time, the geometric mean over seeds of the mission-time ratio to the
*first* variant, the seeds where it is faster / slower than the first, and the
successes. Pairing by seed removes the map-to-map spread that makes medians of
different seed sets disagree (see ``docs/results/del_vs_greedy.md``).

    python bench/del_params.py --cells multi_task/3 hetero/5/1 --seeds 14000-14029 \\
        --variants '{"believed_margin": null}' '{}'

Cells are ``preset/N`` or ``preset/N/faults`` as in ``bench/del_vs_greedy.py``.
Mission times are simulated seconds: they do not depend on the machine's load.
"""

from __future__ import annotations

import os

os.environ["OMP_NUM_THREADS"] = "1"

import argparse  # noqa: E402
import json  # noqa: E402
import math  # noqa: E402
import platform  # noqa: E402
import sys  # noqa: E402
from concurrent.futures import ProcessPoolExecutor  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))
from del_vs_greedy import parse_cell, parse_seeds  # noqa: E402


def episode(job: tuple[str, int, dict]) -> tuple[float, bool]:
    """(mission time, success) of ``del`` with parameters ``params`` on one seed."""
    from epizoo.policies import make_env, make_team, run_episode

    cell, seed, params = job
    preset, over = parse_cell(cell)
    env = make_env("del", preset, **over)
    m = run_episode(env, make_team("del", env, **params), seed=seed)
    return float(m["mission_time"]), bool(m["success"])


def paired_rows(cell: str, variants: list[dict], results: list[list[tuple[float, bool]]]
                ) -> list[str]:
    """Markdown rows of one cell: each variant against the first, seed by seed."""
    base = np.array([t for t, _ in results[0]])
    rows = []
    for params, res in zip(variants, results, strict=True):
        t = np.array([x for x, _ in res])
        ratio = math.exp(float(np.mean(np.log(t / base))))
        rows.append(f"| {cell} | `{json.dumps(params)}` | {np.median(t):.2f} | {ratio:.3f} | "
                    f"{int((t < base).sum())} / {int((t > base).sum())} | "
                    f"{sum(ok for _, ok in res)}/{len(res)} |")
    return rows


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--cells", nargs="+", required=True)
    p.add_argument("--seeds", required=True, help="a-b range or comma list")
    p.add_argument("--variants", nargs="+", required=True,
                   help="JSON objects of del parameters; the first is the reference")
    p.add_argument("--workers", type=int, default=1)
    args = p.parse_args(argv)
    try:
        variants = [json.loads(v) for v in args.variants]
    except json.JSONDecodeError as e:
        p.error(f"--variants: {e}; allowed: JSON objects such as '{{}}' or "
                "'{\"believed_margin\": null}'")
    bad = [v for v in variants if not isinstance(v, dict)]
    if bad:
        p.error(f"--variants {bad} are not JSON objects; allowed: e.g. '{{}}'")
    for c in args.cells:
        parse_cell(c)  # a bad cell fails before any episode runs
    seeds = parse_seeds(args.seeds)
    print(f"machine: {platform.machine()}, {os.cpu_count()} cores, Python "
          f"{platform.python_version()}; seeds {args.seeds}; ratio: geometric mean over "
          "seeds of mission time / the first variant's\n")
    print("| cell | variant | median s | ratio | faster / slower | success |")
    print("|---|---|---:|---:|---:|---:|", flush=True)
    pool = ProcessPoolExecutor(args.workers) if args.workers > 1 else None
    try:
        for cell in args.cells:
            results = []
            for v in variants:
                jobs = [(cell, s, v) for s in seeds]
                results.append(list(pool.map(episode, jobs)) if pool
                               else [episode(j) for j in jobs])
            print("\n".join(paired_rows(cell, variants, results)), flush=True)
    finally:
        if pool is not None:
            pool.shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
