"""The heuristic planner's fast paths give what the general functions they stand for give.

Each one exists only to be faster (issue 13); the planner's episodes must stay bit for
bit what they were, so they are compared on random maps and points against the
``epizoo.core.planning`` functions and scipy filters they replace.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy import ndimage

from epizoo.core import paths, planning
from epizoo.policies import heuristic_rules as rules


@pytest.mark.parametrize("seed", range(3))
def test_frontier_masks_are_the_sobel_frontier_and_the_cells_next_to_unknown(seed):
    rng = np.random.default_rng(seed)
    for _ in range(300):
        h, w = (int(v) for v in rng.integers(1, 25, size=2))
        known = rng.choice(np.array([-1, 0, 1], np.int8), size=(h, w), p=rng.dirichlet([1] * 3))
        sobel, near = rules.frontier_masks(known)
        np.testing.assert_array_equal(sobel, planning.frontier_mask(known))
        want = ndimage.binary_dilation(known == rules.UNKNOWN, np.ones((3, 3), bool))
        want &= known == rules.FREE
        np.testing.assert_array_equal(near, want)
        # Sec. 2.4.1's rule itself: the Sobel magnitude of the {0, 0.5, 1} levels (free,
        # unknown, occupied; ndimage's reflect border), thresholded, on those cells.
        level = np.where(known == rules.UNKNOWN, 0.5, np.where(known == 1, 1.0, 0.0))
        edge = np.hypot(ndimage.sobel(level, axis=1), ndimage.sobel(level, axis=0)) > 1e-6
        np.testing.assert_array_equal(sobel, edge & want)


def test_cell_is_cell_of():
    rng = np.random.default_rng(0)
    for cs in (1.0, 0.5, 0.3, 0.7):
        pts = rng.uniform(-2.0, 20.0, size=(500, 2))
        pts[:50] = np.round(pts[:50] / cs) * cs  # on cell borders
        want = planning.cell_of(pts, cs, (13, 17))
        got = np.array([rules.cell(p, cs, (13, 17)) for p in pts])
        np.testing.assert_array_equal(got, want)


@pytest.mark.parametrize("seed", range(3))
def test_reachable_is_where_the_distance_field_is_finite(seed):
    rng = np.random.default_rng(seed)
    for _ in range(100):
        h, w = (int(v) for v in rng.integers(1, 25, size=2))
        trav = rng.random((h, w)) > rng.uniform(0.0, 0.6)
        cell = (int(rng.integers(h)), int(rng.integers(w)))
        trav[cell] = True
        np.testing.assert_array_equal(rules.reachable(trav, cell),
                                      np.isfinite(paths.distance_field(trav, cell, 1.0)))


@pytest.mark.parametrize("seed", range(3))
def test_route_shortcuts_agree_with_the_route(seed):
    """A known segment is the route, known and not risky; the length bound bounds it."""
    rng = np.random.default_rng(seed)
    for _ in range(60):
        h, w = (int(v) for v in rng.integers(2, 25, size=2))
        known = rng.choice(np.array([-1, 0, 1], np.int8), size=(h, w),
                           p=rng.dirichlet([1, 4, 1]))
        cs = float(rng.choice([1.0, 0.5]))
        size = np.array([w, h]) * cs
        for _ in range(5):
            a, b = rng.uniform(0.0, size), rng.uniform(0.0, size)
            gamma = float(rng.uniform(0.0, 2.0))
            route = rules.route_choice(known, a, b, cs, gamma)
            if rules.known_segment(known, a, b, cs):
                assert not route.risky
                np.testing.assert_array_equal(route.path, np.stack([a, b]))
            bound = rules.route_length_bound(known, a, b, cs)
            if np.isfinite(bound):
                assert route.path is not None and route.length <= bound


@pytest.mark.parametrize("seed", range(3))
def test_chained_length_bounds_bound_the_route(seed):
    """The memo's bound, carried from start to start as the map is revealed, stays above."""
    rng = np.random.default_rng(seed)
    for _ in range(10):
        h, w = (int(v) for v in rng.integers(8, 25, size=2))
        truth = np.where(rng.random((h, w)) < 0.2, rules.OCCUPIED, rules.FREE).astype(np.int8)
        known = np.where(rng.random((h, w)) < 0.5, truth, rules.UNKNOWN).astype(np.int8)
        goal = rng.uniform(0.0, [w, h])
        pos, memo = rng.uniform(0.0, [w, h]), {}
        for _ in range(15):
            known = np.where(rng.random((h, w)) < 0.1, truth, known).astype(np.int8)
            pos = np.clip(pos + rng.uniform(-1.5, 1.5, size=2), 0.0, [w - 1e-6, h - 1e-6])
            bound = rules.route_length_bound(known, pos, goal, 1.0, memo)
            route = rules.route_choice(known, pos, goal, 1.0, float(rng.uniform(0.0, 2.0)))
            if np.isfinite(bound):
                assert route.path is not None and route.length <= bound
