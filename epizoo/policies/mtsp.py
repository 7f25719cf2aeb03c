"""Ch. 5 replanners for the open mTSP: ``mtsp_backtrack`` (baseline) and ``mtsp_epistemic``.

Both act in ``waypoint`` mode from the robot's own ``(obs, view)``; ``mcts``
(:mod:`epizoo.policies.mcts`) extends ``mtsp_epistemic``. Every robot first
computes the centralized plan (:func:`mtsp_team.mission_plan`) from what is
known a priori — tasks, every robot's start and end depot, nominal speeds —
so all robots hold the same routes. Then, each step, from its own knowledge:

**Facts it uses** (shared inside a comm component by the env's merge):
a task is done when its progress was seen or told; robot j is *known stopped*
when its known speed factor is 0 (someone within range learned it from j,
so j has been found); j is *at its depot* when its last known position is
within ``home_radius`` of its end depot.

**Alg. 5 re-auction**, whenever my component's facts change. Pool ``V_c``:
the open tasks whose planned owner is known stopped, or (epistemic policies
only; the baseline re-plans only a found stopped robot's tasks) is a slowed
member of my component. Bidders: my
component's members able to move, each with its planned open tasks (slowed
members without theirs), from its current position at its known speed.
Members hold the same facts and positions, so they compute the same split;
each executes its own share, and keeps every task it ever won. A later split
(new contact) again covers the whole pool among its members, so tasks can be
duplicated but never dropped.
A slowed robot outside my component keeps its tasks (it knows no split).

**Checking** (the baseline's only recovery; the safety net of the others):
robot j is checked by the robot, not known stopped, whose end depot is
nearest to j's (ties: lower id). After finishing its tour, a checker waits at
its depot until j's planned finish time divided by the slowest hypothesis
speed (0.6) has passed (when j is also its checker, the higher id of the two
waits longer, for j's round trip between their depots, so they do not search
for each other at once; while two or more faults may be unknown, the next
robots by depot distance follow, a period apart each, since j's checker may be
stopped too); if j was not seen at its depot by then, it goes to j's end depot
and backtracks along j's planned route to j's start; once the whole path is searched it gives up
on j. A search that senses j moving marks j *checked* (it can finish on its
own): no chase starts for it, and its check is repeated only if it is still
not seen home a period later (it may have stopped since). The epistemic
policies reason more: a checker starts once j's particle of the mildest fault
hypothesis (0.8) would be home (from j's freshest news, plus a step per task
for the landings), since then only the slower hypotheses are left; it never
checks a teammate known slowed (each robot faults at most once: it moves and
comes home), nor anyone once it knows of as many faults as the scenario has
(its count is public: the others are healthy, only late with extra tasks).

**Last resort** (``mtsp_epistemic``, ``mcts``): a teammate's actual route can differ
from the planned one (``mcts`` reorders its own tasks), so a search along the
believed path can pass it by more than ``r_s``. When its tour is done, a checker that
gave up on j sweeps once — j's end depot, then lane by lane (``1.5·r_s`` apart) the
bounding box of j's start, planned tasks and end depot: a robot stopped there is
sensed — one period (j's planned finish at the slowest hypothesis) after it would
start backtracking on j: the sweep is long, and a robot away from home delays the
end of the mission, so it is kept for when j being stopped is all that is left,
and for while a fault is still unknown to me. A j that left its area (to find a
teammate) and stopped outside it is not there: a period after the area sweep,
the whole map is swept once. A sweep that cannot end (with the drive home) before
the mission's time limit is not started: a j that is only slow can still come home,
and the mission end with everyone there.
(The baseline keeps only its backtracking, as L1516 defines it.)

**Epistemic layer** (``mtsp_epistemic``, ``mcts``). Belief particles ``p_ij,b``
move along j's believed path — from its last known position (at the time I
learned it), through its planned open tasks, to its end depot — at ``h_b·v``
for the hypotheses ``B`` (1, 0.8, 0.6; L1515), less half a step's drive per
task passed (the waypoint controller's landing on each task). When my
sensing disc covers a particle and j is not sensed, the particle is refuted
(``perceive(¬track)``, (5.11)); news of j (any fresher knowledge) restores all
of them. A particle is refuted only inside my disc by a margin (r_s less one
step's drive at its speed, at most half of r_s: a healthy robot runs 1–3 m off
its particles, cutting corners at tasks and landing on them), so a healthy j
just out of sensing range is not refuted. Once j's *nominal* particle is
refuted (j is not where a healthy j would be; a slower particle refuted only
says j is not that slow) while a fault is still unknown to me, I *find* j
myself: I intercept ((5.13)) its most likely live particle; when all are
refuted (all belief states checked), I backtrack along j's believed path
from its slowest particle back to where j was last known (L1466,
Fig. 5.4(b)); a search that ends without finding j gives up. Once every task
is known done, nothing is left to re-auction: no such search starts, a running
one is dropped, and finding is left to the depot checks (chasing teammates
that merely deviated from their believed paths kept teams from coming home).
After the re-auction, ``mtsp_epistemic`` may *gossip*: it intercepts ((5.13))
the disconnected teammate that is not believed faulted and whose interception
is soonest, if meeting it and splitting my share of ``V_c`` with it (Alg. 5)
is estimated to finish sooner than doing the share alone. ``mtsp_epistemic``
orders its tasks by nearest neighbour + 2-opt; ``mcts`` searches the order
(find, gossip, tasks) with UCT.

The plans use the ``"bilevel"`` interaction objective (5.8), ``δ = 0.3``,
for the epistemic policies and the makespan objective (5.2) for the baseline
(L1516–L1520). A stopped robot (my own factor 0) holds still.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from epizoo.policies import mtsp_team as team
from epizoo.policies.base import Policy, register
from epizoo.policies.baselines import in_map


class _MTSPPolicy(Policy):
    action_mode = "waypoint"
    variant = "makespan"
    epistemic = False
    last_resort_sweep = False  # sweep j's area once the searches gave up (module docstring)

    @classmethod
    def parameters(cls) -> dict[str, Any]:
        return {"ga_population": 20, "ga_generations": 25, "delta": 0.3}

    def __init__(self, agent: str, spec: Any, **params: Any) -> None:
        super().__init__(agent, spec, **params)
        if not (self.params["ga_population"] >= 2 and self.params["ga_generations"] >= 0
                and 0 <= self.params["delta"] <= 1):
            raise ValueError(f"ga_population={self.params['ga_population']!r} (>= 2), "
                             f"ga_generations={self.params['ga_generations']!r} (>= 0), "
                             f"delta={self.params['delta']!r} (in [0, 1]): out of range")
        r = spec.robots
        self.n = r.n_robots
        kinds = spec.robot_kinds()
        self.nominal = np.array([r.uav_speed if k == "uav" else r.ugv_speed for k in kinds])
        self.hyp = np.asarray(spec.faults.hypotheses, dtype=float)
        self.slowest = float(self.hyp[self.hyp > 0].min()) if (self.hyp > 0).any() else 1.0
        self.nominal_hyp = int(np.argmax(self.hyp))  # the healthy-speed hypothesis (h = 1)
        moving = np.sort(self.hyp[self.hyp > 0])[::-1]  # healthy first
        # The mildest fault hypothesis (0.8): when it is refuted too, only slower ones are left.
        self.mild = float(moving[1]) if len(moving) > 1 else self.slowest
        self.r_s, self.r_c = r.sensing_radius, r.comm_radius
        # (N, |B|) how close p_ij,b must be to refute it: r_s less one step's drive at its
        # speed, at most half of r_s. The particles run 1-3 m off a healthy robot (corners
        # cut at tasks, landings), so at the disc's edge a healthy j was "refuted" where it
        # was just out of sensing range.
        self.refute_radius = self.r_s - np.minimum(
            self.hyp[None, :] * self.nominal[:, None] * spec.world.dt, 0.5 * self.r_s)
        self.home_radius = spec.world.home_radius

    def reset(self, seed: int | None = None) -> None:
        super().reset(seed)
        self.plan0: list[list[int]] | None = None
        self.route: list[int] = []
        self.search: tuple[int, list[np.ndarray]] | None = None  # (robot, waypoints left)
        self.search_lost = False  # the search began because j was lost (_on_lost)
        self.given_up: set[int] = set()
        self.at_depot: set[int] = set()
        self.checked: dict[int, float] = {}  # found moving while I checked on it: when
        self.swept: dict[int, int] = {}  # sweeps I made for j (the last resort): 1 area, 2 map
        self.facts: tuple | None = None
        self.won: list[int] = []  # my share of the last re-auction pool
        self.gossip: int | None = None

    # -- setup ---------------------------------------------------------------------------
    def _setup(self, view: Any) -> None:
        order = sorted(view.tasks, key=lambda t: (float(t.pos[0]), float(t.pos[1])))
        self.tasks = np.array([t.pos for t in order], dtype=float).reshape(-1, 2)
        self.slot = [t.slot for t in order]
        self.starts, self.ends = np.array(view.starts), np.array(view.depots)
        self.plan0 = team.mission_plan(self.starts, self.ends, self.tasks, self.nominal,
                                       self.r_c, self.variant, self.params["delta"],
                                       self.params["ga_population"],
                                       self.params["ga_generations"])
        self.finish0 = np.array([team.tour_time(self.starts[j], self.tasks, self.plan0[j],
                                                self.ends[j], self.nominal[j])
                                 for j in range(self.n)])
        self.period = self.finish0 / self.slowest  # planned finish at the slowest hypothesis
        self.route = list(self.plan0[self.index])
        h = len(self.hyp)
        self.refuted = np.zeros((self.n, h), dtype=bool)
        self.news = np.full(self.n, -1.0)  # kb_time of j when my particles were anchored

    # -- acting --------------------------------------------------------------------------
    def act(self, obs: dict[str, np.ndarray], view: Any) -> np.ndarray:
        if view is None:
            raise ValueError(f"{self.name} needs the robot's AgentView")
        if self.plan0 is None:
            self._setup(view)
        me = self.index
        if view.speed_factor <= 0:
            return in_map(view.position, self.spec)  # stopped: nothing to do but be found
        seen = {t.slot: t.progress for t in view.tasks}
        self.done = np.array([seen[s] >= 1.0 for s in self.slot], dtype=bool)
        for j in range(self.n):
            if np.hypot(*(view.kb_pos[j] - self.ends[j])) <= self.home_radius:
                self.at_depot.add(j)
        stopped = {j for j in range(self.n) if j != me and view.kb_factor[j] <= 0}
        if self.epistemic:
            self._perceive(view, stopped)
        self._replan(view, stopped)
        target = self._target(view, stopped)
        return in_map(target, self.spec)

    def _open(self, route: list[int]) -> list[int]:
        return [k for k in route if not self.done[k]]

    # -- Alg. 5 ----------------------------------------------------------------------------
    def _replan(self, view: Any, stopped: set[int]) -> None:
        me = self.index
        members = [me, *np.flatnonzero(view.linked).tolist()]
        movers = [s for s in members if view.kb_factor[s] > 0 or s == me]
        slowed = {s for s in movers if view.kb_factor[s] < 1.0} if self.epistemic else set()
        owners = stopped | slowed
        pool = [k for j in sorted(owners) for k in self._open(self.plan0[j])]
        facts = (tuple(sorted(stopped)), tuple(sorted(movers)), tuple(pool))
        if facts == self.facts:
            self.route = self._open(self.route)
            return
        self.facts = facts
        base = {s: ([] if s in slowed else self._open(self.plan0[s])) for s in movers}
        if not pool:  # keep the planned order: teammates' particles follow it
            self.route = self._open(self.plan0[me]) + self._open(self.won)
            return
        pos = np.array(view.kb_pos, dtype=float)
        pos[me] = view.position
        speed = self.nominal * np.maximum(np.array(view.kb_factor, dtype=float), 1e-6)
        speed[me] = self.nominal[me] * view.speed_factor
        tours = team.balanced_partition(movers, pos, speed, self.ends, self.tasks, base,
                                        sorted(pool))
        # What I won before stays mine (a teammate may count on it): shares only grow.
        kept = [k for k in self._open(self.won) if k not in tours[me]]
        self.won = [k for k in tours[me] if k in pool] + kept
        self.route = self._order(view, tours[me] + kept)
        self._after_partition(view, stopped)

    def _after_partition(self, view: Any, stopped: set[int]) -> None:
        """Hook: the epistemic policies consider gossip here."""

    def _order(self, view: Any, route: list[int]) -> list[int]:
        return team.order_route(np.array(view.position), self.ends[self.index], self.tasks,
                                route)

    # -- moving ----------------------------------------------------------------------------
    def _target(self, view: Any, stopped: set[int]) -> np.ndarray:
        me = self.index
        if self.search is not None and self.search_lost and self.done.all():
            # Every task is done: nothing is left to re-auction, so finding a lost robot
            # is now the depot checks' job (a chase of teammates that merely deviated
            # from their believed paths would keep the team from ever coming home).
            self.search = None
        if self.search is not None:
            j, pts = self.search
            if view.kb_time[j] >= view.time - 1e-9 or j in stopped:
                self.search = None  # found (sensed) or someone found it
                if j not in stopped:
                    self.checked[j] = view.time  # it moves: it can finish on its own
            elif pts is None:  # find a dynamic robot: intercept its most likely live particle
                live = np.flatnonzero(~self.refuted[j] & (self.hyp > 0))
                if len(live):
                    return self.intercept(view, j, int(live[0]))
                self._start_search(j, self.search_path(view, j))  # all checked: backtrack
                self.search_lost = True
                return self.search[1][0]
            else:
                while pts and np.hypot(*(pts[0] - view.position)) <= 0.5 * self.r_s:
                    pts.pop(0)
                if pts:
                    return pts[0]
                self.given_up.add(j)
                self.search = None
        target = self._next_goal(view, stopped)
        if target is not None:
            return target
        # Tour done: check the teammates I am responsible for, then stay at my depot.
        unknown = self._unknown_faults(view)
        for j in self._check_order(stopped):
            if j in self.at_depot or j in stopped:
                continue
            if self.epistemic and unknown == 0:
                # I know of every fault the scenario has (its count is public), so every
                # other teammate is healthy and comes home on its own; it is only late
                # because it took on a faulted robot's tasks.
                break
            if self.epistemic and 0 < view.kb_factor[j] < 1:
                continue  # known slowed: its one fault struck, it moves and comes home
            if j in self.checked and view.time < self.checked[j] + self.period[j]:
                continue  # seen moving lately; a period later, not home yet, it may have stopped
            start = self._check_after(view, j, stopped, unknown)
            if view.time < start:
                continue
            if j in self.given_up:
                # The sweep is long and keeps me from home (where the mission ends): only
                # once a further period has passed, when j being stopped is all that is left.
                # A j that left its own area (to find a teammate) and stopped there is not
                # in it: a period after that sweep, the whole map is swept once.
                sweeps = self.swept.get(j, 0)
                late = start + (1 + sweeps) * self.period[j]
                if (self.last_resort_sweep and sweeps < 2 and view.time >= late
                        and unknown > 0):
                    self.swept[j] = sweeps + 1
                    path = self.sweep_path(view, j, whole_map=sweeps == 1)
                    if self._ends_in_time(view, path):
                        self._start_search(j, path)
                        return self.search[1][0]
                continue
            path = team.path_points(self.starts[j], self.tasks, self.plan0[j], self.ends[j])
            self._start_search(j, _resample(path[::-1], 0.5 * self.r_s))
            return self.search[1][0] if self.search else self.ends[me]
        return self.ends[me]

    def _next_goal(self, view: Any, stopped: set[int]) -> np.ndarray | None:
        route = self._open(self.route)
        self.route = route
        return self.tasks[route[0]] if route else None

    def _start_search(self, j: int, waypoints: np.ndarray | None) -> None:
        """Search for j through ``waypoints`` in order (``None``: chase its live particles
        first); found when j is sensed."""
        self.search = (j, None if waypoints is None else [np.array(p) for p in waypoints])
        self.search_lost = False  # a depot check or sweep; _on_lost marks its own

    def _ends_in_time(self, view: Any, path: np.ndarray) -> bool:
        """Whether I can drive ``path`` and then home before the mission's time limit. A
        sweep that cannot is not started: if j is only slow (not stopped) the mission can
        still end with everyone home, and a sweeper still out would fail it."""
        me = self.index
        v = self.nominal[me] * view.speed_factor
        legs = np.vstack([view.position, path, self.ends[me]])
        return view.time + team.path_length(legs) / v <= self.spec.world.max_time

    def _check_after(self, view: Any, j: int, stopped: set[int], unknown: int) -> float:
        """When I start checking on j (inf: not my job).

        Once j's planned finish at the slowest moving hypothesis (the period ``P_j``)
        has passed, if I am j's checker (rank 0). If j is also my checker (our depots
        are each other's nearest), the higher id of us waits longer, for j's round trip
        between our depots: a j that moves comes to check on me first (its search
        starts at my depot, where I wait and it senses me), so the two do not search
        for each other at once. The robot of rank r among j's checkers starts r periods
        later, and only while more than r faults are still ``unknown`` to me
        (:meth:`_unknown_faults`): then j's first checkers may be stopped too.
        """
        me = self.index
        period = self.period[j]
        rank = self._checkers(j, stopped).index(me)
        if rank > 0 and rank >= unknown:
            return float("inf")
        # The baseline waits out the slowest hypothesis (L1516). An epistemic checker
        # starts once j's particle of the mildest fault hypothesis (0.8) is at j's depot
        # and j was not seen there: only the slower hypotheses are left, and backtracking
        # j's route meets a slowed j as well as a stopped one. (A healthy j lands on each
        # task, about a step each, so the drive alone would call it late.)
        # Fresher news of j moves that time on: from where j was last known, along its
        # believed path, at the mild hypothesis (or j's known slower speed).
        if self.epistemic:
            mild, dt = self.mild, self.spec.world.dt
            first = self.finish0[j] / mild + len(self.plan0[j]) * dt
            f = float(view.kb_factor[j])
            v = self.nominal[j] * (min(mild, f) if f > 0 else mild)
            left = team.path_length(self.believed_path(view, j)) / v
            first = max(first, view.kb_time[j] + left + len(self._open(self.plan0[j])) * dt)
        else:
            first = period
        t = first + self.spec.world.dt + rank * period
        if rank == 0 and self._checkers(me, stopped)[:1] == [j] and me > j:
            t += 2.0 * float(np.hypot(*(self.ends[me] - self.ends[j]))) / self.nominal[j]
        return t

    def _unknown_faults(self, view: Any) -> int:
        """Faults (the scenario's count, public) I do not know of: every robot whose known
        speed factor is below 1 (stopped or slowed, me included) is one I know."""
        known = int((np.asarray(view.kb_factor) < 1.0).sum())
        return max(self.spec.faults.n_faults - known, 0)

    def _check_order(self, stopped: set[int]) -> list[int]:
        """Teammates I may check on, those I am the first checker of first."""
        me = self.index
        others = [j for j in range(self.n) if j != me and j not in stopped]
        return sorted(others, key=lambda j: (self._checkers(j, stopped).index(me), j))

    def _checkers(self, j: int, stopped: set[int]) -> list[int]:
        """Who checks on j, in turn: the robots not known stopped, by the distance of
        their end depot to j's (ties: lower id)."""
        cands = [s for s in range(self.n) if s not in stopped and s != j]
        return sorted(cands, key=lambda s: (float(np.hypot(*(self.ends[s] - self.ends[j]))), s))

    # -- epistemic --------------------------------------------------------------------------
    def _perceive(self, view: Any, stopped: set[int]) -> None:
        """Refute particles my sensing disc covers where the teammate is not (5.11)."""
        me, t = self.index, view.time
        for j in range(self.n):
            if j == me or j in stopped or j in self.at_depot:
                continue
            if view.kb_time[j] != self.news[j]:
                self.news[j] = view.kb_time[j]
                self.refuted[j] = False  # fresh news of j: every hypothesis possible again
                if j in self.given_up:
                    self.given_up.discard(j)
            if view.kb_time[j] >= t - 1e-9:
                continue  # j is sensed or linked now
            p = self.particles(view, j)
            cover = np.hypot(*(p - view.position).T) <= self.refute_radius[j]
            self.refuted[j] |= cover
            # Only the nominal hypothesis refuted says j is faulted: j is not where a
            # healthy j would be. A slower particle refuted says j is ahead of it (j is
            # *not* that slow); chasing on that sent healthy robots off their tours, which
            # put them off their own particles in turn, and the false alarms cascaded.
            # Knowing of every fault the scenario has, j is healthy: a refuted particle
            # is then the particles' error, not news.
            if (self.refuted[j][self.nominal_hyp] and j not in self.given_up
                    and j not in self.checked and self._unknown_faults(view) > 0):
                self._on_lost(view, j)

    def _on_lost(self, view: Any, j: int) -> None:
        """j is not where I believed: find it now (unless already searching, or every task
        is done: then only the depot checks look for it)."""
        if self.search is None and not self.done.all():
            self._start_search(j, None)
            self.search_lost = True

    def intercept(self, view: Any, j: int, b: int) -> np.ndarray:
        """Where my reachable disc first meets particle ``p_ij,b`` ((5.13))."""
        v = self.nominal[self.index] * view.speed_factor
        age = max(view.time - view.kb_time[j], 0.0)
        speed = self.hyp[b] * self.nominal[j]
        _, where = team.intercept_time(np.array(view.position), v, self.believed_path(view, j),
                                       speed * age, speed, self.r_c)
        return where

    def search_path(self, view: Any, j: int) -> np.ndarray:
        """From j's slowest particle back along its believed path to where it was last known
        (L1466, Fig. 5.4(b))."""
        path = self.believed_path(view, j)
        slow = self.slowest * self.nominal[j] * max(view.time - view.kb_time[j], 0.0)
        step = 0.5 * self.r_s
        return team.along(path, np.append(np.arange(slow, 0.0, -step), 0.0))

    def sweep_path(self, view: Any, j: int, whole_map: bool = False) -> np.ndarray:
        """j's end depot, then lanes ``1.5·r_s`` apart over the bounding box of j's start,
        planned tasks and end depot (inside the map; ``whole_map``: the map), from the
        corner nearest that depot."""
        pts = np.vstack([self.starts[j], self.ends[j], self.tasks[self.plan0[j]]])
        H, W = self.spec.grid_shape()
        size = np.array([W, H], dtype=float) * self.spec.world.cell_size
        lo = np.zeros(2) if whole_map else np.clip(pts.min(axis=0), 0.0, size)
        hi = size.copy() if whole_map else np.clip(pts.max(axis=0), 0.0, size)
        gap = 1.5 * self.r_s
        ys = np.append(np.arange(lo[1], hi[1], gap), hi[1])
        lanes = []
        for k, y in enumerate(ys):
            xs = (lo[0], hi[0]) if k % 2 == 0 else (hi[0], lo[0])
            lanes += [(xs[0], y), (xs[1], y)]
        path = np.array(lanes, dtype=float)
        ends = (path[0], path[-1])
        if np.hypot(*(ends[1] - self.ends[j])) < np.hypot(*(ends[0] - self.ends[j])):
            path = path[::-1]
        # j's end depot first: a j that is home (or waiting there for me) is sensed at once.
        return _resample(np.vstack([self.ends[j], path]), 0.5 * self.r_s)

    def believed_path(self, view: Any, j: int) -> np.ndarray:
        """j's path from where I last knew it: its planned open tasks, then its depot."""
        return team.path_points(view.kb_pos[j], self.tasks, self._open(self.plan0[j]),
                                self.ends[j])

    def particles(self, view: Any, j: int) -> np.ndarray:
        """(|B|, 2) belief particles ``p_ij,b`` at hypotheses ``B`` (L1420).

        Each is ``h_b·v·age`` metres along j's believed path, less half a step's drive
        per task already passed (the waypoint controller lands on each task).
        """
        path = self.believed_path(view, j)
        age = max(view.time - view.kb_time[j], 0.0)
        d = self.hyp * self.nominal[j] * age
        cum = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(path, axis=0).T))])
        passed = np.searchsorted(cum[1:-1], d, side="right")
        d = np.maximum(d - passed * 0.5 * self.spec.world.dt * self.hyp * self.nominal[j], 0.0)
        return team.along(path, d)


