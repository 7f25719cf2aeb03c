"""Distance fields and shortest paths on a grid (line-of-sight tests: :mod:`epizoo.core.sight`).

Conventions are those of :mod:`epizoo.core.planning` (``[row, col]`` grids, ``(x, y)``
metres, traversable masks; outside the grid is not traversable).

Motion model: 8-connected grid moves (orthogonal step ``cell_size``, diagonal
step ``sqrt(2) * cell_size``). A diagonal move is allowed only when both
orthogonal side cells are traversable too, so a path never cuts the corner
of an obstacle cell or slips between two obstacles that touch only at a
corner. ``distance_field``, ``shortest_path`` and ``line_is_free`` all use
this same rule, so a path exists exactly where the distance field is finite
and every path segment passes ``line_is_free``.
"""

from __future__ import annotations

import numpy as np
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import dijkstra

from epizoo.core.planning import (
    _as_traversable,
    _check_cell_size,
    _check_in_grid,
    _Recent,
    center_of,
)
from epizoo.core.sight import _line_free, _smooth

__all__ = [
    "distance_field",
    "distance_field_within",
    "shortest_path",
    "shortest_path_within",
]


_SQRT2 = float(np.sqrt(2.0))


# shortest_path searches as far as slack * the octile distance + extra cells, for each
# (slack, extra) in turn, before it searches everywhere. Most detours are short (the median
# path is 1.06 octile distances on the benchmark's 50 m maps), and a search settles fewer
# cells the nearer it stops.
_PATH_SLACKS = ((1.2, 3.0), (1.5, 4.0))


_GRAPHS = _Recent(16)  # grid graphs, ~1 MB each at 150 x 150 (dijkstra does not modify them)


_FIELDS = _Recent(32)  # distance fields (handed out as copies)


def distance_field(
    traversable: np.ndarray, goal_cell: tuple[int, int], cell_size: float
) -> np.ndarray:
    """Shortest travel distance from every cell to ``goal_cell``.

    8-connected moves; diagonals only when both side cells are traversable
    (see module docstring). On an open grid this is the octile distance
    ``(max(dr, dc) + (sqrt(2) - 1) * min(dr, dc)) * cell_size``.
    This is the ``||f_p - x_k||`` travel term of the frontier cost (2.6).

    Returns float ``(H, W)`` metres, ``np.inf`` where unreachable or not
    traversable (everywhere if the goal cell is not traversable). Raises
    ValueError if ``goal_cell`` ``(row, col)`` is outside the grid.
    """
    trav = _as_traversable(traversable)
    _check_cell_size(cell_size)
    goal = _check_in_grid(goal_cell, trav.shape, "goal_cell")
    if not trav[goal]:
        return np.full(trav.shape, np.inf)
    return _FIELDS.get((trav.shape, trav.tobytes(), goal, float(cell_size)),
                       lambda: _distance_field(trav, goal, cell_size)).copy()


def _distance_field(trav: np.ndarray, goal: tuple[int, int], cell_size: float) -> np.ndarray:
    src = np.ravel_multi_index(goal, trav.shape)
    dist = dijkstra(_grid_graph(trav), directed=False, indices=src)
    return dist.reshape(trav.shape) * cell_size


