"""Per-robot knowledge bases beyond the core's (time, position, fault) columns.

Row ``i`` of every array is what robot ``i`` holds; nothing here is written
from the true state except a robot's own row (a robot knows itself) and
what its sensing gives it. The core merges these columns inside a comm
component with the latest timestamp winning ((4.8)–(4.12)); this module adds:

- ``kb_plan`` / ``kb_arc`` (N, N): the plan id a teammate last announced and
  how far along it the teammate was at ``kb_time``;
- ``snap_*`` (N, N, N): robot i's record of what robot j knew about robot k
  at their last contact (after a merge both hold the same KB, so it is i's
  own row then). ``snap[i, j, i]`` is what j believes of i: the source of
  empathy particles; the full array is the source of second-order particles;
- ``told`` (N, N, T): robot i believes robot j knows task k (it did at their
  last contact, a member of i's comm component believed so, or the tasks were
  known a priori);
- the last global sync record (every robot's state when all were connected),
  the same for every robot that shared it, from which the common belief is
  rolled out without communication ((3.8) consensus).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from epizoo.core.batch import RowStacks, stacked
from epizoo.core.comm import component_pairs, stacked_extra
from epizoo.core.fastnp import any_along, any_true
from epizoo.core.world import World
from epizoo.epistemic.plans import NO_PLAN, PlanBook, project_across


@dataclass(frozen=True)
class SyncRecord:
    """Every robot's state at a global sync: identical in every robot that held it."""

    time: float
    pos: np.ndarray  # (N, 2)
    plan: np.ndarray  # (N,)
    arc: np.ndarray  # (N,)
    factor: np.ndarray  # (N,)
    known: np.ndarray | None = None  # (H, W) the merged map (every robot's is the same then)
    macro: np.ndarray | None = None  # (N,) macro each robot ran (macro mode), else None
    goal: np.ndarray | None = None  # (N, 2) that macro's goal (the end of its plan)


_PLAN, _ARC, _MACRO = 0, 1, 2  # their places in World.kb_extra


