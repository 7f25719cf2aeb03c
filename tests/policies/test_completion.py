"""Completion: ``del`` (and ``heuristic`` on explore) finish every mission before ``max_time``.

Presets coverage, single_task, multi_task and hetero (0, 1, 2 faults), teams
of 2, 3, 5 and 8, seeds 0-4: all tasks done, coverage reached, everyone home.
(``bench/completion.py grid`` prints the same grid as a table.)
"""

from __future__ import annotations

import pytest

from epizoo import policies

GRID = [("coverage", {}), ("single_task", {}), ("multi_task", {}),
        ("hetero", {"n_faults": 0}), ("hetero", {"n_faults": 1}), ("hetero", {"n_faults": 2})]


def _fit(preset: str, n: int) -> dict:
    # single_task's one task needs 2-3 robots: a team of 2 needs both.
    return {"required_robots": (2, min(3, n))} if preset == "single_task" else {}


@pytest.mark.parametrize("n", [2, 3, 5, 8])
@pytest.mark.parametrize(("preset", "overrides"), GRID,
                         ids=[f"{p}-{o.get('n_faults', 0)}f" for p, o in GRID])
def test_del_finishes_every_mission(preset, overrides, n):
    failures = []
    for seed in range(5):
        env = policies.make_env("del", preset, n_robots=n, **overrides, **_fit(preset, n))
        m = policies.run_episode(env, policies.make_team("del", env), seed=seed)
        if not (m["success"] and m["mission_time"] < env.spec.world.max_time):
            failures.append((seed, m["mission_time"], m["coverage"], m["tasks_done"]))
        assert m["tasks_done"] == m["tasks_total"] or not m["success"]
    assert not failures, failures


@pytest.mark.parametrize("n", [2, 3, 5, 8])
def test_heuristic_finishes_explore(n):
    failures = []
    for seed in range(5):
        env = policies.make_env("heuristic", "explore", n_robots=n)
        m = policies.run_episode(env, policies.make_team("heuristic", env), seed=seed)
        if not (m["success"] and m["mission_time"] < env.spec.world.max_time):
            failures.append((seed, m["mission_time"], m["coverage"], m["tasks_done"]))
    assert not failures, failures
