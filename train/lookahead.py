"""A teacher improved by one step of policy rollout, for ``train/imitate.py --lookahead-from``.

At a decision, each deciding robot's candidate macros are scored by playing the rest of
the episode in a copy of the env with the base teacher (``del``) for everyone, from the
candidate on; the label is the candidate of least mission time (an unsuccessful episode
scores ``max_time`` more), the base teacher's own macro on ties. Robots that decide at
the same step are improved one after the other, each scored with the earlier ones' new
macros fixed, so the joint choice scores no worse than the base teacher's (a rollout
algorithm: Bertsekas, *Rollout, Policy Iteration, and Distributed Reinforcement
Learning*, 2020, Ch. 2).

**This teacher is privileged.** Its copies of the env hold the true state of the world
and of every teammate, which no robot has; that is why it can beat the planner it
starts from. The *student* still reads its own observation only (``imitate.Labeled``'s
rule), so the policy it learns is decentralized; only its labels were computed with
hindsight. Cost: one rollout per candidate macro per deciding robot (on ``laptop`` about
45x an ordinary teacher episode: 500 student-driven episodes took 1,839 s against 41 s on
two processes).

    python train/lookahead.py --scenario laptop --seeds 40000 40050   # teacher vs its base
"""

from __future__ import annotations

import copy
import math
import os
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

os.environ.setdefault("OMP_NUM_THREADS", "1")  # before numpy: one thread per process
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # run as a script from anywhere

import numpy as np  # noqa: E402

from epizoo.config import parse_overrides  # noqa: E402
from epizoo.policies import base  # noqa: E402


def team_actions(env: Any, team: dict[str, base.Policy], obs: dict, infos: dict
                 ) -> dict[str, int]:
    """Every live robot's macro from its policy (a view only for those deciding, as
    :func:`epizoo.policies.base.run_episode` gives)."""
    out = {}
    for a in env.agents:
        view = env.agent_view(a) if infos[a]["decision"] > 0 else None
        out[a] = int(team[a].act(obs[a], view))
    return out


def score(env: Any, team: dict[str, base.Policy], obs: dict, infos: dict,
          first: dict[str, int], bound: float = math.inf) -> float:
    """Mission time of the rest of the episode: ``first`` overrides the team's macros at
    this step (the team still acts, so its state follows), then the team plays alone.
    An unsuccessful episode scores its time plus ``max_time``. Stops early, with a score
    ``>= bound``, once the time reaches ``bound`` (it cannot end below it then). Changes
    ``env`` and ``team``: pass copies."""
    max_time = env.spec.world.max_time
    acts = {**team_actions(env, team, obs, infos), **first}
    while True:
        obs, _, _, _, infos = env.step(acts)
        info = next(iter(infos.values()))
        if not env.agents or info["mission_time"] >= max_time - 1e-9:
            return info["mission_time"] + (0.0 if info["success"] else max_time)
        if info["mission_time"] >= bound:
            return info["mission_time"]
        acts = team_actions(env, team, obs, infos)


def improved_actions(env: Any, team: dict[str, base.Policy], obs: dict, infos: dict
                     ) -> tuple[dict[str, int], list[str]]:
    """``(macros, improved)``: the team's macros at this step with each robot that has a
    choice replaced by its rollout-best one, and those robots, in agent order. The team
    acts in ``env`` (its state follows the episode as in ``run_episode``); the rollouts
    run in copies taken before it acted."""
    deciders = [a for a in env.agents if infos[a]["decision"] > 0
                and int(np.asarray(obs[a]["action_mask"]).sum()) > 1]
    snapshot = copy.deepcopy((env, team, obs, infos)) if deciders else None
    acts = team_actions(env, team, obs, infos)
    fixed: dict[str, int] = {}
    best_score = math.nan
    for k, a in enumerate(deciders):
        if k == 0:  # the base teacher's joint choice, scored once
            best_score = _score_copy(snapshot, {})
        best = acts[a]
        for c in np.flatnonzero(np.asarray(obs[a]["action_mask"])):
            if int(c) == acts[a]:
                continue  # its score is best_score (the fixed choices so far, then the base)
            s = _score_copy(snapshot, {**fixed, a: int(c)}, bound=best_score)
            if s < best_score - 1e-9:
                best, best_score = int(c), s
        fixed[a] = best
    return {**acts, **fixed}, deciders


def _score_copy(snapshot: tuple, first: dict[str, int], bound: float = math.inf) -> float:
    env, team, obs, infos = copy.deepcopy(snapshot)
    return score(env, team, obs, infos, first, bound)


def play(env: Any, team: dict[str, base.Policy], seed: int,
         on_decision: Callable[[str, dict, int], int]) -> dict[str, Any]:
    """One episode in which each improved decision goes through ``on_decision(agent, obs,
    label) -> macro to play`` (it records the label, and may let a student drive).
    Returns ``{"success": bool, "mission_time": float}``."""
    base.prepare_team(env, team, seed)
    obs, infos = env.reset(seed=seed)
    max_steps = int(math.ceil(env.spec.world.max_time / env.spec.world.dt)) + 10
    info = next(iter(infos.values()))
    for _ in range(max_steps):
        if not env.agents:
            break
        acts, deciders = improved_actions(env, team, obs, infos)
        for a in deciders:
            acts[a] = on_decision(a, obs[a], acts[a])
        obs, _, _, _, infos = env.step(acts)
        info = next(iter(infos.values()))
    return {"success": bool(info["success"]), "mission_time": float(info["mission_time"])}


def main(argv: list[str] | None = None) -> None:
    """Score the rollout-improved teacher against its base teacher on map seeds: one CSV
    row per seed (``python train/lookahead.py --scenario laptop --seeds 40000 40050``)."""
    import argparse
    import csv

    p = argparse.ArgumentParser(description=main.__doc__.split("\n")[0])
    p.add_argument("--scenario", default="laptop")
    p.add_argument("--teacher", default="del")
    p.add_argument("--seeds", nargs=2, type=int, default=[40_000, 40_050], metavar=("LO", "HI"))
    p.add_argument("--override", action="append", default=[], metavar="FIELD=VALUE")
    args = p.parse_args(argv)
    overrides = parse_overrides(args.override)
    env = base.make_env(args.teacher, args.scenario, **overrides)
    team = base.make_team(args.teacher, env)
    out = csv.writer(sys.stdout)
    out.writerow(["map_seed", f"{args.teacher}_s", "lookahead_teacher_s", "lookahead_success"])
    for s in range(*args.seeds):
        plain = base.run_episode(env, team, seed=s)["mission_time"]
        improved = play(env, team, s, lambda agent, obs, label: label)
        out.writerow([s, plain, improved["mission_time"], improved["success"]])
        sys.stdout.flush()


if __name__ == "__main__":
    main()
