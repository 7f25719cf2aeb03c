"""Grid planning primitives: cells, frontiers, partitions and reachability.

Distance fields, shortest paths and line-of-sight tests live in
:mod:`epizoo.core.paths`, on the same conventions.

Conventions (shared by the whole package):

* grids are numpy arrays indexed ``[row, col]``;
* a position is ``(x, y)`` in metres with ``col = floor(x / cell_size)`` and
  ``row = floor(y / cell_size)``;
* a *known map* is int8 ``(H, W)`` with -1 = unknown, 0 = free, 1 = occupied;
* a *traversable* mask is bool ``(H, W)``; anything outside the grid is
  treated as not traversable.

"""

from __future__ import annotations

import math
import warnings

import numpy as np
from scipy import ndimage
from scipy.cluster.vq import kmeans2
from scipy.spatial.distance import cdist

from epizoo.core.fastnp import clip

__all__ = [
    "cell_of",
    "center_of",
    "frontier_mask",
    "frontier_points",
    "reachable_mask",
    "kmeans_partition",
    "nearest_traversable_cell",
    "weighted_voronoi",
]

UNKNOWN, FREE, OCCUPIED = -1, 0, 1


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


_LABELS = _Recent(32)  # 4-connected component labels by traversable mask (read-only)
_FRONTIERS = _Recent(32)  # (sobel, near) frontier masks by known map (read-only)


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
            return np.array(cell_rc((x, y), cell_size, shape), dtype=np.intp)
    out = np.empty(xy.shape, dtype=np.intp)
    out[..., 1] = clip(np.floor(xy[..., 0] / cell_size).astype(np.intp), 0, shape[1] - 1)
    out[..., 0] = clip(np.floor(xy[..., 1] / cell_size).astype(np.intp), 0, shape[0] - 1)
    return out


def cell_tuple(xy, cell_size: float, shape: tuple[int, int]) -> tuple[int, int]:
    """``tuple(cell_of(xy, cell_size, shape))`` of one point ``(x, y)`` (what indexing a
    grid with a cell wants), without building an array on the way for a finite point."""
    _check_cell_size(cell_size)
    try:
        x, y = (float(v) for v in (xy.tolist() if isinstance(xy, np.ndarray) else xy))
    except (TypeError, ValueError):  # not one point of two numbers: cell_of's own answer
        return tuple(cell_of(xy, cell_size, shape))
    if math.isfinite(x) and math.isfinite(y):
        return cell_rc((x, y), cell_size, shape)
    return tuple(cell_of(xy, cell_size, shape))


def cell_rc(xy, cell_size: float, shape: tuple[int, int]) -> tuple[int, int]:
    """:func:`cell_of` of one finite point ``(x, y)`` as a ``(row, col)`` tuple: the same
    division, floor and clip on Python floats (numpy's calls cost more than that)."""
    col = min(max(math.floor(float(xy[0]) / cell_size), 0), shape[1] - 1)
    row = min(max(math.floor(float(xy[1]) / cell_size), 0), shape[0] - 1)
    return row, col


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
    return frontier_masks(known)[0].copy()


