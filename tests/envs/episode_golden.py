"""Golden episodes for the exact speedups of issue 13: every preset, action mode, belief
order and belief model, and one mission of every scripted planner, hashed per episode.

``python -m tests.envs.episode_golden`` rewrites ``tests/data/episode_golden.json``. It
was first run on main *before* the single-env speedups (straight-line path shortcut,
cached grid graphs, ...), so the test comparing against it proves that they changed no
episode: not an observation, reward, termination, info or state value, nor any metric
of a planner's mission (wall-clock latencies aside), bit for bit.

Env episodes use :func:`tests.envs.rollout.rollout_digest` (seeded random valid
actions, so they depend on the env alone); planner missions hash every step's true
positions and the final metrics of ``run_episode``.
"""

from __future__ import annotations

import hashlib
import json
import sys
from pathlib import Path

import numpy as np

from epizoo.config import PRESETS
from epizoo.policies import base
from tests.envs.rollout import feed_digest, rollout_digest

GOLDEN = Path(__file__).resolve().parents[1] / "data" / "episode_golden.json"
MODES = ("primitive", "waypoint", "macro")
STEPS = {"primitive": 60, "waypoint": 30, "macro": 10}
# (preset, mode, env args) with the env's default belief order and model ...
ENV_CASES = [(p, m, {}) for p in sorted(PRESETS) for m in MODES]
# ... and the other belief orders and models where beliefs matter most.
ENV_CASES += [(p, m, {"belief_order": b}) for p in ("multi_task", "hetero") for m in MODES
              for b in (0, 2) if b or m != "macro"]  # macro mode needs beliefs
ENV_CASES += [(p, m, {"belief_model": "plan" if m == "macro" else "rollout"})
              for p in ("multi_task", "hetero", "coverage") for m in MODES]
ENV_CASES += [("coverage", m, {"n_faults": 2}) for m in MODES]
# One mission of every scripted planner of the gossip env on a preset it is made for.
MISSION_CASES = [("del", "multi_task"), ("del", "hetero"), ("del", "coverage"),
                 ("ideal", "multi_task"), ("random", "laptop"), ("flock", "laptop"),
                 ("greedy_frontier", "multi_task"), ("heuristic", "single_task"),
                 ("rendezvous", "single_task"), ("mcts", "mtsp"), ("mtsp_backtrack", "mtsp"),
                 ("mtsp_epistemic", "mtsp")]
WALL_CLOCK = ("decision_latency", "view_latency", "wall_time")


def env_key(preset: str, mode: str, args: dict, seed: int) -> str:
    return f"env|{preset}|{mode}|{json.dumps(args, sort_keys=True)}|{seed}"


def env_digest(preset: str, mode: str, args: dict, seed: int) -> str:
    args = dict(args)
    order = args.pop("belief_order", 1)
    return rollout_digest(preset, mode, seed, steps=STEPS[mode], belief_order=order, **args)


def mission_digest(policy: str, preset: str, seed: int) -> str:
    """sha256 over every step's true positions, then the mission metrics (not latencies)."""
    env = base.make_env(policy, preset)
    team = base.make_team(policy, env)
    h = hashlib.sha256()
    metrics = base.run_episode(env, team, seed=seed,
                               on_step=lambda e: h.update(e.world.positions.tobytes()))
    for key in sorted(set(metrics) - set(WALL_CLOCK)):
        h.update(key.encode())
        value = metrics[key]
        feed_digest(h, value if isinstance(value, dict) else np.asarray(value, dtype=np.float64))
    return h.hexdigest()


def compute() -> dict[str, str]:
    out = {env_key(p, m, a, s): env_digest(p, m, a, s) for p, m, a in ENV_CASES for s in (0, 1)}
    out.update({f"mission|{pol}|{p}|0": mission_digest(pol, p, 0) for pol, p in MISSION_CASES})
    return out


if __name__ == "__main__":
    GOLDEN.parent.mkdir(exist_ok=True)
    GOLDEN.write_text(json.dumps(compute(), indent=1, sort_keys=True) + "\n")
    print(f"wrote {GOLDEN}", file=sys.stderr)
