"""Ch. 2 heuristic planner (L501-596): frontier exploration, scheduled rendezvous, tasks.

``heuristic`` is the dissertation's approach as one robot's decentralized
waypoint policy; ``rendezvous`` is its Ch. 2.5 baseline (same exploration and
rendezvous, no task allocation: a task's finder works it alone, L615). A robot
reads only its own ``view`` (map, knowledge base, known tasks) and the public
spec. Joint decisions are taken
at a *sync*, when every robot is connected (a global sync) or at a missed
rendezvous (a partial sync of the robots at the meeting point); each member
evaluates the same deterministic function of what the component shares
(merged map, ``kb_pos`` rows, tasks, the clock), so members agree without
exchanging any plan. Ties go to the lower robot index.

At a sync the group (sorted robot indices):

1. splits itself between exploration and the known unfinished tasks by the
   weighted sum (2.12) (``allocation.split_robots``, exhaustive): expected
   length ``L_n = mu_L (1 - progress)`` of a task; for a partial sync, every
   missing robot counts as a task ``mu_L`` minus the time waited since the
   meeting, staffed by searchers; ``q`` = the slowest member's travel time to
   its nearest reachable frontier (``q = tau_e`` when none is left, which
   makes exploring worth nothing);
2. auctions the slots (``allocation.auction``): bids are known-free path
   lengths to the nearest frontier, the task, or the missing robot's last
   known position;
3. k-means-partitions the unknown cells among the explorers and auctions the
   centroids by distance (Sec. 2.4.1);
4. (global sync only) sets the meeting point x_r by (2.8) and the schedule:
   meetings at ``S + k tau_e`` (k = 1, 2, ...) at x_r until the next global
   sync ``S``, so a robot that missed one meets the others at the next.

Between syncs an explorer goes to the frontier of least cost (2.6)-(2.7),
re-chosen when its target stops being a frontier, every few seconds, or when
it is stuck; it leaves for x_r when ``t + travel >= meeting`` (travel from
the (2.9) route, +20 % + 2 s) and waits there until everyone is connected
or ``wait`` seconds past the meeting (then the partial sync). Every trip
(rendezvous, task, search, home) follows the (2.9) route; a route through
unknown cells is fed to the env's known-free waypoint controller as the
farthest point of the route the robot can already plan to.

A task found while exploring is taken up by one finder: the lowest-index robot
that perceives it among those it is linked to. It triggers (2.10) with travel *times*: go cost =
(2.9) cost to x_r, ``p_e`` = distance travelled since the last global sync,
``mu_nu`` = the robot's own estimate of the task's length (``mu_L`` before it
has worked on it, then robot-seconds worked / progress seen, re-evaluated
every 10 s while staying). Stay (psi = 0): skip meetings and work until done.
Rendezvous (psi = 1): work the task until it must leave for the meeting
(idling at x_r would gain nothing), attend it, and let (2.12) send help.
Robots assigned to a task by (2.12) stay until its progress is seen >= 1.
A searcher visits the missing robot's last known position, its centroid and
its announced target in order; on contact it works the unfinished task near
that robot, if any, else explores. With no reachable frontier left (the own
map is complete), a robot works the nearest known unfinished task, then goes
home and stays.
"""

from __future__ import annotations

import math
import numbers
from typing import Any, ClassVar

import numpy as np
from scipy.spatial.distance import cdist

from epizoo.config import KINDS
from epizoo.core import paths, planning
from epizoo.core.fastnp import clip
from epizoo.policies import heuristic_rules as rules
from epizoo.policies.allocation import auction, split_robots
from epizoo.policies.base import Policy, register

_UAV = KINDS.index("uav")
_BIG = 1e6  # finite stand-in for an unreachable bid, so bids stay ordered


