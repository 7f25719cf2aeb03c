"""The bounded, shared searches of epizoo.core.planning give the full searches' answers.

``distance_field_within`` and ``shortest_path_within`` exist only to be faster; a
planner swapping them in must get the same numbers bit for bit, so they are compared
against ``distance_field``/``shortest_path`` and scipy's undirected search on random
maps (walls, open fields with one wall, tiny grids), every bound and cell size.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.sparse.csgraph import dijkstra

from epizoo.core import paths, planning, sight


def random_masks(seed: int, n: int):
    rng = np.random.default_rng(seed)
    for trial in range(n):
        h, w = (int(v) for v in rng.integers(2, 30, size=2))
        trav = rng.random((h, w)) > rng.uniform(0.0, 0.45)
        if trial % 3 == 0:  # open with one wall and a gap: long detours, many ties
            trav[:] = True
            trav[rng.integers(h), :] = False
            trav[rng.integers(h), rng.integers(w)] = True
        yield rng, trav


@pytest.mark.parametrize("seed", range(4))
def test_directed_search_graph_replays_the_undirected_search(seed):
    for rng, trav in random_masks(seed, 40):
        src = int(rng.integers(trav.size))
        d1, p1 = dijkstra(paths._build_grid_graph(trav), directed=False, indices=src,
                          return_predecessors=True)
        d2, p2 = dijkstra(paths._build_search_graph(trav), directed=True, indices=src,
                          return_predecessors=True)
        np.testing.assert_array_equal(d1, d2)
        np.testing.assert_array_equal(p1, p2)


@pytest.mark.parametrize("seed", range(4))
def test_distance_field_within_is_the_field_within_the_bound(seed):
    for rng, trav in random_masks(seed, 40):
        cs = float(rng.choice([1.0, 0.5, 0.3]))
        goal = (int(rng.integers(trav.shape[0])), int(rng.integers(trav.shape[1])))
        full = paths.distance_field(trav, goal, cs)
        limit = float(rng.uniform(0.0, 30.0)) * cs
        near = paths.distance_field_within(trav, goal, cs, limit)
        seen = np.isfinite(near)
        np.testing.assert_array_equal(near[seen], full[seen])
        assert (full[~seen] > limit).all()
        np.testing.assert_array_equal(paths.distance_field_within(trav, goal, cs, np.inf),
                                      full)


@pytest.mark.parametrize("seed", range(4))
def test_shortest_path_within_is_the_shortest_path(seed):
    for rng, trav in random_masks(seed, 40):
        cs = float(rng.choice([1.0, 0.5, 0.3]))
        size = np.array([trav.shape[1], trav.shape[0]]) * cs
        for _ in range(4):
            a, b = rng.uniform(0.0, size), rng.uniform(0.0, size)
            want = paths.shortest_path(trav, a, b, cs)
            got = paths.shortest_path_within(trav, a, b, cs, float(rng.uniform(0, 20)) * cs)
            if want is None:
                assert got is None
            else:
                np.testing.assert_array_equal(got, want)


def _walls_to_go_round(seed: int, n: int):
    """Open maps with one wall from the top edge, of every length: the two sides' points
    below pass round its end, detours from none to several octile distances long."""
    rng = np.random.default_rng(seed)
    for _ in range(n):
        h, w = (int(v) for v in rng.integers(8, 30, size=2))
        trav = np.ones((h, w), dtype=bool)
        trav[: int(rng.integers(1, h)), int(rng.integers(1, w - 1))] = False
        yield rng, trav


def _full_search_path(trav: np.ndarray, a: np.ndarray, b: np.ndarray, cs: float):
    """shortest_path's rule written out: scipy's undirected search over the whole grid,
    the traced cell path between the two points, then smooth_path on it; and the goal
    cell's distance in cells (0 for a free straight line)."""
    start, goal = (paths._cell_or_none(p, cs, trav) for p in (a, b))
    if start is None or goal is None:
        return None, np.inf
    if sight.line_is_free(trav, a, b, cs):
        return np.stack([a, b]), 0.0
    src, dst = (int(np.ravel_multi_index(c, trav.shape)) for c in (start, goal))
    dist, pred = dijkstra(paths._build_grid_graph(trav), directed=False, indices=src,
                          return_predecessors=True)
    cells = paths._trace(pred, src, dst)
    if cells is None:
        return None, np.inf
    rc = np.stack(np.unravel_index(cells, trav.shape), axis=-1)
    raw = np.vstack([a, planning.center_of(rc[1:-1], cs).reshape(-1, 2), b])
    return sight.smooth_path(trav, raw, cs), float(dist[dst])


@pytest.mark.parametrize("seed", range(4))
def test_shortest_path_is_the_full_searchs_path(seed):
    """shortest_path searches as far as 1.2, then 1.5 octile distances (plus a few
    cells), then everywhere, and its smoothing skips the start-to-goal test already
    made: none of that may change a path, whichever search reaches the goal."""
    reached_by = {"first": 0, "second": 0, "everywhere": 0}
    for rng, trav in [*random_masks(100 + seed, 40), *_walls_to_go_round(100 + seed, 80)]:
        cs = float(rng.choice([1.0, 0.5, 0.3]))
        size = np.array([trav.shape[1], trav.shape[0]]) * cs
        for _ in range(8):
            a, b = rng.uniform(0.0, size), rng.uniform(0.0, size)
            want, cells = _full_search_path(trav, a, b, cs)
            got = paths.shortest_path(trav, a, b, cs)
            if want is None:
                assert got is None
                continue
            np.testing.assert_array_equal(got, want)
            if len(want) > 2:  # a search ran: which of the bounds reached the goal
                dx, dy = np.abs(b - a)
                octile = max(dx, dy) + (np.sqrt(2) - 1) * min(dx, dy)
                first, second = ((slack * octile + extra * cs) / cs
                                 for slack, extra in paths._PATH_SLACKS)
                reached_by["first" if cells <= first else
                           "second" if cells <= second else "everywhere"] += 1
    assert min(reached_by.values()) >= 5, reached_by
