"""Sensor.sense against its definition: every cell whose centre lies within r_s of the
robot, and inside the map, takes its true value in that robot's map (no line of sight)."""

import numpy as np
import pytest

from epizoo.core.sensing import UNKNOWN, Sensor


def _disc(pos: np.ndarray, shape: tuple[int, int], radius: float, cs: float) -> np.ndarray:
    """(H, W) bool: the cells a robot at ``pos`` senses, by the definition."""
    ys, xs = (np.mgrid[0:shape[0], 0:shape[1]] + 0.5) * cs
    return (ys - pos[1]) ** 2 + (xs - pos[0]) ** 2 <= radius ** 2


def _positions(rng: np.random.Generator, E: int, n: int, width: float, height: float):
    pos = np.column_stack([rng.uniform(0, width, E * n), rng.uniform(0, height, E * n)])
    # corners, edges and cell borders: where a window reaches past the map
    edges = [(0.0, 0.0), (width, height), (0.0, height / 2), (width / 2, 0.0),
             (width - 1e-9, 3.0), (2.0, 2.0), (width / 2, height)]
    for k, p in enumerate(edges[:len(pos)]):
        pos[(k * 7) % len(pos)] = p
    return pos.reshape(E, n, 2)


@pytest.mark.parametrize("radius, cs", [(5.0, 1.0), (3.2, 0.5), (1.0, 1.0)])
def test_sense_writes_the_disc_of_every_robot(radius, cs):
    rng = np.random.default_rng(7)
    E, n, H, W = 4, 3, 23, 31
    truth = rng.random((E, H, W)) < 0.3
    sensor = Sensor(truth, n, radius, cs)
    expect_known = np.full((E, n, H, W), UNKNOWN, dtype=np.int8)
    expect_sensed = np.zeros((E, n, H, W), dtype=bool)
    for _ in range(6):
        pos = _positions(rng, E, n, W * cs, H * cs)
        before = expect_known.copy()
        for e in range(E):
            for i in range(n):
                disc = _disc(pos[e, i], (H, W), radius, cs)
                expect_known[e, i][disc] = truth[e][disc]
                expect_sensed[e, i] |= disc
        gained = sensor.sense(pos)
        assert np.array_equal(sensor.known, expect_known)
        assert np.array_equal(sensor.sensed_by, expect_sensed)
        assert np.array_equal(sensor.covered, expect_sensed.any(axis=1))
        assert np.array_equal(gained, ((before == UNKNOWN) & (expect_known != UNKNOWN))
                              .sum(axis=(-2, -1)))


def test_sense_of_some_worlds_leaves_the_others_alone():
    rng = np.random.default_rng(8)
    E, n, H, W = 5, 2, 17, 19
    truth = rng.random((E, H, W)) < 0.4
    all_at_once, some = Sensor(truth, n, 4.0, 1.0), Sensor(truth, n, 4.0, 1.0)
    pos = _positions(rng, E, n, W, H)
    worlds = np.array([1, 3, 4])
    gained = some.sense(pos[worlds], worlds)
    full = all_at_once.sense(pos)
    assert np.array_equal(gained, full[worlds])
    assert np.array_equal(some.known[worlds], all_at_once.known[worlds])
    assert np.array_equal(some.sensed_by[worlds], all_at_once.sensed_by[worlds])
    assert np.array_equal(some.covered[worlds], all_at_once.covered[worlds])
    assert (some.known[[0, 2]] == UNKNOWN).all() and not some.covered[[0, 2]].any()


def test_a_sensor_of_one_world_matches_its_row_of_a_batch():
    rng = np.random.default_rng(9)
    E, n, H, W = 3, 4, 20, 20
    truth = rng.random((E, H, W)) < 0.3
    batch = Sensor(truth, n, 5.0, 1.0)
    singles = [Sensor(truth[e:e + 1], n, 5.0, 1.0) for e in range(E)]
    for _ in range(4):
        pos = _positions(rng, E, n, W, H)
        gained = batch.sense(pos)
        for e, one in enumerate(singles):
            assert np.array_equal(one.sense(pos[e]), gained[e])
            assert np.array_equal(one.known[0], batch.known[e])
