"""The common-belief rollout: every robot following the team convention on the believed map.

From one global sync record alone (every robot's state, the merged map, the
macros running at the sync) this is a deterministic simulation of what the
team's rule makes each robot do (seed Ch. 3.3–3.5, L716–L800; Ch. 4.2,
L905–L925). Every robot that shared the record computes the same thing
without talking ((3.8) consensus), so one object per record serves them all
and is advanced incrementally, once per env step, never per observer.

The convention (one *nominal* particle per robot, at nominal speed):

- **At the sync** a robot finishes what it was doing: a robot on a task
  (``TASK`` macro: a bundle told at the sync) follows its announced plan to
  the task and stays ``work`` seconds; one going ``HOME`` goes home and
  stays; any other macro's plan is dropped (the convention re-plans at once).
- **Exploring** ((3.4)–(3.5), (4.2)–(4.5)): the frontier of the *believed*
  map is partitioned by the capability-weighted Voronoi (4.2) of the nominal
  particles; a particle heads for the frontier point minimising distance
  plus the penalty Δ (the map's diagonal) outside its own cell (4.3)–(4.5),
  along a shortest path on the believed map (unknown cells per the
  scenario's prior; UAVs fly straight). It re-chooses a goal only when the
  goal's neighbourhood is believed explored or it arrived (coarse
  replanning keeps the cost per step a few array operations).
- **Simulated sensing** marks the believed map explored within ``r_s`` of
  every nominal particle (no line of sight: the rollout cannot know unknown
  obstacles).
- **Meeting** ((3.6)–(3.7), (4.16)): ``rendezvous_time`` seconds after the
  last (real or simulated) meeting, every particle heads for the meeting
  place, the centroid of the nominal particles then; once all are there they
  have met: the clock restarts and exploration resumes. With no believed
  frontier left the team goes home (the place everyone meets at the end).

Speed hypotheses: a robot's particle runs at the speed factor known at the
sync (1 unless a fault was told); robot j's particle under hypothesis b
(speed ``f_b·v``) follows that trajectory time-dilated by ``f_b / f_known``
(at most 1): it is where the rolled-out particle was at
``t0 + (f_b / f_known)·(t − t0)``. A faulted robot
tracks that particle, the one of its own fault hypothesis (L730, L1453).
"""

from __future__ import annotations

import copy
import functools

import numpy as np

from epizoo.config import KINDS
from epizoo.core import paths, planning
from epizoo.core.fastnp import clip

EXPLORING, TASK, HOME, MEETING, WAITING, IDLE = range(6)
"""Particle statuses (L915): exploring, completing a task, going home, meeting, waiting at
the meeting place, idle at home."""

_UAV = KINDS.index("uav")
HOME_WAIT = 30.0
"""Seconds a robot whose particle is home waits there for the others (to sync) before it
explores what its own map still lacks."""


def claimed_partition(points: np.ndarray, claims: np.ndarray, sites: np.ndarray,
                      weights: np.ndarray, cell_size: float) -> np.ndarray:
    """(F,) owner of each point: its cell's claim where there is one, else the weighted
    Voronoi (4.2) of ``sites``."""
    labels = planning.weighted_voronoi(points, sites, weights)
    if len(points) == 0:
        return labels
    rc = planning.cell_of(points, cell_size, claims.shape)
    claim = claims[rc[:, 0], rc[:, 1]]
    return np.where(claim >= 0, claim, labels).astype(np.intp)


@functools.cache
def _sensing_disc(r: float) -> np.ndarray:
    """(K, 2) read-only (row, col) offsets of the cells within ``r`` cells of a cell: the
    simulated lidar's stencil, the same for every rollout of a scenario (rollouts are
    built every few steps, contact rollouts too)."""
    k = int(np.ceil(r))
    dr, dc = np.mgrid[-k:k + 1, -k:k + 1]
    inside = dr ** 2 + dc ** 2 <= r ** 2 + 1e-9
    disc = np.stack([dr[inside], dc[inside]], axis=1)
    disc.flags.writeable = False
    return disc


