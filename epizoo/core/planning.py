"""Grid planning primitives: frontiers, partitions, distance fields and paths.

Conventions (shared by the whole package):

* grids are numpy arrays indexed ``[row, col]``;
* a position is ``(x, y)`` in metres with ``col = floor(x / cell_size)`` and
  ``row = floor(y / cell_size)``;
* a *known map* is int8 ``(H, W)`` with -1 = unknown, 0 = free, 1 = occupied;
* a *traversable* mask is bool ``(H, W)``; anything outside the grid is
  treated as not traversable.

Motion model: 8-connected grid moves (orthogonal step ``cell_size``, diagonal
step ``sqrt(2) * cell_size``). A diagonal move is allowed only when both
orthogonal side cells are traversable too, so a path never cuts the corner
of an obstacle cell or slips between two obstacles that touch only at a
corner. ``distance_field``, ``shortest_path`` and ``line_is_free`` all use
this same rule, so a path exists exactly where the distance field is finite
and every path segment passes ``line_is_free``.
"""

from __future__ import annotations

import math
import warnings

import numpy as np
from scipy import ndimage
from scipy.cluster.vq import kmeans2
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import dijkstra
from scipy.spatial.distance import cdist

from epizoo.core.fastnp import clip, unit_steps

__all__ = [
    "cell_of",
    "center_of",
    "distance_field",
    "frontier_mask",
    "frontier_points",
    "reachable_mask",
    "kmeans_partition",
    "line_is_free",
    "path_samples",
    "nearest_traversable_cell",
    "shortest_path",
    "smooth_path",
    "weighted_voronoi",
]

UNKNOWN, FREE, OCCUPIED = -1, 0, 1
# Sobel responses on the {0, 0.5, 1} image are multiples of 0.5, so this
# threshold only removes floating-point noise.
_SOBEL_EPS = 1e-6
# Obstacle cells are grown by this many cells in `line_is_free`, so a
# segment that only grazes an obstacle (touches an edge or corner) is
# reported blocked even if rounding puts it a hair outside.
_TOUCH_EPS = 1e-9
_SCALAR_COLUMNS = 24  # segments spanning at most this many columns: _line_free_scalar
_SQRT2 = float(np.sqrt(2.0))
_PATH_SLACK = 1.5  # shortest_path searches this many octile distances (+4 cells) first


class _Recent:
    """The last ``size`` values computed, by key, least recently used dropped first.

    Keys hold a mask's or known map's bytes, so a changed map is a new entry, never a stale
    one. Planners search the same map several times per step (the rollout, every robot
    whose map did not change), and building a graph or a distance field costs far more
    than hashing the mask.
    """

    def __init__(self, size: int) -> None:
        self.size, self._values = size, {}

    def get(self, key, make):
        value = self._values.pop(key, None)
        if value is None:
            value = make()
            if len(self._values) >= self.size:
                del self._values[next(iter(self._values))]
        self._values[key] = value
        return value


_GRAPHS = _Recent(16)  # grid graphs, ~1 MB each at 150 x 150 (dijkstra does not modify them)
_FIELDS = _Recent(32)  # distance fields (handed out as copies)
_FRONTIERS = _Recent(32)  # frontier masks, by known map (handed out as copies)


def cell_of(xy: np.ndarray, cell_size: float, shape: tuple[int, int]) -> np.ndarray:
    """``(..., 2)`` positions ``(x, y)`` in metres -> ``(..., 2)`` int ``(row, col)``.

    Clipped into a grid of ``shape`` ``(H, W)`` so callers can index with the
    result even for positions slightly outside.
    """
    _check_cell_size(cell_size)
    xy = np.asarray(xy, dtype=float)
    if xy.shape == (2,):  # one point (most calls): Python floats, the same floor and clip
        x, y = xy.tolist()
        if math.isfinite(x) and math.isfinite(y):
            row = min(max(math.floor(y / cell_size), 0), shape[0] - 1)
            col = min(max(math.floor(x / cell_size), 0), shape[1] - 1)
            return np.array([row, col], dtype=np.intp)
    out = np.empty(xy.shape, dtype=np.intp)
    out[..., 1] = clip(np.floor(xy[..., 0] / cell_size).astype(np.intp), 0, shape[1] - 1)
    out[..., 0] = clip(np.floor(xy[..., 1] / cell_size).astype(np.intp), 0, shape[0] - 1)
    return out


