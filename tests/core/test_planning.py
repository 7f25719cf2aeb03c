"""Tests for epizoo.core.planning with hand-derived expectations."""

from __future__ import annotations

from itertools import pairwise

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from epizoo.core import paths, planning, sight
from epizoo.core.paths import distance_field, shortest_path
from epizoo.core.planning import (
    cell_of,
    center_of,
    frontier_mask,
    frontier_points,
    kmeans_partition,
    nearest_traversable_cell,
    weighted_voronoi,
)
from epizoo.core.sight import line_is_free, smooth_path

SQ2 = float(np.sqrt(2.0))
FAST = settings(max_examples=50, deadline=None)


def octile(dr: np.ndarray, dc: np.ndarray) -> np.ndarray:
    lo, hi = np.minimum(dr, dc), np.maximum(dr, dc)
    return hi + (SQ2 - 1.0) * lo


def wall_with_gap(n: int = 10, wall_col: int = 5, gap_row: int = 7) -> np.ndarray:
    trav = np.ones((n, n), bool)
    trav[:, wall_col] = False
    trav[gap_row, wall_col] = True
    return trav


def segments_free(trav: np.ndarray, path: np.ndarray, cs: float) -> bool:
    return all(line_is_free(trav, p, q, cs) for p, q in pairwise(path))


# ---------------------------------------------------------------- coordinates


def test_cell_of_floor_and_row_col_order() -> None:
    # x = 2.3 m, y = 0.7 m, cs = 0.5 -> col 4, row 1.
    assert cell_of(np.array([2.3, 0.7]), 0.5, (10, 10)).tolist() == [1, 4]


def test_cell_of_clips_and_keeps_batch_shape() -> None:
    xy = np.array([[[-1.0, 99.0], [0.0, 0.0]]])  # (1, 2, 2)
    out = cell_of(xy, 1.0, (3, 4))
    assert out.shape == (1, 2, 2)
    assert out[0, 0].tolist() == [2, 0]  # row clipped to H-1, col to 0
    assert out[0, 1].tolist() == [0, 0]


def test_cell_tuple_is_the_tuple_of_cell_of() -> None:
    rng = np.random.default_rng(0)
    points = [*rng.uniform(-3.0, 23.0, size=(300, 2)), np.array([2.5, 1.0]),  # on borders
              np.array([np.nan, 1.0]), np.array([1.0, np.inf]), [3, 4],
              np.array([1.2, 3.3], dtype=np.float32), np.array([[1.0, 2.0]])]
    for xy in points:
        want = tuple(cell_of(xy, 0.5, (40, 30)))
        got = planning.cell_tuple(xy, 0.5, (40, 30))
        assert len(got) == len(want)
        assert all(np.array_equal(a, b) for a, b in zip(got, want, strict=True)), xy
    with pytest.raises(ValueError, match="cell_size"):
        planning.cell_tuple([1.0, 1.0], 0.0, (4, 4))


def test_center_of_inverts_cell_of() -> None:
    cells = np.array([[0, 0], [2, 3]])
    xy = center_of(cells, 0.5)
    assert np.allclose(xy, [[0.25, 0.25], [1.75, 1.25]])
    assert (cell_of(xy, 0.5, (5, 5)) == cells).all()


# ------------------------------------------------------------------ frontiers


def test_frontier_is_free_column_beside_unknown() -> None:
    known = np.full((5, 5), -1, np.int8)
    known[:, :3] = 0  # cols 0-2 free, cols 3-4 unknown
    expected = np.zeros((5, 5), bool)
    expected[:, 2] = True
    assert (frontier_mask(known) == expected).all()


def test_occupied_beside_unknown_is_not_frontier() -> None:
    known = np.full((5, 5), -1, np.int8)
    known[:, :3] = 0
    known[1:4, 2] = 1  # obstacle cells on the boundary, rows 1-3
    mask = frontier_mask(known)
    # Only the free boundary cells remain; col 1 touches no unknown cell.
    expected = np.zeros((5, 5), bool)
    expected[[0, 4], 2] = True
    assert (mask == expected).all()


def test_no_frontier_without_unknown_and_grid_edge_is_not_unknown() -> None:
    known = np.zeros((4, 4), np.int8)
    known[1, 1] = 1
    assert not frontier_mask(known).any()


