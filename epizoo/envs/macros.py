"""Macro-actions: the robot "statuses" of the dissertation (L915, L1837) as options.

Action ids: ``0 CONTINUE, 1 EXPLORE, 2 HOME, 3 MEET``, then ``GOSSIP(j)`` for
every robot j (every j < ``max_robots`` when the scenario sets it; absent robots'
ids are never valid), then ``TASK(k)`` for every task slot k of the robot's own
``tasks`` observation. Each macro picks a goal from the robot's *own*
knowledge and drives there with the waypoint controller (the path it follows
is the plan it announces):

| macro | goal | ends when |
|---|---|---|
| EXPLORE | while the team is not all connected (`belief_model="rollout"`) and my particle in the common-belief rollout (at my own fault hypothesis) is to be *tracked* (L740–L745, L1453) — with `empathy_tracking="always"` whenever it still follows the convention, with `"meet"` (default) once it meets or goes home (unless my own map still has frontier the rollout claims for me): head for its goal when within `r_s` of it (always for `"always"`), else for where it is, refreshed every `TRACK_EVERY` s. Otherwise: best reachable frontier cell of my own map inside my cell of the common belief (the rollout's claims, else the Voronoi (4.2); distance utility, penalty Δ = map diagonal outside it, (4.3)–(4.5)), re-chosen whenever the current goal's neighbourhood is sensed | my map has no reachable frontier left |
| HOME | home (my own end depot in `depots="random"` scenarios), then wait there | I arrive (within `home_radius`); started at home, it waits until an event or the time cap |
| MEET | the common meeting place, the centroid of the common-belief particles (4.16) | I arrive (within one cell); started there, it waits |
| GOSSIP(j) | j's most likely live belief particle, re-read every step (4.3 rules, L981) | j is in my comm component, or every particle of j is refuted |
| TASK(k) | the task in my slot k; I stay there and work | I see it done |

Each family is one handler in :data:`MACROS` (mask entries, goal, per-step steering,
end condition), and :class:`MacroIds` is the one place action ids are computed; adding
a macro is a handler there and its ids here.

Any running macro also ends on an *event* — I learned of a new task, learned
that a task is done, made a new contact, my own fault struck, or I refuted a belief; an
``EXPLORE`` also when I come to believe the mission needs no more exploring (every task
known done, the coverage target believed reached: the env's ``mission_believed_done``
event) — or after `macro_max_time` seconds. A robot whose macro ended stops and must decide;
while its macro runs, ``CONTINUE`` is its only valid action.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from epizoo.core import planning
from epizoo.core.world import World
from epizoo.envs.actions import WaypointController, reachable
from epizoo.epistemic.rollout import EXPLORING, MEETING, WAITING
from epizoo.epistemic.state import EpistemicState

CONTINUE, EXPLORE, HOME, MEET = 0, 1, 2, 3
FIXED = ("CONTINUE", "EXPLORE", "HOME", "MEET")
FAMILIES = (*FIXED, "GOSSIP", "TASK")
"""Macro families in id order (:meth:`MacroIds.families`)."""
TRACKING = ("meet", "always")
"""``empathy_tracking`` modes: ``"meet"`` tracks the rollout particle once it meets or goes
home (while it explores, the robot applies the very rule it follows, on its own map);
``"always"`` heads for the particle's goals the whole time it is disconnected."""
TRACK_EVERY = 2.0  # s: how often a catch-up target is refreshed (each refresh replans)


