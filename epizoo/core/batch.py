"""E worlds of one scenario stepped together: their state as ``(E, ...)`` arrays.

A :class:`~epizoo.core.world.World` does not own the arrays its step changes: they
are row ``e`` of a :class:`WorldBatch` (struct of arrays: positions ``(E, N, 2)``,
known maps ``(E, N, H, W)``, knowledge bases ``(E, N, N, ...)``, links ``(E, N, N)``
...), and ``World.step`` is the step of its own batch of one. So there is one
implementation of the dynamics. Motion, sensing, the robots' mutual distances,
sightings, links, components and the knowledge merges inside them, and the tasks'
work are computed for every robot of every world in single array operations (a
batch of one runs the same kernels on its world's own ``(N, ...)`` rows, or, where a
loop over a world's few components is cheaper, :func:`comm.merge_world`); what each
world does alone (its fault schedule, process noise, the merge of its known maps,
the epistemic layer's hooks) runs world by world.
Element-wise numpy on a leading axis computes each row with the same floating-point
operations, so E worlds stepped as a batch play exactly the episodes they play stepped
one by one (``tests/core/test_batch.py``).

``step(velocity, worlds=...)`` advances only some worlds (macro mode, where envs
whose robots are deciding wait for the others).
"""

from __future__ import annotations

import math
import operator
from typing import TYPE_CHECKING

import numpy as np

from epizoo.config import KINDS
from epizoo.core import comm, sensing
from epizoo.core.fastnp import (
    any_along,
    any_true,
    cells_of,
    clip,
    flat_nonzero,
    total,
    unit_steps,
)
from epizoo.core.tasks import (
    TASK_FIXED,
    TASK_STATE,
    counts_within,
    drain,
    progress_of,
)

if TYPE_CHECKING:
    from epizoo.core.world import World

BOUND = ("positions", "factor", "distance", "contacts", "task_known", "task_progress_seen",
         "kb_time", "kb_pos", "kb_factor", "sync_time", "links", "labels", "sees")
"""World fields that are views of the batch's rows (besides the sensor's maps)."""

UGV = KINDS.index("ugv")