def center_of(cells: np.ndarray, cell_size: float) -> np.ndarray:
    """``(..., 2)`` int ``(row, col)`` -> ``(..., 2)`` cell-centre ``(x, y)`` metres.

    Inverse of :func:`cell_of`: ``x = (col + 0.5) * cs``, ``y = (row + 0.5) * cs``.
    """
    _check_cell_size(cell_size)
    cells = np.asarray(cells)
    out = np.empty(cells.shape, dtype=float)
    out[..., 0] = (cells[..., 1] + 0.5) * cell_size
    out[..., 1] = (cells[..., 0] + 0.5) * cell_size
    return out


def frontier_mask(known: np.ndarray) -> np.ndarray:
    """Frontier cells of a known map by Sobel edge detection.

    Follows Sec. 2.4.1: each cell is given its measurement level
    h in {0, 0.5, 1} (free, unknown, occupied), the Sobel gradient magnitude
    of that image is thresholded, and edge cells on obstacles are removed.
    We keep only known-free cells that have an unknown 8-neighbour, so the
    result is exactly the free side of the free/unknown boundary (obstacle
    edges and the unknown side are never frontiers). Out-of-grid counts as
    not unknown.

    Note: Sobel can cancel to zero in symmetric layouts (e.g. a one-cell-wide
    free strip with unknown on both sides); such cells are not frontiers,
    as in the seed method.

    Takes an int8 ``(H, W)`` known map, returns a bool ``(H, W)`` mask.
    """
    known = np.asarray(known)
    if known.ndim != 2:
        raise ValueError(f"known map must be 2-D (H, W), got shape {known.shape}")
    key = (known.shape, known.dtype.str, known.tobytes())
    return _FRONTIERS.get(key, lambda: _frontier_mask(known)).copy()


def _frontier_mask(known: np.ndarray) -> np.ndarray:
    level = np.where(known == UNKNOWN, 0.5, np.where(known == OCCUPIED, 1.0, 0.0))
    gx = ndimage.sobel(level, axis=1)
    gy = ndimage.sobel(level, axis=0)
    edge = np.hypot(gx, gy) > _SOBEL_EPS
    # border_value=0: cells outside the grid are not unknown.
    near_unknown = ndimage.binary_dilation(
        known == UNKNOWN, structure=np.ones((3, 3), bool), border_value=0
    )
    return edge & near_unknown & (known == FREE)


def frontier_points(known: np.ndarray, cell_size: float,
                    reachable: np.ndarray | None = None) -> np.ndarray:
    """``(F, 2)`` metres: centres of frontier cells, row-major (``(0, 2)`` if none).

    ``reachable`` (bool ``(H, W)``, see :func:`reachable_mask`) keeps only the
    frontier cells a robot can drive to: the lidar reveals free pockets behind
    walls, and a goal there has no path.
    """
    mask = frontier_mask(known)
    if reachable is not None:
        mask &= reachable
    cells = np.argwhere(mask)  # argwhere is row-major
    return center_of(cells, cell_size).reshape(-1, 2)


def reachable_mask(traversable: np.ndarray, start_cell: tuple[int, int]) -> np.ndarray:
    """Cells connected to ``start_cell`` over ``traversable`` cells (the start counts as one).

    4-connected labelling gives exactly the components of the path graph: a
    diagonal step exists only inside a fully traversable 2x2 block, where two
    straight steps make the same move (module docstring).
    """
    trav = _as_traversable(traversable).copy()
    start = _check_in_grid(start_cell, trav.shape, "start_cell")
    trav[start] = True  # the robot stands here whatever its map says
    labels, _ = ndimage.label(trav)
    return labels == labels[start]