def test_frontier_points_row_major_centres() -> None:
    known = np.full((3, 3), -1, np.int8)
    known[0, :] = 0  # top row free, rest unknown
    pts = frontier_points(known, 2.0)
    assert np.allclose(pts, [[1.0, 1.0], [3.0, 1.0], [5.0, 1.0]])
    assert frontier_points(np.zeros((2, 2), np.int8), 1.0).shape == (0, 2)


# -------------------------------------------------------------- partitioning


def test_weighted_voronoi_shifts_toward_heavier_site() -> None:
    sites = np.array([[0.0, 0.0], [1.6, 0.0]])
    pts = np.array([[0.8, 0.0], [1.0, 0.0], [1.5, 0.0]])
    # (0.8): 1*0.8 < 2*0.8 -> 0.  (1.0): 1*1 < 2*0.6 -> 0.  (1.5): 1.5 > 0.2 -> 1.
    assert weighted_voronoi(pts, sites, np.array([1.0, 2.0])).tolist() == [0, 0, 1]
    # Unweighted, the point at distance 1 vs 0.6 goes to site 1.
    assert weighted_voronoi(pts, sites, np.ones(2)).tolist() == [0, 1, 1]


def test_weighted_voronoi_ties_go_to_lowest_index() -> None:
    sites = np.array([[0.0, 0.0], [2.0, 0.0], [0.0, 0.0]])
    assert weighted_voronoi(np.array([[1.0, 0.0]]), sites, np.ones(3)).tolist() == [0]
    assert weighted_voronoi(np.zeros((0, 2)), sites, np.ones(3)).shape == (0,)


def test_weighted_voronoi_rejects_bad_weights() -> None:
    with pytest.raises(ValueError):
        weighted_voronoi(np.zeros((1, 2)), np.zeros((2, 2)), np.array([1.0, -1.0]))
    with pytest.raises(ValueError):
        weighted_voronoi(np.zeros((1, 2)), np.zeros((2, 2)), np.ones(3))


def two_blobs(seed: int) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    pts = np.vstack([rng.normal(0.0, 0.3, (30, 2)), rng.normal(20.0, 0.3, (30, 2))])
    return pts, np.repeat([0, 1], 30)


def test_kmeans_separates_blobs_and_is_deterministic() -> None:
    pts, truth = two_blobs(3)
    labels, cents = kmeans_partition(pts, 2, seed=7)
    labels2, cents2 = kmeans_partition(pts, 2, seed=7)
    assert (labels == labels2).all() and np.array_equal(cents, cents2)
    # Same partition up to renaming of the two clusters.
    assert (labels == truth).all() or (labels == 1 - truth).all()
    assert cents.shape == (2, 2)
    assert np.allclose(np.sort(cents[:, 0]), [0.0, 20.0], atol=0.5)


def test_kmeans_fewer_points_than_clusters() -> None:
    pts = np.array([[5.0, 5.0], [1.0, 1.0], [5.0, 5.0]])
    labels, cents = kmeans_partition(pts, 4, seed=0)
    assert labels.tolist() == [0, 1, 0]  # distinct points, first-appearance order
    assert np.allclose(cents, [[5, 5], [1, 1], [5, 5], [1, 1]])


def test_kmeans_rejects_empty_and_bad_k() -> None:
    with pytest.raises(ValueError):
        kmeans_partition(np.zeros((0, 2)), 2, seed=0)
    with pytest.raises(ValueError):
        kmeans_partition(np.ones((3, 2)), 0, seed=0)


# ----------------------------------------------------------- distance fields


def test_distance_field_open_grid_is_octile() -> None:
    trav = np.ones((10, 10), bool)
    d = distance_field(trav, (2, 3), 0.5)
    r, c = np.indices((10, 10))
    assert np.allclose(d, 0.5 * octile(np.abs(r - 2), np.abs(c - 3)))
    assert d[2, 3] == 0.0


