"""Announced plans: immutable polylines with arc-length lookup, shared by id.

A robot announces its plan (the path its controller follows) by giving it an
id; knowledge bases store ids, never copies, so merging a plan is copying an
int. Position lookups are by arc length (``np.interp``'s rule on the cumulative
length), over padded tables of every live plan, so a step moves every particle
on every plan in one pass.

Team convention at a plan's end (DESIGN §4): the robot stays at the last
point. Plan id ``-1`` means "no plan announced": the robot is assumed to stay
where it was last known (primitive mode announces nothing).
"""

from __future__ import annotations

import math

import numpy as np

from epizoo.core.fastnp import any_along, any_true, clip, flat_nonzero, total

NO_PLAN = -1


class PlanBook:
    """Every plan announced this episode, by id (ids are never reused)."""

    def __init__(self) -> None:
        self._pts: dict[int, np.ndarray] = {}
        self._cum: dict[int, np.ndarray] = {}
        self._segs: dict[int, tuple[np.ndarray, np.ndarray, np.ndarray]] = {}
        self._seg_floats: dict[int, list[tuple[float, ...]]] = {}  # see _segment_floats
        self._frozen: dict[int, np.ndarray] = {}  # read-only copies handed to views
        self._next = 0
        self._many_key: tuple[int, ...] = ()  # the plans of _segment_tables's last call
        self._many: tuple[np.ndarray, ...] = ()
        # By plan id (ids are 0, 1, 2, ...): its length, and its row in the tables below.
        self._length_of = np.zeros(64)
        self._slot_of = np.full(64, -1, dtype=np.int64)
        # Every live plan as one padded row (arc padded with +inf, points with 0) of two
        # tables, so the particles on all plans are moved in one pass (see displacement).
        # Rows of pruned plans are reused.
        self._free_slots: list[int] = []
        self._rows_used = 0
        self._tab_arc = np.full((8, 8), np.inf)
        self._tab_pts = np.zeros((8, 8, 2))
        # Each knot's slope to the next, (p[k+1] - p[k]) / (arc[k+1] - arc[k]); 0 at a
        # plan's last knot and in the padding (see _interp_rows).
        self._tab_slope = np.zeros((8, 8, 2))
        self._tab_keys: np.ndarray | None = None  # _knot_keys(_tab_arc), made when asked

    def add(self, points: np.ndarray) -> int:
        # + 0.0 turns a -0.0 coordinate into +0.0 and leaves every other value as it is:
        # a lookup on the tables adds a zero to a knot's point (see _interp_rows), which
        # must give the point back bit for bit.
        pts = np.asarray(points, dtype=float).reshape(-1, 2) + 0.0
        seg = np.hypot(*np.diff(pts, axis=0).T) if len(pts) > 1 else np.zeros(0)
        pid, self._next = self._next, self._next + 1
        self._pts[pid] = pts
        self._cum[pid] = np.concatenate([[0.0], np.cumsum(seg)])
        if pid >= len(self._length_of):  # both by-id arrays double together
            self._length_of = np.concatenate([self._length_of, np.zeros_like(self._length_of)])
            self._slot_of = np.concatenate([self._slot_of, np.full_like(self._slot_of, -1)])
        self._length_of[pid] = self._cum[pid][-1]
        self._slot_of[pid] = self._store_row(self._cum[pid], pts)
        return pid

    def _store_row(self, cum: np.ndarray, pts: np.ndarray) -> int:
        """Write one plan into a free row of the padded tables (grown as needed)."""
        if self._free_slots:
            slot = self._free_slots.pop()
        else:
            slot, self._rows_used = self._rows_used, self._rows_used + 1
        rows, width = self._tab_arc.shape
        # One padding column past the longest plan, so a knot's successor always exists.
        need_w = max(width, len(cum) + 1)
        need_r = rows if slot < rows else 2 * rows
        if (need_r, need_w) != (rows, width):
            arc = np.full((need_r, need_w), np.inf)
            tab, slope = np.zeros((need_r, need_w, 2)), np.zeros((need_r, need_w, 2))
            arc[:rows, :width], tab[:rows, :width] = self._tab_arc, self._tab_pts
            slope[:rows, :width] = self._tab_slope
            self._tab_arc, self._tab_pts, self._tab_slope = arc, tab, slope
        k = len(cum)
        self._tab_keys = None
        self._tab_arc[slot] = np.inf
        self._tab_arc[slot, :k] = cum
        self._tab_pts[slot] = 0.0
        self._tab_pts[slot, :k] = pts
        self._tab_slope[slot] = 0.0
        # np.interp's slope of each segment; a zero-length one (two equal knots) is never
        # read (the search lands on the later knot) and is left 0 rather than 0 / 0.
        dc = np.diff(cum)
        long = dc > 0
        self._tab_slope[slot, :k - 1][long] = (pts[1:] - pts[:-1])[long] / dc[long, None]
        return slot

    @property
    def announced_any(self) -> bool:
        """Some plan was announced this episode (else every plan id anywhere is
        ``NO_PLAN``: primitive mode)."""
        return self._next > 0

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

    def rest(self, pid: int, arc: float, start: np.ndarray) -> np.ndarray | None:
        """``start`` then plan ``pid``'s points beyond arc length ``arc`` (None: at its end)."""
        cum = self._cum[pid]
        if arc >= cum[-1] - 1e-9:
            return None
        k = int(np.searchsorted(cum, arc, side="right"))
        return np.vstack([np.asarray(start, dtype=float)[None], self._pts[pid][k:]])

    def _segments(self, pid: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Plan ``pid``'s segment starts, vectors and squared lengths (floored at 1e-12),
        derived once: robots project onto their plans every step."""
        segs = self._segs.get(pid)
        if segs is None:
            pts = self._pts[pid]
            a = pts[:-1]
            d = pts[1:] - a
            segs = self._segs[pid] = (a, d, np.maximum((d ** 2).sum(1), 1e-12))
        return segs

    def _segment_floats(self, pid: int) -> list[tuple[float, ...]]:
        """Plan ``pid``'s segments as Python floats, one ``(ax, ay, dx, dy, L2, arc at
        the start, sqrt(L2))`` tuple each (:meth:`_segments`'s values; ``math.sqrt`` and
        numpy's are both the correctly rounded root), derived once."""
        out = self._seg_floats.get(pid)
        if out is None:
            a, d, L2 = self._segments(pid)
            l2 = L2.tolist()
            out = self._seg_floats[pid] = [
                (*ai, *di, li, ci, math.sqrt(li)) for ai, di, li, ci in
                zip(a.tolist(), d.tolist(), l2, self._cum[pid][:-1].tolist(), strict=True)]
        return out

    def project(self, pid: int, xy: np.ndarray) -> float:
        """Arc length of the point of the plan closest to ``xy`` (its first closest
        segment's, on a tie)."""
        return _project_few(self, [pid], np.asarray(xy, dtype=float).reshape(1, 2))[0]

    def project_many(self, pids: list[int], xy: np.ndarray) -> list[float]:
        """``[project(p, q) for p, q in zip(pids, xy)]`` (``xy``: one point per entry),
        the same floats."""
        return project_across([self], [pids], [xy])[0]

    def _segment_tables(self, pids: list[int]) -> tuple[list[int], tuple[np.ndarray, ...]]:
        """The entries of ``pids`` whose plan has a segment, and those plans' segments
        end to end (starts, vectors, squared lengths, arc at each start, segments per
        plan, each plan's first segment), cached for the same plans as the last call
        (own plans change rarely)."""
        multi = [k for k, p in enumerate(pids) if len(self._pts[p]) > 1]
        if not multi:
            return multi, ()
        key = tuple(pids[k] for k in multi)
        if key != self._many_key:
            segs = [self._segments(p) for p in key]
            counts = np.array([len(sg[0]) for sg in segs])
            self._many_key = key
            self._many = (np.concatenate([sg[0] for sg in segs]),
                          np.concatenate([sg[1] for sg in segs]),
                          np.concatenate([sg[2] for sg in segs]),
                          np.concatenate([self._cum[p][:-1] for p in key]),
                          counts, np.cumsum(counts) - counts)
        return multi, self._many

    def displacement(self, plan: np.ndarray, arc0: np.ndarray, ds: np.ndarray) -> np.ndarray:
        """Displacement (…, 2) from arc ``arc0`` to ``arc0 + ds`` along each entry's plan.

        ``plan`` and ``arc0`` have shape S, ``ds`` shape S + (H,) (one per
        hypothesis). Entries with ``NO_PLAN`` do not move (:func:`displacement_across`
        of this book alone).
        """
        return displacement_across([self], plan[None], arc0[None], ds[None])[0]

    def prune(self, keep: set[int]) -> None:
        """Forget plans nobody references any more (memory stays bounded)."""
        for pid in [p for p in self._pts if p not in keep]:
            del self._pts[pid], self._cum[pid]
            self._segs.pop(pid, None)
            self._seg_floats.pop(pid, None)
            self._frozen.pop(pid, None)
            self._free_slots.append(int(self._slot_of[pid]))
            self._slot_of[pid] = -1


def project_across(books: list[PlanBook], pids: list[list[int]], xy: list[np.ndarray]
                   ) -> list[list[float]]:
    """``[b.project_many(p, q) for b, p, q in zip(books, pids, xy)]`` (``xy[k]``: one point
    per entry of ``pids[k]``, a plan of ``books[k]``) in one pass over the segments of
    every book's plans: the same operations element by element, so the same floats.

    A vector env projects every env's robots on their own plans this way at once (book
    by book in Python floats while each has at most ``_FEW_POINTS`` points)."""
    if all(len(p) <= _FEW_POINTS for p in pids):
        return [_project_few(b, p, q) for b, p, q in zip(books, pids, xy, strict=True)]
    out = [[0.0] * len(p) for p in pids]
    parts = []  # (book number, entries with a segment, their tables)
    for k, (book, p) in enumerate(zip(books, pids, strict=True)):
        if p:
            multi, tables = book._segment_tables(p)
            if multi:
                parts.append((k, multi, tables))
    if not parts:
        return out
    if len(parts) == 1:
        k, multi, (a, d, L2, cum, counts, starts) = parts[0]
        points = xy[k][multi]
    else:
        a, d, L2, cum, counts = (np.concatenate([t[2][c] for t in parts]) for c in range(5))
        starts = np.cumsum(counts) - counts
        points = np.concatenate([xy[k][multi] for k, multi, _ in parts])
    q = points.repeat(counts, axis=0)
    t = clip(total((q - a) * d, 1) / L2, 0.0, 1.0)
    dist = np.hypot(*(a + d * t[:, None] - q).T)
    # Each plan's first closest segment (argmin's choice): the first index of a group
    # that equals the group's minimum.
    low = flat_nonzero(dist == np.minimum.reduceat(dist, starts).repeat(counts))
    j = low[low.searchsorted(starts)]
    arcs = iter((cum[j] + t[j] * np.sqrt(L2[j])).tolist())
    for k, multi, _ in parts:
        row = out[k]
        for m in multi:
            row[m] = next(arcs)
    return out


# Books of at most this many points each (an env's robots) are projected book by book in
# Python floats by _project_few: for a single env, the array form's two dozen small array
# calls cost more; for many, so does stacking every book's segment tables each step.
_FEW_POINTS = 16


def _project_few(book: PlanBook, pids: list[int], xy: np.ndarray) -> list[float]:
    """:func:`project_across` of one book, in Python floats: each segment's formulas of
    the array form in the same order (``t``, its clip to [0, 1], the closest point), the
    distances in one ``np.hypot`` call, each plan's first closest segment, its arc. So
    the same floats (``tests/epistemic/test_plans.py`` compares them)."""
    out = [0.0] * len(pids)
    ts: list[float] = []
    ex: list[float] = []
    ey: list[float] = []
    spans = []  # (entry, its first segment in the lists above, its segments)
    for m, (pid, (qx, qy)) in enumerate(zip(pids, xy.tolist(), strict=True)):
        if len(book._pts[pid]) < 2:
            continue  # a one-point plan: arc 0
        segs = book._segment_floats(pid)
        spans.append((m, len(ts), segs))
        for ax, ay, dx, dy, l2, _, _ in segs:
            t = ((qx - ax) * dx + (qy - ay) * dy) / l2
            t = 0.0 if t < 0.0 else 1.0 if t > 1.0 else t
            ts.append(t)
            ex.append(ax + dx * t - qx)
            ey.append(ay + dy * t - qy)
    if not spans:
        return out
    dist = np.hypot(ex, ey).tolist()
    for m, first, segs in spans:
        near = dist[first:first + len(segs)]
        k = near.index(min(near))  # the first closest, as argmin
        _, _, _, _, _, arc0, root = segs[k]
        out[m] = arc0 + ts[first + k] * root
    return out


def displacement_across(books: list[PlanBook], plan: np.ndarray, arc0: np.ndarray,
                        ds: np.ndarray) -> np.ndarray:
    """``np.stack([b.displacement(plan[e], arc0[e], ds[e]) for e, b in enumerate(books)])``
    (``plan``, ``arc0``: ``(E, S...)``, entry ``[e, ...]`` a plan of ``books[e]``; ``ds``:
    ``(E, S..., H)``) in one lookup over every book's plans: their by-id arrays and padded
    tables end to end (a wider table only adds +inf columns, which no arc reaches), so
    the same operations on the same values, the same floats.

    A vector env moves every env's particles along their plans this way at once."""
    out = np.zeros((*ds.shape, 2))
    live = plan != NO_PLAN
    if not any_true(live):
        return out  # nobody announced anything (primitive mode): nothing moves
    if len(books) == 1:  # its own tables (a single env, every step)
        b = books[0]
        lengths, slots, tab_arc, tab_pts, tab_slope = (b._length_of, b._slot_of, b._tab_arc,
                                                       b._tab_pts, b._tab_slope)
        if b._tab_keys is None:
            b._tab_keys = _knot_keys(tab_arc)
        keys = b._tab_keys
        # NO_PLAN (-1) reads the last by-id entry: `live` leaves those entries out below.
        gid = plan
    else:
        ids = np.cumsum([0] + [len(b._length_of) for b in books])
        rows = np.cumsum([0] + [b._tab_arc.shape[0] for b in books])
        width = max(b._tab_arc.shape[1] for b in books)
        tab_arc = np.full((int(rows[-1]), width), np.inf)
        tab_pts = np.zeros((int(rows[-1]), width, 2))
        tab_slope = np.zeros((int(rows[-1]), width, 2))
        for b, r in zip(books, rows.tolist(), strict=False):
            h, w = b._tab_arc.shape
            tab_arc[r:r + h, :w], tab_pts[r:r + h, :w] = b._tab_arc, b._tab_pts
            tab_slope[r:r + h, :w] = b._tab_slope
        lengths = np.concatenate([b._length_of for b in books])
        slots = np.concatenate([b._slot_of + r
                                for b, r in zip(books, rows.tolist(), strict=False)])
        gid = np.where(live, plan + ids[:-1].reshape(-1, *(1,) * (plan.ndim - 1)), 0)
        keys = _knot_keys(tab_arc)
    # Entries that cannot move are left at zero, which is exactly what the lookup gives
    # them (the same position twice): no time elapsed (ds = 0, fresh news), or already
    # at the plan's end (both arcs clamp to its last point).
    # (An entry with no plan reads some plan's length: `live` leaves it out.)
    moving = live & (arc0 < lengths[gid]) & any_along(ds > 0, -1)
    sel = flat_nonzero(moving)  # entries in flat order, as moving.nonzero() lists them
    if len(sel) == 0:
        return out
    h = ds.shape[-1]
    a0 = arc0.ravel()[sel][:, None]
    both = _interp_rows(np.concatenate([a0, a0 + ds.reshape(-1, h)[sel]], axis=1),
                        slots[gid.ravel()[sel]], tab_arc, tab_pts, tab_slope, keys)
    out.reshape(-1, h, 2)[sel] = both[:, 1:] - both[:, :1]  # (out is fresh: a view)
    return out


def _knot_keys(arc: np.ndarray) -> np.ndarray:
    """The padded arc table ``arc`` (R, W) as one sorted flat array for
    :func:`_interp_rows`'s search: entry ``r * W + k`` is the complex ``r + arc[r, k] j``.
    numpy orders complex numbers by real part, then imaginary part, so row by row, each
    row's arcs ascending (+inf padding last)."""
    keys = np.empty(arc.size, dtype=complex)
    keys.real = np.arange(arc.shape[0]).repeat(arc.shape[1])
    keys.imag = arc.reshape(-1)
    return keys


def _interp_rows(x: np.ndarray, row: np.ndarray, arc: np.ndarray, pts: np.ndarray,
                 slope: np.ndarray, keys: np.ndarray) -> np.ndarray:
    """(M, K, 2) positions at arcs ``x`` (M, K), entry m on the plan in row ``row[m]`` of
    the padded tables ``arc`` (R, W; each row from 0, +inf past a plan's end), ``pts``
    (R, W, 2) and ``slope`` (R, W, 2: each knot's slope to the next, 0 at the last):
    ``np.interp``'s rule element by element, in one pass over every plan instead of one
    call per plan. ``keys``: :func:`_knot_keys` of ``arc``.

    The same floating-point operations as numpy's compiled ``interp``: below the first
    knot, at or past the last, or exactly on a knot it returns that knot's value, else
    ``slope * (x - x_j) + y_j`` with ``slope = (y_{j+1} - y_j) / (x_{j+1} - x_j)``. So
    the same values, bit for bit (``tests/epistemic/test_plans.py`` compares them): a
    knot's own value comes out as ``slope * 0 + y_j`` or ``0 * (x - x_j) + y_j``, that
    is ``y_j`` plus a zero, which is ``y_j`` itself (no table holds a -0.0).
    """
    # Below the first knot (arc 0) reads as on it: x clamped to 0 gives that knot.
    x = np.maximum(x, 0.0)
    # The last knot at or before x (numpy's binary search finds the same one), as a flat
    # index into the tables: one search of every entry's (row, x) among the (row, knot)
    # keys, exact comparisons.
    query = np.empty(x.shape, dtype=complex)
    query.real, query.imag = row[:, None], x
    at = keys.searchsorted(query, side="right") - 1
    cj = arc.reshape(-1).take(at)
    return (slope.reshape(-1, 2).take(at, axis=0) * (x - cj)[..., None]
            + pts.reshape(-1, 2).take(at, axis=0))