@dataclass(frozen=True)
class MacroIds:
    """The action ids of ``Discrete(4 + S + max_tasks)``: the one place they are computed.

    ``CONTINUE, EXPLORE, HOME, MEET`` are 0..3, ``GOSSIP(j)`` is ``4 + j`` and
    ``TASK(k)`` (slot k of the robot's own ``tasks`` observation) is ``4 + S + k``, where
    ``S`` (``team_slots``) is the scenario's ``max_robots`` when set, else ``n_robots``:
    the ids of ``GOSSIP(j)`` for ``n_robots <= j < S`` exist but are never valid.
    """

    n_robots: int
    max_tasks: int
    team_slots: int | None = None

    def __post_init__(self) -> None:
        if self.team_slots is not None and self.team_slots < self.n_robots:
            raise ValueError(f"team_slots={self.team_slots!r} is below n_robots="
                             f"{self.n_robots!r}; allowed: None or >= n_robots")

    @classmethod
    def for_scenario(cls, spec) -> MacroIds:
        """The ids of a scenario's macro action space."""
        return cls(spec.robots.n_robots, spec.tasks.max_tasks, spec.team_slots())

    @property
    def slots(self) -> int:
        """Gossip ids: ``team_slots``, or ``n_robots`` without padding."""
        return self.n_robots if self.team_slots is None else self.team_slots

    @property
    def n_macros(self) -> int:
        return len(FIXED) + self.slots + self.max_tasks

    def gossip(self, j: int) -> int:
        return len(FIXED) + int(j)

    def task(self, slot: int) -> int:
        return len(FIXED) + self.slots + int(slot)

    def decode(self, action: int) -> tuple[str, int]:
        """``(family, argument)``: ``("HOME", 0)``, ``("GOSSIP", j)``, ``("TASK", slot)`` ..."""
        a = int(action)
        if not 0 <= a < self.n_macros:
            raise ValueError(f"macro {action!r}; allowed: 0..{self.n_macros - 1}")
        if a < len(FIXED):
            return FIXED[a], 0
        if a < len(FIXED) + self.slots:
            return "GOSSIP", a - len(FIXED)
        return "TASK", a - len(FIXED) - self.slots

    def families(self, ids: np.ndarray) -> np.ndarray:
        """The family of each macro id in ``ids`` (any shape) as an index into
        ``FAMILIES``: 0 ``CONTINUE`` (0 also stands for "none known"), then ``EXPLORE``,
        ``HOME``, ``MEET``, ``GOSSIP``, ``TASK``."""
        return np.minimum(ids, len(FIXED)) + (ids >= len(FIXED) + self.slots)

    def names(self) -> list[str]:
        return [*FIXED, *(f"GOSSIP({j})" if j < self.n_robots else
                          f"GOSSIP({j}): robot_{j} is absent (a padding row of max_robots="
                          f"{self.slots}, n_robots={self.n_robots})" for j in range(self.slots)),
                *(f"TASK({k})" for k in range(self.max_tasks))]


def macro_names(n_robots: int, max_tasks: int, team_slots: int | None = None) -> list[str]:
    return MacroIds(n_robots, max_tasks, team_slots).names()


# -- one handler per macro family: goal, per-step steering, end condition, mask --------
class Macro:
    """A macro family's rules (the table in the module docstring); stateless, the state
    lives in the :class:`MacroController` passed in."""

    def allow(self, ctl: MacroController, world: World, i: int, slots: np.ndarray,
              row: np.ndarray) -> None:
        """Set this family's entries of deciding robot i's mask ``row``."""

    def goal(self, ctl: MacroController, world: World, i: int, arg: int,
             slots: np.ndarray) -> np.ndarray:
        return world.positions[i].copy()

    def steer(self, ctl: MacroController, world: World, i: int, arg: int) -> None:
        """Refresh robot i's goal before this step's motion (the families in ``STEER_ORDER``)."""

    def reached(self, ctl: MacroController, world: World, i: int, arg: int,
                slots: np.ndarray) -> bool:
        return False

    def arrived(self, ctl: MacroController, world: World, i: int) -> bool:
        """Whether robot i stands at its goal (begun there, HOME and MEET wait)."""
        return False


class Continue(Macro):
    """No macro runs (before the first decision)."""


class Explore(Macro):
    def allow(self, ctl, world, i, slots, row) -> None:
        row[EXPLORE] = int(ctl._has_frontier(world, i))

    def goal(self, ctl, world, i, arg, slots) -> np.ndarray:
        return ctl._explore_goal(world, i)

    def steer(self, ctl, world, i, arg) -> None:
        track = ctl._track_target(world, i)
        if track is not None:
            target, on_goal = track
            # My particle's goal changes only when it replans; a catch-up target
            # moves every step, so it is refreshed only every TRACK_EVERY seconds.
            stale = world.time - ctl.tracked_at[i] >= TRACK_EVERY - 1e-9
            if not ctl.tracking[i] or on_goal or stale:
                if not np.array_equal(target, ctl.goal[i]):
                    ctl.goal[i], ctl.tracked_at[i] = target, world.time
            ctl.tracking[i] = True
        elif ctl.tracking[i] or not ctl._unknown_near(world, i, ctl.goal[i]):
            ctl.goal[i] = ctl._explore_goal(world, i)  # sensed: next frontier

    def reached(self, ctl, world, i, arg, slots) -> bool:
        return not ctl._has_frontier(world, i)