def frontier_masks(known: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(sobel, near)`` (H, W) bool, read-only, remembered per map: the frontier of
    :func:`frontier_mask`, and every known-free cell with an unknown 8-neighbour (the
    fallback of planners where Sobel cancels)."""
    known = np.asarray(known)
    if known.ndim != 2:
        raise ValueError(f"known map must be 2-D (H, W), got shape {known.shape}")
    key = (known.shape, known.dtype.str, known.tobytes())
    return _FRONTIERS.get(key, lambda: _frontier_masks(known))


def _frontier_masks(known: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Both masks from shifted slices of the padded map, in integers: exactly what
    ``ndimage.sobel`` on the {0, 0.5, 1} levels (thresholded at 1e-6) and a 3 x 3
    ``binary_dilation`` give. Those Sobel responses are sums of small multiples of 0.5,
    exact in floating point, so "above the threshold" is "not zero", computed here on
    twice the levels; the ``reflect`` border repeats the edge cell, and the dilation
    sees nothing unknown outside the grid (``test_heuristic_exact`` compares them)."""
    h, w = known.shape
    unknown = known == UNKNOWN
    level = np.where(unknown, 1, np.where(known == OCCUPIED, 2, 0)).astype(np.int8)
    # The paddings written by hand: on these small maps np.pad's own overhead was most of
    # this function. Edge mode: the border rows, then the border columns of those.
    p = np.empty((h + 2, w + 2), dtype=np.int8)
    p[1:-1, 1:-1] = level
    p[0, 1:-1], p[-1, 1:-1] = level[0], level[-1]
    p[:, 0], p[:, -1] = p[:, 1], p[:, -2]
    dx, dy = p[:, 2:] - p[:, :-2], p[2:, :] - p[:-2, :]
    gx = dx[:-2] + 2 * dx[1:-1] + dx[2:]
    gy = dy[:, :-2] + 2 * dy[:, 1:-1] + dy[:, 2:]
    u = np.zeros((h + 2, w + 2), dtype=bool)
    u[1:-1, 1:-1] = unknown
    # The 3 x 3 dilation as two 3-wide passes (the same cells as its nine shifts).
    rows = u[:-2] | u[1:-1] | u[2:]
    near_unknown = rows[:, :-2] | rows[:, 1:-1] | rows[:, 2:]
    near = near_unknown & (known == FREE)
    sobel = near & ((gx != 0) | (gy != 0))
    sobel.flags.writeable = near.flags.writeable = False
    return sobel, near


def frontier_points(known: np.ndarray, cell_size: float,
                    reachable: np.ndarray | None = None) -> np.ndarray:
    """``(F, 2)`` metres: centres of frontier cells, row-major (``(0, 2)`` if none).

    ``reachable`` (bool ``(H, W)``, see :func:`reachable_mask`) keeps only the
    frontier cells a robot can drive to: the lidar reveals free pockets behind
    walls, and a goal there has no path.
    """
    mask = frontier_masks(known)[0]
    if reachable is not None:
        mask = mask & reachable
    cells = np.argwhere(mask)  # argwhere is row-major
    return center_of(cells, cell_size).reshape(-1, 2)


def reachable_mask(traversable: np.ndarray, start_cell: tuple[int, int]) -> np.ndarray:
    """Cells connected to ``start_cell`` over ``traversable`` cells (the start counts as one).

    4-connected labelling gives exactly the components of the path graph: a
    diagonal step exists only inside a fully traversable 2x2 block, where two
    straight steps make the same move (module docstring).
    """
    trav = _as_traversable(traversable)
    start = _check_in_grid(start_cell, trav.shape, "start_cell")
    if not trav[start]:
        trav = trav.copy()
        trav[start] = True  # the robot stands here whatever its map says
    labels = _LABELS.get((trav.shape, trav.tobytes()), lambda: _labelled(trav))
    return labels == labels[start]


def _labelled(trav: np.ndarray) -> np.ndarray:
    labels, _ = ndimage.label(trav)
    labels.flags.writeable = False
    return labels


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


def _check_in_grid(cell: tuple[int, int], shape: tuple[int, int], name: str) -> tuple[int, int]:
    row, col = (int(v) for v in np.asarray(cell).reshape(2))
    if not (0 <= row < shape[0] and 0 <= col < shape[1]):
        raise ValueError(f"{name} {(row, col)} is outside the grid of shape {shape}")
    return row, col


def _check_cell_size(cell_size: float) -> None:
    if not (cell_size > 0 and math.isfinite(cell_size)):  # (math: a call costs less)
        raise ValueError(f"cell_size must be a positive finite number of metres, got {cell_size}")


def _as_traversable(traversable: np.ndarray) -> np.ndarray:
    trav = np.asarray(traversable, dtype=bool)
    if trav.ndim != 2:
        raise ValueError(f"traversable must be 2-D (H, W), got shape {trav.shape}")
    return trav


# Path searches and line tests moved to their own modules; the old names still resolve.
_MOVED = {"distance_field": "paths", "distance_field_within": "paths",
          "shortest_path": "paths", "shortest_path_within": "paths",
          "line_is_free": "sight", "path_samples": "sight", "smooth_path": "sight"}


def __getattr__(name: str):
    """``planning.shortest_path`` and the other moved names, with a DeprecationWarning."""
    if name in _MOVED:
        import importlib

        where = f"epizoo.core.{_MOVED[name]}"
        warnings.warn(f"epizoo.core.planning.{name} moved to {where}.{name}",
                      DeprecationWarning, stacklevel=2)
        return getattr(importlib.import_module(where), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
