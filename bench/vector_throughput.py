#!/usr/bin/env python
"""Batched stepping: GossipVectorEnv at E envs vs the single env, MPE2 and VMAS, side by side.

    python bench/vector_throughput.py                  # E = 1, 8, 32, 128
    python bench/vector_throughput.py --quick          # E = 1, 8; short runs
    python bench/vector_throughput.py --envs 1 32 --steps 200

Rows, in one run with random valid actions drawn before timing (macro mode:
uniform over each robot's mask, drawn as the run goes, since masks change):

- ``GossipEnv`` (PettingZoo dict API), primitive mode, ``multi_task`` 50x50 m,
  N = 5, beliefs on (``belief_order=1``), and macro mode on ``laptop`` (N = 3);
- ``GossipVectorEnv`` at each E, the same envs, actions as one ``(E, N)`` array;
- the same macro envs with ``lockstep=True`` (frames of one ``dt``), counting the
  env steps that ended in its frames (CONTINUE frames left out), the other rows' unit;
- MPE2 ``simple_spread`` (parallel API, N = 5; it has no batched form);
- VMAS ``discovery`` (N = 5, discrete actions, CPU) at each E, where VMAS is
  installed (``pip install vmas``; not a dependency of epizoo).

env-steps/s counts one step of one env (E per batched call), agent-steps/s is
that times N. Each figure is the best of ``--repeats`` timed runs after a
warm-up, rows interleaved per repeat so drift hits all alike.
"""

from __future__ import annotations

import os

os.environ["OMP_NUM_THREADS"] = "1"

import argparse  # noqa: E402
import platform  # noqa: E402
import time  # noqa: E402
import warnings  # noqa: E402
from collections.abc import Callable  # noqa: E402

import numpy as np  # noqa: E402

from epizoo.envs.gossip import GossipEnv  # noqa: E402
from epizoo.vector import GossipVectorEnv  # noqa: E402

warnings.filterwarnings("ignore")
N = 5
PRIMITIVE = dict(scenario="multi_task", n_robots=N, width=50.0, height=50.0, max_time=1e6,
                 action_mode="primitive")
MACRO = dict(scenario="laptop", action_mode="macro")
LOCKSTEP_MORE = 5  # a laptop macro step lasts about 5.5 dt: lockstep runs 5x the frames


def single_runner(kw: dict, steps: int) -> tuple[Callable[[], None], int, int]:
    env = GossipEnv(**kw)
    obs, _ = env.reset(seed=0)
    rng = np.random.default_rng(0)
    n = len(env.possible_agents)
    moves = rng.integers(9, size=(steps, n)).tolist()
    state = {"obs": obs}

    def go() -> None:
        seed = 1
        for t in range(steps):
            if not env.agents:
                state["obs"], _ = env.reset(seed=seed)
                seed += 1
            if kw["action_mode"] == "macro":
                acts = {a: int(rng.choice(np.flatnonzero(o["action_mask"])))
                        for a, o in state["obs"].items()}
            else:
                acts = dict(zip(env.possible_agents, moves[t], strict=True))
            state["obs"] = env.step(acts)[0]
    return go, steps, n


