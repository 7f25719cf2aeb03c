"""Honesty: a policy's actions are a function of its own ``(obs, view)`` stream only.

For every registered policy, record each robot's ``(obs, view, action)``
during a real episode, delete the env, then feed the streams into fresh
policy objects built from the spec alone: the actions must be identical. The
streams are replayed robot after robot (not interleaved as in the episode),
so a policy that peeked at a teammate's object or any shared state would
diverge.
"""

from __future__ import annotations

import copy
import gc
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from epizoo import policies
from epizoo.policies.base import episode_seeds

SCENARIO = {"single_task": dict(n_robots=3, max_time=120.0)}


def _same(a, b) -> bool:
    return bool(np.array_equal(np.asarray(a), np.asarray(b)))


ROOT = Path(__file__).resolve().parents[2]
PRESET = {"heuristic": "explore", "rendezvous": "explore", "learned": "laptop", "sb3": "laptop",
          "sb3_maskable": "laptop",
          "mtsp_backtrack": "mtsp", "mtsp_epistemic": "mtsp", "mcts": "mtsp",
          **{n: "rendezvous" for n in ("aif_first", "aif_higher", "nearest_goal",
                                       "learned_converge")}}
TRAINED = ("learned", "sb3", "sb3_maskable", "learned_converge")
SHORT = {"epizoo/converge-v0": {"max_iterations": 60}}  # per env id; gossip: max_time=120
OVERRIDES = {"mtsp_backtrack": {"n_faults": 2}, "mtsp_epistemic": {"n_faults": 2},
             "mcts": {"n_faults": 2}}


def _trained(name: str, out: Path) -> dict:
    """A tiny trained model for the learned policies (the replay needs real weights)."""
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    if name in ("learned", "learned_converge"):
        cmd = [sys.executable, str(ROOT / "train" / "mappo.py"), "--preset", "smoke",
               "--eval-episodes", "0", "--no-progress", "--out-dir", str(out)]
        if name == "learned_converge":
            cmd += ["--env", "converge-v0"]
        params = {"checkpoint": str(out / "final.pt")}
    else:
        cmd = [sys.executable, str(ROOT / "train" / "sb3_ppo.py"), "--preset", "laptop",
               "--total-timesteps", "200", "--n-envs", "1", "--eval-seeds", "1", "--out",
               str(out)] + (["--algo", "maskable"] if name == "sb3_maskable" else [])
        params = {"path": str(out / "model.zip")}
    proc = subprocess.run(cmd, cwd=ROOT, env=env, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-2000:]
    return params


@pytest.mark.parametrize("name", policies.names())
def test_replayed_streams_give_the_recorded_actions(name, tmp_path):
    params = _trained(name, tmp_path) if name in TRAINED else {}
    # A trained model refuses another scenario (max_time is in its observation), so its
    # episode is capped by run_episode rather than by overriding the scenario.
    short = SHORT.get(policies.policy_class(name).env_id, {"max_time": 120.0})
    scenario = {} if name in TRAINED else {**short, **OVERRIDES.get(name, {})}
    env = policies.make_env(name, PRESET.get(name, "single_task"), n_robots=3, **scenario)
    spec = env.spec
    streams: dict[str, list] = {a: [] for a in env.possible_agents}

    def record(agent, obs, view, action):
        streams[agent].append((copy.deepcopy(obs), view, copy.deepcopy(action)))

    team = policies.make_team(name, env, **params)
    metrics = policies.run_episode(env, team, seed=3, recorder=record, max_time=120.0)
    assert metrics["decisions"] >= 3  # the streams hold real choices
    agents = list(env.possible_agents)
    del env, team
    gc.collect()

    seeds = episode_seeds(3, len(agents))
    for agent, seed in zip(reversed(agents), reversed(seeds), strict=True):
        fresh = policies.make(name, agent, spec, **params)
        fresh.reset(seed)
        for step, (obs, view, action) in enumerate(streams[agent]):
            again = fresh.act(obs, view)
            assert _same(again, action), (name, agent, step, again, action)


def test_run_episode_rejects_a_team_for_another_action_mode():
    env = policies.make_env("del", "multi_task", n_robots=2)
    team = {a: policies.make("greedy_frontier", a, env.spec) for a in env.possible_agents}
    with pytest.raises(ValueError, match="action_mode"):
        policies.run_episode(env, team, seed=0)
    with pytest.raises(ValueError, match="no policy"):
        policies.run_episode(env, {}, seed=0)


def test_unknown_policy_and_parameter_are_named():
    spec = policies.make_env("del", "single_task").spec
    with pytest.raises(ValueError, match="unknown policy 'nope'.*allowed"):
        policies.make("nope", "robot_0", spec)
    with pytest.raises(TypeError, match="unknown parameter.*allowed"):
        policies.make("del", "robot_0", spec, not_a_parameter=1)
    with pytest.raises(ValueError, match="robot_9"):
        policies.make("del", "robot_9", spec)


def test_a_policy_refuses_a_scenario_without_its_overrides():
    # make_team("ideal", env) on a finite-range env used to run plain del silently.
    from epizoo.envs.gossip import GossipEnv
    from epizoo.policies import make, make_env, make_team

    finite = GossipEnv("laptop", action_mode="macro")
    with pytest.raises(ValueError, match=r"comm_radius.*10\.0.*make_env\('ideal'"):
        make_team("ideal", finite)
    with pytest.raises(ValueError, match="make_env"):
        make("ideal", "robot_0", finite.spec)
    ideal_env = make_env("ideal", "laptop")
    assert ideal_env.spec.robots.comm_radius == float("inf")
    assert len(make_team("ideal", ideal_env)) == ideal_env.spec.robots.n_robots