@register
class MTSPBacktrack(_MTSPPolicy):
    """Baseline (L1516): makespan-optimal routes; find missing robots after the depot."""

    name = "mtsp_backtrack"


@register
class MTSPEpistemic(_MTSPPolicy):
    """Interaction-rewarded plan, belief particles, find, Alg. 5 and gossip, no search."""

    name = "mtsp_epistemic"
    variant = "bilevel"
    epistemic = True
    last_resort_sweep = True

    def _after_partition(self, view: Any, stopped: set[int]) -> None:
        self.gossip = None
        if not self.won or not stopped:
            return
        me = self.index
        v = self.nominal[me] * view.speed_factor
        alone = team.tour_time(view.position, self.tasks, self.route, self.ends[me], v)
        best = None
        for j in range(self.n):
            if j == me or view.linked[j] or j in stopped or self.refuted[j].all():
                continue
            b = int(np.flatnonzero(~self.refuted[j])[0]) if (~self.refuted[j]).any() else 0
            path = self.believed_path(view, j)
            age = max(view.time - view.kb_time[j], 0.0)
            t_r, where = team.intercept_time(view.position, v, path,
                                             self.hyp[b] * self.nominal[j] * age,
                                             self.hyp[b] * self.nominal[j], self.r_c)
            if not np.isfinite(t_r):
                continue
            # After meeting at ``where``, split my share of the pool with j (Alg. 5).
            pos = np.array([where, where])
            base = {0: [k for k in self.route if k not in self.won], 1: self._open(self.plan0[j])}
            split = team.balanced_partition([0, 1], pos, np.array([v, self.nominal[j]]),
                                            self.ends[[me, j]], self.tasks, base, self.won)
            shared = t_r + max(team.tour_time(where, self.tasks, split[0], self.ends[me], v),
                               team.tour_time(where, self.tasks, split[1], self.ends[j],
                                              self.nominal[j]))
            if shared < alone and (best is None or t_r < best[0]):
                best = (t_r, j)
        if best is not None:
            self.gossip = best[1]

    def _next_goal(self, view: Any, stopped: set[int]) -> np.ndarray | None:
        j = self.gossip
        if j is not None:
            if view.linked[j] or j in stopped or self.refuted[j].all():
                self.gossip = None  # told (the re-auction runs with j now), or j is lost
            else:
                live = np.flatnonzero(~self.refuted[j])
                return self.particles(view, j)[int(live[0]) if len(live) else 0]
        return super()._next_goal(view, stopped)


def _resample(path: np.ndarray, step: float) -> np.ndarray:
    """Points every ``step`` metres along a polyline, both ends included."""
    length = team.path_length(path)
    if length <= 0:
        return path[:1]
    return team.along(path, np.append(np.arange(0.0, length, step), length))
