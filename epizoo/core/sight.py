"""Line-of-sight tests on a grid, and path smoothing and sampling built on them.

Conventions are those of :mod:`epizoo.core.planning`; the motion model (no corner
cutting) is that of :mod:`epizoo.core.paths`: every segment of a path it returns
passes :func:`line_is_free`.
"""

from __future__ import annotations

import math

import numpy as np

from epizoo.core.fastnp import unit_steps
from epizoo.core.planning import _as_traversable, _check_cell_size

__all__ = ["line_is_free", "path_samples", "smooth_path"]

# Obstacle cells are grown by this many cells in `line_is_free`, so a
# segment that only grazes an obstacle (touches an edge or corner) is
# reported blocked even if rounding puts it a hair outside.
_TOUCH_EPS = 1e-9


# Segments spanning at most this many columns: _line_free_scalar. It stops at the first
# blocked cell, and on the long sight tests of a waypoint run's smoothing (measured at 24-48
# columns) it took 19-24 us where the array form took 84-89 us; a free line costs it about
# 1.2 us a column, the array form about 55 us.
_SCALAR_COLUMNS = 64


def path_samples(path: np.ndarray, cell_size: float) -> np.ndarray:
    """(S, 2) points along a polyline every quarter cell, in order, ends included."""
    if len(path) == 2:  # one segment (most paths: a free line needs no search)
        # The loop's points in one expression: 0.0 times the segment added to the start
        # is the start itself, so the first sample is the start row exactly.
        a, b = path
        n = max(1, int(np.ceil(np.hypot(*(b - a)) / (0.25 * cell_size))))
        return a + (b - a) * unit_steps(n + 1)[:, None]
    if len(path) < 2:
        return path[:1].copy()
    # Every segment's samples in one expression: each segment's own formula, element by
    # element (its start plus its vector times linspace(0, 1, n + 1) past the start).
    d = path[1:] - path[:-1]
    counts = np.maximum(1, np.ceil(np.hypot(d[:, 0], d[:, 1]) / (0.25 * cell_size))
                        ).astype(np.intp)
    t = np.concatenate([unit_steps(n + 1)[1:] for n in counts.tolist()])
    seg = np.arange(len(d)).repeat(counts)
    return np.vstack([path[:1], path[:-1][seg] + d[seg] * t[:, None]])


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


def _smooth(path: np.ndarray, trav: np.ndarray, cell_size: float,
            ends_blocked: bool = False) -> np.ndarray:
    """:func:`smooth_path` on a validated ``(P, 2)`` path and traversable mask.
    ``ends_blocked``: the caller found the line from the first point to the last
    blocked (on this mask, with these points divided by ``cell_size``), so it is not
    tested again."""
    if len(path) <= 2:
        return path.copy()
    # In cell units and Python floats: this loop is O(P^2) line tests in the worst case
    # (mazes), so per-test overhead matters.
    pts = (path / cell_size).tolist()
    h, w = trav.shape
    keep = [0]
    last = len(path) - 1
    while (i := keep[-1]) < last:
        # The farthest later point joined by a free line, else the next point. Most
        # candidates are blocked; a point of the segment on a blocked cell shows it in a
        # few reads, so only the candidates that pass that are given the full test.
        ax, ay = pts[i]
        found = i + 1
        for j in range(last - 1 if i == 0 and ends_blocked else last, i + 1, -1):
            bx, by = pts[j]
            if not _samples_blocked(trav, h, w, ax, ay, bx, by) and line_free_cells(
                    trav, ax, ay, bx, by):
                found = j
                break
        keep.append(found)
    return path[keep]


def _samples_blocked(trav: np.ndarray, h: int, w: int, ax: float, ay: float, bx: float,
                     by: float) -> bool:
    """Whether a point of segment a-b (cell units), taken about a cell apart, lies outside
    the grid or on a cell that is not traversable: then :func:`line_free_cells` says the
    segment is blocked too. (Its cells are every cell whose closed square, grown by
    ``_TOUCH_EPS``, meets the segment; a sample is within rounding of it, under 1e-12
    cells on a map a thousand cells wide, far inside that growth, so the cell under it is
    one of them.) ``False`` proves nothing: the full test decides."""
    dx, dy = bx - ax, by - ay
    n = int(max(abs(dx), abs(dy))) + 1
    for k in range(1, n):
        t = k / n
        x, y = ax + dx * t, ay + dy * t
        if not (0.0 <= x < w and 0.0 <= y < h) or not trav[int(y), int(x)]:
            return True
    return False


def _line_free(trav: np.ndarray, a: np.ndarray, b: np.ndarray) -> bool:
    """:func:`line_is_free` on a traversable mask, endpoints in cells: every cell the
    segment touches is in the grid and traversable (read directly: one segment meets
    few cells, so this beats a prefix table over the whole map)."""
    return line_free_cells(trav, float(a[0]), float(a[1]), float(b[0]), float(b[1]))


def line_free_cells(trav: np.ndarray, ax: float, ay: float, bx: float, by: float) -> bool:
    """:func:`line_is_free` with the endpoints as Python floats in cell units (metres
    divided by the cell size) on a validated 2-D bool mask: for callers that test one
    segment per robot per step, where the checks and array conversions cost more than
    the test."""
    if abs(bx - ax) <= _SCALAR_COLUMNS:
        return _line_free_scalar(trav, ax, ay, bx, by)
    a, b = np.array([ax, ay]), np.array([bx, by])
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
    dx, dy = bx - ax, by - ay
    lo, hi = min(ay, by), max(ay, by)
    # min and max of two floats written out as Python's own rule (the first unless the
    # second is strictly smaller / larger): the same floats without the call overhead.
    for col in range(first, last + 1):
        c = float(col)
        xl = c - eps
        if ax > xl:
            xl = ax
        xh = c + 1 + eps
        if bx < xh:
            xh = bx
        if dx > 0:
            yl, yh = ay + dy * ((xl - ax) / dx), ay + dy * ((xh - ax) / dx)
        else:
            yl, yh = ay, by
        ymin = yh if yh < yl else yl
        ymax = yh if yh > yl else yl
        r_lo = math.ceil((lo if lo > ymin else ymin) - 1 - eps)
        r_hi = math.floor((hi if hi < ymax else ymax) + eps)
        if r_lo < 0 or r_hi >= h:
            return False
        if r_hi - r_lo < 4:
            # Cell by cell: a shallow segment touches one or two cells per column, and
            # reading a cell costs a tenth of an ``.all()`` call on a slice.
            for row in range(r_lo, r_hi + 1):
                if not trav[row, col]:
                    return False
        elif not trav[r_lo:r_hi + 1, col].all():
            return False
    return True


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