def test_distance_field_wall_gap_and_unreachable() -> None:
    trav = wall_with_gap()
    d = distance_field(trav, (0, 0), 1.0)
    assert np.isinf(d[:, 5][trav[:, 5] == 0]).all()  # wall cells
    # The gap can only be entered orthogonally from (7,4): a diagonal entry
    # would cut a wall corner. octile((0,0),(7,4)) + 1 = 7 + 4(sqrt2 - 1) + 1.
    assert d[7, 5] == pytest.approx(4 + 4 * SQ2)
    trav[7, 5] = False  # close the gap
    d = distance_field(trav, (0, 0), 1.0)
    assert np.isinf(d[:, 6:]).all() and np.isfinite(d[:, :5]).all()


def test_distance_field_no_corner_cutting() -> None:
    # Obstacles touching only at a corner must block diagonal travel.
    trav = np.array([[1, 0], [0, 1]], bool)
    assert np.isinf(distance_field(trav, (0, 0), 1.0)[1, 1])
    # One blocked side cell forces the two-step detour (2 instead of sqrt 2).
    trav = np.array([[1, 0], [1, 1]], bool)
    assert distance_field(trav, (0, 0), 1.0)[1, 1] == pytest.approx(2.0)


def test_distance_field_goal_checks() -> None:
    with pytest.raises(ValueError):
        distance_field(np.ones((3, 3), bool), (3, 0), 1.0)
    trav = np.ones((3, 3), bool)
    trav[1, 1] = False
    assert np.isinf(distance_field(trav, (1, 1), 1.0)).all()


# ---------------------------------------------------------------- line tests


def test_line_is_free_basic_cases() -> None:
    trav = np.ones((5, 5), bool)
    trav[2, 2] = False
    assert line_is_free(trav, [0.5, 0.5], [4.5, 0.5], 1.0)
    assert not line_is_free(trav, [0.5, 2.5], [4.5, 2.5], 1.0)  # straight through
    assert not line_is_free(trav, [0.5, 0.5], [4.5, 4.5], 1.0)  # diagonal through
    assert not line_is_free(trav, [2.5, 2.5], [2.5, 2.5], 1.0)  # point in obstacle
    assert not line_is_free(trav, [0.5, 0.5], [5.5, 0.5], 1.0)  # leaves the grid


def test_line_is_free_corner_touch_and_thin_clip_are_blocked() -> None:
    trav = np.ones((3, 3), bool)
    trav[0, 1] = False
    # Centre (0,0) -> centre (1,1) touches the corner of (0,1) exactly.
    assert not line_is_free(trav, [0.5, 0.5], [1.5, 1.5], 1.0)
    # Clips a sliver (0.01 cells) off the bottom-left corner of (0,1):
    # crosses x = 1 at y = 0.99; dense sampling at cs/4 misses it.
    assert not line_is_free(trav, [0.5, 0.98], [1.5, 1.0], 1.0)
    # Anti-diagonal past the same corner, from the other side.
    trav = np.ones((3, 3), bool)
    trav[1, 1] = False
    assert not line_is_free(trav, [0.5, 1.5], [1.5, 0.5], 1.0)


@FAST
@given(
    grid=st.lists(st.booleans(), min_size=36, max_size=36),
    a=st.tuples(st.floats(0.0, 2.99), st.floats(0.0, 2.99)),
    b=st.tuples(st.floats(0.0, 2.99), st.floats(0.0, 2.99)),
)
def test_line_is_free_never_misses_an_obstacle(grid, a, b) -> None:
    trav = np.array(grid, bool).reshape(6, 6)
    cs = 0.5
    if line_is_free(trav, a, b, cs):
        t = np.linspace(0.0, 1.0, 2001)[:, None]
        pts = (1 - t) * np.asarray(a) + t * np.asarray(b)
        rc = np.floor(pts / cs).astype(int)[:, ::-1]
        assert trav[rc[:, 0], rc[:, 1]].all()


# --------------------------------------------------------------------- paths


def test_path_goes_through_the_gap() -> None:
    trav = wall_with_gap()
    start, goal = np.array([1.2, 1.3]), np.array([8.5, 1.5])
    path = shortest_path(trav, start, goal, 1.0)
    assert path is not None
    assert np.array_equal(path[0], start) and np.array_equal(path[-1], goal)
    assert segments_free(trav, path, 1.0)
    # Some vertex must sit in the gap row's neighbourhood to pass the wall.
    crossings = [p for p, q in pairwise(path) if (p[0] - 5.5) * (q[0] - 5.5) <= 0]
    assert crossings and all(6.0 <= p[1] <= 8.0 for p in crossings)


