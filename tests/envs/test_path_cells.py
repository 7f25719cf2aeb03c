"""The cells a waypoint path is checked against: the cells of its quarter-cell samples,
segment by segment (``sight.path_samples``'s rule, written out below), whatever the path."""

import numpy as np

from epizoo.core import planning, sight
from epizoo.core.fastnp import unit_steps
from epizoo.envs.actions import _path_cells


def samples_by_segment(path: np.ndarray, cs: float) -> np.ndarray:
    """Every segment sampled every quarter cell after the start point (the rule)."""
    pts = [path[:1]]
    for a, b in zip(path[:-1], path[1:], strict=False):
        n = max(1, int(np.ceil(np.hypot(*(b - a)) / (0.25 * cs))))
        pts.append(a + (b - a) * unit_steps(n + 1)[1:, None])
    return np.vstack(pts)


def test_path_cells_are_the_cells_of_the_paths_samples():
    rng = np.random.default_rng(11)
    shape, cs = (40, 30), 0.5
    for _ in range(400):
        points = int(rng.integers(2, 6))
        path = rng.uniform(-1.0, 21.0, (points, 2))  # some samples off the grid: clipped
        if rng.random() < 0.2:
            path[1] = path[0]  # a zero-length segment
        samples = samples_by_segment(path, cs)
        np.testing.assert_array_equal(sight.path_samples(path, cs), samples)  # points too
        expected = planning.cell_of(samples, cs, shape)
        got = _path_cells(path, cs, shape)
        # the same cells in the same order (points and rounding alike), not just the same set
        np.testing.assert_array_equal(got, expected)
    assert _path_cells(None, cs, shape).shape == (0, 2)
    one = np.array([[3.0, 4.0]])  # a path of one point: that point alone
    np.testing.assert_array_equal(sight.path_samples(one, cs), one)