def vector_runner(kw: dict, envs: int, steps: int) -> tuple[Callable[[], None], int, int]:
    venv = GossipVectorEnv(num_envs=envs, autoreset=True, **kw)
    venv.reset(seed=0)
    rng = np.random.default_rng(0)
    calls = max(1, steps // envs)
    moves = rng.integers(9, size=(calls, envs, venv.n_agents))

    def go() -> None:
        for t in range(calls):
            a = venv.sample_actions(rng) if kw["action_mode"] == "macro" else moves[t]
            venv.step(a)
    return go, calls * envs, venv.n_agents


def lockstep_runner(kw: dict, envs: int, steps: int
                    ) -> tuple[Callable[[], int], int, int]:
    """Macro mode with ``lockstep=True``: frames of one dt; ``go`` returns how many env
    steps (macro steps, the other rows' unit) ended in its frames."""
    venv = GossipVectorEnv(num_envs=envs, autoreset=True, lockstep=True, **kw)
    venv.reset(seed=0)
    rng = np.random.default_rng(0)
    frames = max(1, LOCKSTEP_MORE * steps // envs)

    def go() -> int:
        ended = 0
        for _ in range(frames):
            _, _, term, trunc, info = venv.step(venv.sample_actions(rng))
            ended += int(np.count_nonzero((info["duration"][:, 0] > 0) | term | trunc))
        return ended
    return go, 0, venv.n_agents


def mpe2_runner(steps: int) -> tuple[Callable[[], None], int, int] | None:
    try:
        from mpe2 import simple_spread_v3 as spread
    except ImportError:
        try:
            from mpe2 import simple_spread_v4 as spread
        except ImportError:
            return None
    env = spread.parallel_env(N=N, continuous_actions=False, max_cycles=10**9)
    env.reset(seed=0)
    rng = np.random.default_rng(0)
    moves = rng.integers(5, size=(steps, N)).tolist()

    def go() -> None:
        for t in range(steps):
            env.step(dict(zip(env.possible_agents, moves[t], strict=True)))
    return go, steps, N


def vmas_runner(envs: int, steps: int) -> tuple[Callable[[], None], int, int] | None:
    try:
        import torch
        import vmas
    except ImportError:
        return None
    torch.set_num_threads(1)
    env = vmas.make_env("discovery", num_envs=envs, device="cpu", continuous_actions=False,
                        n_agents=N, seed=0)
    env.reset()
    calls = max(1, steps // envs)
    g = torch.Generator().manual_seed(0)
    moves = torch.randint(0, 5, (calls, N, envs, 1), generator=g)

    def go() -> None:
        for t in range(calls):
            env.step([moves[t, i] for i in range(N)])
    return go, calls * envs, N


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--quick", action="store_true", help="E = 1, 8 and short runs")
    p.add_argument("--envs", type=int, nargs="*", help="batch sizes E (default 1 8 32 128)")
    p.add_argument("--steps", type=int, help="env-steps per timed run (default 1024; quick 128)")
    p.add_argument("--repeats", type=int, default=2)
    ns = p.parse_args()
    envs = ns.envs or ([1, 8] if ns.quick else [1, 8, 32, 128])
    steps = ns.steps or (128 if ns.quick else 1024)
    if min(envs) < 1 or steps < 1 or ns.repeats < 1:
        p.error(f"--envs {envs}, --steps {steps}, --repeats {ns.repeats}: all must be >= 1")
    rows: dict[str, tuple[Callable[[], int | None], int, int]] = {
        "GossipEnv primitive": single_runner(PRIMITIVE, steps),
        "GossipEnv macro (laptop)": single_runner(MACRO, max(1, steps // 4)),
    }
    for e in envs:
        rows[f"GossipVectorEnv primitive E={e}"] = vector_runner(PRIMITIVE, e, max(steps, e))
    for e in envs:
        rows[f"GossipVectorEnv macro (laptop) E={e}"] = vector_runner(MACRO, e,
                                                                   max(steps // 4, e))
    for e in envs:
        rows[f"GossipVectorEnv macro (laptop) E={e} lockstep"] = lockstep_runner(
            MACRO, e, max(steps // 4, e))
    mpe = mpe2_runner(steps)
    if mpe:
        rows["MPE2 simple_spread (parallel)"] = mpe
    vmas_rows = {f"VMAS discovery E={e}": vmas_runner(e, max(steps, e)) for e in envs}
    rows.update({k: v for k, v in vmas_rows.items() if v is not None})
    best: dict[str, float] = {}
    for go, _, _ in rows.values():  # warm-up
        go()
    for _ in range(ns.repeats):
        for name, (go, count, _) in rows.items():
            t0 = time.perf_counter()
            done = go()  # a lockstep row counts the env steps that ended
            rate = (done or count) / (time.perf_counter() - t0)
            best[name] = max(best.get(name, 0.0), rate)
    print(f"machine: {platform.machine()}, {os.cpu_count()} CPUs, Python "
          f"{platform.python_version()}, numpy {np.__version__}, one thread; best of "
          f"{ns.repeats}, {steps} env-steps per primitive run; VMAS "
          f"{'installed' if any(vmas_rows.values()) else 'not installed (rows left out)'}")
    base = {"primitive": best["GossipEnv primitive"], "macro": best["GossipEnv macro (laptop)"]}
    print("\n| row | N | env-steps/s | agent-steps/s | x single env |")
    print("|---|---|---|---|---|")
    for name, (_, _, n) in rows.items():
        kind = "macro" if "macro" in name else "primitive"
        ratio = (f"{best[name] / base[kind]:.2f}" if name.startswith("Gossip") else "-")
        print(f"| {name} | {n} | {best[name]:.1f} | {best[name] * n:.1f} | {ratio} |")


if __name__ == "__main__":
    main()