def weighted_voronoi(points: np.ndarray, sites: np.ndarray, weights: np.ndarray) -> np.ndarray:
    """Capability-weighted Voronoi labels, dissertation eq. (4.2).

    ``V_j = {f : psi_j ||f - c_j|| <= psi_k ||f - c_k||  for all k != j}``:
    point ``p`` gets the label ``j`` minimising ``weights[j] * ||p - sites[j]||``.
    A heavier weight therefore shrinks a site's cell. Ties go to the lowest
    index (``argmin`` returns the first minimum).

    ``points`` ``(M, 2)`` and ``sites`` ``(K, 2)`` in metres, ``weights``
    ``(K,)`` finite and non-negative; returns ``(M,)`` int labels in ``[0, K)``.
    """
    points = np.asarray(points, dtype=float).reshape(-1, 2)
    sites = np.asarray(sites, dtype=float).reshape(-1, 2)
    weights = np.asarray(weights, dtype=float).reshape(-1)
    if len(sites) == 0:
        raise ValueError("weighted_voronoi needs at least one site")
    if weights.shape != (len(sites),):
        raise ValueError(f"weights has shape {weights.shape}, expected ({len(sites)},)")
    if not np.all(np.isfinite(weights)) or np.any(weights < 0):
        raise ValueError("weights must be finite and non-negative")
    if len(points) == 0:
        return np.zeros(0, dtype=np.intp)
    cost = cdist(points, sites) * weights[None, :]
    return np.argmin(cost, axis=1).astype(np.intp)