class ConventionRollout:
    """The team convention rolled out from one sync record; see the module docstring.

    Built from public data only: the record, the scenario (speeds, radii,
    dt, prior), the robots' kinds and the home position.
    """

    def __init__(self, record, scenario, kinds: np.ndarray, home: np.ndarray,
                 rendezvous_time: float) -> None:
        s = scenario
        self.t0 = float(record.time)
        self.dt = float(s.world.dt)
        self.cs = float(s.world.cell_size)
        self.home = np.asarray(home, dtype=float)
        self.kinds = np.asarray(kinds)
        self.n = len(self.kinds)
        nominal = np.where(self.kinds == _UAV, s.robots.uav_speed, s.robots.ugv_speed)
        # A fault known at the sync is part of the record: that robot rolls out slower.
        self.known_factor = clip(np.asarray(record.factor, dtype=float), 1e-3, 1.0)
        self.speed = nominal * self.known_factor
        self.weights = self.speed.min() / self.speed  # (4.2) ψ_j
        self.rendezvous_time = float(rendezvous_time)
        self.prior_free = s.world.prior == "free"
        self.work = s.tasks.work if s.tasks.progress == "simultaneous" else s.tasks.work / 2
        self.max_tasks = int(s.tasks.max_tasks)
        self.team_slots = s.team_slots()  # the macro ids' layout (max_robots)
        self.map = np.array(record.known, dtype=np.int8, copy=True)  # believed map
        # Who the rollout says sensed each cell (-1: nobody); int16 like the claims, so a
        # view's copy of it stays small.
        self.swept = np.full(self.map.shape, -1, dtype=np.int16)
        self._claims: np.ndarray | None = None
        H, W = self.map.shape
        self.diag = float(np.hypot(H, W) * self.cs)
        self.sensing_radius = float(s.robots.sensing_radius)
        self._disc = _sensing_disc(s.robots.sensing_radius / self.cs)  # stencil, cells
        self.pos = np.array(record.pos, dtype=float, copy=True)
        self.goal = self.pos.copy()
        self.paths: list[np.ndarray] = [self.pos[i][None].copy() for i in range(self.n)]
        self.cursor = np.zeros(self.n, dtype=np.int64)
        self.status = np.full(self.n, EXPLORING, dtype=np.int64)
        self.until = np.full(self.n, np.nan)  # end of a task's work (nan: not begun)
        self.idle_since = np.full(self.n, np.nan)  # when the particle came home for good
        self.needs_goal = np.ones(self.n, dtype=bool)
        self.anchor = self.t0  # time of the last meeting (real or simulated)
        # First simulated meeting (inf: none yet). m10 merge: met_by(t) must answer for a
        # t earlier than where the rollout has advanced (the (3.9) anchor walks its grid,
        # and reads slower hypotheses at dilated times), so it compares with this.
        self.first_met = float("inf")
        self.meet = None
        self._frontier: np.ndarray | None = None
        self._record = record  # statuses are read at the first step (building stays cheap)
        self._traj = np.empty((64, self.n, 2))
        self._traj[0] = self.pos
        self._goals = np.empty((64, self.n, 2))  # each step's goals (read time-dilated too)
        self._goals[0] = self.goal
        self._status = np.empty((64, self.n), dtype=np.int64)  # each step's statuses
        self._status[0] = self.status
        self.steps = 0
        self._sense()

    # -- public ------------------------------------------------------------------------
    def advance_to(self, t: float) -> None:
        """Advance the simulation, ``dt`` at a time, until its clock reaches ``t``."""
        target = int(round((t - self.t0) / self.dt))
        while self.steps < target:
            self._step()

    def positions(self, t: float, factor: np.ndarray | float = 1.0) -> np.ndarray:
        """(N, 2) particles at time ``t`` under speed factors ``factor`` (scalar or (N,)).

        Factor ``f`` (of nominal speed) reads robot j's rolled-out trajectory, which runs
        at the factor known at the sync, at ``t0 + (f / known_j)·(t − t0)`` (no later
        than ``t``).
        """
        self.advance_to(t)
        f = np.broadcast_to(np.asarray(factor, dtype=float), (self.n,))
        return self._read(np.minimum(f / self.known_factor, 1.0), t, np.arange(self.n))

    def _read(self, f: np.ndarray, t: float, robots: np.ndarray | int) -> np.ndarray:
        """Trajectory points of ``robots`` read at ``t0 + f·(t − t0)`` (``f`` relative to
        the rolled-out speed, at most 1), interpolated between steps."""
        k = clip(f * (t - self.t0) / self.dt, 0.0, self.steps)
        lo = np.floor(k).astype(np.int64)
        hi = np.minimum(lo + 1, self.steps)
        w = (k - lo)[..., None]
        return self._traj[lo, robots] * (1 - w) + self._traj[hi, robots] * w

    def hypotheses(self, t: float, hyp: np.ndarray) -> np.ndarray:
        """(N, H, 2): every robot's particle under every speed hypothesis ``hyp`` (H,):
        :meth:`positions` at each, read for all of them at once (the same operations
        element by element, so the same floats)."""
        self.advance_to(t)
        f = np.asarray(hyp, dtype=float)[None, :] / self.known_factor[:, None]  # (N, H)
        return self._read(np.minimum(f, 1.0), t, np.arange(self.n)[:, None])

    def goal_of(self, i: int, t: float, factor: float = 1.0) -> np.ndarray:
        """Where robot i's particle under speed factor ``factor`` is heading at ``t``."""
        return self._goals[self._index(t, factor, i), i].copy()

    def status_of(self, i: int, t: float, factor: float = 1.0) -> int:
        """Robot i's particle's status (``EXPLORING``…``IDLE``) at ``t`` under ``factor``."""
        return int(self._status[self._index(t, factor, i), i])

    def _index(self, t: float, factor: float, i: int) -> int:
        self.advance_to(t)
        f = min(factor / self.known_factor[i], 1.0)
        return int(clip(np.floor(f * (t - self.t0) / self.dt + 1e-9), 0, self.steps))

    def active(self, i: int, t: float) -> bool:
        """Whether robot i is to track its particle at ``t``: it still follows the convention,
        or came home less than ``HOME_WAIT`` s ago (it waits there for the others)."""
        self.advance_to(t)
        return bool(self.status[i] != IDLE or t - self.idle_since[i] < HOME_WAIT - 1e-9)

    def finished(self, t: float) -> bool:
        """Whether every particle is home for good: the believed map holds no frontier, so
        the common belief no longer partitions anything."""
        self.advance_to(t)
        return bool((self.status == IDLE).all())

    def partition(self, points: np.ndarray, t: float) -> np.ndarray:
        """(F,) robot responsible for each point: the one the rollout says sensed the
        unknown cells next to it by ``t`` (its route, so its job), else the weighted
        Voronoi (4.2) of the nominal particles at ``t``."""
        return claimed_partition(points, self.claims(t), self.positions(t), self.weights,
                                 self.cs)

    def claims(self, t: float) -> np.ndarray:
        """(H, W) int16: the robot whose particle swept each cell or a neighbour (3×3) by
        ``t`` (-1: nobody; the cell was known at the sync or is still believed unknown)."""
        self.advance_to(t)
        if self._claims is None:
            from scipy import ndimage

            self._claims = (ndimage.grey_dilation(self.swept + 1, size=(3, 3)) - 1).astype(
                np.int16)
        return self._claims

    def swept_at(self, t: float) -> np.ndarray:
        """(H, W) int16: the robot whose particle first sensed each cell by ``t`` (-1:
        nobody; the cell was known at the sync or is still believed unknown). The live
        array, which later steps of the rollout write to: copy it to keep it."""
        self.advance_to(t)
        return self.swept

    def met_by(self, t: float) -> bool:
        """Whether the common-belief particles should have met (all at the meeting place)
        at least once since the sync, by ``t`` (what the anchor switch (3.9) checks)."""
        self.advance_to(t)
        return self.first_met <= t + 1e-9

    def particle(self, j: int, t: float, hyp: np.ndarray) -> np.ndarray:
        """(H, 2): robot j's particle under every speed hypothesis ``hyp`` at ``t``."""
        self.advance_to(t)
        return self._read(np.minimum(np.asarray(hyp, dtype=float) / self.known_factor[j], 1.0),
                          t, j)

    def reanchored(self, j: int, t: float, pos: np.ndarray, path: np.ndarray | None,
                   status: int, factor: float) -> ConventionRollout:
        """A copy of this rollout at ``t`` in which robot j's particle restarts from what an
        observer last learned of it: at ``pos``, at speed factor ``factor``, following
        ``path`` (the rest of its announced plan; None: none) with ``status``
        (``EXPLORING``, ``TASK`` or ``HOME``), then the convention with the others.

        Every other particle, the believed map and the meeting clock are this rollout's
        at ``t``; from there the copy simulates the whole team again (the others react to
        where j really was). Its clock starts at ``t``: speed hypotheses dilate from there.
        A deterministic function of this rollout and the arguments, so observers holding
        the same knowledge of j compute the same copy; it never writes to this one.
        """
        self.advance_to(t)
        c = copy.copy(self)
        for name in ("map", "swept", "pos", "goal", "cursor", "status", "until", "idle_since",
                     "needs_goal", "known_factor"):
            setattr(c, name, getattr(self, name).copy())
        c.paths = list(self.paths)  # arrays replaced, never written in place
        c._claims = None
        c.known_factor[j] = min(max(float(factor), 1e-3), 1.0)
        c.speed = self.speed / self.known_factor * c.known_factor
        c.weights = c.speed.min() / c.speed
        c.t0, c.steps, c.first_met, c._record = float(t), 0, float("inf"), None
        c.pos[j] = np.asarray(pos, dtype=float)
        c.until[j] = c.idle_since[j] = np.nan
        c.status[j] = status
        if path is not None and len(path) >= 2:
            c.paths[j], c.cursor[j], c.goal[j] = np.asarray(path, dtype=float), 1, path[-1]
            c.needs_goal[j] = False
        else:
            c.paths[j], c.cursor[j], c.goal[j] = c.pos[j][None].copy(), 1, c.pos[j].copy()
            c.needs_goal[j] = status == EXPLORING
            if status == HOME:
                c._go(j, c.home)
        if c.meet is not None and status == EXPLORING:  # a meeting is on: j joins it
            c.status[j], c.needs_goal[j] = MEETING, False
            c._go(j, c.meet)
        c._traj = np.empty((64, c.n, 2))
        c._goals = np.empty((64, c.n, 2))
        c._status = np.empty((64, c.n), dtype=np.int64)
        c._traj[0], c._goals[0], c._status[0] = c.pos, c.goal, c.status
        c._sense()
        return c

    # -- statuses ------------------------------------------------------------------------
    def _start_statuses(self, record) -> None:
        macro = getattr(record, "macro", None)
        goal = getattr(record, "goal", None)
        if macro is None:
            return  # no macro known (waypoint mode): everyone explores by the convention
        from epizoo.envs.macros import MacroIds  # macro ids (HOME, TASK(k)...)

        ids = MacroIds(self.n, self.max_tasks, self.team_slots)
        for i in range(self.n):
            family = ids.decode(int(macro[i]))[0]
            if family == "TASK":  # a task bundle told at the sync
                self.status[i] = TASK
            elif family == "HOME":
                self.status[i] = HOME
            else:
                continue
            self._go(i, np.asarray(goal[i], dtype=float))
            self.needs_goal[i] = False

    def _step(self) -> None:
        if self._record is not None:
            self._start_statuses(self._record)
            self._record = None
        t = self.t0 + (self.steps + 1) * self.dt
        if self.meet is None and (self.status == EXPLORING).any() and (
                t - self.anchor >= self.rendezvous_time - 1e-9):
            self._call_meeting()
        self._choose_goals()
        self._move()
        self._arrivals(t)
        self._sense()
        self.steps += 1
        if self.steps >= len(self._traj):
            self._traj = np.concatenate([self._traj, np.empty_like(self._traj)])
            self._goals = np.concatenate([self._goals, np.empty_like(self._goals)])
            self._status = np.concatenate([self._status, np.empty_like(self._status)])
        self._traj[self.steps] = self.pos
        self._goals[self.steps] = self.goal
        self._status[self.steps] = self.status

    def _call_meeting(self) -> None:
        """(3.7) φ > 0 after τ: everyone heads for the centroid of the common belief."""
        self.meet = self._reachable(self.pos.mean(axis=0))
        for i in range(self.n):
            if self.status[i] in (EXPLORING, WAITING):
                self.status[i] = MEETING
                self._go(i, self.meet)

    def _arrivals(self, t: float) -> None:
        at_goal = np.hypot(*(self.pos - self.goal).T) <= 1e-6
        for i in np.flatnonzero(at_goal):
            st = self.status[i]
            if st == TASK and np.isnan(self.until[i]):
                self.until[i] = t + self.work
            elif st == TASK and t >= self.until[i] - 1e-9:
                self.status[i], self.needs_goal[i] = EXPLORING, True
                if self.meet is not None:  # a meeting was called meanwhile: join it
                    self.status[i] = MEETING
                    self._go(i, self.meet)
            elif st == HOME:
                self.status[i], self.idle_since[i] = IDLE, t
            elif st == MEETING:
                self.status[i] = WAITING
            elif st == EXPLORING:
                self.needs_goal[i] = True
        st = self.status  # np.isin(st, (EXPLORING, TASK, MEETING)) without its sorting
        busy = (st == EXPLORING) | (st == TASK) | (st == MEETING)
        if self.meet is not None and not busy.any():
            self.meet, self.anchor = None, t  # they met: the clock (3.7) restarts
            self.first_met = min(self.first_met, t)
            self.status[:] = EXPLORING
            self.needs_goal[:] = True
            self.idle_since[:] = np.nan

    def _choose_goals(self) -> None:
        exploring = self.status == EXPLORING
        for i in np.flatnonzero(exploring & ~self.needs_goal):
            if not self._unknown_near(self.goal[i]):
                self.needs_goal[i] = True  # its goal was sensed: next frontier
        want = np.flatnonzero(exploring & self.needs_goal)
        if len(want) == 0:
            return
        frontier = self._frontier_points()
        if len(frontier) == 0:
            for i in want:  # nothing left in the believed map: home, where all meet
                self.status[i], self.needs_goal[i] = HOME, False
                self._go(i, self.home)
            return
        owner = planning.weighted_voronoi(frontier, self.pos, self.weights)  # (4.2)
        spread = 2.0 * self.sensing_radius
        for i in want:
            cost = np.hypot(*(frontier - self.pos[i]).T) + self.diag * (owner != i)  # (4.3)
            # (3.4) gives each particle a unique subset of the frontier: points another
            # exploring particle already heads for (within 2 r_s) cost Δ/2 more, so particles
            # that sit together after a meeting do not all pick the same one.
            others = (self.status == EXPLORING) & ~self.needs_goal
            others[i] = False
            if others.any():
                near = (np.hypot(*(frontier[:, None] - self.goal[others][None]).transpose(
                    2, 0, 1)) < spread).any(axis=1)
                cost = cost + 0.5 * self.diag * near
            self._go(i, frontier[int(np.argmin(cost))])  # (4.4)-(4.5)
            self.needs_goal[i] = False

    # -- motion and sensing -------------------------------------------------------------
    def _go(self, i: int, goal: np.ndarray) -> None:
        goal = np.asarray(goal, dtype=float)
        path = None
        if self.kinds[i] != _UAV:
            trav = self._traversable()
            shape = trav.shape
            g = planning.cell_tuple(goal, self.cs, shape)
            if not trav[g]:
                g = planning.nearest_traversable_cell(trav, g)
                goal = planning.center_of(np.asarray(g), self.cs)
            grid = trav.copy()
            grid[planning.cell_tuple(self.pos[i], self.cs, shape)] = True
            path = paths.shortest_path(grid, self.pos[i], goal, self.cs)
        if path is None:
            path = np.vstack([self.pos[i], goal])
        self.paths[i], self.cursor[i], self.goal[i] = path, 1, path[-1]

    def _move(self) -> None:
        for i in range(self.n):
            path, k = self.paths[i], int(self.cursor[i])
            left, p = self.speed[i] * self.dt, self.pos[i].copy()
            while left > 1e-12 and k < len(path):
                d = path[k] - p
                L = float(np.hypot(*d))
                if L <= left:
                    p, left, k = path[k].copy(), left - L, k + 1
                else:
                    p, left = p + d * (left / L), 0.0
            self.pos[i], self.cursor[i] = p, k

    def _sense(self) -> None:
        H, W = self.map.shape
        rc = planning.cell_of(self.pos, self.cs, (H, W))  # (N, 2) row, col
        cells = rc[:, None, :] + self._disc[None]
        cells = cells.reshape(-1, 2)
        ok = (cells[:, 0] >= 0) & (cells[:, 0] < H) & (cells[:, 1] >= 0) & (cells[:, 1] < W)
        r, c = cells[ok, 0], cells[ok, 1]
        unknown = self.map[r, c] == planning.UNKNOWN
        if unknown.any():
            # Believed free: the rollout cannot know an obstacle nobody has sensed.
            self.map[r[unknown], c[unknown]] = planning.FREE
            who = np.repeat(np.arange(self.n), len(self._disc))[ok][unknown]
            self.swept[r[unknown], c[unknown]] = who
            self._frontier = self._claims = None

    def _frontier_points(self) -> np.ndarray:
        if self._frontier is None:
            self._frontier = planning.frontier_points(self.map, self.cs)
        return self._frontier

    def _traversable(self) -> np.ndarray:
        return self.map != planning.OCCUPIED if self.prior_free else self.map == planning.FREE

    def _reachable(self, xy: np.ndarray) -> np.ndarray:
        trav = self._traversable()
        cell = planning.cell_tuple(xy, self.cs, trav.shape)
        if not trav[cell]:
            cell = planning.nearest_traversable_cell(trav, cell)
        return planning.center_of(np.asarray(cell), self.cs)

    def _unknown_near(self, xy: np.ndarray) -> bool:
        r, c = planning.cell_tuple(xy, self.cs, self.map.shape)
        win = self.map[max(0, r - 1):r + 2, max(0, c - 1):c + 2]
        return bool((win == planning.UNKNOWN).any())