class WorldBatch:
    """The per-step state of ``worlds`` (same scenario, so the same shapes), stacked.

    Building a batch copies each world's state into row ``e`` and makes that world's
    fields views of it; :meth:`replace` puts a new world (a reset) in a row.
    """

    def __init__(self, worlds: list[World]) -> None:
        first = worlds[0]
        self.scenario = s = first.scenario
        self.worlds = list(worlds)
        n = first.n_robots
        for w in worlds:
            _check_shapes(first, w)
        for name in BOUND:
            setattr(self, name, np.stack([getattr(w, name) for w in worlds]))
        self.occupancy = np.stack([w.occupancy for w in worlds])
        self.free = ~self.occupancy
        self.max_speed = np.stack([w.max_speed for w in worlds]).astype(float)
        self.kinds = np.stack([w.kinds for w in worlds])
        self.onehot = np.stack([w._kind_onehot for w in worlds])
        self.ends = np.stack([w.ends for w in worlds]).astype(float)
        for name in (*TASK_STATE, *TASK_FIXED):  # tasks.<name> as task_<name>
            setattr(self, "task_" + name, np.stack([getattr(w.tasks, name) for w in worlds]))
        self.sensor = sensing.Sensor(self.occupancy, n, s.robots.sensing_radius,
                                     s.world.cell_size, s.world.line_of_sight)
        self.extra_rows = RowStacks()  # the worlds' kb_extra arrays, stacked by the merges
        for e, w in enumerate(worlds):
            self._copy_maps(e, w)
        self._derive()
        for e, w in enumerate(worlds):
            self._bind(e, w)
        # Fixed for the scenario, so computed once rather than every step.
        H, W = first.occupancy.shape
        self.cell_size, self.dt = s.world.cell_size, s.world.dt
        self._map_max = np.array([W, H]) * self.cell_size - 1e-6
        self._last_cell = np.array([W - 1, H - 1])  # of a (col, row) cell index
        self._eye = np.eye(n, dtype=bool)
        self.off_diagonal = ~self._eye
        self._own = np.arange(n)
        r = s.robots
        # A sample count fixed per world, not taken from this step's longest move: a
        # robot's motion must not depend on what its teammates did (decentralization).
        reach = max(r.ugv_speed, r.uav_speed) * s.world.dt + 6 * r.noise_std
        self._samples = int(np.ceil(reach / (0.25 * self.cell_size))) + 1
        self._noise_std = r.noise_std * math.sqrt(s.world.dt)

    @property
    def size(self) -> int:
        return len(self.worlds)

    # -- rows -----------------------------------------------------------------------
    def replace(self, e: int, world: World) -> None:
        """Put ``world`` (a new episode of the same scenario) in row ``e``. The world it
        replaces keeps its state in a batch of its own."""
        _check_shapes(self.worlds[0], world)
        old = self.worlds[e]
        if old is not world and old._batch is self:
            WorldBatch([old])  # detach: it must not share the row with the new world
        for name in BOUND:
            getattr(self, name)[e] = getattr(world, name)
        self.occupancy[e] = world.occupancy
        self.free[e] = ~world.occupancy
        self.max_speed[e] = world.max_speed
        self.kinds[e] = world.kinds
        self.onehot[e] = world._kind_onehot
        self.ends[e] = world.ends
        for name in (*TASK_STATE, *TASK_FIXED):
            getattr(self, "task_" + name)[e] = getattr(world.tasks, name)
        P, (H, W) = self.sensor.P, world.occupancy.shape
        self.sensor.truth_p[e, P:P + H, P:P + W] = world.occupancy
        self._copy_maps(e, world)
        self.worlds[e] = world
        self._derive()
        self._bind(e, world)

    def _copy_maps(self, e: int, world: World) -> None:
        self.sensor.known[e] = world.known
        self.sensor.sensed_by[e] = world.sensed_by
        self.sensor.covered[e] = world.covered

    def _derive(self) -> None:
        self._ugv = np.nonzero(self.kinds == UGV)  # (world, robot) of every UGV
        # Whether a task with nobody at it never drains: work drained per robot present,
        # or every requirement asks for at least one robot (else it is met by nobody).
        self._idle_tasks_wait = (self.scenario.tasks.progress != "simultaneous"
                                 or bool((self.task_requirement.sum(-1) > 0).all()))

    def _bind(self, e: int, world: World) -> None:
        for name in BOUND:
            setattr(world, name, getattr(self, name)[e])
        world.known, world.sensed_by = self.sensor.known[e], self.sensor.sensed_by[e]
        world.covered = self.sensor.covered[e]
        world._free = self.free[e]
        for name in TASK_STATE:
            setattr(world.tasks, name, getattr(self, "task_" + name)[e])
        world._batch, world._row = self, e

    def at_home(self) -> np.ndarray:
        """``(E, N)``: :meth:`World.at_home` of every world."""
        d2 = ((self.positions - self.ends) ** 2).sum(-1)
        return d2 <= self.scenario.world.home_radius ** 2

    # -- dynamics -------------------------------------------------------------------
    def _select(self, worlds: np.ndarray | None) -> tuple[int | slice | np.ndarray, list]:
        """``(rows, members)``: how to index the stacked arrays for worlds ``worlds``
        (``None``: all), and those worlds. A batch of one indexes row 0, so every
        kernel below runs on that world's own ``(N, ...)`` views (a single env pays
        for no leading axis and no world index arrays); the kernels index from the end
        (``...``, negative axes), so the same code serves ``(N, ...)`` and
        ``(E', N, ...)``. Picked rows are gathered, and written back by index."""
        if len(self.worlds) == 1:
            return 0, self.worlds
        if worlds is None:
            return slice(None), self.worlds
        rows = np.asarray(worlds)
        return rows, [self.worlds[e] for e in rows]

    def step(self, velocity: np.ndarray, worlds: np.ndarray | None = None
             ) -> list[dict[str, np.ndarray]]:
        """Advance worlds ``worlds`` (ascending row numbers; default all) by ``dt`` under
        commanded velocities ``(E', N, 2)`` m/s: :meth:`World.step` for each, the same
        events in a list."""
        rows, members = self._select(worlds)
        dt = self.dt
        for w in members:
            w._apply_faults()
        old = self.positions[rows].copy()  # (indexing gives a view unless rows are picked)
        n = old.shape[-2]
        v = np.asarray(velocity, dtype=float).reshape(old.shape)
        speed = np.hypot(v[..., 0], v[..., 1])
        limit = self.max_speed[rows] * self.factor[rows]
        scale = np.where(speed > limit, limit / np.maximum(speed, 1e-12), 1.0)
        disp = v * scale[..., None] * dt
        moving = (speed > 0) & (limit > 0)
        if old.ndim == 2:
            noise = members[0].rng.normal(0.0, self._noise_std, size=(n, 2))
        else:  # each world's own stream, drawn into its row: normal(0, s) is 0 + s * z
            noise = np.empty(old.shape)
            for w, row in zip(members, noise, strict=True):
                w.rng.standard_normal(out=row)
            noise = noise * self._noise_std + 0.0  # + 0.0: a -0.0 becomes +0.0, as in normal
        disp = disp + noise * moving[..., None]  # actuation noise: a parked robot stays put
        new = self._move(old, disp, rows)
        self.positions[rows] = new
        gap = new - old
        self.distance[rows] += np.hypot(gap[..., 0], gap[..., 1])
        for w in members:
            w.time += dt
            w.steps += 1
        # Squared robot-task distances, for the work on tasks and for seeing them.
        task_d2 = total((new[..., :, None, :] - self.task_pos[rows][..., None, :, :]) ** 2, -1)
        events = self._work_tasks(rows, members, task_d2)
        single = old.ndim == 2  # a batch of one: (N, ...) results, not (E', N, ...)
        gained = self.observe(worlds, task_d2)
        gained = (gained,) if single else gained
        if single:
            for hook in members[0].after_sensing:
                hook(members[0])
        elif len({len(w.after_sensing) for w in members}) == 1:
            for hooks in zip(*(w.after_sensing for w in members), strict=True):
                _run_hooks(hooks, members)  # the k-th hook of every world
        else:  # worlds built differently: each its own hooks
            for w in members:
                for hook in w.after_sensing:
                    hook(w)
        new_contacts = self.communicate(worlds)
        new_contacts = (new_contacts,) if single else new_contacts
        for k, ev in enumerate(events):
            ev["new_contacts"], ev["cells_gained"] = new_contacts[k], gained[k]
        return events

    def _work_tasks(self, rows, members: list, task_d2: np.ndarray) -> list[dict]:
        """Drain the tasks robots now stand at (every world at once in a stack), given
        the squared distances ``([E',] N, T)`` from each robot to each task; the events
        ``{"newly_done": (T,) bool}`` of each world."""
        radius = self.scenario.tasks.task_radius
        single = task_d2.ndim == 2  # a batch of one: its (T,) rows, one time
        if self._idle_tasks_wait and not any_true(task_d2 <= radius * radius):
            # Nobody at any task, and every task needs someone: nothing drains.
            newly = np.zeros(self.task_done[rows].shape, dtype=bool)
            return [{"newly_done": row} for row in ((newly,) if single else newly)]
        counts = counts_within(task_d2.swapaxes(-1, -2), radius, self.onehot[rows])
        state = [self.task_remaining[rows], self.task_done[rows], self.task_done_time[rows]]
        now = members[0].time if single else np.array([w.time for w in members])[:, None]
        newly = drain(*state, self.task_requirement[rows], counts, self.scenario.tasks.progress,
                      self.dt, now)
        if isinstance(rows, np.ndarray):  # gathered rows: write them back
            self.task_remaining[rows], self.task_done[rows], self.task_done_time[rows] = state
        return [{"newly_done": row} for row in ((newly,) if single else newly)]

    def _move(self, start: np.ndarray, disp: np.ndarray, rows) -> np.ndarray:
        """Move along ``disp``; a UGV that meets an obstacle slides along it.

        Segments are sampled every quarter cell so a fast UGV cannot tunnel
        through a one-cell wall. A blocked UGV stops at the last free sample,
        then spends the rest of its step on the x part, then the y part, of
        the remaining displacement (axis-separated sliding, so grazing a
        corner does not pin it in place).
        """
        target = clip(start + disp, 0.0, self._map_max)  # the map's walls
        out = target.copy()
        if isinstance(rows, int):  # one world: its UGVs' indices in (N, 2)
            at, world_of = (self._ugv[1],), self._ugv[0]
        elif isinstance(rows, slice):
            at, world_of = self._ugv, self._ugv[0]  # (world, robot) in (E, N, 2)
        else:
            member = np.zeros(len(self.worlds), dtype=bool)
            member[rows] = True
            pick = member[self._ugv[0]]  # np.isin(self._ugv[0], rows), without its sort
            world_of = self._ugv[0][pick]
            at = (np.searchsorted(rows, world_of), self._ugv[1][pick])  # rows of start
        if len(world_of) == 0:
            return out
        hit, stops = self._advance(world_of, start[at], target[at] - start[at])
        for m, stop in zip(hit, stops, strict=True):
            robot = tuple(int(i[m]) for i in at)
            x, y = stop.tolist()
            rx, ry = (target[robot] - stop).tolist()
            w = self.worlds[int(world_of[m])]
            x, y = w._slide(x, y, rx, 0.0)
            x, y = w._slide(x, y, 0.0, ry)
            out[(*robot, 0)], out[(*robot, 1)] = x, y
        return out

    def _advance(self, world_of: np.ndarray, start: np.ndarray, seg: np.ndarray
                 ) -> tuple[list[int], list[np.ndarray]]:
        """Which of the segments (M, 2) of robots of worlds ``world_of`` are blocked (their
        numbers), and the last free sample along each of those."""
        s = unit_steps(self._samples + 1)[1:]  # (S,) excludes the start point
        pts = start[:, None, :] + seg[:, None, :] * s[None, :, None]  # (M, S, 2)
        cell = cells_of(pts, self.cell_size, self._last_cell)  # (col, row)
        blocked = (self.occupancy[0][cell[..., 1], cell[..., 0]] if len(self.worlds) == 1
                   else self.occupancy[world_of[:, None], cell[..., 1], cell[..., 0]])
        if not any_true(blocked):
            return [], []
        hit = flat_nonzero(any_along(blocked, 1)).tolist()
        first = np.argmax(blocked, axis=1)
        return hit, [pts[m, first[m] - 1] if first[m] > 0 else start[m] for m in hit]

    # -- knowledge ------------------------------------------------------------------
    def observe(self, worlds: np.ndarray | None = None, task_d2: np.ndarray | None = None
                ) -> np.ndarray:
        """Own sensing: map cells, tasks and robots within r_s (and in sight, with
        ``line_of_sight``: walls hide robots and tasks as they hide cells). Returns
        ``(E', N)`` cells each robot newly learned (``(N,)`` in a batch of one).
        ``task_d2``: the squared robot-task distances ``(E', N, T)`` at the current
        positions, where the caller has them already."""
        rows, members = self._select(worlds)
        picked = isinstance(rows, np.ndarray)
        r = self.scenario.robots.sensing_radius
        pos = self.positions[rows]
        n = pos.shape[-2]
        gained = self.sensor.sense(pos, rows if picked else None)
        target = self.scenario.world.coverage_target
        # Squared distances between robots, shared with the links of communicate().
        self._pair_d2 = d2 = total((pos[..., :, None, :] - pos[..., None, :, :]) ** 2, -1)
        sees = (d2 <= r * r) & self.off_diagonal  # sensing.within's rule
        los = self.scenario.world.line_of_sight
        each_sees = sees.reshape(-1, n, n) if los else None  # row k: members[k]'s (views)
        self._see_tasks(rows, members, pos, r, task_d2)
        covered = self.sensor.covered[rows] & self.free[rows]
        covered_free = ([np.count_nonzero(covered)] if covered.ndim == 2
                        else np.count_nonzero(covered, axis=(-2, -1)).tolist())
        for k, w in enumerate(members):
            w._coverage = 1.0 if w.free_cells == 0 else covered_free[k] / w.free_cells
            if w.coverage_time != w.coverage_time and w._coverage >= target - 1e-12:
                w.coverage_time = float(w.time)  # nan != nan: not reached before
            if los:
                each_sees[k] = w.in_sight(each_sees[k], w.positions[None])
        self.sees[rows] = sees
        seen = (sees | self._eye).nonzero()  # ([world,] holder, subject)
        subject = seen[-1]
        if picked:  # gathered rows: write into the stacked arrays at their worlds' rows
            at = (rows[seen[0]], *seen[1:])
            self.kb_time[at] = np.array([w.time for w in members])[seen[0]]
            self.kb_pos[at] = pos[seen[0], subject]
            self.kb_factor[rows[:, None], self._own, self._own] = self.factor[rows]
        elif len(members) == 1:  # one world: its own (N, N) rows
            w = members[0]
            w.kb_time[seen] = w.time
            w.kb_pos[seen] = pos[subject]
            w.kb_factor[self._own, self._own] = w.factor  # a robot knows its own fault
        else:
            self.kb_time[seen] = np.array([w.time for w in members])[seen[0]]
            self.kb_pos[seen] = pos[seen[0], subject]
            self.kb_factor[:, self._own, self._own] = self.factor
        return gained

    def _see_tasks(self, rows, members: list, pos: np.ndarray, r: float,
                   d2: np.ndarray | None) -> None:
        """Tasks within r_s (in sight) become known, with the progress they show now."""
        if d2 is None:
            d2 = total((pos[..., :, None, :] - self.task_pos[rows][..., None, :, :]) ** 2, -1)
        see = d2 <= r * r  # sensing.within's rule, ([E',] N, T)
        if self.scenario.world.line_of_sight and see.shape[-1]:
            each = see.reshape(-1, *see.shape[-2:])  # one (N, T) mask per member
            see = np.stack([w.in_sight(m, w.tasks.pos[None])
                            for w, m in zip(members, each, strict=True)]).reshape(see.shape)
        if not any_true(see):
            return  # no task in sight: nothing learned
        self.task_known[rows] |= see
        progress = progress_of(self.task_remaining[rows], self.task_work[rows],
                               self.task_done[rows])
        seen = self.task_progress_seen[rows]
        np.copyto(seen, progress[..., None, :], where=see)
        self.task_progress_seen[rows] = seen

    def communicate(self, worlds: np.ndarray | None = None) -> np.ndarray:
        """Link by disc range, then merge everything inside each component. Returns
        ``(E', N)`` new links per robot (``(N,)`` in a batch of one). Needs
        :meth:`observe` of the same worlds first (it reuses the distances)."""
        rows, members = self._select(worlds)
        adj = comm.links_from_d2(self._pair_d2, self.scenario.robots.comm_radius,
                                 self.off_diagonal)
        new_contacts = total(adj > self.links[rows], -1)  # (bools: linked now, not before)
        self.contacts[rows] += new_contacts
        self.links[rows] = adj
        if adj.ndim == 2:
            w = members[0]
            comm.merge_world(w, adj)
            if not np.count_nonzero(w.labels):  # everyone connected: a global sync
                w.sync_time[:] = w.time
            return new_contacts
        comm.merge_stacked(self, rows, members, adj)
        labels = self.labels[rows].reshape(len(members), -1)
        for k in np.flatnonzero(~labels.any(axis=-1)).tolist():  # everyone connected:
            members[k].sync_time[:] = members[k].time  # a global sync
        return new_contacts


