"""Golden episodes for the mission refactor: rewards, ends and motion, hashed per episode.

``python -m tests.core.mission_golden`` rewrites ``tests/data/mission_golden.json``;
it was first run on main *before* termination, success and reward moved into
per-scenario mission objects, so the test comparing against it proves the
existing presets kept their behaviour bit for bit.

The driver is a test harness (it reads the true world to steer, in
``primitive`` mode, without beliefs), so the hashes depend only on the world's
dynamics and the mission rules, not on any planner or particle code that other
work may change. Each step hashes the team reward, terminations, truncations,
the info fields ``success``, ``mission_time``, ``tasks_done``, ``coverage``
and the robots' true positions (raw float64 bytes).
"""

from __future__ import annotations

import hashlib
import json
import sys
from pathlib import Path

import numpy as np

from epizoo.config import PRESETS
from epizoo.envs.actions import DIRECTIONS
from epizoo.envs.gossip import GossipEnv

GOLDEN = Path(__file__).resolve().parents[1] / "data" / "mission_golden.json"
# Open, small variants so the driver actually finishes some missions (success and bonus).
EASY = dict(n_obstacles=(0, 0), coverage_required=False, max_time=300.0)
# ``mtsp`` is left out on purpose: issue 11 redefines that preset (depots, faults, rules).
KEPT = sorted(p for p in PRESETS if not p.startswith("mtsp"))
CASES = [(p, {}) for p in KEPT] + [(p, EASY) for p in KEPT]
STEPS = 400


def _drive(env: GossipEnv, rng: np.random.Generator) -> dict[str, int]:
    """Head for the nearest unfinished task, then home; a random move one step in five."""
    w = env.world
    open_tasks = np.flatnonzero(~w.tasks.done)
    out = {}
    for i, a in enumerate(env.agents):
        if rng.random() < 0.2:
            out[a] = int(rng.integers(len(DIRECTIONS)))
            continue
        goal = (w.tasks.pos[open_tasks[np.argmin(np.hypot(*(w.tasks.pos[open_tasks]
                                                              - w.positions[i]).T))]]
                if len(open_tasks) else w.home)
        d = goal - w.positions[i]
        if np.hypot(*d) < 0.5:
            out[a] = 0
            continue
        out[a] = 1 + int(np.argmax(DIRECTIONS[1:] @ d))
    return out


def episode_digest(preset: str, overrides: dict, seed: int) -> str:
    env = GossipEnv(preset, action_mode="primitive", belief_order=0, **overrides)
    _, infos = env.reset(seed=seed)
    rng = np.random.default_rng(seed + 1000)
    h = hashlib.sha256()
    for _ in range(STEPS):
        if not env.agents:
            break
        _, rew, term, trunc, infos = env.step(_drive(env, rng))
        a = env.possible_agents[0]
        info = infos[a]
        h.update(np.array([rew[a], term[a], trunc[a], info["success"], info["mission_time"],
                           info["tasks_done"], info["coverage"]], dtype=np.float64).tobytes())
        h.update(env.world.positions.tobytes())
    return h.hexdigest()


def compute() -> dict[str, str]:
    return {f"{p}|{json.dumps(o, sort_keys=True)}|{s}": episode_digest(p, o, s)
            for p, o in CASES for s in (0, 1)}


if __name__ == "__main__":
    GOLDEN.parent.mkdir(exist_ok=True)
    GOLDEN.write_text(json.dumps(compute(), indent=1, sort_keys=True) + "\n")
    print(f"wrote {GOLDEN}", file=sys.stderr)