class Home(Macro):
    def allow(self, ctl, world, i, slots, row) -> None:
        row[HOME] = 1

    def goal(self, ctl, world, i, arg, slots) -> np.ndarray:
        return world.ends[i].copy()  # its own end point (home, or its depot)

    def reached(self, ctl, world, i, arg, slots) -> bool:
        return not ctl.waiting[i] and self.arrived(ctl, world, i)

    def arrived(self, ctl, world, i) -> bool:
        return bool(world.at_home()[i])


class Meet(Home):
    def allow(self, ctl, world, i, slots, row) -> None:
        row[MEET] = 1

    def goal(self, ctl, world, i, arg, slots) -> np.ndarray:
        cb = ctl.epi.common_belief(world, i)
        return ctl._reachable(world, i, cb.positions(world.time).mean(axis=0))

    def arrived(self, ctl, world, i) -> bool:
        return bool(np.hypot(*(world.positions[i] - ctl.goal[i])) <= world.cell_size)


class Gossip(Macro):
    def allow(self, ctl, world, i, slots, row) -> None:
        alive = ~ctl.epi.particles.refuted[i].all(axis=1)  # (N,) some hypothesis unrefuted
        others = (world.labels != world.labels[i]) & alive
        others[i] = False
        row[ctl.ids.gossip(0):ctl.ids.gossip(ctl.n)] = others

    def goal(self, ctl, world, i, arg, slots) -> np.ndarray:
        return ctl._gossip_goal(i, arg)

    def steer(self, ctl, world, i, arg) -> None:
        ctl.goal[i] = ctl._gossip_goal(i, arg)

    def reached(self, ctl, world, i, arg, slots) -> bool:
        lost = not ctl.epi.particles.alive()[i, arg].any()
        return bool(world.labels[i] == world.labels[arg] or lost)


class Task(Macro):
    def allow(self, ctl, world, i, slots, row) -> None:
        for k in np.flatnonzero(slots[i] >= 0):
            need = world.tasks.requirement[k, world.kinds[i]] > 0
            if need and world.task_progress_seen[i, k] < 1.0:
                row[ctl.ids.task(slots[i, k])] = 1

    def goal(self, ctl, world, i, arg, slots) -> np.ndarray:
        k = int(np.flatnonzero(slots[i] == arg)[0])
        return world.tasks.pos[k].copy()  # the robot knows it: it is in its own slot

    def reached(self, ctl, world, i, arg, slots) -> bool:
        k = np.flatnonzero(slots[i] == arg)
        return bool(world.task_progress_seen[i, k[0]] >= 1.0)


MACROS: dict[str, Macro] = {"CONTINUE": Continue(), "EXPLORE": Explore(), "HOME": Home(),
                            "MEET": Meet(), "GOSSIP": Gossip(), "TASK": Task()}
"""Every macro family's handler. Adding a macro is a handler here and its ids in
:class:`MacroIds`. Steering runs in this order (GOSSIP goals before EXPLORE ones)."""
STEER_ORDER = ("GOSSIP", "EXPLORE")


