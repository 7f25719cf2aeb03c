"""Per-scenario mission rules: termination (success), and the team reward.

A scenario names its mission in ``WorldSpec.mission``; the env builds the
object with :func:`make_mission`, calls ``reset(world)`` at the start of an
episode, ``update(world, events)`` after every world step (it returns that
step's team reward), and ``success(world)`` to decide termination. On success
the env adds ``bonus()`` once. Truncation at ``max_time`` stays the env's
(it is the same for every mission). This mirrors MPE2/VMAS scenarios owning
their reward and done hooks.

Missions:

- ``"explore"`` (Ch. 2–4): success when every task is done, the map is
  covered to ``coverage_target`` where ``coverage_required``, and every robot
  is within ``home_radius`` of its end point (home, for these presets).
  Reward per step: ``-time_penalty·dt + coverage_weight·Δcoverage +
  task_weight·Σ task_reward`` of the tasks completed this step.
- ``"open_mtsp"`` (Ch. 5, L1355, issue 11): success when every task is done,
  every robot able to move (speed factor > 0) is within ``home_radius`` of
  its own end depot, and every stopped robot (factor 0) has been *found*: a
  teammate came within ``r_c`` of it at a step after it stopped. Reward per
  step: ``-time_penalty·dt + task_weight·Σ task_reward``, plus
  ``find_reward`` (= ``task_weight`` times the mean task reward, a choice: finding a
  robot is one more thing to visit) for each stopped robot found this step.
  Coverage plays no part (the map is open and known to be free).
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from typing import ClassVar

import numpy as np

from epizoo.config import MISSIONS, Scenario
from epizoo.core.fastnp import all_true, any_true
from epizoo.core.world import World


class Mission(ABC):
    """A scenario's termination and reward rules; one object per env, reset per episode."""

    name: ClassVar[str] = ""

    def __init__(self, scenario: Scenario) -> None:
        self.scenario = scenario

    @abstractmethod
    def reset(self, world: World) -> None:
        """Start of an episode (``world`` as built, before any step)."""

    @abstractmethod
    def update(self, world: World, events: dict[str, np.ndarray]) -> float:
        """After one ``world.step``: track what the rules need; return the step's team reward."""

    @abstractmethod
    def success(self, world: World) -> bool:
        """Whether the mission is accomplished now (the episode terminates)."""

    def bonus(self) -> float:
        """Reward added once when the mission succeeds."""
        return float(self.scenario.rewards.mission_bonus)

    def _time_and_tasks(self, world: World,
                        events: dict[str, np.ndarray]) -> tuple[float, float]:
        r = self.scenario.rewards
        newly = events["newly_done"]
        done_reward = float(world.tasks.reward[newly].sum()) if any_true(newly) else 0.0
        return -r.time_penalty * self.scenario.world.dt, r.task_weight * done_reward


class ExploreMission(Mission):
    """Ch. 2–4: tasks done, coverage where required, everyone home."""

    name = "explore"

    def reset(self, world: World) -> None:
        self._last_coverage = world.coverage()

    def update(self, world: World, events: dict[str, np.ndarray]) -> float:
        r = self.scenario.rewards
        cov = world.coverage()
        gain, self._last_coverage = cov - self._last_coverage, cov
        time_part, task_part = self._time_and_tasks(world, events)
        # Same operation order as before the refactor (float sums are not associative).
        return float(time_part + r.coverage_weight * gain + task_part)

    def success(self, world: World) -> bool:
        w = self.scenario.world
        covered = not w.coverage_required or world.coverage() >= w.coverage_target - 1e-12
        return all_true(world.tasks.done) and covered and all_true(world.at_home())


class OpenMTSPMission(Mission):
    """Ch. 5 open mTSP: tasks done, movers at their own end depots, stopped robots found."""

    name = "open_mtsp"

    def reset(self, world: World) -> None:
        self.found = np.zeros(world.n_robots, dtype=bool)
        """(N,) stopped robots a teammate has come within r_c of since they stopped."""

    def update(self, world: World, events: dict[str, np.ndarray]) -> float:
        stopped = world.factor <= 0.0
        before = self.found.copy()
        if stopped.any():
            d = np.hypot(*(world.positions[:, None, :] - world.positions[None, :, :]).T)
            near = d <= world.comm_radius
            np.fill_diagonal(near, False)
            self.found |= stopped & near.any(axis=0)
        time_part, task_part = self._time_and_tasks(world, events)
        find = self.scenario.rewards.task_weight * float(np.mean(world.tasks.reward)
                                                         if world.tasks.n else 1.0)
        return float(time_part + task_part + find * int((self.found & ~before).sum()))

    def success(self, world: World) -> bool:
        stopped = world.factor <= 0.0
        movers_home = bool(world.at_home()[~stopped].all())
        return bool(world.tasks.done.all() and movers_home and self.found[stopped].all())


_CLASSES: dict[str, type[Mission]] = {c.name: c for c in (ExploreMission, OpenMTSPMission)}
assert tuple(_CLASSES) == MISSIONS


def make_mission(scenario: Scenario) -> Mission:
    """The mission object named by ``scenario.world.mission``."""
    name = scenario.world.mission
    if name not in _CLASSES:
        raise ValueError(f"mission={name!r}; allowed: {MISSIONS}")
    return _CLASSES[name](scenario)