@register
class HeuristicPlanner(Policy):
    """Ch. 2.4 exploration, rendezvous and task allocation; see the module docstring."""

    name = "heuristic"
    action_mode = "waypoint"
    needs_view = True
    allocate_tasks: ClassVar[bool] = True

    @classmethod
    def parameters(cls) -> dict[str, Any]:
        """``tau_e`` s of exploration between rendezvous; ``gamma`` risk coefficient of
        (2.9)/(2.10) per unknown cell; ``alpha``/``beta`` task/exploration weights of
        (2.12); ``delta`` out-of-partition penalty multiplier of (2.6); ``mu_L`` expected
        task length, robot-seconds (200 steps of 0.5 s); ``wait`` s a robot waits at the
        rendezvous after the meeting time before the robots present re-plan without the
        missing ones."""
        return {"tau_e": 60.0, "gamma": 1.0, "alpha": 0.5, "beta": 0.5, "delta": 1.0,
                "mu_L": 100.0, "wait": 20.0}

    def __init__(self, agent: str, spec: Any, **params: Any) -> None:
        super().__init__(agent, spec, **params)  # rejects unknown parameters
        p = self.params
        for key, value in p.items():
            if not (isinstance(value, numbers.Real) and math.isfinite(value) and value >= 0):
                raise ValueError(f"{key}={value!r}; allowed: a finite number >= 0")
        if p["tau_e"] <= 0:
            raise ValueError(f"tau_e={p['tau_e']!r}; allowed: seconds > 0")
        self.tau_e, self.gamma = float(p["tau_e"]), float(p["gamma"])
        self.alpha, self.beta, self.delta = float(p["alpha"]), float(p["beta"]), float(p["delta"])
        self.mu_L, self.wait = float(p["mu_L"]), float(p["wait"])
        w, r = spec.world, spec.robots
        self.n = r.n_robots
        self.cs, self.dt, self.shape = w.cell_size, w.dt, spec.grid_shape()
        speed = {"ugv": r.ugv_speed, "uav": r.uav_speed}
        self.speeds = np.array([speed[k] for k in spec.robot_kinds()], dtype=float)
        self.r_s, self.r_t = r.sensing_radius, spec.tasks.task_radius
        self.r_meet = min(r.comm_radius / 2.0, max(self.shape) * self.cs)
        self.min_gap = min(10.0, self.tau_e / 4.0)
        self._hi = np.array([self.shape[1], self.shape[0]], dtype=float) * self.cs - 1e-3
        self.reset()

    def reset(self, seed: int | None = None) -> None:
        super().reset(seed)
        self.S, self.xr = -math.inf, None  # last global sync, its meeting point
        self.partial_k, self.heading = 0, None  # last partial sync done, meeting I head to
        self.prev_linked = False
        self.role, self.task_key, self.keep_schedule, self.stayer = "explore", None, True, False
        self.search_for, self.search_wps = -1, []
        self.part_cents, self.my_label = None, -1
        self.centroid_of: dict[int, np.ndarray] = {}
        self.seen: set[tuple[float, float]] = set()
        self.odo, self.last_pos = 0.0, None
        self.target, self.target_t = None, -math.inf
        self.blacklist: dict[tuple[int, int], float] = {}
        self.stuck_ref, self.stuck_t = None, 0.0
        self.work, self.p0, self.reeval_t = 0.0, None, 0.0
        self.routes: dict[tuple, rules.Trip] = {}
        self.bound_memo: dict = {}  # rules.route_length_bound's last bound
        self.syncs = 0  # global + partial syncs this robot took part in (diagnostics)
        self.events: list[tuple] = []  # (time, what, details...) for diagnostics and tests

    # -- the step ---------------------------------------------------------------------
    def act(self, obs: dict[str, np.ndarray], view: Any) -> np.ndarray:
        goal = self._step(view)
        if goal is None:
            goal = view.position if view is not None else self.spec.world.home
        return clip(np.asarray(goal, dtype=float), 0.0, self._hi).astype(np.float32)

    def _step(self, view: Any) -> np.ndarray:
        t, me, pos = view.time, self.index, np.asarray(view.position, dtype=float)
        if self.last_pos is not None:
            self.odo += float(np.hypot(*(pos - self.last_pos)))
        self.last_pos = pos
        tasks = sorted(((round(float(k.pos[0]), 6), round(float(k.pos[1]), 6)), float(k.progress))
                       for k in view.tasks)
        new = [(key, prog) for key, prog in tasks if key not in self.seen]
        self.seen.update(key for key, _ in tasks)
        others = np.arange(self.n) != me
        all_linked = bool(np.asarray(view.linked)[others].all())
        if all_linked and (t >= self.S + self.tau_e - 1e-9
                           or (not self.prev_linked and t - self.S >= self.min_gap)):
            self._sync(view, list(range(self.n)), tasks, None)
        else:
            self._maybe_partial(view, tasks)
        self.prev_linked = all_linked
        self.routes = {k: v for k, v in self.routes.items() if t - v.time < 1.0 - 1e-9}

        mycell = rules.cell(pos, self.cs, self.shape)
        trav = view.known_map == rules.FREE
        trav[mycell] = True
        # What I can reach, my frontier and my distance field are worked out only when a
        # decision reads them (_reachable, _frontier, _field): a robot at its task needs
        # none of them, and most exploring steps keep their target.
        self._known, self._trav, self._mycell = view.known_map, trav, mycell
        self._reach = self._fcells = self._dist = None
        open_tasks = [(key, prog) for key, prog in tasks if prog < 1.0 - 1e-9]
        progress = dict(tasks)

        for key, prog in new:  # (2.10) on tasks I perceived myself while exploring
            if (self.role == "explore" and prog < 1.0 - 1e-9 and len(self._frontier())
                    and self._finder(view, np.array(key))):
                self._set_task(key, keep_schedule=True)
                if self.allocate_tasks:
                    self.stayer = self._stay(view, key)
                    self.keep_schedule = not self.stayer
                else:  # the Ch. 2.5 baseline: work it alone, no meetings, until done (L615)
                    self.keep_schedule = False
                self.events.append((t, "found", key, self.stayer or not self.keep_schedule))
                break

        if self.role == "task" and progress.get(self.task_key, 1.0) >= 1.0 - 1e-9:
            self.role = "explore"
        if self.role == "search":
            j = self.search_for
            if np.asarray(view.linked)[j]:
                near = [key for key, _ in open_tasks
                        if np.hypot(*(np.array(key) - view.kb_pos[j])) <= 2 * self.r_t + self.cs]
                if near:
                    self._set_task(near[0], keep_schedule=False)
                else:
                    self.role = "explore"
            else:
                reach = min(self.r_meet, self.r_s)
                while self.search_wps and np.hypot(*(self.search_wps[0] - pos)) <= reach:
                    self.search_wps.pop(0)
                if not self.search_wps:
                    self.role = "explore"

        if self.role == "task":
            key = self.task_key
            if self.keep_schedule and self._meeting_due(view):
                return self._goto(view, self.xr)
            self._track_work(view, key, progress[key])
            return self._goto(view, np.array(key))
        if self.role == "search":
            if self._meeting_due(view):
                return self._goto(view, self.xr)
            return self._goto(view, self.search_wps[0])
        fcells = self._frontier()
        if len(fcells) == 0:  # my map is complete: finish known tasks, then home
            if open_tasks:
                d = [self._travel(np.array(k)) for k, _ in open_tasks]
                self._set_task(open_tasks[int(np.argmin(d))][0], keep_schedule=False)
                return self._goto(view, np.array(self.task_key))
            return self._goto(view, view.home)
        if self._meeting_due(view):
            return self._goto(view, self.xr)
        return self._explore(view, fcells)

    def _finder(self, view: Any, at: np.ndarray) -> bool:
        """Whether I am the one robot that takes up a task I just perceived at ``at``:
        within sensing range, and no linked teammate of lower index is (one finder per
        task, which every member of a group computes alike from the shared ``kb_pos``)."""
        reach = self.r_s + self.cs
        if np.hypot(*(np.asarray(view.position) - at)) > reach:
            return False
        kb, linked = np.asarray(view.kb_pos), np.asarray(view.linked)
        lower = [j for j in range(self.index)
                 if linked[j] and np.hypot(*(kb[j] - at)) <= reach]
        return not lower

    # -- exploration (2.6)-(2.7) ----------------------------------------------------------
    def _reachable(self) -> np.ndarray:
        """Where I can plan to through known-free cells this step."""
        if self._reach is None:
            self._reach = rules.reachable(self._trav, self._mycell)
        return self._reach

    def _frontier(self) -> np.ndarray:
        """My reachable frontier cells this step."""
        if self._fcells is None:
            self._fcells = self._frontier_cells(self._known, self._reachable())
        return self._fcells

    def _frontier_cells(self, known: np.ndarray, reach: np.ndarray) -> np.ndarray:
        """Reachable Sobel frontier cells; if none, known-free cells next to unknown ones
        (Sobel cancels on some symmetric layouts, which would stop exploring early)."""
        sobel, near = rules.frontier_masks(known)
        mask = sobel & reach
        if not mask.any():
            mask = near & reach
        return np.argwhere(mask)

    def _explore(self, view: Any, fcells: np.ndarray) -> np.ndarray:
        t, pos = view.time, np.asarray(view.position, dtype=float)
        if self.stuck_ref is None or t - self.stuck_t >= 10.0:
            if (self.stuck_ref is not None and self.target is not None
                    and np.hypot(*(pos - self.stuck_ref)) < 1.0):
                self.blacklist[rules.cell(self.target, self.cs, self.shape)] = t + 60
                self.target = None
            self.stuck_ref, self.stuck_t = pos, t
        self.blacklist = {c: u for c, u in self.blacklist.items() if u > t}
        if self.blacklist:
            banned = np.array([c in self.blacklist for c in map(tuple, fcells)])
            if not banned.all():
                fcells = fcells[~banned]
        is_frontier = False
        if self.target is not None:
            tc = rules.cell(self.target, self.cs, self.shape)
            is_frontier = bool(((fcells == tc).all(axis=1)).any())
        if is_frontier and t - self.target_t < 5.0:
            return self.target
        pts = planning.center_of(fcells, self.cs)
        self.target, self.target_t = pts[int(np.argmin(self._frontier_costs(fcells, pts)))], t
        return self.target

    def _frontier_costs(self, fcells: np.ndarray, pts: np.ndarray) -> np.ndarray:
        """(2.6) at each frontier cell, my map searched only as far as the cheapest needs."""
        return rules.nearest_frontier_costs(
            self._trav, self._mycell, fcells, pts, self.cs,
            lambda travel: rules.frontier_cost(pts, travel, self.part_cents, self.my_label,
                                               self.delta), self._field)

    # -- routes (2.9) -------------------------------------------------------------------
    def _speed(self, view: Any) -> float:
        return max(float(self.speeds[self.index] * view.speed_factor), 1e-3)

    def _trip(self, view: Any, goal: np.ndarray) -> rules.Trip:
        """The route to ``goal`` as of when it was first asked for; kept 1 s."""
        key = (round(float(goal[0]), 3), round(float(goal[1]), 3))
        if key not in self.routes:
            self.routes[key] = rules.Trip(view.time, view.known_map, view.position, goal,
                                          self.cs, self.gamma, self.bound_memo)
        return self.routes[key]

    def _goto(self, view: Any, goal: np.ndarray) -> np.ndarray:
        goal = np.asarray(goal, dtype=float)
        if view.kind == _UAV:
            return goal
        trip = self._trip(view, goal)
        if not trip.worked_out and trip.known:
            return goal  # a known, not risky route: no need to work it out
        route = trip.route
        if route.path is None or not route.risky:
            return goal  # the env's controller plans p_k itself
        return rules.known_prefix(route.path, self._reachable(), self.cs)

    def _field(self) -> np.ndarray:
        """My known-free distance field of this step, searched on first use."""
        if self._dist is None:
            self._dist = paths.distance_field_within(self._trav, self._mycell, self.cs,
                                                        math.inf)
        return self._dist

    def _travel(self, goal: np.ndarray) -> float:
        d = self._field()[rules.cell(goal, self.cs, self.shape)]
        return float(d) if np.isfinite(d) else _BIG + float(np.hypot(*(goal - self.last_pos)))

    # -- rendezvous (2.8) ----------------------------------------------------------------
    def _meeting_due(self, view: Any) -> bool:
        """Whether it is time to be on the way to (or waiting at) the next meeting."""
        if self.xr is None or not math.isfinite(self.S):
            return False
        t = view.time
        if self.heading is not None:
            if t <= self.S + self.heading * self.tau_e + self.wait:
                return True
            self.heading = None
        k = max(1, math.ceil((t - self.wait - self.S) / self.tau_e - 1e-9))
        trip = self._trip(view, self.xr)
        if not trip.worked_out:
            # Most of the time the meeting is far off: with the route's length at most
            # the bound, travel is at most ``most`` (the same operations, rounded the same
            # way, on a larger number), and leaving that late is still early for both
            # meetings, so the answer is no without working out the route.
            for tight in (False, True):  # the cheap bound first, then the searched one
                most = 1.2 * trip.length_bound(tight) / self._speed(view) + 2.0
                if all(self.S + kk * self.tau_e - most > t for kk in (k, k + 1)):
                    return False
        route = trip.route
        if route.path is None:
            return False
        travel = 1.2 * route.length / self._speed(view) + 2.0
        for kk in (k, k + 1):
            m = self.S + kk * self.tau_e
            if m - travel <= t <= m + self.wait - travel:
                self.heading = kk
                return True
        return False

    def _maybe_partial(self, view: Any, tasks: list) -> None:
        """At ``wait`` s past a meeting, the robots at x_r re-plan without the missing."""
        if self.xr is None or not math.isfinite(self.S):
            return
        k = math.floor((view.time - self.wait - self.S) / self.tau_e + 1e-9)
        if k < 1 or k <= self.partial_k:
            return
        self.partial_k = k
        kb = np.asarray(view.kb_pos)
        near = np.hypot(*(kb - self.xr).T) <= self.r_meet
        if not near[self.index]:
            return
        linked = np.asarray(view.linked).copy()
        linked[self.index] = True
        group = [int(r) for r in np.flatnonzero(near & linked)]
        # The baseline has no searchers, so keeping x_r for the absent robots' sake would
        # only make the present ones commute to a stale point: they re-plan it (and the
        # schedule) among themselves, as at a global sync. An absent robot then meets
        # nobody at the old point and explores on alone (L557).
        self._sync(view, group, tasks, self.S + k * self.tau_e if self.allocate_tasks else None)

    def _sync(self, view: Any, group: list[int], tasks: list, meeting: float | None) -> None:
        """Joint allocation of ``group``; ``meeting`` None for a global sync (see module doc)."""
        t, me, known = view.time, self.index, view.known_map
        kb = np.asarray(view.kb_pos, dtype=float)
        if not self.allocate_tasks:  # the Ch. 2.5 baseline keeps a task's worker on it
            workers = self._lone_workers(kb, group, tasks)
            if me in workers:
                self._set_task(workers[me], keep_schedule=False)
                self.target, self.heading, self.syncs = None, None, self.syncs + 1
                if meeting is None:
                    self.S, self.partial_k, self.odo = t, 0, 0.0
                self.events.append((t, "keep_task", tuple(group), workers[me]))
                return
            group = [r for r in group if r not in workers]
        cells = planning.cell_of(kb[group], self.cs, self.shape)
        trav = known == rules.FREE
        trav[cells[:, 0], cells[:, 1]] = True
        fields = [paths.distance_field(trav, tuple(c), self.cs) for c in cells]
        fcells = self._frontier_cells(known, np.isfinite(np.stack(fields)).any(axis=0))
        speed = self.speeds[group] * np.maximum(np.asarray(view.kb_factor)[group], 1e-3)
        front = np.array([f[fcells[:, 0], fcells[:, 1]].min() if len(fcells) else np.inf
                          for f in fields])
        ok = np.isfinite(front)
        q = float((front[ok] / speed[ok]).max()) if ok.any() else self.tau_e
        open_tasks = [(np.array(key), self.mu_L * (1.0 - prog)) for key, prog in tasks
                      if prog < 1.0 - 1e-9]
        missing: list[int] = []
        if meeting is not None and self.mu_L - (t - meeting) > 0:
            missing = [j for j in range(self.n) if j not in group]
        goals = open_tasks + [(kb[j], self.mu_L - (t - meeting)) for j in missing]
        while len(goals) > 1 and math.comb(len(group) + len(goals), len(goals)) > 20000:
            goals.pop()  # keep the exhaustive search of (2.12) small
        if self.allocate_tasks and goals:
            z, _ = split_robots(len(group), [g[1] for g in goals], self.tau_e,
                                q if len(fcells) else self.tau_e, self.alpha, self.beta)
        else:
            z = (len(group),) + (0,) * len(goals)
        slots = [-1] * z[0] + [n for n in range(len(goals)) for _ in range(z[n + 1])]
        cost = np.empty((len(group), len(slots)))
        for i, f in enumerate(fields):
            for s, n in enumerate(slots):
                if n < 0:
                    cost[i, s] = front[i] if np.isfinite(front[i]) else _BIG
                else:
                    g = goals[n][0]
                    c = planning.cell_of(g, self.cs, self.shape)
                    d = f[c[0], c[1]]
                    cost[i, s] = d if np.isfinite(d) else _BIG + np.hypot(*(g - kb[group[i]]))
        won = auction(cost)
        mine = slots[won[group.index(me)]]
        explorers = [group[i] for i in range(len(group)) if slots[won[i]] < 0]
        cents, sizes = np.zeros((0, 2)), np.zeros(0)
        unknown = np.argwhere(known == rules.UNKNOWN)
        if explorers and len(unknown):
            seed = int(round(t / self.dt)) * 131 + len(group)
            labels, cents = planning.kmeans_partition(planning.center_of(unknown, self.cs),
                                                      len(explorers), seed)
            sizes = np.bincount(labels, minlength=len(explorers)).astype(float)
            got = auction(cdist(kb[explorers], cents))
            for r, k in zip(explorers, got, strict=True):
                self.centroid_of[r] = cents[k]
            if me in explorers:
                self.part_cents, self.my_label = cents, int(got[explorers.index(me)])
        self.target, self.heading, self.syncs = None, None, self.syncs + 1
        self.stayer = False
        if mine < 0:
            self.role = "explore"
        elif mine < len(open_tasks):
            self._set_task(tuple(float(v) for v in open_tasks[mine][0]), keep_schedule=False)
        else:
            j = missing[mine - len(open_tasks)]
            plan = view.kb_plans[j]
            wps = [kb[j], self.centroid_of.get(j), None if plan is None else plan[-1]]
            self.role, self.search_for = "search", j
            self.search_wps = [np.asarray(w, dtype=float) for w in wps if w is not None]
        if meeting is None:
            self.S, self.partial_k, self.odo = t, 0, 0.0
            valid = rules.reachable_mask(known, cells)
            self.xr = rules.rendezvous_point(cents, sizes, valid, self.cs) if len(cents) else None
            if self.xr is None:
                c = rules.moore_validate(valid, tuple(cells.mean(axis=0).astype(int)))
                self.xr = None if c is None else planning.center_of(np.asarray(c), self.cs)
        xr = None if self.xr is None else tuple(float(v) for v in self.xr)
        self.events.append((t, "sync" if meeting is None else "partial", tuple(group), z,
                            int(mine), xr))

    def _lone_workers(self, kb: np.ndarray, group: list[int],
                      tasks: list) -> dict[int, tuple[float, float]]:
        """Baseline only (no (2.12)): for each unfinished task, the lowest-index member of
        ``group`` within the task radius keeps working it alone; robot -> task key. Every
        member computes this alike from the shared ``kb_pos`` and tasks."""
        out: dict[int, tuple[float, float]] = {}
        for key, prog in tasks:
            if prog >= 1.0 - 1e-9:
                continue
            near = [r for r in group if r not in out
                    and np.hypot(*(kb[r] - np.array(key))) <= self.r_t]
            if near:
                out[near[0]] = key
        return out

    # -- tasks (2.10) -------------------------------------------------------------------
    def _set_task(self, key: tuple[float, float], keep_schedule: bool) -> None:
        if self.role != "task" or self.task_key != key:
            self.work, self.p0, self.reeval_t = 0.0, None, 0.0
        self.role, self.task_key, self.keep_schedule = "task", key, keep_schedule
        self.stayer = False

    def _mu_nu(self, progress: float) -> float:
        """My estimate of the task's actual length: robot-seconds worked / progress seen."""
        if self.p0 is None or progress - self.p0 < 0.005:
            return self.mu_L
        return self.work / (progress - self.p0)

    def _track_work(self, view: Any, key: tuple[float, float], progress: float) -> None:
        at = np.array(key)
        if np.hypot(*(np.asarray(view.position) - at)) > self.r_t:
            return
        if self.p0 is None:
            self.p0, self.reeval_t = progress, view.time
        kb = np.asarray(view.kb_pos)
        helpers = np.asarray(view.linked) & (np.hypot(*(kb - at).T) <= self.r_t)
        self.work += (1 + int(helpers.sum())) * self.dt
        if self.stayer and view.time - self.reeval_t >= 10.0:  # re-evaluate (2.10)
            self.reeval_t = view.time
            self.stayer = self._stay(view, key, self._mu_nu(progress))
            self.keep_schedule = not self.stayer
            self.events.append((view.time, "reevaluate", key, self.stayer))

    def _stay(self, view: Any, key: tuple[float, float], mu_nu: float | None = None) -> bool:
        """(2.10) for the task at ``key``: True = stay until done, False = rendezvous."""
        if self.xr is None:
            return True
        speed = self._speed(view)
        go = self._trip(view, self.xr).route.cost / speed
        mu = self.mu_L if mu_nu is None else mu_nu
        return rules.stay_at_task(go, self.odo / speed, mu, self.mu_L)



@register
class RendezvousPlanner(HeuristicPlanner):
    """Ch. 2.5 baseline: the same exploration and rendezvous, no task allocation.

    As the seed describes it (L615: "agents complete tasks alone until the other
    agents have completed their respective partitions"): the robot that finds a
    task while exploring stays and works it alone until it is done, skipping
    every meeting (no (2.10) choice). A sync makes every other member an explorer
    (no (2.12), no searchers); a member at an unfinished task (the lowest-index
    one within its radius) keeps working it, and the others partition the map
    without it. With no searchers, the robots present at a missed meeting
    re-plan x_r and the schedule among themselves, as at a global sync. Once a
    robot's map is complete it works the nearest known unfinished task until
    done, then goes home.
    """

    name = "rendezvous"
    allocate_tasks = False