def kmeans_partition(points: np.ndarray, k: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """Partition points into ``k`` clusters with k-means++ (Sec. 2.4.1).

    Uses ``scipy.cluster.vq.kmeans2(minit="++", rng=default_rng(seed))`` so
    the result is a pure function of ``(points, k, seed)``.

    When there are at most ``k`` distinct points, k-means is degenerate
    (k-means++ would divide by zero), so each distinct point becomes its own
    cluster, in order of first appearance, and the remaining centroids repeat
    those points cyclically; such clusters are empty. This keeps callers
    with more robots than frontier points working instead of raising.

    ``points`` is ``(M, D)`` metres with ``M >= 1``; returns ``labels`` ``(M,)``
    int in ``[0, k)`` and ``centroids`` ``(k, D)`` metres.
    """
    points = np.asarray(points, dtype=float)
    if points.ndim != 2 or len(points) == 0:
        raise ValueError(
            f"kmeans_partition needs a non-empty (M, D) array, got shape {points.shape}"
        )
    if k < 1:
        raise ValueError(f"k must be >= 1, got {k}")
    if len(np.unique(points, axis=0)) <= k:
        return _distinct_clusters(points, k)
    with warnings.catch_warnings():
        # An empty cluster keeps its previous centroid; that is acceptable
        # here and would otherwise warn on every environment step.
        warnings.filterwarnings("ignore", message="One of the clusters is empty")
        centroids, labels = kmeans2(points, k, minit="++", rng=np.random.default_rng(seed))
    return labels.astype(np.intp), centroids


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
    # The search stops at a few times the octile distance (a lower bound of the grid
    # path): what lies farther cannot be on the path, and the bounded search gives the
    # full one's path (see shortest_path_within); a longer detour searches everything.
    a = np.asarray(start_xy, dtype=float).reshape(2)
    b = np.asarray(goal_xy, dtype=float).reshape(2)
    dx, dy = (abs(float(v)) for v in (b - a))
    octile = max(dx, dy) + (_SQRT2 - 1.0) * min(dx, dy)
    return shortest_path_within(traversable, a, b, cell_size,
                                _PATH_SLACK * octile + 4.0 * cell_size)


def path_samples(path: np.ndarray, cell_size: float) -> np.ndarray:
    """(S, 2) points along a polyline every quarter cell, in order, ends included."""
    pts = [path[:1]]
    for a, b in zip(path[:-1], path[1:], strict=False):
        n = max(1, int(np.ceil(np.hypot(*(b - a)) / (0.25 * cell_size))))
        pts.append(a + (b - a) * unit_steps(n + 1)[1:, None])
    return np.vstack(pts)


def line_is_free(
    traversable: np.ndarray, a_xy: np.ndarray, b_xy: np.ndarray, cell_size: float
) -> bool:
    """Whether the segment ``a_xy``-``b_xy`` (``(2,)`` metres) avoids obstacles.

    Exact, conservative supercover: the segment is clipped against every
    column slab it spans, giving every cell whose *closed* square (grown by
    ``1e-9`` cells) it meets; all of them must be inside the grid and
    traversable. So grazing an obstacle's edge or corner also counts as
    blocked; sampling was not used because it can miss thin corner clips.
    Every point of a free segment therefore maps (by :func:`cell_of`) to a
    traversable cell, whichever way ties on cell borders are rounded.
    """
    _check_cell_size(cell_size)
    a = np.asarray(a_xy, dtype=float).reshape(2) / cell_size
    b = np.asarray(b_xy, dtype=float).reshape(2) / cell_size
    return _line_free(_as_traversable(traversable), a, b)


def smooth_path(traversable: np.ndarray, path_xy: np.ndarray, cell_size: float) -> np.ndarray:
    """Greedy line-of-sight shortcutting of a polyline.

    From the current point, jump to the farthest later point joined to it by
    a free straight line (:func:`line_is_free`); if none is, keep the next
    point so the input segment is preserved. First and last points are kept.
    Returns ``(Q, 2)`` metres, ``Q <= P``, a subsequence of ``path_xy`` ``(P, 2)``.
    """
    trav = _as_traversable(traversable)
    _check_cell_size(cell_size)
    path = np.asarray(path_xy, dtype=float).reshape(-1, 2)
    return _smooth(path, trav, cell_size)


def _smooth(path: np.ndarray, trav: np.ndarray, cell_size: float) -> np.ndarray:
    """:func:`smooth_path` on a validated ``(P, 2)`` path and traversable mask."""
    if len(path) <= 2:
        return path.copy()
    # Test in cell units: this loop is O(P^2) line tests in the worst case (mazes), so
    # per-call overhead matters.
    cells = path / cell_size
    blocked = None  # the prefix table, built only if a batch of tests is needed
    keep = [0]
    last = len(path) - 1
    while (i := keep[-1]) < last:
        # The farthest later point joined by a free line (else the next point). The
        # farthest alone first: in open maps it usually is free. Then all the others at
        # once, which gives the same answer as trying them one by one, farthest first.
        if i + 1 < last and _line_free(trav, cells[i], cells[last]):
            keep.append(last)
            continue
        if blocked is None:
            blocked = _blocked_prefix(trav)
        free = np.flatnonzero(_segments_free(blocked, cells[i], cells[i + 2:last]))
        keep.append(i + 2 + int(free[-1]) if len(free) else i + 1)
    return path[keep]


def nearest_traversable_cell(traversable: np.ndarray, cell: tuple[int, int]) -> tuple[int, int]:
    """Nearest traversable cell to ``cell`` by Euclidean cell distance.

    Uses the feature transform of ``scipy.ndimage.distance_transform_edt``;
    a traversable ``cell`` returns itself.
    Raises ValueError if ``cell`` is off the grid or nothing is traversable.
    """
    trav = _as_traversable(traversable)
    rc = _check_in_grid(cell, trav.shape, "cell")
    if not trav.any():
        raise ValueError("no traversable cell in the grid")
    if trav[rc]:
        return rc
    # EDT measures distance to the nearest zero, so feed it the obstacle
    # mask: zeros are traversable cells, indices point at the nearest one.
    idx = ndimage.distance_transform_edt(~trav, return_distances=False, return_indices=True)
    return int(idx[0][rc]), int(idx[1][rc])


def _distinct_clusters(points: np.ndarray, k: int) -> tuple[np.ndarray, np.ndarray]:
    """One cluster per distinct point (first-appearance order), centroids cycled.

    k-means++ samples seeds by squared distance, which is all zero once every
    distinct point is a centre, so this case is assigned directly.
    """
    uniq, first, inverse = np.unique(points, axis=0, return_index=True, return_inverse=True)
    order = np.argsort(first)  # unique() sorts; restore first-appearance order
    rank = np.empty_like(order)
    rank[order] = np.arange(len(order))
    centroids = uniq[order][np.arange(k) % len(uniq)]
    return rank[inverse.reshape(-1)].astype(np.intp), centroids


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
    h, w = trav.shape
    block = trav[:-1, :-1] & trav[:-1, 1:] & trav[1:, :-1] & trav[1:, 1:]
    has = np.zeros((h, w, 4), dtype=bool)
    has[:, :-1, 0] = trav[:, :-1] & trav[:, 1:]
    has[:-1, 1:, 1] = block
    has[:-1, :, 2] = trav[:-1, :] & trav[1:, :]
    has[:-1, :-1, 3] = block
    e = np.flatnonzero(has)  # cell * 4 + neighbour kind, ascending: CSR order
    cell, kind = e >> 2, e & 3
    cols = (cell + np.array([1, w - 1, w, w + 1])[kind]).astype(np.int32)
    indptr = np.zeros(h * w + 1, dtype=np.int32)
    np.cumsum(np.bincount(cell, minlength=h * w), out=indptr[1:])
    wts = np.array([1.0, _SQRT2, 1.0, _SQRT2])[kind]
    return csr_matrix((wts, cols, indptr), shape=(h * w, h * w))


def _trace(pred: np.ndarray, start: int, goal: int) -> np.ndarray | None:
    """Flat cell indices start..goal from a dijkstra predecessor array."""
    if start != goal and pred[goal] < 0:
        return None
    cells = [goal]
    while cells[-1] != start:
        cells.append(int(pred[cells[-1]]))
    return np.asarray(cells[::-1])


def _blocked_prefix(trav: np.ndarray) -> np.ndarray:
    """``(H + 1, W)`` column-wise prefix counts of non-traversable cells.

    Lets :func:`_segments_free` count the blocked cells of a whole vertical
    run of cells with two lookups instead of one per cell.
    """
    cum = np.zeros((trav.shape[0] + 1, trav.shape[1]), np.int32)
    np.cumsum(~trav, axis=0, out=cum[1:])
    return cum


def _line_free(trav: np.ndarray, a: np.ndarray, b: np.ndarray) -> bool:
    """:func:`line_is_free` on a traversable mask, endpoints in cells: every cell the
    segment touches is in the grid and traversable (read directly: one segment meets
    few cells, so this beats a prefix table over the whole map)."""
    if abs(float(b[0]) - float(a[0])) <= _SCALAR_COLUMNS:
        return _line_free_scalar(trav, float(a[0]), float(a[1]), float(b[0]), float(b[1]))
    cols, r_lo, r_hi = _touched_runs(a, b)
    h, w = trav.shape
    if cols[0] < 0 or cols[-1] >= w or r_lo.min() < 0 or r_hi.max() >= h:
        return False  # outside the grid counts as not traversable
    count = np.maximum(r_hi - r_lo + 1, 0)
    starts = np.cumsum(count) - count
    rows = np.repeat(r_lo - starts, count) + np.arange(int(count.sum()))
    return bool(trav[rows, np.repeat(cols, count)].all())


def _line_free_scalar(trav: np.ndarray, ax: float, ay: float, bx: float, by: float) -> bool:
    """:func:`_line_free` column by column in Python floats: the per-column formulas of
    :func:`_touched_runs` with the same floating-point operations in the same order (so
    the same cells), which beats a dozen small array calls when few columns are spanned."""
    eps = _TOUCH_EPS
    if ax > bx:
        ax, ay, bx, by = bx, by, ax, ay
    first, last = math.ceil(ax - 1 - eps), math.floor(bx + eps)
    h, w = trav.shape
    if first < 0 or last >= w:
        return False  # outside the grid counts as not traversable
    dx = bx - ax
    lo, hi = min(ay, by), max(ay, by)
    for col in range(first, last + 1):
        c = float(col)
        xl = max(c - eps, ax)
        xh = min(c + 1 + eps, bx)
        if dx > 0:
            yl, yh = ay + (by - ay) * ((xl - ax) / dx), ay + (by - ay) * ((xh - ax) / dx)
        else:
            yl, yh = ay, by
        r_lo = math.ceil(max(min(yl, yh), lo) - 1 - eps)
        r_hi = math.floor(min(max(yl, yh), hi) + eps)
        if r_lo < 0 or r_hi >= h:
            return False
        if r_hi >= r_lo and not trav[r_lo:r_hi + 1, col].all():
            return False
    return True


def _segments_free(blocked: np.ndarray, a: np.ndarray, bs: np.ndarray) -> np.ndarray:
    """(S,) :func:`_line_free` of the segments from ``a`` to each row of ``bs`` (S, 2), on
    the mask's :func:`_blocked_prefix` (many segments: two lookups per touched column).

    The per-column formulas of :func:`_touched_runs`, evaluated for every segment's
    columns in one flat array: the same floating-point operations in the same order per
    element, so the same answers (``test_planning`` compares them).
    """
    if len(bs) == 0:
        return np.zeros(0, dtype=bool)
    eps = _TOUCH_EPS
    h, w = blocked.shape[0] - 1, blocked.shape[1]
    ax0, ay0 = float(a[0]), float(a[1])
    bx0, by0 = bs[:, 0], bs[:, 1]
    swap = ax0 > bx0
    ax, ay = np.where(swap, bx0, ax0), np.where(swap, by0, ay0)
    bx, by = np.where(swap, ax0, bx0), np.where(swap, ay0, by0)
    first = np.ceil(ax - 1 - eps)
    count = (np.floor(bx + eps) + 1 - first).astype(np.intp)
    seg = np.repeat(np.arange(len(bs)), count)
    starts = np.zeros(len(bs), dtype=np.intp)
    np.cumsum(count[:-1], out=starts[1:])
    cols = first[seg] + (np.arange(len(seg)) - starts[seg])
    sax, say, sbx, sby = ax[seg], ay[seg], bx[seg], by[seg]
    xl = np.maximum(cols - eps, sax)
    xh = np.minimum(cols + 1 + eps, sbx)
    dx = sbx - sax
    with np.errstate(divide="ignore", invalid="ignore"):  # dx == 0 rows take the else
        yl = np.where(dx > 0, say + (sby - say) * ((xl - sax) / dx), say)
        yh = np.where(dx > 0, say + (sby - say) * ((xh - sax) / dx), sby)
    lo, hi = np.minimum(say, sby), np.maximum(say, sby)
    ylo = np.maximum(np.minimum(yl, yh), lo)
    yhi = np.minimum(np.maximum(yl, yh), hi)
    r_lo = np.ceil(ylo - 1 - eps).astype(np.intp)
    r_hi = np.floor(yhi + eps).astype(np.intp)
    c = cols.astype(np.intp)
    outside = (c < 0) | (c >= w) | (r_lo < 0) | (r_hi >= h)
    c, r_lo, r_hi = clip(c, 0, w - 1), clip(r_lo, 0, h), clip(r_hi, -1, h - 1)
    bad = outside | ((blocked[r_hi + 1, c] - blocked[r_lo, c]) != 0)
    return np.add.reduceat(bad.astype(np.intp), starts) == 0


def _touched_runs(a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Cells whose closed square grown by ``_TOUCH_EPS`` meets segment a-b.

    ``a`` and ``b`` are ``(x, y)`` in cell units. For each column slab
    ``[c - eps, c + 1 + eps]`` the segment spans, take the y-range of the
    segment inside it; every row whose grown y-range overlaps it is touched.
    Returns ``(cols, r_lo, r_hi)``: column ``cols[i]`` is touched in rows
    ``r_lo[i]..r_hi[i]`` inclusive (``cols`` ascending, never empty).
    """
    eps = _TOUCH_EPS
    ax, ay, bx, by = float(a[0]), float(a[1]), float(b[0]), float(b[1])
    if ax > bx:
        ax, ay, bx, by = bx, by, ax, ay
    cols = np.arange(np.ceil(ax - 1 - eps), np.floor(bx + eps) + 1)
    # Slab limits clipped to the segment's own x-extent.
    xl = np.maximum(cols - eps, ax)
    xh = np.minimum(cols + 1 + eps, bx)
    dx = bx - ax
    if dx > 0:
        yl, yh = ay + (by - ay) * ((xl - ax) / dx), ay + (by - ay) * ((xh - ax) / dx)
    else:
        yl, yh = np.full_like(cols, ay), np.full_like(cols, by)
    # Clip away rounding overshoot of the line equation on steep segments.
    lo, hi = min(ay, by), max(ay, by)
    ylo = np.maximum(np.minimum(yl, yh), lo)
    yhi = np.minimum(np.maximum(yl, yh), hi)
    r_lo = np.ceil(ylo - 1 - eps).astype(np.intp)
    r_hi = np.floor(yhi + eps).astype(np.intp)
    return cols.astype(np.intp), r_lo, r_hi


def _cell_or_none(xy: np.ndarray, cell_size: float, trav: np.ndarray) -> tuple[int, int] | None:
    """Unclipped cell of ``xy`` if it lies in the grid on a traversable cell."""
    col, row = (int(v) for v in np.floor(xy / cell_size))
    h, w = trav.shape
    if not (0 <= row < h and 0 <= col < w) or not trav[row, col]:
        return None
    return row, col


def _check_in_grid(cell: tuple[int, int], shape: tuple[int, int], name: str) -> tuple[int, int]:
    row, col = (int(v) for v in np.asarray(cell).reshape(2))
    if not (0 <= row < shape[0] and 0 <= col < shape[1]):
        raise ValueError(f"{name} {(row, col)} is outside the grid of shape {shape}")
    return row, col


def _check_cell_size(cell_size: float) -> None:
    if not (np.isfinite(cell_size) and cell_size > 0):
        raise ValueError(f"cell_size must be a positive finite number of metres, got {cell_size}")


def _as_traversable(traversable: np.ndarray) -> np.ndarray:
    trav = np.asarray(traversable, dtype=bool)
    if trav.ndim != 2:
        raise ValueError(f"traversable must be 2-D (H, W), got shape {trav.shape}")
    return trav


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
    bound = _cells_bound(limit, cell_size) if _BOUNDED_PATHS else np.inf
    dist, pred = _search(trav, src, bound)
    if not np.isfinite(dist[dst]) and bound < np.inf:
        dist, pred = _search(trav, src, np.inf)
    cells = _trace(pred, src, dst)
    if cells is None:
        return None
    rc = np.stack(np.unravel_index(cells, trav.shape), axis=-1)
    inner = center_of(rc[1:-1], cell_size).reshape(-1, 2)
    raw = np.vstack([start_xy, inner, goal_xy])
    return _smooth(raw, trav, cell_size)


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
    h, w = trav.shape
    block = trav[:-1, :-1] & trav[:-1, 1:] & trav[1:, :-1] & trav[1:, 1:]
    has = np.zeros((h, w, 8), dtype=bool)
    has[:, :-1, 0] = trav[:, :-1] & trav[:, 1:]
    has[:-1, 1:, 1] = block
    has[:-1, :, 2] = trav[:-1, :] & trav[1:, :]
    has[:-1, :-1, 3] = block
    has[1:, 1:, 4] = has[:-1, :-1, 3]  # each lower neighbour's edge to this cell
    has[1:, :, 5] = has[:-1, :, 2]
    has[1:, :-1, 6] = has[:-1, 1:, 1]
    has[:, 1:, 7] = has[:, :-1, 0]
    e = np.flatnonzero(has)  # cell * 8 + neighbour kind: rows in order, kinds in row order
    cell, kind = e >> 3, e & 7
    step = np.array([1, w - 1, w, w + 1, -w - 1, -w, -w + 1, -1])
    cols = (cell + step[kind]).astype(np.int32)
    indptr = np.zeros(h * w + 1, dtype=np.int32)
    np.cumsum(np.bincount(cell, minlength=h * w), out=indptr[1:])
    wts = np.array([1.0, _SQRT2, 1.0, _SQRT2, _SQRT2, 1.0, _SQRT2, 1.0])[kind]
    return csr_matrix((wts, cols, indptr), shape=(h * w, h * w))
