"""``mcts``: the MCTS epistemic replanner of Ch. 5.3.4 (Alg. 6) on top of ``mtsp_epistemic``.

When my beliefs change (a re-auction, a teammate believed lost), I search the
order of my own next actions — *add a task to my route*: a regular task, a
``gossip(j)`` (intercept teammate j, (5.13)) or a ``find(j)`` (a lost
teammate) — with UCT, from my own view only (my particles, my knowledge).

- **Simulation** (Alg. 6): walk the sequence from my position and time;
  a regular task costs its straight-line drive; ``find(j)`` for a *static*
  robot (every particle refuted: believed stopped) drives to its slowest
  particle and then back along its believed path to where it was last
  known (``reverse(particle.tasks)``), costed as the whole reversed path;
  ``gossip(j)`` with a *dynamic* robot drives to the interception point
  of its most likely live particle (``find_intersect_point``), after which
  the rest of my share of the re-auction pool is split with j (Alg. 5) and j's
  extra work counts too. Then the drive to my end depot.
- **Cost**: the makespan of what the sequence implies (my finish, and the
  finish of a gossiped teammate's extra work) — not the sum — since the
  mission ends with its last robot. Reward ``= −cost``, normalised as
  ``ref / cost`` with ``ref`` the cost of the ``mtsp_epistemic`` order, so
  rewards lie in (0, ~1] and ``c = 1/√2`` (``uct_c``) suits them.
- **Search**: selection by UCT, expansion by one random untried action,
  random rollout to the end, backpropagation of the reward along the path;
  ``budget = 200`` simulations (parameter). The lowest-cost complete
  sequence seen in any simulation is returned (Alg. 6's "tour with the lowest
  estimated cost"); the ``mtsp_epistemic`` order is simulated first, so the
  search never returns worse than it by its own cost model.

Draws come from the policy's rng (seeded by ``reset``): deterministic given the seed.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from epizoo.policies import mtsp_team as team
from epizoo.policies.base import register
from epizoo.policies.mtsp import MTSPEpistemic

Item = tuple[str, int]


@register
class MCTSReplanner(MTSPEpistemic):
    """Alg. 6 UCT over gossip/find/task insertions (see the module docstring)."""

    name = "mcts"

    @classmethod
    def parameters(cls) -> dict[str, Any]:
        return {**super().parameters(), "budget": 200, "uct_c": 1 / math.sqrt(2)}

    def __init__(self, agent: str, spec: Any, **params: Any) -> None:
        super().__init__(agent, spec, **params)
        if not (int(self.params["budget"]) >= 1 and self.params["uct_c"] >= 0):
            raise ValueError(f"budget={self.params['budget']!r} (>= 1), "
                             f"uct_c={self.params['uct_c']!r} (>= 0): out of range")

    def reset(self, seed: int | None = None) -> None:
        super().reset(seed)
        self.sequence: list[Item] = []
        self.lost: set[int] = set()

    # A lost teammate becomes a find action for the search instead of an immediate search.
    def _on_lost(self, view: Any, j: int) -> None:
        if j not in self.lost:
            self.lost.add(j)
            self._search_order(view)

    def _after_partition(self, view: Any, stopped: set[int]) -> None:
        self._search_order(view)

    def _next_goal(self, view: Any, stopped: set[int]) -> np.ndarray | None:
        while self.sequence:
            kind, x = self.sequence[0]
            if kind == "task":
                if x in self.route:
                    return self.tasks[x]
            elif kind == "find":
                if (x not in stopped and x not in self.given_up and x not in self.checked
                        and view.kb_time[x] < view.time):
                    self.sequence.pop(0)
                    self._start_search(x, None)
                    return self._target(view, stopped)
            elif kind == "gossip":
                if not view.linked[x] and x not in stopped and not self.refuted[x].all():
                    live = np.flatnonzero(~self.refuted[x])
                    return self.particles(view, x)[int(live[0]) if len(live) else 0]
            self.sequence.pop(0)
        route = self._open(self.route)
        self.route = route
        return self.tasks[route[0]] if route else None

    # -- the search --------------------------------------------------------------------
    def _search_order(self, view: Any) -> None:
        stopped = {j for j in range(self.n) if j != self.index and view.kb_factor[j] <= 0}
        items: list[Item] = [("task", k) for k in self._open(self.route)]
        self.lost -= set(self.checked)  # found moving: nothing left to find
        items += [("find", j) for j in sorted(self.lost)
                  if j not in stopped and j not in self.given_up]
        if self.won and stopped:
            items += [("gossip", j) for j in range(self.n)
                      if j != self.index and not view.linked[j] and j not in stopped
                      and not self.refuted[j].all()]
        if not items:
            self.sequence = []
            return
        default = [i for i in items if i[0] == "find"] + [i for i in items if i[0] == "task"]
        self.sequence = self.plan(view, items, default)

    def plan(self, view: Any, items: list[Item], default: list[Item]) -> list[Item]:
        """UCT over orderings of ``items``; the lowest-cost complete sequence seen."""
        rng, c = self.rng, float(self.params["uct_c"])
        ref = self.simulate(view, default)
        best = (ref, list(default))
        visits: dict[tuple, int] = {(): 0}
        value: dict[tuple, float] = {(): 0.0}
        for _ in range(int(self.params["budget"])):
            node: tuple = ()
            while True:  # selection
                left = [i for i in items if i not in node]
                if not left:
                    break
                tried = [node + (i,) for i in left if node + (i,) in visits]
                if len(tried) < len(left):  # expansion: one random untried action
                    untried = [i for i in left if node + (i,) not in visits]
                    node = node + (untried[int(rng.integers(len(untried)))],)
                    visits[node], value[node] = 0, 0.0
                    break
                log_n = math.log(max(visits[node], 1))
                node = max(tried, key=lambda ch: value[ch] / visits[ch]
                           + c * math.sqrt(log_n / visits[ch]))
            rest = [i for i in items if i not in node]
            order = list(node) + [rest[k] for k in rng.permutation(len(rest))]
            cost = self.simulate(view, order)
            if cost < best[0] - 1e-9:
                best = (cost, order)
            reward = ref / cost if cost > 0 else 1.0
            for k in range(len(node) + 1):  # backpropagation
                visits[node[:k]] += 1
                value[node[:k]] += reward
        return best[1]

    def _intercept(self, view: Any, x: int, b: int, pos: np.ndarray, v: float,
                   t: float) -> tuple[float, np.ndarray, float]:
        """Seconds for me (at ``pos``, speed ``v``, ``t`` s into the plan) to come within
        r_c of x's hypothesis-b particle, where that happens, and that particle's speed."""
        speed = self.hyp[b] * self.nominal[x]
        age = max(view.time - view.kb_time[x], 0.0)
        t_r, where = team.intercept_time(pos, v, self.believed_path(view, x),
                                         speed * (age + t), speed, self.r_c)
        return t_r, where, speed

    def simulate(self, view: Any, order: list[Item]) -> float:
        """Alg. 6: the estimated makespan of executing ``order`` (module docstring)."""
        me = self.index
        v = self.nominal[me] * view.speed_factor
        pos, t, extra = np.array(view.position, dtype=float), 0.0, 0.0
        shared: set[int] = set()
        for idx, (kind, x) in enumerate(order):
            if kind == "task":
                if x in shared:
                    continue
                t += float(np.hypot(*(self.tasks[x] - pos))) / v
                pos = self.tasks[x]
            elif kind == "find":
                live = np.flatnonzero(~self.refuted[x] & (self.hyp > 0))
                if len(live):  # dynamic: intercept its most likely live particle
                    t_r, where, _ = self._intercept(view, x, int(live[0]), pos, v, t)
                    if not math.isfinite(t_r):
                        return float("inf")
                    t += t_r
                    pos = where
                else:  # static: reversed path from the slowest particle
                    path = self.search_path(view, x)
                    t += (float(np.hypot(*(path[0] - pos))) + team.path_length(path)) / v
                    pos = path[-1]
            else:  # gossip: intercept, then split the rest of my pool share with x
                live = np.flatnonzero(~self.refuted[x])
                b = int(live[0]) if len(live) else 0
                t_r, where, speed = self._intercept(view, x, b, pos, v, t)
                if not math.isfinite(t_r):
                    return float("inf")
                t += t_r
                pos = where
                pool = [k for kd, k in order[idx + 1:] if kd == "task" and k in self.won]
                if pool:
                    mine = [k for kd, k in order[idx + 1:] if kd == "task" and k not in pool]
                    split = team.balanced_partition(
                        [0, 1], np.array([pos, pos]), np.array([v, max(speed, 1e-6)]),
                        self.ends[[me, x]], self.tasks,
                        {0: mine, 1: self._open(self.plan0[x])}, pool)
                    extra = max(extra, t + team.tour_time(pos, self.tasks, split[1],
                                                          self.ends[x], max(speed, 1e-6)))
                    shared |= set(split[1])
        t += float(np.hypot(*(self.ends[me] - pos))) / v
        return max(t, extra)