class Knowledge:
    """Plan columns, contact snapshots and sync records for a world; see the module doc."""

    def __init__(self, world: World, plans: PlanBook, second_order: bool) -> None:
        n = world.n_robots
        self.plans = plans
        self.second_order = second_order
        self.own_plan = np.full(n, NO_PLAN, dtype=np.int64)
        # kb_plan, kb_arc and kb_macro (the macro a teammate ran at kb_time, macro mode;
        # 0 = none known; what a contact rollout restarts it with) live in the world's
        # kb_extra list, which the merges update (a vector env's merge may replace them
        # there by rows of one stack): the properties below read them from it.
        if world.kb_extra:
            raise ValueError("this world has a knowledge base already (kb_extra is taken)")
        self._extra = world.kb_extra
        world.kb_extra.extend([np.full((n, n), NO_PLAN, dtype=np.int64), np.zeros((n, n)),
                               np.zeros((n, n), dtype=np.int64)])
        world.after_sensing.append(OwnRows(self))
        # Snapshots start as everyone's initial knowledge (initial positions are known).
        depth = n if second_order else 1
        self.snap_time = np.zeros((n, n, depth))
        if second_order:  # snap_pos[i, j, k] = kb_pos[i, k]
            self.snap_pos = np.repeat(world.kb_pos[:, None], n, axis=1)
        else:  # only k = i is kept: snap_pos[i, j, 0] is j's record of i
            own = world.kb_pos[np.arange(n), np.arange(n)]
            self.snap_pos = np.repeat(own[:, None, None, :], n, axis=1)
        self.snap_plan = np.full((n, n, depth), NO_PLAN, dtype=np.int64)
        self.snap_arc = np.zeros((n, n, depth))
        self.snap_factor = np.ones((n, n, depth))
        self.snap_macro = np.zeros((n, n, depth), dtype=np.int64)
        self.told = np.repeat(world.task_known[:, None, :], n, axis=1).copy()
        self.syncs: dict[float, SyncRecord] = {}
        self.status_source = None
        """Set by the env in macro mode: ``f() -> (macro (N,), goal (N, 2))``, what each
        robot is doing (its status, L915), shared at a global sync like its plan."""
        self._record_sync(world)

    @property
    def kb_plan(self) -> np.ndarray:
        """(N, N) int: the plan id each robot last learned of each teammate (NO_PLAN)."""
        return self._extra[_PLAN]

    @property
    def kb_arc(self) -> np.ndarray:
        """(N, N): the arc length along that plan at the recorded position."""
        return self._extra[_ARC]

    @property
    def kb_macro(self) -> np.ndarray:
        """(N, N) int: the macro id each teammate ran then (macro mode; 0 = none known)."""
        return self._extra[_MACRO]

    # -- announcing -----------------------------------------------------------------
    def announce(self, i: int, path: np.ndarray | None) -> None:
        """Robot ``i`` adopts ``path`` as its plan (None: no plan, it stays put)."""
        self.own_plan[i] = NO_PLAN if path is None else self.plans.add(path)

    def _write_own_rows(self, world: World) -> None:
        """Own plan into own KB row; sensed teammates re-anchored on the plan known for them."""
        Knowledge.write_own_rows_all([self], [world])

    @staticmethod
    def write_own_rows_all(kbs: list[Knowledge], worlds: list[World]) -> None:
        """:meth:`_write_own_rows` of every ``kbs[k]`` on ``worlds[k]``, with the own-plan
        projections of all of them in one :func:`project_across` call: a vector env's
        envs at once, the same floats."""
        todo = [(kb, w, *own) for kb, w in zip(kbs, worlds, strict=True)
                if (own := kb._write_own_plans()) is not None]
        if not todo:
            return
        # (kb, world, moving robots, their own plans) of each env with a plan somewhere
        own_arcs = project_across([kb.plans for kb, _, _, _ in todo],
                                  [pids for _, _, _, pids in todo],
                                  [w.positions[moving] for _, w, moving, _ in todo])
        for (kb, w, moving, pids), arcs in zip(todo, own_arcs, strict=True):
            kb._write_arcs(w, moving, pids, arcs)

    def _write_own_plans(self) -> tuple[list[int], list[int]] | None:
        """The first part of :meth:`_write_own_rows`: own macros and plans into the own
        entries; the robots with a plan to project onto and those plans (None: no plan
        anywhere)."""
        # The own entries [i, i], written one scalar at a time: a few robots' values
        # cost less so than through index arrays.
        if self.status_source is not None:
            kb_macro = self.kb_macro
            for i, macro in enumerate(self.status_source()[0].tolist()):
                kb_macro[i, i] = macro
        if not self.plans.announced_any:
            # No plan anywhere (primitive mode, or none yet): every plan entry is NO_PLAN
            # and every arc 0 already (nothing else writes them), so nothing to write.
            return None
        kb_plan, kb_arc = self.kb_plan, self.kb_arc
        own = self.own_plan.tolist()
        for i, pid in enumerate(own):
            kb_plan[i, i] = pid
            kb_arc[i, i] = 0.0
        moving = [i for i, pid in enumerate(own) if pid != NO_PLAN]
        return moving, [own[i] for i in moving]

    def _write_arcs(self, world: World, moving: list[int], pids: list[int],
                    own_arcs: list[float]) -> None:
        """The rest of :meth:`_write_own_rows`, given the ``moving`` robots' arcs on their
        own plans ``pids``: those, then the arcs of sensed teammates on the plans known
        for them."""
        # A sensed teammate's recorded position is its true one and its known plan is
        # usually its own, so most projections repeat one already made this step: they
        # are looked up by (plan, position), which gives the very same float.
        kb_arc = self.kb_arc
        pos = world.positions.tolist()
        arcs: dict[tuple[int, float, float], float] = {
            (pid, *pos[i]): arc for i, pid, arc in zip(moving, pids, own_arcs, strict=True)}
        for i, arc in zip(moving, own_arcs, strict=True):  # a few scalar writes
            kb_arc[i, i] = arc
        if not any_true(world.sees):
            return
        project = self.plans.project
        kb_plan = self.kb_plan.tolist()
        for i, j in zip(*world.sees.nonzero(), strict=True):
            pid = kb_plan[i][j]
            if pid != NO_PLAN:
                xy = world.kb_pos[i, j]
                key = (pid, *xy.tolist())
                arc = arcs.get(key)
                if arc is None:
                    arc = arcs[key] = project(pid, xy)
                kb_arc[i, j] = arc

    # -- after the merge ----------------------------------------------------------------
    def after_merge(self, world: World) -> None:
        """Refresh contact snapshots, told-bits and the sync record from the merged KBs."""
        same = component_pairs(world.labels)[0]  # (N, N) includes i == j
        if self.second_order:
            hi, hj = np.nonzero(same)
            self.snap_time[hi, hj] = world.kb_time[hi]
            self.snap_pos[hi, hj] = world.kb_pos[hi]
            self.snap_plan[hi, hj] = self.kb_plan[hi]
            self.snap_arc[hi, hj] = self.kb_arc[hi]
            self.snap_factor[hi, hj] = world.kb_factor[hi]
            self.snap_macro[hi, hj] = self.kb_macro[hi]
            self.told[hi, hj] = world.task_known[hi]
        else:  # [i, j, 0] = holder i's own row, wherever j is with i: masked copies
            pairs = [(self.snap_time, world.kb_time), (self.snap_factor, world.kb_factor)]
            # Before any plan (primitive mode) every plan entry is NO_PLAN and every arc 0,
            # in the snapshots as in the rows; without a status source every macro is 0.
            if self.plans.announced_any:
                pairs += [(self.snap_plan, self.kb_plan), (self.snap_arc, self.kb_arc)]
            if self.status_source is not None:
                pairs.append((self.snap_macro, self.kb_macro))
            for snap, kb in pairs:
                np.copyto(snap[:, :, 0], kb.diagonal()[:, None], where=same)
            np.copyto(self.snap_pos[:, :, 0], world.kb_pos.diagonal().T[:, None, :],
                      where=same[..., None])
            np.copyto(self.told, world.task_known[:, None, :], where=same[..., None])
        # What any member believes a teammate knows travels with the merge like the rest of
        # its knowledge (a known task stays known, so the union is exact).
        for members in world.groups:
            self.told[members] = any_along(self.told[members], 0)
        self._record_sync(world)

    @staticmethod
    def after_merge_all(kbs: list[Knowledge], worlds: list[World],
                        rows: RowStacks | None = None) -> None:
        """:meth:`after_merge` of every ``kbs[k]`` after ``worlds[k]``'s merge (the envs of
        a vector env), the same values: first-order snapshots and told-bits of all of
        them as one set of masked copies on their stacked rows (each knowledge base's
        arrays become its row of the stack, kept from step to step by ``rows``; nothing
        else holds them)."""
        if len(kbs) == 1 or kbs[0].second_order:
            for kb, w in zip(kbs, worlds, strict=True):
                kb.after_merge(w)
            return
        rows = rows if rows is not None else RowStacks()
        labels = stacked(worlds, "labels")
        same = labels[:, :, None] == labels[:, None, :]  # (E, N, N) includes i == j
        eye = np.arange(labels.shape[1])
        kb_time, kb_factor = stacked(worlds, "kb_time"), stacked(worlds, "kb_factor")
        for name, own in (("snap_time", kb_time[:, eye, eye]),
                          ("snap_plan", stacked_extra(worlds, _PLAN)[:, eye, eye]),
                          ("snap_arc", stacked_extra(worlds, _ARC)[:, eye, eye]),
                          ("snap_factor", kb_factor[:, eye, eye]),
                          ("snap_macro", stacked_extra(worlds, _MACRO)[:, eye, eye]),
                          ("snap_pos", stacked(worlds, "kb_pos")[:, eye, eye])):
            snap = rows.stack(name, [getattr(kb, name) for kb in kbs])
            mine = own[:, :, None]
            np.copyto(snap[:, :, :, 0], mine, where=same if mine.ndim == 3 else same[..., None])
            rows.adopt(name, snap, kbs, name)
        told = rows.stack("told", [kb.told for kb in kbs])
        np.copyto(told, stacked(worlds, "task_known")[:, :, None, :], where=same[..., None])
        # after_merge's union over each group's members, for every robot at once (a robot
        # alone is its own group of one: the union is its own row): robot i's row is set
        # where the count of its members' set bits is positive, a product of (E, N, N)
        # by (E, N, N*T) (exact in float32: counts are at most N; no (E, N, N, N, T) mask).
        e_, n_ = told.shape[:2]
        count = same.astype(np.float32) @ told.reshape(e_, n_, -1).astype(np.float32)
        told[...] = (count > 0).reshape(told.shape)
        rows.adopt("told", told, kbs, "told")
        # _record_sync records only when the whole team is one component, or at t = 0.
        for e in np.flatnonzero(~labels.any(axis=-1) | (np.array([w.time for w in worlds])
                                                        <= 0)):
            kbs[e]._store_sync(worlds[e])

    def empathy_source(self, macro: bool = False) -> tuple[np.ndarray, ...]:
        """(time, pos, plan, arc, factor) of what each j last learned of i, indexed [i, j]
        (first order: read-only views of the snapshots, which keep only that entry);
        ``macro=True`` appends the macro i ran then."""
        if not self.second_order:
            out = (self.snap_time[:, :, 0], self.snap_pos[:, :, 0], self.snap_plan[:, :, 0],
                   self.snap_arc[:, :, 0], self.snap_factor[:, :, 0])
            return (*out, self.snap_macro[:, :, 0]) if macro else out
        n = len(self.own_plan)
        k = np.arange(n)[:, None]
        rows, cols = np.arange(n)[:, None], np.arange(n)[None, :]
        out = (self.snap_time[rows, cols, k], self.snap_pos[rows, cols, k],
               self.snap_plan[rows, cols, k], self.snap_arc[rows, cols, k],
               self.snap_factor[rows, cols, k])
        return (*out, self.snap_macro[rows, cols, k]) if macro else out

    def intent(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """What each robot knows of what each teammate is doing, indexed [i, j]: the end
        of j's plan known to i ``(N, N, 2)`` (zeros where none), whether i knows one
        ``(N, N)`` bool, and the macro id j ran (``kb_macro``, 0 = none known; macro mode
        only). Row i is read from i's own knowledge rows (its own plan on the diagonal)."""
        plan = self.kb_plan
        has = plan != NO_PLAN
        goal = np.zeros((*plan.shape, 2))
        if has.any():
            ids = np.unique(plan[has])
            ends = np.array([self.plans.points(int(pid))[-1] for pid in ids])
            goal[has] = ends[np.searchsorted(ids, plan[has])]
        return goal, has, self.kb_macro

    def _record_sync(self, world: World) -> None:
        """Record a sync when the whole team is one component (or at t = 0)."""
        if any_true(world.labels) and world.time > 0:  # not everyone connected
            return  # (the initial state is common knowledge: a sync at t = 0)
        self._store_sync(world)

    def _store_sync(self, world: World) -> None:
        """:meth:`_record_sync` once its condition holds: the record of now (if new), and
        only the records some robot still holds."""
        t = float(world.time)
        if t not in self.syncs:  # rows are identical after a global merge: take row 0
            macro, goal = (None, None) if self.status_source is None else self.status_source()
            self.syncs[t] = SyncRecord(t, world.kb_pos[0].copy(), self.kb_plan[0].copy(),
                                       self.kb_arc[0].copy(), world.kb_factor[0].copy(),
                                       world.known[0].copy(), macro, goal)
        held = set(world.sync_time.tolist())
        for old in [s for s in self.syncs if s not in held]:
            del self.syncs[old]

    def referenced_plans(self) -> set[int]:
        refs = {*self.own_plan.tolist(), *self.kb_plan.ravel().tolist(),
                *self.snap_plan.ravel().tolist()}
        for rec in self.syncs.values():
            refs.update(rec.plan.tolist())
        return refs


class OwnRows:
    """The hook (``World.after_sensing``) that writes a knowledge base's own rows after
    sensing. A batch of worlds whose hooks are all ``OwnRows`` runs them as one
    :meth:`run_all`."""

    def __init__(self, knowledge: Knowledge) -> None:
        self.knowledge = knowledge

    def __call__(self, world: World) -> None:
        self.knowledge._write_own_rows(world)

    @staticmethod
    def run_all(hooks: list[OwnRows], worlds: list[World]) -> None:
        Knowledge.write_own_rows_all([h.knowledge for h in hooks], worlds)
