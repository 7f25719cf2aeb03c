"""Baselines: ``random``, ``greedy_frontier`` and ``flock`` (the "flock/connected" method).

* ``random`` picks uniformly among the valid macro-actions whenever it must decide.
* ``greedy_frontier`` drives to the nearest frontier of its own map with no
  coordination at all; a robot that knows an unfinished task it can help
  with goes there and stays until it sees it done; then home.
* ``flock`` keeps the whole team connected while covering (Ch. 2–4's
  "connected"/"flock" comparison): a leader goes to the frontier nearest to it
  and waits whenever any teammate is out of its comm component; the others
  follow the leader; known tasks are visited by the whole flock one at a
  time; then everyone goes home. Because the team is always connected, every
  robot holds the same knowledge and computes the same team goal.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from epizoo.config import KINDS
from epizoo.core import planning
from epizoo.envs.macros import CONTINUE
from epizoo.policies.base import Policy, register


@register
class RandomPolicy(Policy):
    """Uniform over the valid macro-actions (``action_mask``) at every decision."""

    name = "random"
    action_mode = "macro"
    needs_view = False

    def act(self, obs: dict[str, np.ndarray], view: Any) -> int:
        valid = np.flatnonzero(obs["action_mask"])
        if len(valid) == 1:
            return int(valid[0])
        choices = valid[valid != CONTINUE]
        return int(self.rng.choice(choices))


def open_tasks_for(view: Any) -> list[Any]:
    """Known tasks not yet seen done that need a robot of ``view.kind``."""
    return [t for t in view.tasks if t.progress < 1.0 and t.requirement[view.kind] > 0]


def in_map(xy: np.ndarray, spec: Any) -> np.ndarray:
    """Clip a target strictly inside the map (the waypoint space is half-open)."""
    H, W = spec.grid_shape()
    c = spec.world.cell_size
    return np.clip(np.asarray(xy, dtype=float), 0.0, np.array([W, H]) * c - 1e-3).astype(
        np.float32)


class _FrontierChaser(Policy):
    """Shared machinery: hold a frontier target until it is sensed or goes stale."""

    action_mode = "waypoint"
    retarget_every = 20  # steps: re-choose even if the target was not sensed (walls)

    def reset(self, seed: int | None = None) -> None:
        super().reset(seed)
        self.target: np.ndarray | None = None
        self.age = 0

    def _frontier_target(self, view: Any, origin: np.ndarray) -> np.ndarray | None:
        """Keep the current frontier target while it still borders unknown space."""
        self.age += 1
        if (self.target is not None and self.age < self.retarget_every
                and _unknown_near(view, self.target)):
            return self.target
        pts = view.frontier()
        self.age = 0
        if len(pts) == 0:
            self.target = None
            return None
        self.target = pts[int(np.argmin(np.hypot(*(pts - origin).T)))]
        return self.target


def _unknown_near(view: Any, xy: np.ndarray) -> bool:
    r, c = planning.cell_of(xy, view.cell_size, view.known_map.shape)
    win = view.known_map[max(0, r - 1):r + 2, max(0, c - 1):c + 2]
    return bool((win == -1).any())


@register
class GreedyFrontier(_FrontierChaser):
    """Nearest frontier of my own map, no coordination; known tasks first; then home."""

    name = "greedy_frontier"

    def act(self, obs: dict[str, np.ndarray], view: Any) -> np.ndarray:
        pos = view.position
        tasks = open_tasks_for(view)
        if tasks:
            spots = np.array([t.pos for t in tasks])
            return in_map(spots[int(np.argmin(np.hypot(*(spots - pos).T)))], self.spec)
        target = self._frontier_target(view, pos)
        return in_map(view.home if target is None else target, self.spec)


@register
class Flock(_FrontierChaser):
    """The whole team moves as one connected flock (see the module docstring)."""

    name = "flock"

    @classmethod
    def parameters(cls) -> dict[str, Any]:
        return {"spread": 0.5}

    def __init__(self, agent: str, spec: Any, **params: Any) -> None:
        super().__init__(agent, spec, **params)
        spread = self.params["spread"]
        if not 0.0 < spread < 1.0:
            raise ValueError(f"spread={spread!r}; allowed: a fraction of comm_radius in (0, 1)")
        kinds = [KINDS.index(k) for k in spec.robot_kinds()]
        ugvs = [i for i, k in enumerate(kinds) if k == KINDS.index("ugv")]
        # A ground leader paces the flock along paths every member can follow.
        self.leader = ugvs[0] if ugvs else 0
        self.spread = spread * spec.robots.comm_radius

    def act(self, obs: dict[str, np.ndarray], view: Any) -> np.ndarray:
        all_linked = bool(view.linked.sum() == len(view.linked) - 1)
        lead = view.kb_pos[self.leader]
        tasks = [t for t in view.tasks if t.progress < 1.0]
        if tasks and all_linked:
            # Same order for everyone: the task nearest to the leader.
            spots = np.array([t.pos for t in tasks])
            return in_map(spots[int(np.argmin(np.hypot(*(spots - lead).T)))], self.spec)
        if not tasks and len(view.frontier()) == 0:
            return in_map(view.home, self.spec)  # covered, nothing left: everyone home
        if self.index != self.leader:
            return in_map(lead, self.spec)
        spread = np.hypot(*(view.kb_pos - lead).T).max()
        if not all_linked or spread > self.spread:
            return in_map(view.position, self.spec)  # wait for the flock
        target = self._frontier_target(view, view.position)
        return in_map(view.home if target is None else target, self.spec)