class MacroController:
    """Runs every robot's current macro; decides who must choose next."""

    def __init__(self, world: World, epi: EpistemicState, max_tasks: int,
                 macro_max_time: float, tracking: str = "meet") -> None:
        if tracking not in TRACKING:
            raise ValueError(f"empathy_tracking={tracking!r}; allowed: {TRACKING}")
        self.tracking_mode = tracking
        n = world.n_robots
        self.n, self.max_tasks, self.max_time = n, max_tasks, macro_max_time
        self.ids = MacroIds(n, max_tasks, world.scenario.team_slots())
        self.n_macros = self.ids.n_macros
        self.waypoint = WaypointController(world)
        self.macro = np.zeros(n, dtype=np.int64)  # 0: none running
        self.goal = world.positions.copy()
        self.started = np.zeros(n)
        self.deciding = np.ones(n, dtype=bool)
        self.waiting = np.zeros(n, dtype=bool)
        self.tracking = np.zeros(n, dtype=bool)  # EXPLORE is tracking the rollout particle
        self.tracked_at = np.full(n, -np.inf)  # when the tracking target was last set
        self._frontiers: dict[tuple[int, int], np.ndarray] = {}
        self.epi = epi
        H, W = world.occupancy.shape
        self.diag = float(np.hypot(H, W) * world.cell_size)

    @property
    def paths(self) -> list[np.ndarray | None]:
        """The paths the robots follow (their announced plans)."""
        return self.waypoint.paths

    def statuses(self) -> tuple[np.ndarray, np.ndarray]:
        """(macro (N,), goal (N, 2)) each robot runs now (0: deciding), for sync records."""
        return np.where(self.deciding, CONTINUE, self.macro), self.goal.copy()

    def _handler(self, i: int) -> tuple[Macro, int]:
        family, arg = self.ids.decode(self.macro[i])
        return MACROS[family], arg

    # -- masks -------------------------------------------------------------------------
    def masks(self, world: World, slots: np.ndarray) -> np.ndarray:
        """(N, n_macros) int8 valid actions; never all zero (HOME is always valid)."""
        m = np.zeros((self.n, self.n_macros), dtype=np.int8)
        m[~self.deciding, CONTINUE] = 1
        for i in np.flatnonzero(self.deciding):
            for name in ("HOME", "MEET", "EXPLORE", "GOSSIP", "TASK"):
                MACROS[name].allow(self, world, i, slots, m[i])
        return m

    def _frontier(self, world: World, i: int) -> np.ndarray:
        """(F, 2) frontier points of robot i's own map that it can reach, once per step.

        Unreachable ones (free pockets the lidar saw behind a wall) are left out,
        so EXPLORE is masked, and ends, when no reachable frontier is left.
        """
        key = (i, world.steps)
        if key not in self._frontiers:
            if self._frontiers and next(iter(self._frontiers))[1] != world.steps:
                self._frontiers.clear()
            self._frontiers[key] = planning.frontier_points(world.known[i], world.cell_size,
                                                            reachable(world, i))
        return self._frontiers[key]

    def _has_frontier(self, world: World, i: int) -> bool:
        return len(self._frontier(world, i)) > 0


    # -- starting ------------------------------------------------------------------------
    def start(self, world: World, i: int, action: int, slots: np.ndarray) -> None:
        """Begin macro ``action`` for a deciding robot (validated against the mask)."""
        self.macro[i], self.started[i], self.deciding[i] = action, world.time, False
        self.tracking[i] = False
        handler, arg = self._handler(i)
        self.goal[i] = handler.goal(self, world, i, arg, slots)
        self.waiting[i] = handler.arrived(self, world, i)  # HOME/MEET begun in place: wait

    def _explore_goal(self, world: World, i: int) -> np.ndarray:
        track = self._track_target(world, i)
        self.tracking[i] = track is not None
        if track is not None:
            self.tracked_at[i] = world.time
            return track[0]
        frontier = self._frontier(world, i)
        if len(frontier) == 0:
            return world.positions[i].copy()
        owner = self.epi.common_belief(world, i).partition(frontier, world.time)
        cost = np.hypot(*(frontier - world.positions[i]).T) + self.diag * (owner != i)  # (4.3)
        return frontier[int(np.argmin(cost))]  # (4.4)–(4.5)

    def _track_target(self, world: World, i: int) -> tuple[np.ndarray, bool] | None:
        """(target, on my particle's goal) tracking my empathy particle sends me to now,
        or None when not tracking.

        Only what robot i holds: its sync record's rollout and its own fault. In
        ``"meet"`` mode, while my own map has frontier that is mine (the rollout's
        claims), I apply the rule my particle follows on my own, better-informed map
        (healthy, I also help with others' frontier while my particle explores); once
        it meets or goes home, or I am faulted with nothing of mine left, I follow my
        particle (to the meeting place, home), so the team syncs where the others
        expect me.
        """
        if self.epi.belief_model != "rollout" or not world.labels.any():
            return None  # all connected: the record is now, the convention is the frontier rule
        roll = self.epi.rollout(world, i)
        if not roll.active(i, world.time):
            return None  # my particle is done (home): explore what my own map still lacks
        p = self.epi.particles
        f = float(p.hyp[p.own_hypothesis(world)[i]])
        status = roll.status_of(i, world.time, f)
        if self.tracking_mode == "meet" and status not in (MEETING, WAITING):
            # While my own map has frontier that is mine (the rollout's claims), I explore
            # it by the rule my particle follows; with none left I follow my particle.
            frontier = self._frontier(world, i)
            if len(frontier) and (roll.partition(frontier, world.time) == i).any():
                return None
            if f == 1.0 and status == EXPLORING:
                return None  # healthy and nothing of mine left: help by the rule (+Δ, (4.3))
        me = roll.positions(world.time, f)[i]
        if self.tracking_mode == "always":
            return roll.goal_of(i, world.time, f), True
        if np.hypot(*(me - world.positions[i])) <= world.sensing_radius:
            return roll.goal_of(i, world.time, f), True
        return me.copy(), False

    def _gossip_goal(self, i: int, j: int) -> np.ndarray:
        p = self.epi.particles
        alive = np.flatnonzero(p.alive()[i, j])
        b = int(alive[0]) if len(alive) else 0  # most likely live hypothesis first
        return p.belief[i, j, b].copy()

    def _reachable(self, world: World, i: int, xy: np.ndarray) -> np.ndarray:
        """The centre of the cell nearest ``xy`` that robot i can reach from where it is."""
        trav = reachable(world, i)
        if trav is None:  # a UAV
            trav = np.ones(world.occupancy.shape, dtype=bool)
        cell = planning.cell_tuple(xy, world.cell_size, trav.shape)
        if not trav[cell]:
            cell = planning.nearest_traversable_cell(trav, cell)
        return planning.center_of(np.asarray(cell), world.cell_size)

    # -- running ---------------------------------------------------------------------------
    def velocities(self, world: World) -> np.ndarray:
        running = np.flatnonzero(~self.deciding).tolist()
        families = [self.ids.decode(a) for a in self.macro]
        for name in STEER_ORDER:
            for i in running:
                family, arg = families[i]
                if family == name:
                    MACROS[name].steer(self, world, i, arg)
        v = self.waypoint.velocities(world, [g.astype(float) for g in self.goal])
        v[self.deciding] = 0.0  # a robot waiting for a decision holds still
        return v

    def finish(self, world: World, events: dict[str, np.ndarray], slots: np.ndarray,
               prev_slots: np.ndarray, prev_factor: np.ndarray) -> np.ndarray:
        """Mark robots whose macro ended this step; return the (N,) bool newly deciding."""
        done = self._goal_reached(world, slots)
        event = ((slots >= 0).sum(1) > (prev_slots >= 0).sum(1)) | (events["new_contacts"] > 0)
        event |= world.factor != prev_factor
        event |= events.get("tasks_seen_done", False)
        event |= events["new_refutations"]
        event |= events.get("mission_believed_done", False)
        timeout = world.time - self.started >= self.max_time - 1e-9
        ended = ~self.deciding & (done | event | timeout)
        self.deciding |= ended
        self.goal[ended] = world.positions[ended]
        return ended

    def _goal_reached(self, world: World, slots: np.ndarray) -> np.ndarray:
        out = np.zeros(self.n, dtype=bool)
        for i in range(self.n):
            handler, arg = self._handler(i)
            out[i] = handler.reached(self, world, i, arg, slots)
        return out

    def _unknown_near(self, world: World, i: int, xy: np.ndarray) -> bool:
        r, c = planning.cell_tuple(xy, world.cell_size, world.occupancy.shape)
        win = world.known[i, max(0, r - 1):r + 2, max(0, c - 1):c + 2]
        return bool((win == -1).any())