def test_path_none_when_blocked_or_endpoint_invalid() -> None:
    trav = wall_with_gap()
    trav[7, 5] = False
    assert shortest_path(trav, [1.5, 1.5], [8.5, 1.5], 1.0) is None
    assert shortest_path(trav, [5.5, 1.5], [1.5, 1.5], 1.0) is None  # start in wall
    assert shortest_path(trav, [1.5, 1.5], [-0.5, 1.5], 1.0) is None  # goal off grid


def test_path_open_grid_is_straight_and_same_cell() -> None:
    trav = np.ones((8, 8), bool)
    path = shortest_path(trav, [0.3, 0.4], [3.7, 2.1], 0.5)
    assert np.allclose(path, [[0.3, 0.4], [3.7, 2.1]])
    path = shortest_path(trav, [0.1, 0.1], [0.2, 0.3], 0.5)
    assert np.allclose(path, [[0.1, 0.1], [0.2, 0.3]])


def test_smooth_path_shortcuts_and_keeps_ends() -> None:
    trav = np.ones((5, 5), bool)
    trav[1:, 2] = False  # wall from row 1 down in col 2; go over the top
    cells = [
        [4, 0],
        [3, 0],
        [2, 0],
        [1, 1],
        [0, 1],
        [0, 2],
        [0, 3],
        [1, 3],
        [2, 4],
        [3, 4],
        [4, 4],
    ]
    raw = center_of(np.array(cells), 1.0)
    assert segments_free(trav, raw, 1.0)
    out = smooth_path(trav, raw, 1.0)
    assert np.array_equal(out[0], raw[0]) and np.array_equal(out[-1], raw[-1])
    assert len(out) < len(raw) and segments_free(trav, out, 1.0)
    # Hand-derived: every longer jump from each kept point crosses column 2
    # below row 0, so the path is start -> top-left -> top-right -> goal.
    assert np.allclose(out, [[0.5, 4.5], [1.5, 0.5], [3.5, 0.5], [4.5, 4.5]])
    assert np.allclose(shortest_path(trav, raw[0], raw[-1], 1.0), out)


@FAST
@given(
    seed=st.integers(0, 2**31 - 1),
    density=st.floats(0.0, 0.45),
    start=st.tuples(
        st.integers(0, 11),
        st.integers(0, 11),
        st.floats(0.05, 0.95),
        st.floats(0.05, 0.95),
    ),
    goal=st.tuples(st.integers(0, 11), st.integers(0, 11)),
)
def test_path_exists_iff_distance_finite_and_is_free(seed, density, start, goal) -> None:
    rng = np.random.default_rng(seed)
    trav = rng.random((12, 12)) >= density
    cs = 0.5
    r0, c0, fx, fy = start
    trav[r0, c0] = True
    trav[goal] = True
    start_xy = np.array([(c0 + fx) * cs, (r0 + fy) * cs])
    goal_xy = center_of(np.array(goal), cs)
    path = shortest_path(trav, start_xy, goal_xy, cs)
    reachable = np.isfinite(distance_field(trav, goal, cs)[r0, c0])
    assert (path is not None) == reachable
    if path is not None:
        assert np.array_equal(path[0], start_xy) and np.array_equal(path[-1], goal_xy)
        assert segments_free(trav, path, cs)
        # Smoothing never makes the path longer than the grid distance
        # plus the half-cell offsets of the exact endpoints.
        length = np.linalg.norm(np.diff(path, axis=0), axis=1).sum()
        bound = distance_field(trav, (r0, c0), cs)[goal] + cs * SQ2
        assert length <= bound + 1e-9


# ------------------------------------------------------- nearest traversable


def test_nearest_traversable_cell() -> None:
    trav = np.zeros((5, 5), bool)
    trav[4, 1] = True
    trav[0, 4] = True
    assert nearest_traversable_cell(trav, (3, 1)) == (4, 1)
    assert nearest_traversable_cell(trav, (1, 3)) == (0, 4)
    assert nearest_traversable_cell(trav, (0, 4)) == (0, 4)
    with pytest.raises(ValueError):
        nearest_traversable_cell(np.zeros((3, 3), bool), (1, 1))
    with pytest.raises(ValueError):
        nearest_traversable_cell(trav, (5, 0))


