"""No leakage in macro mode: hidden changes to a robot's true state stay hidden from the others.

Two envs share a seed and run the ``del`` team (one policy object per robot and env). At a
moment when robot j is out of touch with some teammate, env B secretly changes j's true
state: it moves j by a couple of metres and degrades its speed. From then on the teams act
on their own, so j (and whoever learns of it) does differently in B.

A macro ``step()`` lasts until *some* robot's macro ends, so the two envs' step boundaries
drift apart once j behaves differently: they are compared at the simulated times both
reach (each env catches up with the other), and the information that reached a robot
is tracked every ``dt`` from both worlds: sensing a tainted robot or a task whose progress
differs, and sharing a comm component with a tainted robot. Every robot it has not
reached must have bit-identical observations (action mask included), ``AgentView``
(beliefs, empathy, second order, common belief and its (3.9) anchor, DEL model inputs) and
``del`` decisions in A and B, over many steps.
"""

from __future__ import annotations

import numpy as np
import pettingzoo
import pytest

from epizoo import policies
from epizoo.core import planning
from epizoo.policies.base import episode_seeds
from tests.epistemic.test_information_flow import _views_equal

T_PERTURB = 30.0  # simulated seconds before the secret change (the team has split by then)
MAX_TIME = 360.0


def _record_every_dt(world, log: list) -> None:
    """Log (sees, labels, remaining task work) after each dt of ``world``."""
    inner = world.step

    def step(velocity):
        out = inner(velocity)
        log.append((world.sees.copy(), world.labels.copy(), world.tasks.remaining.copy(),
                    world.tasks.pos.copy(), world.positions.copy()))
        return out

    world.step = step


def _spread(taint: np.ndarray, rec_a, rec_b, sensing_radius: float) -> None:
    """One dt of information flow from both worlds' records (in place)."""
    (sees_a, lab_a, rem_a, tpos, pos_a), (sees_b, lab_b, rem_b, _, pos_b) = rec_a, rec_b
    for sees in (sees_a, sees_b):
        taint |= sees[:, taint].any(axis=1)
    differs = ~np.isclose(rem_a, rem_b)
    if differs.any():
        for pos in (pos_a, pos_b):
            d2 = ((pos[:, None] - tpos[None, differs]) ** 2).sum(-1)
            taint |= (d2 <= sensing_radius ** 2).any(axis=1)
    for labels in (lab_a, lab_b):
        for lab in np.unique(labels):
            members = labels == lab
            if (members & taint).any():
                taint |= members


def _move_secretly(world, j: int) -> None:
    """Move robot j ~2 m to a free cell and slow it down (its true state only)."""
    occ = world.occupancy
    for d in ([2.0, 0.0], [-2.0, 0.0], [0.0, 2.0], [0.0, -2.0], [1.5, 1.5], [-1.5, -1.5]):
        target = world.positions[j] + np.array(d)
        cell = tuple(planning.cell_of(target, world.cell_size, occ.shape))
        size = np.array(occ.shape[::-1]) * world.cell_size  # (width, height) metres
        inside = (0 <= target).all() and (target < size).all()
        if inside and not occ[cell]:
            world.positions[j] = target
            break
    else:
        raise AssertionError("no free cell next to the robot")
    world.factor[j] = min(world.factor[j], 0.5) * 0.9


class _Run:
    """One env with its del team, stepped one macro step at a time."""

    def __init__(self, preset: str, belief_order: int, seed: int, **extra) -> None:
        self.env = pettingzoo.make("parallel", "epizoo/gossip-v0", scenario=preset,
                                   action_mode="macro", belief_order=belief_order,
                                   comm_radius=8.0, max_time=MAX_TIME, **extra)
        self.obs, self.infos = self.env.reset(seed=seed)
        self.world = self.env.world
        self.agents = list(self.env.possible_agents)
        self.team = policies.make_team("del", self.env)
        for a, s in zip(self.agents, episode_seeds(seed, len(self.agents)), strict=True):
            self.team[a].reset(s)
        self.log: list = []
        _record_every_dt(self.world, self.log)

    @property
    def time(self) -> float:
        return float(self.world.time)

    def actions(self) -> dict[str, int]:
        out = {}
        for a in self.env.agents:
            deciding = self.infos[a]["decision"] > 0
            view = self.env.agent_view(a) if deciding else None
            out[a] = int(self.team[a].act(self.obs[a], view))
        return out

    def step(self, actions: dict[str, int]) -> None:
        self.obs, _, _, _, self.infos = self.env.step(actions)


@pytest.mark.parametrize("preset", ["coverage", "multi_task", "hetero"])
@pytest.mark.parametrize("belief_order", [1, 2])
def test_hidden_change_of_a_disconnected_robot_stays_hidden_in_macro_mode(preset, belief_order):
    _check_hidden_change(preset, belief_order)


def test_hidden_change_stays_hidden_from_the_intent_observation():
    """``observe_intent``'s block (teammates' known plans and macros) leaks nothing either."""
    _check_hidden_change("multi_task", 1, observe_intent=True)


def _check_hidden_change(preset: str, belief_order: int, **extra) -> None:
    runs = [_Run(preset, belief_order, seed=4, **extra) for _ in range(2)]
    a_run, b_run = runs
    n = a_run.world.n_robots
    taint, j = None, None
    done = 0  # dt records both worlds have been spread over
    compared = decisions = 0
    leaked_later = False
    for _ in range(2000):
        if not a_run.env.agents or not b_run.env.agents:
            break
        if abs(a_run.time - b_run.time) > 1e-9:  # drifted apart: the one behind catches up
            late = a_run if a_run.time < b_run.time else b_run
            late.step(late.actions())
            continue
        if taint is not None:
            while done < min(len(a_run.log), len(b_run.log)):
                _spread(taint, a_run.log[done], b_run.log[done], a_run.world.sensing_radius)
                done += 1
            for i in np.flatnonzero(~taint):
                ag = a_run.agents[i]
                for key in a_run.obs[ag]:
                    assert np.array_equal(a_run.obs[ag][key], b_run.obs[ag][key]), (
                        a_run.time, i, key)
                assert _views_equal(a_run.env.agent_view(ag), b_run.env.agent_view(ag)), (
                    a_run.time, i)
                compared += 1
            leaked_later |= any(
                not _views_equal(a_run.env.agent_view(a_run.agents[i]),
                                 b_run.env.agent_view(b_run.agents[i]))
                for i in np.flatnonzero(taint) if i != j)
        elif a_run.time >= T_PERTURB:
            apart = [k for k in range(n) if (a_run.world.labels != a_run.world.labels[k]).any()]
            if apart:
                j = apart[0]
                _move_secretly(b_run.world, j)
                taint = np.zeros(n, dtype=bool)
                taint[j] = True
                done = len(a_run.log)
        acts = [r.actions() for r in runs]
        if taint is not None:
            for i in np.flatnonzero(~taint):
                ag = a_run.agents[i]
                assert acts[0][ag] == acts[1][ag], (a_run.time, i, acts[0][ag], acts[1][ag])
                decisions += a_run.infos[ag]["decision"] > 0
        for r, act in zip(runs, acts, strict=True):
            r.step(act)
    assert j is not None, "the team never split; the test would prove nothing"
    assert not np.allclose(a_run.world.positions[j], b_run.world.positions[j])
    assert compared > 0 and decisions > 0  # untouched robots were compared, and decided
    assert set(extra) != {"observe_intent"} or "intent" in a_run.obs[a_run.agents[0]]
    if taint.sum() > 1:  # once it could, the change did reach someone (the test is sensitive)
        assert leaked_later
