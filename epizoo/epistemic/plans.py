"""Announced plans: immutable polylines with arc-length lookup, shared by id.

A robot announces its plan (the path its controller follows) by giving it an
id; knowledge bases store ids, never copies, so merging a plan is copying an
int. Position lookups are by arc length (``np.interp`` on the cumulative
length), vectorized over every particle that follows the same plan, so a
step costs one lookup per distinct plan, not one per particle.

Team convention at a plan's end (DESIGN §4): the robot stays at the last
point. Plan id ``-1`` means "no plan announced": the robot is assumed to stay
where it was last known (primitive mode announces nothing).
"""

from __future__ import annotations

import numpy as np

from epizoo.core.fastnp import clip, interp

NO_PLAN = -1


class PlanBook:
    """Every plan announced this episode, by id (ids are never reused)."""

    def __init__(self) -> None:
        self._pts: dict[int, np.ndarray] = {}
        self._cum: dict[int, np.ndarray] = {}
        self._xy: dict[int, tuple[np.ndarray, np.ndarray]] = {}
        self._segs: dict[int, tuple[np.ndarray, np.ndarray, np.ndarray]] = {}
        self._frozen: dict[int, np.ndarray] = {}  # read-only copies handed to views
        self._next = 0
        self._length_of = np.zeros(64)  # plan length by id (ids are 0, 1, 2, ...)

    def add(self, points: np.ndarray) -> int:
        pts = np.asarray(points, dtype=float).reshape(-1, 2)
        seg = np.hypot(*np.diff(pts, axis=0).T) if len(pts) > 1 else np.zeros(0)
        pid, self._next = self._next, self._next + 1
        self._pts[pid] = pts
        self._cum[pid] = np.concatenate([[0.0], np.cumsum(seg)])
        # Contiguous coordinate columns: np.interp would copy a strided column per call.
        self._xy[pid] = (np.ascontiguousarray(pts[:, 0]), np.ascontiguousarray(pts[:, 1]))
        if pid >= len(self._length_of):
            self._length_of = np.concatenate([self._length_of, np.zeros_like(self._length_of)])
        self._length_of[pid] = self._cum[pid][-1]
        return pid

    def points(self, pid: int) -> np.ndarray:
        return self._pts[pid]

    def frozen_points(self, pid: int) -> np.ndarray:
        """A read-only copy of plan ``pid``'s points, made once (plans never change)."""
        out = self._frozen.get(pid)
        if out is None:
            out = self._frozen[pid] = np.array(self._pts[pid], copy=True)
            out.flags.writeable = False
        return out

    def length(self, pid: int) -> float:
        return float(self._cum[pid][-1])

    def at(self, pid: int, arc: np.ndarray) -> np.ndarray:
        """Positions (…, 2) at arc lengths ``arc`` (…), clamped to the plan's ends."""
        cum, pts = self._cum[pid], self._pts[pid]
        a = np.asarray(arc, dtype=float)
        if len(pts) == 1:
            return np.broadcast_to(pts[0], (*a.shape, 2)).copy()
        xs, ys = self._xy[pid]
        out = np.empty((*a.shape, 2))
        out[..., 0] = interp(a, cum, xs, None, None)
        out[..., 1] = interp(a, cum, ys, None, None)
        return out

    def project(self, pid: int, xy: np.ndarray) -> float:
        """Arc length of the point of the plan closest to ``xy``."""
        pts, cum = self._pts[pid], self._cum[pid]
        if len(pts) == 1:
            return 0.0
        segs = self._segs.get(pid)
        if segs is None:  # the plan's segments, derived once (robots project every step)
            a = pts[:-1]
            d = pts[1:] - a
            segs = self._segs[pid] = (a, d, np.maximum((d ** 2).sum(1), 1e-12))
        a, d, L2 = segs
        t = clip(((xy - a) * d).sum(1) / L2, 0.0, 1.0)
        dist = np.hypot(*(a + d * t[:, None] - xy).T)
        k = int(np.argmin(dist))
        return float(cum[k] + t[k] * np.sqrt(L2[k]))

    def displacement(self, plan: np.ndarray, arc0: np.ndarray, ds: np.ndarray) -> np.ndarray:
        """Displacement (…, 2) from arc ``arc0`` to ``arc0 + ds`` along each entry's plan.

        ``plan`` and ``arc0`` have shape S, ``ds`` shape S + (H,) (one per
        hypothesis). Entries with ``NO_PLAN`` do not move.
        """
        out = np.zeros((*ds.shape, 2))
        if plan.size == 0 or plan.max() == NO_PLAN:
            return out  # nobody announced anything (primitive mode): nothing moves
        # Entries that cannot move are left at zero, which is exactly what the lookup
        # gives them (the same position twice): no time elapsed (ds = 0, fresh news),
        # or already at the plan's end (both arcs clamp to its last point).
        ends = self._lengths(plan)
        moving = (plan != NO_PLAN) & (arc0 < ends) & (ds > 0).any(axis=-1)
        for pid in np.unique(plan[moving]):
            sel = moving & (plan == pid)
            a0 = arc0[sel][:, None]
            # One lookup for the start and every hypothesis' end (column 0 is the start).
            both = self.at(int(pid), np.concatenate([a0, a0 + ds[sel]], axis=1))
            out[sel] = both[:, 1:] - both[:, :1]
        return out

    def _lengths(self, plan: np.ndarray) -> np.ndarray:
        """Each entry's plan length (inf for ``NO_PLAN``: never "at the end")."""
        return np.where(plan == NO_PLAN, np.inf, self._length_of[plan])

    def prune(self, keep: set[int]) -> None:
        """Forget plans nobody references any more (memory stays bounded)."""
        for pid in [p for p in self._pts if p not in keep]:
            del self._pts[pid], self._cum[pid], self._xy[pid]
            self._segs.pop(pid, None)
            self._frozen.pop(pid, None)