def shortest_path(
    traversable: np.ndarray,
    start_xy: np.ndarray,
    goal_xy: np.ndarray,
    cell_size: float,
) -> np.ndarray | None:
    """Shortest grid path from ``start_xy`` to ``goal_xy``, then smoothed.

    The raw polyline is ``start_xy``, the centres of the intermediate cells
    of the shortest cell path, then ``goal_xy``; :func:`smooth_path` then
    drops points that line-of-sight makes unnecessary.

    Returns ``(P, 2)`` metres, ``P >= 2``, first row exactly ``start_xy`` and
    last row exactly ``goal_xy``; ``None`` when either endpoint is off the
    grid or on a non-traversable cell, or the goal is unreachable. Every
    segment passes :func:`line_is_free`, except that an endpoint lying
    within ``1e-9`` cells of an obstacle's border fails its touch tolerance.
    """
    # The search stops at 1.2, then 1.5 times the octile distance (a lower bound of the
    # grid path), plus a few cells: what lies farther cannot be on the path, and a bounded
    # search that reaches the goal gives the full one's path (see _search); a longer
    # detour searches everything.
    a = np.asarray(start_xy, dtype=float).reshape(2)
    b = np.asarray(goal_xy, dtype=float).reshape(2)
    dx, dy = (abs(float(v)) for v in (b - a))
    octile = max(dx, dy) + (_SQRT2 - 1.0) * min(dx, dy)
    limits = tuple(slack * octile + cells * cell_size for slack, cells in _PATH_SLACKS)
    return _path_within(traversable, a, b, cell_size, limits)


def _grid_graph(trav: np.ndarray) -> csr_matrix:
    """:func:`_build_grid_graph`, remembered for the last few distinct masks."""
    return _GRAPHS.get((trav.shape, trav.tobytes()), lambda: _build_grid_graph(trav))


def _build_grid_graph(trav: np.ndarray) -> csr_matrix:
    """Undirected 8-connected graph over cells, edge weights in cells.

    Diagonals exist only inside fully traversable 2x2 blocks: that is the
    no-corner-cutting rule, and it is why this is not
    ``skimage.graph.MCP_Geometric``, whose per-cell costs cannot forbid a
    diagonal step between two obstacles that share a corner.

    Each edge is stored once, from its lower-numbered cell u, whose neighbours
    u+1 (right), u+W-1 (down-left), u+W (down), u+W+1 (down-right) are already in
    ascending order: the CSR arrays are written directly in canonical form, with
    no COO sort (the matrix a COO build of the same edges gives; ``test_planning`` checks it).
    """
    w = trav.shape[1]
    has = _edges_up(trav, 4)  # cell * 4 + neighbour kind, ascending: CSR order
    return _csr(has, np.array([1, w - 1, w, w + 1]), np.array([1.0, _SQRT2, 1.0, _SQRT2]))


def _edges_up(trav: np.ndarray, kinds: int) -> np.ndarray:
    """(H, W, kinds) bool, kinds 0-3 filled: the edge from each cell to its right,
    down-left, down and down-right neighbour (diagonals only in free 2x2 blocks)."""
    h, w = trav.shape
    block = trav[:-1, :-1] & trav[:-1, 1:] & trav[1:, :-1] & trav[1:, 1:]
    has = np.zeros((h, w, kinds), dtype=bool)
    has[:, :-1, 0] = trav[:, :-1] & trav[:, 1:]
    has[:-1, 1:, 1] = block
    has[:-1, :, 2] = trav[:-1, :] & trav[1:, :]
    has[:-1, :-1, 3] = block
    return has


def _csr(has: np.ndarray, step: np.ndarray, weight: np.ndarray) -> csr_matrix:
    """The CSR graph whose row u holds, in kind order, an edge of kind k to u + step[k]
    (weight[k]) wherever ``has[u // W, u % W, k]``."""
    h, w, kinds = has.shape
    e = np.flatnonzero(has)  # cell * kinds + kind: rows in order, kinds in row order
    cell, kind = e // kinds, e % kinds
    cols = (cell + step[kind]).astype(np.int32)
    indptr = np.zeros(h * w + 1, dtype=np.int32)
    np.cumsum(np.bincount(cell, minlength=h * w), out=indptr[1:])
    return csr_matrix((weight[kind], cols, indptr), shape=(h * w, h * w))


def _trace(pred: np.ndarray, start: int, goal: int) -> np.ndarray | None:
    """Flat cell indices start..goal from a dijkstra predecessor array."""
    if start != goal and pred[goal] < 0:
        return None
    cells = [goal]
    while cells[-1] != start:
        cells.append(int(pred[cells[-1]]))
    return np.asarray(cells[::-1])


