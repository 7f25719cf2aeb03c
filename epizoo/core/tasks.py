"""Stationary tasks with capability requirements (L688, L895) and their progress."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from epizoo.config import KINDS, Scenario
from epizoo.core.fastnp import all_along, any_true, clip, total


@dataclass
class Tasks:
    """All tasks of an episode as parallel arrays; T may be 0.

    ``requirement[k, c]`` is the number of robots of kind ``KINDS[c]`` task k
    needs at once; ``remaining`` is work left in seconds (simultaneous) or
    robot-seconds (proportional).
    """

    pos: np.ndarray  # (T, 2) metres
    requirement: np.ndarray  # (T, len(KINDS)) int
    work: np.ndarray  # (T,) seconds
    reward: np.ndarray  # (T,)
    remaining: np.ndarray  # (T,)
    done: np.ndarray  # (T,) bool
    done_time: np.ndarray  # (T,) seconds, nan until done

    @property
    def n(self) -> int:
        return len(self.pos)

    def progress(self) -> np.ndarray:
        """Fraction of each task's work done, in [0, 1]."""
        return progress_of(self.remaining, self.work, self.done)


# Every function below indexes from the end, so the same code serves one world's (T, ...)
# arrays and a batch's (E, T, ...) stacks (epizoo.core.batch.WorldBatch).
TASK_STATE = ("remaining", "done", "done_time")
"""The fields of :class:`Tasks` a step changes (views of a batch's rows)."""
TASK_FIXED = ("pos", "requirement", "work")
"""The fields fixed for the episode (a batch keeps a stacked copy)."""


def progress_of(remaining: np.ndarray, work: np.ndarray, done: np.ndarray) -> np.ndarray:
    """:meth:`Tasks.progress` of ``(..., T)`` arrays."""
    if work.min(initial=1.0) > 0:  # the usual case: no zero-work task to guard
        return clip(1.0 - remaining / work, 0.0, 1.0)
    with np.errstate(divide="ignore", invalid="ignore"):
        frac = 1.0 - remaining / work
    return np.where(work > 0, clip(frac, 0.0, 1.0), done.astype(float))


def draw_requirements(scenario: Scenario, n: int, rng: np.random.Generator) -> np.ndarray:
    """Requirements for ``n`` tasks, always satisfiable by the team.

    Each task needs k robots, k drawn from ``required_robots``; the kinds are
    those of k distinct team members drawn at random, so a requirement never
    asks for more robots of a kind than exist. ``total_required_max`` caps the
    sum by shrinking later tasks (never below one robot).
    """
    t = scenario.tasks
    team = np.array([KINDS.index(k) for k in scenario.robot_kinds()])
    req = np.zeros((n, len(KINDS)), dtype=np.int64)
    budget = t.total_required_max if t.total_required_max is not None else np.inf
    for i in range(n):
        k = int(rng.integers(t.required_robots[0], t.required_robots[1] + 1))
        k = int(max(1, min(k, budget - (n - i - 1), len(team))))
        members = rng.choice(len(team), size=k, replace=False)
        np.add.at(req[i], team[members], 1)
        budget -= k
    return req


def make_tasks(scenario: Scenario, positions: list[tuple[float, float]],
               rng: np.random.Generator) -> Tasks:
    n = len(positions)
    t = scenario.tasks
    work = np.full(n, float(t.work))
    return Tasks(
        pos=np.asarray(positions, dtype=float).reshape(n, 2),
        requirement=draw_requirements(scenario, n, rng),
        work=work,
        reward=np.full(n, float(t.task_reward)),
        remaining=work.copy(),
        done=np.zeros(n, dtype=bool),
        done_time=np.full(n, np.nan),
    )


def counts_near(task_pos: np.ndarray, positions: np.ndarray, radius: float,
                onehot: np.ndarray) -> np.ndarray:
    """``(..., T, len(KINDS))`` robots of each kind within ``radius`` of each task, for
    ``(..., T, 2)`` tasks and ``(..., N, 2)`` robots whose kinds are ``onehot``
    ``(..., N, K)`` (``np.eye(len(KINDS), dtype=np.int64)[kinds]``)."""
    if task_pos.shape[-2] == 0:
        return np.zeros((*task_pos.shape[:-1], onehot.shape[-1]), dtype=np.int64)
    d2 = total((task_pos[..., :, None, :] - positions[..., None, :, :]) ** 2, -1)
    return counts_within(d2, radius, onehot)


def counts_within(d2: np.ndarray, radius: float, onehot: np.ndarray) -> np.ndarray:
    """:func:`counts_near` from the ``(..., T, N)`` squared task-robot distances."""
    inside = d2 <= radius * radius  # (..., T, N)
    return inside.astype(np.int64) @ onehot


def drain(remaining: np.ndarray, done: np.ndarray, done_time: np.ndarray,
          requirement: np.ndarray, counts: np.ndarray, mode: str, dt: float,
          now: float | np.ndarray) -> np.ndarray:
    """Drain work for ``dt`` seconds on ``(..., T)`` task state arrays (updated in place)
    given the robots present ``counts`` (:func:`counts_near`); return the bool mask of
    tasks completed now, at ``now`` (a time, or ``(..., 1)`` times of a stack of worlds).

    ``"simultaneous"`` (Ch. 3–4): work drains at 1 s/s only while every
    per-kind requirement is met at once; progress is kept if robots leave.
    ``"proportional"`` (Ch. 2): work drains at one robot-second per robot
    present, whatever the requirement.
    """
    if remaining.shape[-1] == 0:
        return np.zeros(remaining.shape, dtype=bool)
    if mode == "simultaneous":
        rate = all_along(counts >= requirement, -1).astype(float)
    else:
        rate = total(counts, -1).astype(float)
    active = ~done & (rate > 0)
    if not any_true(active):
        return active  # nothing drains: no task completes (all False)
    remaining[active] -= rate[active] * dt
    newly = active & (remaining <= 1e-9)
    remaining[newly] = 0.0
    done[newly] = True
    done_time[newly] = now if np.ndim(now) == 0 else np.broadcast_to(now, newly.shape)[newly]
    return newly
