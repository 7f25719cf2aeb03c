"""The pure decision rules of the Ch. 2 heuristic planner (L501-596), no env.

Everything here is a deterministic function of its arguments, so robots that
share a map and knowledge base and call it with the same inputs agree:

* :func:`frontier_cost` — the frontier cost (2.6) whose argmin is (2.7);
* :func:`moore_validate` / :func:`rendezvous_point` — the cluster-size-weighted
  meeting point (2.8), validated on the known map by Moore-neighbourhood rings;
* :func:`route_choice` — the risk-aware route R_phi (2.9): the shortest path
  through unknown cells ``p_m`` (plus ``gamma`` per unknown cell) against the
  shortest path through known-free cells ``p_k``;
* :func:`stay_at_task` — the stay/rendezvous decision R_psi (2.10);
* :func:`known_prefix` — how a route through unknown space is fed to a
  waypoint controller that only plans through known-free cells.

The centroid auction and the explorer/task split (2.12) are
:func:`epizoo.policies.allocation.auction` and ``split_robots``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import ndimage
from scipy.spatial.distance import cdist

from epizoo.core import paths, planning, sight

UNKNOWN, FREE, OCCUPIED = planning.UNKNOWN, planning.FREE, planning.OCCUPIED
path_samples = sight.path_samples  # (S, 2) points every quarter cell along a polyline
cell = planning.cell_rc  # one point's (row, col)
frontier_masks = planning.frontier_masks  # (sobel, near) frontier masks, remembered per map
_SQRT2 = float(np.sqrt(2.0))


def frontier_cost(points: np.ndarray, travel: np.ndarray, centroids: np.ndarray | None,
                  mine: int, delta: float) -> np.ndarray:
    """(2.6): ``F_p = travel_p + delta ||f_p - c_k||`` if ``f_p`` is outside my cluster.

    ``points`` (F, 2) frontier points (metres), ``travel`` (F,) my travel
    distance to each (the ``||f_p - x_k||`` term; the planner passes the
    known-free path length), ``centroids`` (K, 2) the partition's centroids
    and ``mine`` the index of my own ``c_k``. Frontier points are known-free
    cells, never themselves in the unknown cluster ``zeta_k``, so
    ``f_p in zeta_k`` is read as "``c_k`` is ``f_p``'s nearest centroid" (the
    k-means labelling extended to the whole plane). Without a partition
    (``centroids`` None or ``mine < 0``) the cost is the travel alone.
    """
    pts = np.asarray(points, dtype=float).reshape(-1, 2)
    cost = np.asarray(travel, dtype=float).reshape(-1).copy()
    if centroids is None or mine < 0 or len(pts) == 0:
        return cost
    cents = np.asarray(centroids, dtype=float).reshape(-1, 2)
    d = cdist(pts, cents)
    outside = np.argmin(d, axis=1) != mine
    cost[outside] += delta * d[outside, mine]
    return cost


def reachable(trav: np.ndarray, cell: tuple[int, int]) -> np.ndarray:
    """``trav`` cells 4-connected to ``cell``: where a path from it exists, as the distance
    field's finite cells (:func:`epizoo.core.planning.reachable_mask`, whose labelling is
    remembered per mask), without searching distances."""
    return planning.reachable_mask(trav, cell)


def nearest_frontier_costs(trav: np.ndarray, cell: tuple[int, int], fcells: np.ndarray,
                           pts: np.ndarray, cell_size: float, cost, field) -> np.ndarray:
    """``cost(travel)`` ((2.6), :func:`frontier_cost`) with travel the known-free distance
    from ``cell`` over ``trav`` to each of ``fcells`` (their centres ``pts``), exact where
    its first minimum is decided, searching only as far as that needs; ``field()`` is
    the full distance field, asked for only when the nearby search does not settle it.

    A cell beyond the search bound gets cost inf here, and in truth a travel, so a
    cost, above the bound: once the cheapest cost found is within the bound, the first
    minimum is the one the full field gives. The bound starts at twice the cheapest cost
    with open-grid (octile) travel, which walls only raise.
    """
    dr, dc = np.abs(fcells - np.asarray(cell)).T
    octile = (np.maximum(dr, dc) + (_SQRT2 - 1.0) * np.minimum(dr, dc)) * cell_size
    limit = 2.0 * float(cost(octile).min()) + 4.0 * cell_size
    near = paths.distance_field_within(trav, cell, cell_size, limit)
    c = cost(near[fcells[:, 0], fcells[:, 1]])
    if c.min() <= limit:
        return c
    return cost(field()[fcells[:, 0], fcells[:, 1]])


def reachable_mask(known: np.ndarray, cells: np.ndarray) -> np.ndarray:
    """Known-free cells 4-connected to any of ``cells`` ((M, 2) row, col; forced free).

    With the no-corner-cutting rule of :mod:`epizoo.core.planning`, 8-connected
    grid paths exist exactly between 4-connected cells, so this is where the
    team can plan to through known-free space.
    """
    free = np.asarray(known) == FREE
    cells = np.asarray(cells, dtype=np.intp).reshape(-1, 2)
    free[cells[:, 0], cells[:, 1]] = True
    lab, _ = ndimage.label(free)
    ids = np.unique(lab[cells[:, 0], cells[:, 1]])
    return np.isin(lab, ids[ids > 0])


def moore_validate(valid: np.ndarray, cell: tuple[int, int],
                   score: np.ndarray | None = None) -> tuple[int, int] | None:
    """The rendezvous validation of Sec. 2.4.2: ``cell`` if valid, else Moore rings outward.

    Ring ``r`` is the cells at Chebyshev distance ``r`` from ``cell`` (its
    Moore neighbourhood of range r minus range r - 1). The first ring holding
    a valid cell wins; inside it the lowest ``score`` (default: row-major
    order) wins, ties row-major. Returns ``(row, col)`` or None if no cell of
    ``valid`` ((H, W) bool) is valid.
    """
    valid = np.asarray(valid, dtype=bool)
    H, W = valid.shape
    r0, c0 = (int(v) for v in cell)
    if not valid.any():
        return None
    if 0 <= r0 < H and 0 <= c0 < W and valid[r0, c0]:
        return r0, c0
    rows, cols = np.indices(valid.shape)
    ring = np.maximum(np.abs(rows - r0), np.abs(cols - c0))
    r = int(ring[valid].min())
    cand = np.argwhere(valid & (ring == r))  # row-major
    if score is not None:
        s = np.asarray(score, dtype=float)[cand[:, 0], cand[:, 1]]
        cand = cand[np.argsort(s, kind="stable")]
    return int(cand[0, 0]), int(cand[0, 1])


def rendezvous_point(centroids: np.ndarray, sizes: np.ndarray, valid: np.ndarray,
                     cell_size: float) -> np.ndarray | None:
    """(2.8): the cell minimising the |zeta_j|-weighted mean distance to the centroids.

    The objective is evaluated at every cell centre of the grid (a weighted
    geometric median on the grid; first minimum in row-major order), then
    validated with :func:`moore_validate` on ``valid`` (known-free cells the
    team can reach), scoring candidates by the same objective. Zero total
    weight falls back to equal weights. Returns the cell centre (2,) metres or
    None when nothing is valid.
    """
    cents = np.asarray(centroids, dtype=float).reshape(-1, 2)
    if len(cents) == 0:
        return None
    w = np.asarray(sizes, dtype=float).reshape(-1)
    if w.sum() <= 0:
        w = np.ones(len(cents))
    shape = np.asarray(valid).shape
    cells = np.indices(shape).reshape(2, -1).T
    obj = (cdist(planning.center_of(cells, cell_size), cents) @ w) / w.sum()
    best = np.unravel_index(int(np.argmin(obj)), shape)
    cell = moore_validate(valid, best, obj.reshape(shape))
    return None if cell is None else planning.center_of(np.asarray(cell), cell_size)


def _length(path: np.ndarray | None) -> float:
    if path is None:
        return float("inf")
    return float(np.hypot(*np.diff(path, axis=0).T).sum())


@dataclass(frozen=True)
class Route:
    """One (2.9) decision: ``risky`` is phi (True: p_m through unknown cells)."""

    risky: bool
    path: np.ndarray | None  # the chosen polyline (metres), None if the goal is unreachable
    p_m: float  # length of the shortest path when unknown cells are allowed (m)
    n_unk: int  # unknown cells that path crosses
    p_k: float  # length of the shortest path through known-free cells (m)
    cost: float  # R_phi (m), inf if unreachable

    @property
    def length(self) -> float:
        return self.p_m if self.risky else self.p_k


def route_choice(known: np.ndarray, start: np.ndarray, goal: np.ndarray, cell_size: float,
                 gamma: float) -> Route:
    """(2.9): ``R_phi = min_phi phi (p_m + gamma n_unk) + (1 - phi) p_k``.

    ``p_m`` is planned on cells not known to be occupied, ``p_k`` on known-free
    cells only (the start cell counts as traversable: the robot stands on
    it). ``gamma n_unk`` is charged in metres (``gamma * n_unk * cell_size``)
    so both sides are lengths. Ties choose the known route. A goal on a cell
    that is not traversable moves to the nearest traversable one first.
    """
    known = np.asarray(known)
    shape = known.shape
    start = np.asarray(start, dtype=float).reshape(2)
    goal = np.asarray(goal, dtype=float).reshape(2)
    sc, gc = cell(start, cell_size, shape), cell(goal, cell_size, shape)
    if known_segment(known, start, goal, cell_size):
        # Both searches would return the segment: it is free of the known-free cells,
        # so of the larger set of cells not known occupied, and its ends lie on them.
        pm_path, pk_path = np.stack([start, goal]), np.stack([start, goal])
    else:
        limit = _search_limit(sc, gc, cell_size)
        routes = []
        for trav in (known != OCCUPIED, known == FREE):
            trav[sc] = True
            g = goal
            if not trav[gc]:
                g = planning.center_of(np.asarray(planning.nearest_traversable_cell(trav, gc)),
                                       cell_size)
            routes.append(paths.shortest_path_within(trav, start, g, cell_size, limit))
        pm_path, pk_path = routes
    p_m, p_k = _length(pm_path), _length(pk_path)
    n_unk = 0
    if pm_path is not None:
        cells = planning.cell_of(path_samples(pm_path, cell_size), cell_size, shape)
        crossed = np.zeros(shape, dtype=bool)  # each cell counted once
        crossed[cells[:, 0], cells[:, 1]] = True
        n_unk = int(np.count_nonzero(crossed & (known == UNKNOWN)))
    cost_m = p_m + gamma * n_unk * cell_size
    risky = bool(cost_m < p_k)
    return Route(risky, pm_path if risky else pk_path, p_m, n_unk, p_k,
                 float(min(cost_m, p_k)))


class Trip:
    """The route from ``start`` to ``goal`` on ``known`` (a snapshot: views are
    read-only), and cheaper facts about it, each worked out from those inputs when first
    read: a planner that keeps a route for a while asks for it before knowing whether a
    decision will read it, and most decisions settle on the cheaper facts."""

    def __init__(self, time: float, known: np.ndarray, start: np.ndarray, goal: np.ndarray,
                 cell_size: float, gamma: float, memo: dict | None = None) -> None:
        self.time = time
        self._args = (known, start, goal, cell_size)
        self._gamma, self._memo = gamma, memo
        self._route: Route | None = None
        self._known: bool | None = None
        self._bound: float | None = None
        self._tight = False

    @property
    def worked_out(self) -> bool:
        return self._route is not None

    @property
    def route(self) -> Route:
        """:func:`route_choice`."""
        if self._route is None:
            self._route = route_choice(*self._args, self._gamma)
        return self._route

    @property
    def known(self) -> bool:
        """:func:`known_segment`: if so, the route is that segment, not risky."""
        if self._known is None:
            self._known = known_segment(*self._args)
        return self._known

    def length_bound(self, tight: bool = False) -> float:
        """:func:`route_length_bound` (with the planner's ``memo``); ``tight``: searched
        to the goal, not chained from the last bound."""
        if self._bound is None or (tight and not self._tight):
            self._bound = route_length_bound(*self._args, self._memo, tight)
            self._tight = tight
        return self._bound


def known_segment(known: np.ndarray, start: np.ndarray, goal: np.ndarray,
                  cell_size: float) -> bool:
    """Whether the segment start-goal crosses only known-free cells (and the start's):
    then :func:`route_choice` takes that segment, known and not risky."""
    known = np.asarray(known)
    known_free = known == FREE
    known_free[cell(start, cell_size, known.shape)] = True
    return sight.line_is_free(known_free, np.asarray(start, dtype=float).reshape(2),
                                 np.asarray(goal, dtype=float).reshape(2), cell_size)


def route_length_bound(known: np.ndarray, start: np.ndarray, goal: np.ndarray,
                       cell_size: float, memo: dict | None = None,
                       tight: bool = False) -> float:
    """An upper bound of ``route_choice(known, start, goal, ...).length`` (any ``gamma``),
    ``inf`` when none comes cheaply.

    Whenever ``p_k`` is finite the chosen route is no longer than it (the risky one is
    taken only when ``p_m <= p_m + gamma n_unk < p_k``), and ``p_k``, a shortcut of the
    grid path through the cell centres, is at most the known-free grid distance ``D``
    between the end cells plus the two ends' offsets from their centres, ``sqrt(2)/2``
    cell each. ``D`` comes from one search (the one ``p_k`` would reuse) or, with a
    ``memo`` of the last call toward the same goal, from that call's bound plus a short
    search back to its start cell (unless ``tight``): while no known-free cell is lost,
    the old path is still there. Every margin covers rounding, which is relative and far
    smaller.
    """
    known = np.asarray(known)
    start = np.asarray(start, dtype=float).reshape(2)
    goal = np.asarray(goal, dtype=float).reshape(2)
    sc, gc = cell(start, cell_size, known.shape), cell(goal, cell_size, known.shape)
    h, w = known.shape
    if not all(0 <= v / cell_size < n for v, n in ((start[0], w), (start[1], h),
                                                   (goal[0], w), (goal[1], h))):
        return np.inf  # an end off the grid: no p_k
    if known_segment(known, start, goal, cell_size):
        return float(np.hypot(*(goal - start))) * (1.0 + 1e-9)  # the segment itself
    free = known == FREE
    trav = free.copy()
    trav[sc] = True
    if not trav[gc]:
        return np.inf
    upper = np.inf  # of D, metres
    last = memo.get("last") if memo is not None else None
    if (not tight and last is not None and last[0] == gc and trav[last[1]]
            and not (last[2] & ~free).any()):
        hop = paths.distance_field_within(trav, sc, cell_size, 3.0 * cell_size)[last[1]]
        upper = (last[3] + hop) * (1.0 + 1e-9)
    if not np.isfinite(upper):
        d = paths.distance_field_within(trav, sc, cell_size,
                                           _search_limit(sc, gc, cell_size))[gc]
        upper = float(d) * (1.0 + 1e-9)
    if memo is not None:
        memo["last"] = (gc, sc, free, upper) if np.isfinite(upper) else None
    return float(upper + _SQRT2 * cell_size) * (1.0 + 1e-9)


def _search_limit(sc: tuple[int, int], gc: tuple[int, int], cell_size: float) -> float:
    """How far a route's searches look first (twice the open-grid distance, plus a margin
    for a detour); the whole map only if the goal lies farther: most routes are short."""
    dr, dc = abs(sc[0] - gc[0]), abs(sc[1] - gc[1])
    return (2.0 * (max(dr, dc) + (_SQRT2 - 1.0) * min(dr, dc)) + 8.0) * cell_size


def known_prefix(path: np.ndarray, reachable: np.ndarray, cell_size: float) -> np.ndarray:
    """The farthest point of ``path`` before it first leaves ``reachable`` cells.

    The env's waypoint controller (prior ``"unknown"``) plans only through
    known-free cells, so a risky route is followed by feeding this point: it
    lies on the route, ahead of the robot, inside what the robot can already
    plan to; as the robot advances its lidar uncovers the next stretch.
    """
    pts = path_samples(np.asarray(path, dtype=float), cell_size)
    cells = planning.cell_of(pts, cell_size, reachable.shape)
    ok = np.asarray(reachable)[cells[:, 0], cells[:, 1]]
    bad = np.flatnonzero(~ok)
    if len(bad) == 0:
        return pts[-1]
    return pts[max(int(bad[0]) - 1, 0)]


def stay_at_task(go_cost: float, p_e: float, mu_nu: float, mu_L: float) -> bool:
    """(2.10): ``R_psi = min_psi psi (p_m + gamma n_unk) + (1 - psi)(p_e + mu_nu - mu_L)``.

    ``go_cost`` is the (2.9) cost of the route to the rendezvous point and
    ``p_e`` the path already travelled exploring since the last rendezvous,
    both as travel *times* (s) so they add to the task lengths ``mu_nu`` (the
    robot's estimate of the actual task length) and ``mu_L`` (the expected
    one), robot-seconds. Returns True for psi = 0 (stay and finish the task),
    False for psi = 1 (rendezvous); ties rendezvous.
    """
    return bool(p_e + mu_nu - mu_L < go_cost)