def _run_hooks(hooks: tuple, worlds: list[World]) -> None:
    """``hooks[k](worlds[k])`` for every k: as one ``run_all(hooks, worlds)`` where every
    hook is of one class that has it (worlds are independent, so the order over them
    does not matter)."""
    run_all = getattr(type(hooks[0]), "run_all", None)
    if run_all is not None and len(hooks) > 1 and all(type(h) is type(hooks[0]) for h in hooks):
        run_all(list(hooks), worlds)
    else:
        for hook, w in zip(hooks, worlds, strict=True):
            hook(w)


def stacked(worlds: list[World], name: str) -> np.ndarray:
    """Field ``name`` of ``worlds`` as one ``(E, ...)`` array: their batch's own array (no
    copy; do not write to it) when they are that batch's worlds in row order, else a new
    stack."""
    batch = worlds[0]._batch
    if same_objects(worlds, batch.worlds):
        return getattr(batch, name)
    return np.stack([getattr(w, name) for w in worlds])


def same_objects(a: list, b: list) -> bool:
    """Whether lists ``a`` and ``b`` hold the very same objects in the same order (by
    identity: ``==`` would compare arrays or dataclass fields). ``map`` over
    ``operator.is_`` runs in C, a third of a generator's time on the batch's lists."""
    return len(a) == len(b) and all(map(operator.is_, a, b))