def _coo_grid_graph(trav):
    """The grid graph built the plain way, through COO (what the direct build must equal)."""
    from scipy.sparse import csr_matrix

    h, w = trav.shape
    idx = np.arange(h * w).reshape(h, w)
    block = trav[:-1, :-1] & trav[:-1, 1:] & trav[1:, :-1] & trav[1:, 1:]
    edges = [(idx[:, :-1], idx[:, 1:], trav[:, :-1] & trav[:, 1:], 1.0),
             (idx[:-1, :], idx[1:, :], trav[:-1, :] & trav[1:, :], 1.0),
             (idx[:-1, :-1], idx[1:, 1:], block, np.sqrt(2.0)),
             (idx[:-1, 1:], idx[1:, :-1], block, np.sqrt(2.0))]
    src = np.concatenate([u[m] for u, _, m, _ in edges])
    dst = np.concatenate([v[m] for _, v, m, _ in edges])
    wts = np.concatenate([np.full(int(m.sum()), c) for _, _, m, c in edges])
    return csr_matrix((wts, (src, dst)), shape=(h * w, h * w))


def test_direct_csr_grid_graph_equals_the_coo_build():
    rng = np.random.default_rng(3)
    for _ in range(300):
        h, w = rng.integers(1, 13, size=2)
        trav = rng.random((h, w)) > rng.random()
        got, want = paths._build_grid_graph(trav), _coo_grid_graph(trav)
        for field in ("indptr", "indices", "data"):
            a, b = getattr(got, field), getattr(want, field)
            assert a.dtype == b.dtype and np.array_equal(a, b), (h, w, field)


def test_grid_graph_cache_never_serves_a_changed_map():
    trav = np.ones((6, 7), dtype=bool)
    first = paths.distance_field(trav, (0, 0), 1.0)
    trav[:, 3] = False  # same array object, new content
    assert np.isinf(paths.distance_field(trav, (0, 0), 1.0)[0, 6])
    assert np.isfinite(first[0, 6])


def test_straight_line_shortcut_is_what_the_search_gives():
    """A free segment returns [start, goal]: exactly the smoothed search path."""
    rng = np.random.default_rng(4)
    checked = 0
    for _ in range(200):
        trav = rng.random((12, 12)) > 0.15
        a, b = rng.uniform(0, 12, size=(2, 2))
        if not sight.line_is_free(trav, a, b, 1.0):
            continue
        got = paths.shortest_path(trav, a, b, 1.0)
        src, dst = (np.ravel_multi_index((int(p[1]), int(p[0])), trav.shape) for p in (a, b))
        _, pred = paths.dijkstra(_coo_grid_graph(trav), directed=False, indices=src,
                                    return_predecessors=True)
        cells = paths._trace(pred, src, dst)
        rc = np.stack(np.unravel_index(cells, trav.shape), axis=-1)
        raw = np.vstack([a, planning.center_of(rc[1:-1], 1.0).reshape(-1, 2), b])
        assert np.array_equal(got, sight.smooth_path(trav, raw, 1.0))
        checked += 1
    assert checked > 50


def _smooth_one_by_one(trav: np.ndarray, path: np.ndarray, cs: float) -> np.ndarray:
    """smooth_path's rule read literally: from each kept point, the farthest later point
    joined by line_is_free, tried farthest first (else the next point)."""
    keep, last = [0], len(path) - 1
    while (i := keep[-1]) < last:
        keep.append(next((j for j in range(last, i + 1, -1)
                          if line_is_free(trav, path[i], path[j], cs)), i + 1))
    return path[keep]