def _cell_or_none(xy: np.ndarray, cell_size: float, trav: np.ndarray) -> tuple[int, int] | None:
    """Unclipped cell of ``xy`` if it lies in the grid on a traversable cell."""
    col, row = (int(v) for v in np.floor(xy / cell_size))
    h, w = trav.shape
    if not (0 <= row < h and 0 <= col < w) or not trav[row, col]:
        return None
    return row, col


# -- searches shared by the questions of one step, and bounded ones (issue 13) ----------
# A planner may ask one map for a distance field, then for a path from the same cell, and
# often only about nearby cells. `_search` answers all of them from one remembered
# search that stops at a distance bound, exactly (see there).


def _scipy_heap_settles_by_value() -> bool:
    """Whether scipy's dijkstra settles nodes in (distance, -index) order (scipy >= 1.16,
    a binary heap of such pairs), so ties never depend on what else is in the heap."""
    import scipy

    return tuple(int(v) for v in scipy.__version__.split(".")[:2]) >= (1, 16)


# On older scipy (a Fibonacci heap: ties follow the heap's shape) a bounded search keeps
# exact distances but maybe not the full search's predecessors; paths then search fully.
_BOUNDED_PATHS = _scipy_heap_settles_by_value()


_SEARCH_GRAPHS = _Recent(16)  # directed grid graphs, by mask


_SEARCHES = _Recent(64)  # [bound, distances, predecessors] by mask and source (never modified)


def distance_field_within(traversable: np.ndarray, goal_cell: tuple[int, int],
                          cell_size: float, limit: float) -> np.ndarray:
    """:func:`distance_field` searched only as far as ``limit`` metres from ``goal_cell``.

    Every cell within ``limit`` of the goal gets exactly :func:`distance_field`'s value;
    a cell farther away gets that value too or ``np.inf``. Enough for a question about
    the nearest of some cells: when the best answer found is within ``limit``, no cell
    left at ``np.inf`` could have beaten it.
    """
    trav = _as_traversable(traversable)
    _check_cell_size(cell_size)
    goal = _check_in_grid(goal_cell, trav.shape, "goal_cell")
    if not trav[goal]:
        return np.full(trav.shape, np.inf)
    bound = _cells_bound(limit, cell_size)
    # Every step is at least one cell long and moves at most one row and one column, so
    # paths within the bound stay within ``reach`` rows and columns of the goal: a small
    # bound needs only that window of the map (and of its graph), with the same distances.
    reach = int(min(bound, max(trav.shape))) + 1
    r0, r1 = max(goal[0] - reach, 0), min(goal[0] + reach + 1, trav.shape[0])
    c0, c1 = max(goal[1] - reach, 0), min(goal[1] + reach + 1, trav.shape[1])
    window = np.ascontiguousarray(trav[r0:r1, c0:c1])
    src = int(np.ravel_multi_index((goal[0] - r0, goal[1] - c0), window.shape))
    dist, _ = _search(window, src, bound)
    out = np.full(trav.shape, np.inf)
    out[r0:r1, c0:c1] = dist.reshape(window.shape) * cell_size
    return out


def shortest_path_within(traversable: np.ndarray, start_xy: np.ndarray, goal_xy: np.ndarray,
                         cell_size: float, limit: float) -> np.ndarray | None:
    """:func:`shortest_path`, the same path, searching only ``limit`` metres around the
    start when the goal lies within them (the whole grid otherwise).

    The search of :func:`_search` answers a path from a remembered distance field of
    the same cell and mask without searching again.
    """
    return _path_within(traversable, start_xy, goal_xy, cell_size, (limit,))