class RowStacks:
    """Per-env arrays kept as the rows of one stacked array from one step to the next.

    :meth:`adopt` hands each owner row e of a stack and remembers the rows;
    :meth:`stack` of the same owners' arrays later returns that stack without copying
    when each array is still the very row it was given (owners that write into their
    row write into the stack; an owner that replaced its array, or other owners, get a
    new stack)."""

    def __init__(self) -> None:
        self._held: dict[str, tuple[np.ndarray, list[np.ndarray]]] = {}

    def stack(self, key: str, arrays: list[np.ndarray]) -> np.ndarray:
        held = self._held.get(key)
        if held is not None and same_objects(arrays, held[1]):
            return held[0]
        return np.stack(arrays)

    def reusable(self, key: str, arrays: list[np.ndarray], shape: tuple[int, ...]
                 ) -> np.ndarray:
        """A float64 ``shape`` array to fill and :meth:`adopt` as the new stack ``key``:
        the held stack itself when ``arrays`` are still its rows (so the owners keep
        their rows, and nothing is rebound), else a new empty one."""
        held = self._held.get(key)
        if held is not None and held[0].shape == shape and held[0].dtype == np.float64 \
                and same_objects(arrays, held[1]):
            return held[0]
        return np.empty(shape)

    def refill(self, key: str, owners: list, shape: tuple[int, ...], attr: str | None = None
               ) -> np.ndarray:
        """The float64 ``shape`` stack ``key`` whose row e ``owners[e].<attr>`` (default
        ``key``) is, for the caller to fill: :meth:`reusable`, then :meth:`adopt`."""
        attr = key if attr is None else attr
        base = self.reusable(key, [getattr(o, attr) for o in owners], shape)
        self.adopt(key, base, owners, attr)
        return base

    def adopt(self, key: str, base: np.ndarray, owners: list, attr: str | int) -> None:
        """Set ``owners[e].<attr>`` (``owners[e][attr]`` for an int: an item of a list) to
        row e of ``base``."""
        held = self._held.get(key)
        if held is not None and held[0] is base:
            return  # they hold its rows already
        rows = list(base)
        for owner, row in zip(owners, rows, strict=True):
            if isinstance(attr, int):
                owner[attr] = row
            else:
                setattr(owner, attr, row)
        self._held[key] = (base, rows)


def _check_shapes(first: World, other: World) -> None:
    a = (first.n_robots, first.occupancy.shape, first.tasks.n)
    b = (other.n_robots, other.occupancy.shape, other.tasks.n)
    if a != b:
        raise ValueError(f"a world with (robots, grid, tasks) = {b} cannot join a batch of "
                         f"{a}; allowed: worlds of one scenario")