def test_smooth_path_keeps_the_farthest_point_in_sight():
    """smooth_path skips the full test of a segment that a sampled point shows blocked;
    its answer must still be the one-by-one rule's, on searched paths through clutter
    and on arbitrary polylines (points on cell borders, outside the grid)."""
    rng = np.random.default_rng(21)
    checked = 0
    for _ in range(400):
        h, w = (int(v) for v in rng.integers(4, 30, size=2))
        cs = float(rng.choice([1.0, 0.5, 2.0]))
        trav = rng.random((h, w)) > rng.uniform(0.0, 0.4)
        if rng.random() < 0.5:
            pts = rng.uniform(0, 1, size=(int(rng.integers(3, 12)), 2)) * [w * cs, h * cs]
            if rng.random() < 0.3:
                pts = np.round(pts / cs) * cs  # on cell corners
            if rng.random() < 0.2:
                pts[rng.integers(len(pts))] += [w * cs, 0.0]  # a point off the grid
        else:
            a, b = rng.uniform(0, 1, size=(2, 2)) * [w * cs, h * cs]
            pts = paths.shortest_path(trav, a, b, cs)
            if pts is None or len(pts) <= 2:
                continue
            # the search's raw cells, not its smoothed answer: smooth that again
            pts = np.vstack([pts[0], planning.center_of(
                planning.cell_of(sight.path_samples(pts, cs), cs, trav.shape)[1:-1], cs),
                pts[-1]])
        assert np.array_equal(smooth_path(trav, pts, cs), _smooth_one_by_one(trav, pts, cs))
        checked += 1
    assert checked > 250


def test_a_blocked_sample_means_a_blocked_line():
    """The sampled pre-test may only ever say "blocked" of a segment the full test calls
    blocked: borders, corners, vertical and horizontal lines, the grid's edges."""
    rng = np.random.default_rng(22)
    said_blocked = 0
    for _ in range(20000):
        h, w = (int(v) for v in rng.integers(1, 15, size=2))
        trav = rng.random((h, w)) > 0.5 * rng.random()
        p = rng.integers(-1, max(h, w) + 1, size=4) + rng.choice(
            [0.0, 0.5, 1e-10, -1e-10, 0.3, 1 - 1e-12], size=4)
        if rng.random() < 0.2:
            p[2] = p[0]
        if rng.random() < 0.2:
            p[3] = p[1]
        ax, ay, bx, by = p.tolist()
        if sight._samples_blocked(trav, h, w, ax, ay, bx, by):
            said_blocked += 1
            assert not sight.line_free_cells(trav, ax, ay, bx, by)
    assert said_blocked > 5000


def _line_free_by_runs(trav: np.ndarray, a: np.ndarray, b: np.ndarray) -> bool:
    """The array form of _line_free: every cell of _touched_runs in the grid and free."""
    cols, r_lo, r_hi = sight._touched_runs(a, b)
    h, w = trav.shape
    if cols[0] < 0 or cols[-1] >= w or r_lo.min() < 0 or r_hi.max() >= h:
        return False
    return all(trav[lo:hi + 1, c].all() for c, lo, hi in zip(cols, r_lo, r_hi, strict=True))


def test_scalar_segment_test_equals_the_array_one():
    """Short segments are tested column by column in Python floats; the cells (and so
    the answer) must be those of the array formulas, borders and vertical lines too."""
    rng = np.random.default_rng(11)
    for k in range(6000):
        h, w = rng.integers(1, 30, size=2)
        trav = rng.random((h, w)) > 0.5 * rng.random()
        if k % 2:
            a = rng.integers(-1, max(h, w) + 1, size=2) + rng.choice([0.0, 0.5, 1e-10, -1e-10])
            b = a + rng.integers(-9, 10, size=2) * rng.choice([1.0, 0.5, 1.0000001])
        else:
            a = rng.uniform(-1, max(h, w) + 1, size=2)
            b = a + rng.normal(0, rng.choice([1.0, 6.0, 20.0]), size=2)
        if rng.random() < 0.15:
            b[0] = a[0]  # vertical
        want = _line_free_by_runs(trav, a, b)
        got = sight._line_free_scalar(trav, float(a[0]), float(a[1]), float(b[0]),
                                         float(b[1]))
        assert got == want, (trav.shape, a, b)


def test_moved_path_functions_still_resolve_from_planning_with_a_warning():
    with pytest.warns(DeprecationWarning, match="moved to epizoo.core.paths.shortest_path"):
        assert planning.shortest_path is paths.shortest_path
    with pytest.warns(DeprecationWarning, match="moved to epizoo.core.sight.line_is_free"):
        assert planning.line_is_free is sight.line_is_free
    with pytest.raises(AttributeError, match="no_such_name"):
        planning.no_such_name  # noqa: B018