def _path_within(traversable: np.ndarray, start_xy: np.ndarray, goal_xy: np.ndarray,
                 cell_size: float, limits: tuple[float, ...]) -> np.ndarray | None:
    """:func:`shortest_path_within` searching as far as each of ``limits`` (ascending) in
    turn until the goal is reached, then everywhere: the same path whichever search
    reaches it first (see :func:`_search`)."""
    trav = _as_traversable(traversable)
    _check_cell_size(cell_size)
    start_xy = np.asarray(start_xy, dtype=float).reshape(2)
    goal_xy = np.asarray(goal_xy, dtype=float).reshape(2)
    start, goal = (_cell_or_none(start_xy, cell_size, trav),
                   _cell_or_none(goal_xy, cell_size, trav))
    if start is None or goal is None:
        return None
    if _line_free(trav, start_xy / cell_size, goal_xy / cell_size):
        return np.stack([start_xy, goal_xy])
    src, dst = (int(np.ravel_multi_index(c, trav.shape)) for c in (start, goal))
    bounds = [_cells_bound(limit, cell_size) for limit in limits] if _BOUNDED_PATHS else []
    for bound in [*bounds, np.inf]:
        dist, pred = _search(trav, src, bound)
        if np.isfinite(dist[dst]):
            break
    cells = _trace(pred, src, dst)
    if cells is None:
        return None
    rc = np.stack(np.unravel_index(cells, trav.shape), axis=-1)
    inner = center_of(rc[1:-1], cell_size).reshape(-1, 2)
    raw = np.vstack([start_xy, inner, goal_xy])
    # The straight line from start to goal was found blocked above: not tested again.
    return _smooth(raw, trav, cell_size, ends_blocked=True)


def _cells_bound(limit: float, cell_size: float) -> float:
    """A search bound in cells covering every cell within ``limit`` metres: a distance of
    ``d`` cells is ``d * cell_size`` metres rounded, so the bound is widened by far more
    than that rounding."""
    return float(limit) / cell_size * (1.0 + 1e-9)


def _search(trav: np.ndarray, source: int, bound: float) -> tuple[np.ndarray, np.ndarray]:
    """Distances (cells) and predecessors of dijkstra from flat cell ``source``, run only
    as far as ``bound`` cells (``np.inf``: everywhere), remembered per mask and source so
    a wider search answers a narrower question.

    Exact within the bound: a node's distance is the same min of ``d(u) + w`` over its
    neighbours whatever the search order, and the bounded search settles the nodes within
    the bound as the full one does; with ``_BOUNDED_PATHS`` in the same order, so with the
    same predecessors (the first settled neighbour that reaches the minimum). Every finite
    distance it returns is exact (nothing beyond the bound is ever written).
    """
    entry = _SEARCHES.get((trav.shape, trav.tobytes(), source), lambda: [-1.0, None, None])
    if entry[0] < bound:
        graph = _SEARCH_GRAPHS.get((trav.shape, trav.tobytes()),
                                   lambda: _build_search_graph(trav))
        entry[1], entry[2] = dijkstra(graph, directed=True, indices=source,
                                      return_predecessors=True, limit=bound)
        entry[0] = bound
    return entry[1], entry[2]


def _build_search_graph(trav: np.ndarray) -> csr_matrix:
    """:func:`_build_grid_graph` with every edge stored both ways, for ``directed=True``.

    scipy's undirected dijkstra scans a node's row of the graph, then its row of the
    transpose, which it rebuilds on every call (a third of a search on these grids). Row
    u here lists the same neighbours in that order with the same weights: the higher ones
    (right, down-left, down, down-right), then the lower ones ascending (up-left, up,
    up-right, left); so a directed search performs the same operations.
    """
    w = trav.shape[1]
    has = _edges_up(trav, 8)
    has[1:, 1:, 4] = has[:-1, :-1, 3]  # each lower neighbour's edge to this cell
    has[1:, :, 5] = has[:-1, :, 2]
    has[1:, :-1, 6] = has[:-1, 1:, 1]
    has[:, 1:, 7] = has[:, :-1, 0]
    return _csr(has, np.array([1, w - 1, w, w + 1, -w - 1, -w, -w + 1, -1]),
                np.array([1.0, _SQRT2, 1.0, _SQRT2, _SQRT2, 1.0, _SQRT2, 1.0]))
