"""Connected robots that decide at the same step compute the same ``del`` allocation.

Within a comm component the knowledge bases are merged, so the planner's inputs should be
the same for every member, and with them the allocation (SSI, Alg. 2, the GA seeded from
shared data). Two tests over real missions:

* the allocation is a function of the epistemic inputs: whenever the members' alive sets,
  told bits and bundles told to disconnected robots agree, their allocations agree;
* the acceptance test of issue 10 — the allocations agree, full stop. It holds since
  refutations are merged within a component and a disconnected robot's kept task is
  read from its last known plan (merged knowledge), not from each planner's own memory
  of what it once decided for it (which differed between members).
"""

from __future__ import annotations

import functools

import numpy as np
import pytest

from epizoo import policies

CELLS = [("multi_task", 5, 0), ("hetero", 5, 1), ("coverage", 3, 2)]
SEEDS = (1000, 1001)


@functools.cache  # both tests read the same missions
def _groups(preset: str, n: int, faults: int, seed: int) -> list[list[tuple]]:
    """Per step and comm component, (allocation, alive, told, plans) of each deciding
    member that allocated, for components where at least two did."""
    env = policies.make_env("del", preset, n_robots=n, n_faults=faults)
    team = policies.make_team("del", env)
    batch: list[tuple] = []
    out: list[list[tuple]] = []

    def record(agent, obs, view, action):
        p = team[agent]
        if view is None or p.last_allocation is None:
            return
        told = {tuple(t.pos.tolist()): tuple(t.believed_known_by.tolist()) for t in view.tasks}
        batch.append((int(env.world.labels[view.index]), p.last_allocation, view.alive.copy(),
                      told, tuple(None if q is None else q.tobytes() for q in view.kb_plans)))
        p.last_allocation = None  # the next decision must allocate afresh to be compared

    def after_step(_env):
        by_component: dict[int, list[tuple]] = {}
        for label, *rest in batch:
            by_component.setdefault(label, []).append(tuple(rest))
        out.extend(g for g in by_component.values() if len(g) > 1)
        batch.clear()

    policies.run_episode(env, team, seed=seed, recorder=record, on_step=after_step)
    return out


def _same(group: list[tuple], k: int) -> bool:
    first = group[0][k]
    if isinstance(first, np.ndarray):
        return all(np.array_equal(g[k], first) for g in group)
    return all(g[k] == first for g in group)


@pytest.mark.parametrize("preset, n, faults", CELLS)
def test_same_inputs_give_the_same_allocation(preset, n, faults):
    together = 0
    for seed in SEEDS:
        for group in _groups(preset, n, faults, seed):
            if _same(group, 1) and _same(group, 2) and _same(group, 3):
                assert _same(group, 0), (preset, seed, [g[0] for g in group])
                together += 1
    assert together > 0  # robots did decide together with the same inputs


def test_connected_robots_deciding_together_allocate_identically():
    groups = [g for cell in CELLS for seed in SEEDS for g in _groups(*cell, seed)]
    assert groups
    differ = [[g[0] for g in group] for group in groups if not _same(group, 0)]
    assert not differ, f"{len(differ)} of {len(groups)} components disagree: {differ[:2]}"
