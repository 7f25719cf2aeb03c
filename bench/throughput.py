#!/usr/bin/env python
"""Step throughput of epizoo/gossip-v0 by belief order, with MPE2 simple_spread_v3 as a baseline.

Measures env-steps/s and agent-steps/s (= env-steps/s x N) with random valid
primitive actions on the 50x50 m ``multi_task`` map, render off, for
``belief_order`` 0 (epistemic layer off: the bare simulator), 1 (first-order
belief/empathy particles, the env's default) and 2 (plus second-order particles).

For each N the envs of all measured orders are built side by side and stepped
through the *same* pre-generated joint actions (drawn once with a seeded numpy
Generator before timing, so action sampling is not measured); the timed runs are
interleaved (repeat 1 of every order, then repeat 2, ...; the order of the envs
rotates between repeats) so slow drift of the machine hits all orders alike.
Resets are timed whenever an episode ends (``max_time`` is huge, so they are
rare). Each number is the best of ``--repeats`` timed runs of ``--steps`` steps
after a 100-step warm-up, timed with ``time.perf_counter``.

A belief-model section measures ``belief_order=1`` with ``belief_model="plan"``
(primitive mode's default) and ``"rollout"`` (macro mode's default) side by side at the
MPE2 team sizes.

The scaling section reports the per-step cost of beliefs,
``1/steps_per_s(order k) - 1/steps_per_s(order 0)`` seconds per step, for
k = 1, 2 and N = 2, 3, 4, 6, 8, 12, 16, and fits ``cost ~ a * N**p`` by least
squares on log-log axes (``numpy.polyfit``). Differences <= 0 (noise) are
reported and left out of the fit.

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
import math  # noqa: E402
import platform  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from collections.abc import Callable, Sequence  # noqa: E402
from importlib import metadata  # noqa: E402

import numpy as np  # noqa: E402
import pettingzoo  # noqa: E402
from gymnasium import spaces  # noqa: E402

import epizoo  # noqa: E402, F401  (registers epizoo/gossip-v0)

try:
    from mpe2 import simple_spread_v3
except ImportError:  # mpe2 >= 1.2 renamed it; optional baseline: pip install "epizoo[bench]"
    try:
        from mpe2 import simple_spread_v4 as simple_spread_v3
    except ImportError:
        simple_spread_v3 = None

WARMUP_STEPS = 100
MAP_SIZE = 50.0
MAX_TIME = 1e6  # simulated seconds; float, and long enough that resets are rare
ORDERS = (0, 1, 2)  # belief_order values, in table-column order
DEFAULT_ORDER = 1  # the env's default belief_order

FULL_N = (2, 3, 5, 8, 16)
FULL_ORDERS = (0, 1, 2)
FULL_MPE2_N = (3, 8)
FULL_SCALE_N = (2, 3, 4, 6, 8, 12, 16)
QUICK_N = (2, 5)
QUICK_ORDERS = (0, 1)
QUICK_MPE2_N = (3,)
QUICK_SCALE_N = (2, 4, 8)
QUICK_SCALE_STEPS = 150

TARGET_N5_ENV_STEPS = 2000.0  # for belief_order=0 (the bare simulator)
TARGET_N8_BELIEF_RATIO = 0.5  # N=8: env-steps/s(order 1) >= 0.5 x env-steps/s(order 0)
TARGET_EXPONENT = {1: 2.0, 2: 3.0}  # cost of beliefs ~ a * N**p with p <~ target

HEADER = ("| N | env-steps/s b=0 | env-steps/s b=1 | env-steps/s b=2 | agent-steps/s b=0 | "
          "agent-steps/s b=1 | agent-steps/s b=2 | MPE2 agent-steps/s | ratio b=0 | "
          "ratio b=1 |")
SCALE_HEADER = ("| N | steps/s b=0 | steps/s b=1 | steps/s b=2 | cost b=1 (us/step) | "
                "cost b=2 (us/step) |")

Result = dict[str, float]  # {"env": env-steps/s, "agent": agent-steps/s, "resets": count}


# -- environments ---------------------------------------------------------------------
def make_epizoo(n: int, belief_order: int, belief_model: str | None = None):
    return pettingzoo.make("parallel", "epizoo/gossip-v0", scenario="multi_task", n_robots=n,
                           action_mode="primitive", width=MAP_SIZE, height=MAP_SIZE,
                           max_time=MAX_TIME, render_mode=None, belief_order=belief_order,
                           belief_model=belief_model)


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


def measure_side_by_side(makers: dict[object, Callable[[], object]], n: int, steps: int,
                         repeats: int, seed: int) -> dict[object, Result]:
    """Best-of-``repeats`` env-steps/s and agent-steps/s for each env in ``makers``.

    All envs get the same warm-up and timed joint actions (so their action spaces must
    match) and the same reset seeds; timed runs are interleaved across the envs.
    """
    envs = {key: make() for key, make in makers.items()}
    first = next(iter(envs.values()))
    for key, env in envs.items():
        if list(env.possible_agents) != list(first.possible_agents) or any(
                env.action_space(a) != first.action_space(a) for a in first.possible_agents):
            raise ValueError(f"{key}: action spaces differ; cannot share pre-generated actions")
    rng = np.random.default_rng(seed)
    warmup = pregenerate(first, WARMUP_STEPS, rng)
    timed = [pregenerate(first, steps, rng) for _ in range(repeats)]
    episodes = {key: [0] for key in envs}
    best = {key: float("inf") for key in envs}
    keys = list(envs)
    for key, env in envs.items():
        env.reset(seed=seed)
        run(env, warmup, seed, episodes[key])
    for r, actions in enumerate(timed):
        for key in keys[r % len(keys):] + keys[:r % len(keys)]:
            t0 = time.perf_counter()
            run(envs[key], actions, seed, episodes[key])
            best[key] = min(best[key], time.perf_counter() - t0)
    for env in envs.values():
        env.close()
    return {key: {"env": steps / best[key], "agent": steps / best[key] * n,
                  "resets": float(episodes[key][0])} for key in keys}


def measure_orders(n: int, orders: Sequence[int], steps: int, repeats: int,
                   seed: int) -> dict[int, Result]:
    """``measure_side_by_side`` over epizoo envs with the given belief orders."""
    makers = {k: (lambda k=k: make_epizoo(n, k)) for k in orders}
    return measure_side_by_side(makers, n, steps, repeats, seed)


def measure_models(n: int, steps: int, repeats: int, seed: int) -> dict[str, Result]:
    """belief_order=1 with each belief model side by side (primitive mode's default is
    ``"plan"``; ``"rollout"``, macro mode's default, simulates the team convention)."""
    makers = {m: (lambda m=m: make_epizoo(n, 1, m)) for m in ("plan", "rollout")}
    return measure_side_by_side(makers, n, steps, repeats, seed)


def measure_mpe2(n: int, steps: int, repeats: int, seed: int) -> Result:
    return measure_side_by_side({"mpe2": lambda: make_mpe2(n)}, n, steps, repeats, seed)["mpe2"]


def log_progress(label: str, n: int, res: dict[object, Result]) -> None:
    parts = [f"{key}: {r['env']:.1f} env-steps/s ({r['resets']:.0f} resets)"
             for key, r in res.items()]
    print(f"{label} N={n}: " + "; ".join(parts), file=sys.stderr, flush=True)


# -- analysis -------------------------------------------------------------------------
def belief_costs(scale: dict[int, dict[int, Result]], order: int) -> dict[int, float]:
    """Seconds per env-step that belief order ``order`` adds over order 0, per N."""
    return {n: 1.0 / res[order]["env"] - 1.0 / res[0]["env"]
            for n, res in sorted(scale.items()) if order in res and 0 in res}


def fit_power_law(costs: dict[int, float]) -> tuple[float, float, list[int], list[int]] | None:
    """Least-squares ``log cost = log a + p log N`` over the N with cost > 0.

    Returns ``(a, p, used, excluded)`` (``a`` in seconds per step), or None with fewer
    than two positive costs.
    """
    used = [n for n, c in costs.items() if c > 0]
    excluded = [n for n, c in costs.items() if not c > 0]
    if len(used) < 2:
        return None
    p, log_a = np.polyfit(np.log(used), np.log([costs[n] for n in used]), 1)
    return math.exp(log_a), float(p), used, excluded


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


def cell(res: dict[int, Result] | None, order: int, field: str) -> str:
    return fmt(res[order][field]) if res and order in res else ""


def ratio_cell(res: dict[int, Result] | None, order: int, m: Result | None) -> str:
    return f"{res[order]['agent'] / m['agent']:.2f}" if res and order in res and m else ""


def report(ep: dict[int, dict[int, Result]], mp: dict[int, Result],
           scale: dict[int, dict[int, Result]], args, mpe2_note: str | None,
           models: dict[int, dict[str, Result]] | None = None) -> str:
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
        "- b = belief_order: 0 = epistemic layer off (bare simulator, \"primitive mode\"), "
        "1 = first-order belief/empathy particles (default), 2 = plus second-order particles; "
        "the orders of one N are measured side by side on the same pre-generated actions; "
        f"belief orders measured: {', '.join(map(str, args.orders))}",
        "- ratio b=k = epizoo agent-steps/s with belief_order=k / MPE2 agent-steps/s",
        "",
        HEADER,
        "|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for n in sorted(set(ep) | set(mp)):
        e, m = ep.get(n), mp.get(n)
        lines.append(f"| {n} | {cell(e, 0, 'env')} | {cell(e, 1, 'env')} | {cell(e, 2, 'env')} | "
                     f"{cell(e, 0, 'agent')} | {cell(e, 1, 'agent')} | {cell(e, 2, 'agent')} | "
                     f"{fmt(m and m['agent'])} | {ratio_cell(e, 0, m)} | {ratio_cell(e, 1, m)} |")

    # -- scaling of the cost of beliefs
    reused = sorted(n for n in scale if n in ep and scale[n] is ep[n])
    lines += [
        "",
        "### Cost of beliefs vs N",
        "",
        "cost b=k = 1/steps_per_s(belief_order=k) - 1/steps_per_s(belief_order=0), in "
        f"microseconds per env-step; best of {args.repeats} x {args.scale_steps} steps"
        + (f" (N={', '.join(map(str, reused))}: same measurements as the table above)"
           if reused else ""),
        "",
        SCALE_HEADER,
        "|---:|---:|---:|---:|---:|---:|",
    ]
    costs = {k: belief_costs(scale, k) for k in (1, 2)}
    for n in sorted(scale):
        s = scale[n]
        cost_cells = []
        for k in (1, 2):
            c = costs[k].get(n)
            cost_cells.append("" if c is None else f"{c * 1e6:.1f}"
                              + ("" if c > 0 else " (<= 0: noise, excluded from fit)"))
        lines.append(f"| {n} | {cell(s, 0, 'env')} | {cell(s, 1, 'env')} | {cell(s, 2, 'env')} | "
                     f"{cost_cells[0]} | {cost_cells[1]} |")
    lines += ["", "Power-law fit cost ~ a * N^p (numpy.polyfit on log N, log cost):"]
    for k in (1, 2):
        target = f"target order {k}: p <~ {TARGET_EXPONENT[k]:g}"
        fit = fit_power_law(costs[k]) if costs[k] else None
        if fit is None:
            why = ("not measured" if not costs[k]
                   else "fewer than 2 N with a positive cost difference")
            lines.append(f"- belief_order={k}: fitted exponent p = n/a ({why}); {target}")
            continue
        a, p, used, excluded = fit
        ok = p <= TARGET_EXPONENT[k]
        lines.append(
            f"- belief_order={k}: fitted exponent p = {p:.2f}, a = {a * 1e6:.2f} us "
            f"(fit over N = {', '.join(map(str, used))}"
            + (f"; excluded N = {', '.join(map(str, excluded))}: cost difference <= 0, noise"
               if excluded else "")
            + f"); {target}: {'PASS' if ok else 'FAIL'}")

    # -- belief models
    if models:
        lines += ["", "### Belief model (belief_order=1)", "",
                  "`plan` (primitive mode's default: announced plans, then parked) and "
                  "`rollout` (macro mode's default: the common-belief rollout of the team "
                  "convention, advanced every step) measured side by side",
                  "", "| N | env-steps/s plan | env-steps/s rollout | rollout / plan | "
                  "ratio to MPE2 plan | ratio to MPE2 rollout |", "|---:|---:|---:|---:|---:|---:|"]
        for n, r in sorted(models.items()):
            m = mp.get(n)
            to_m = [f"{r[k]['agent'] / m['agent']:.2f}" if m else "" for k in ("plan", "rollout")]
            lines.append(f"| {n} | {r['plan']['env']:.1f} | {r['rollout']['env']:.1f} | "
                         f"{r['rollout']['env'] / r['plan']['env']:.2f} | {to_m[0]} | {to_m[1]} |")

    # -- targets
    lines += ["", "Targets:"]
    if 5 in ep and 0 in ep[5]:
        ok = ep[5][0]["env"] >= TARGET_N5_ENV_STEPS
        extra = f"; belief_order=1: {ep[5][1]['env']:.1f}" if 1 in ep[5] else ""
        lines.append(f"- N=5 env-steps/s (belief_order=0) >= {TARGET_N5_ENV_STEPS:.0f}: "
                     f"{'PASS' if ok else 'FAIL'} ({ep[5][0]['env']:.1f}{extra})")
    else:
        lines.append(f"- N=5 env-steps/s (belief_order=0) >= {TARGET_N5_ENV_STEPS:.0f}: "
                     "not measured")
    if 8 in ep and 0 in ep[8] and 8 in mp:
        e0, m = ep[8][0]["agent"], mp[8]["agent"]
        ok = e0 >= m
        extra = (f"; default belief_order=1: {ep[8][1]['agent']:.1f}, ratio "
                 f"{ep[8][1]['agent'] / m:.2f}" if 1 in ep[8] else "")
        lines.append(f"- N=8 agent-steps/s epizoo (belief_order=0, primitive mode) >= MPE2: "
                     f"{'PASS' if ok else 'FAIL'} ({e0:.1f} vs {m:.1f}, ratio {e0 / m:.2f}{extra})")
    else:
        lines.append("- N=8 agent-steps/s epizoo (belief_order=0, primitive mode) >= MPE2: "
                     "not measured")
    n8 = next((src[8] for src in (ep, scale) if 8 in src and {0, 1} <= set(src[8])), None)
    label = (f"- N=8: belief_order=1 env-steps/s >= {TARGET_N8_BELIEF_RATIO:g} x "
             "belief_order=0")
    if n8 is None:
        lines.append(f"{label}: not measured")
    else:
        r = n8[1]["env"] / n8[0]["env"]
        ok = r >= TARGET_N8_BELIEF_RATIO
        lines.append(f"{label}: {'PASS' if ok else 'FAIL'} (ratio {r:.2f}: "
                     f"{n8[1]['env']:.1f} vs {n8[0]['env']:.1f})")
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--quick", action="store_true",
                        help="short run: N in (2, 5) with belief orders 0 and 1, 200 steps, "
                             "1 repeat, MPE2 at N=3 only; scaling at N in (2, 4, 8), 150 steps")
    parser.add_argument("--steps", type=int, default=None,
                        help="timed steps per repeat (default 2000; 200 with --quick)")
    parser.add_argument("--scale-steps", type=int, default=None,
                        help="timed steps per repeat in the scaling section "
                             f"(default --steps; {QUICK_SCALE_STEPS} with --quick)")
    parser.add_argument("--repeats", type=int, default=None,
                        help="timed runs per measurement, best kept (default 3; 1 with --quick)")
    parser.add_argument("--seed", type=int, default=0, help="seed for actions and resets")
    parser.add_argument("--out", default=None, help="also write the markdown report here")
    args = parser.parse_args(argv)
    if args.steps is None:
        args.steps = 200 if args.quick else 2000
    if args.scale_steps is None:
        args.scale_steps = QUICK_SCALE_STEPS if args.quick else args.steps
    if args.repeats is None:
        args.repeats = 1 if args.quick else 3
    if args.steps < 1 or args.scale_steps < 1 or args.repeats < 1:
        parser.error("--steps, --scale-steps and --repeats must be >= 1")
    ns = QUICK_N if args.quick else FULL_N
    args.orders = QUICK_ORDERS if args.quick else FULL_ORDERS
    mpe2_ns = QUICK_MPE2_N if args.quick else FULL_MPE2_N
    scale_ns = QUICK_SCALE_N if args.quick else FULL_SCALE_N

    ep: dict[int, dict[int, Result]] = {}
    for n in ns:
        ep[n] = measure_orders(n, args.orders, args.steps, args.repeats, args.seed)
        log_progress("epizoo belief_order", n, ep[n])

    scale: dict[int, dict[int, Result]] = {}
    for n in scale_ns:
        if n in ep and args.scale_steps == args.steps and set(ORDERS) <= set(ep[n]):
            scale[n] = ep[n]  # identical protocol: reuse the main-table measurement
            continue
        scale[n] = measure_orders(n, ORDERS, args.scale_steps, args.repeats, args.seed)
        log_progress("scaling belief_order", n, scale[n])

    mp: dict[int, Result] = {}
    mpe2_note = None
    if simple_spread_v3 is None:
        mpe2_note = "skipped (mpe2 not installed; pip install 'epizoo[bench]')"
        print(f"MPE2 baseline {mpe2_note}")
    else:
        for n in mpe2_ns:
            mp[n] = measure_mpe2(n, args.steps, args.repeats, args.seed)
            log_progress("MPE2", n, {"mpe2": mp[n]})
        for n in mpe2_ns:
            if n in ep:
                ratios = ", ".join(f"belief_order={k}: {ep[n][k]['agent'] / mp[n]['agent']:.2f}"
                                   for k in args.orders)
                print(f"ratio epizoo/MPE2 agent-steps/s at N={n}: {ratios}")
            else:
                print(f"ratio epizoo/MPE2 at N={n}: epizoo not measured at this N")

    models = {}
    for n in mpe2_ns:
        models[n] = measure_models(n, args.steps, args.repeats, args.seed)
        log_progress("belief_model", n, models[n])

    text = report(ep, mp, scale, args, mpe2_note, models)
    print()
    print(text, end="")
    if args.out:
        with open(args.out, "w", encoding="utf-8") as f:
            f.write(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
