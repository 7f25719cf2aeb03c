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

from epizoo.core import paths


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
