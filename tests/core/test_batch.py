"""WorldBatch: E worlds stepped together are the same worlds stepped one by one."""

from __future__ import annotations

import copy
import pickle

import numpy as np
import pytest

from epizoo.config import make_scenario
from epizoo.core import comm, fastnp
from epizoo.core.batch import BOUND, RowStacks, WorldBatch, same_objects
from epizoo.core.world import build_world

FIELDS = (*BOUND, "known", "sensed_by", "covered")
# Obstacles, UGVs and UAVs, walls that hide robots and tasks, faults early in the episode.
SCENARIOS = {
    "plain": dict(n_robots=4, width=20.0, height=20.0, n_obstacles=(4, 6), n_tasks=3),
    "hetero_sight": dict(scenario="hetero", width=24.0, height=24.0, line_of_sight=True,
                         n_faults=1, fault_window=(0.0, 0.05)),
    # Work drained per robot present (Ch. 2), short tasks so that some complete.
    "proportional": dict(n_robots=4, width=16.0, height=16.0, n_tasks=4, progress="proportional",
                         work=3.0),
    "no_tasks": dict(n_robots=3, width=16.0, height=16.0, n_tasks=0),
    "one_robot": dict(n_robots=1, width=16.0, height=16.0, n_tasks=1, required_robots=(1, 1)),
}


def scenario(name: str):
    kw = dict(SCENARIOS[name])
    return make_scenario(kw.pop("scenario", "multi_task"), **kw)


def assert_same_world(a, b) -> None:
    for name in FIELDS:
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)
    assert (a.time, a.steps, a.coverage()) == (b.time, b.steps, b.coverage())
    np.testing.assert_array_equal(a.tasks.remaining, b.tasks.remaining)
    assert [g.tolist() for g in a.groups] == [g.tolist() for g in b.groups]


def velocities(rng: np.random.Generator, shape: tuple[int, ...]) -> np.ndarray:
    """Headings held for a while, fast enough to run UGVs into walls (and slide)."""
    return rng.normal(0.0, 4.0, size=shape)


@pytest.mark.parametrize("name", sorted(SCENARIOS))
def test_batched_worlds_equal_worlds_stepped_alone(name: str) -> None:
    spec, seeds = scenario(name), [3, 4, 5, 6]
    batched = [build_world(spec, s) for s in seeds]
    alone = [build_world(spec, s) for s in seeds]
    batch = WorldBatch(batched)
    rng = np.random.default_rng(0)
    slid = 0
    for t in range(120):
        if t % 15 == 0:
            v = velocities(rng, (len(seeds), spec.robots.n_robots, 2))
        events = batch.step(v)
        for e, w in enumerate(alone):
            target = w.positions + v[e] * spec.world.dt
            ev = w.step(v[e])
            slid += int((np.abs(w.positions - target) > 0.2).any())
            for key, value in ev.items():
                np.testing.assert_array_equal(events[e][key], value, err_msg=key)
            assert_same_world(batched[e], w)
    assert slid > 0  # blocked moves were exercised
    if spec.tasks.n_tasks and name == "proportional":
        assert any(w.tasks.done.any() for w in alone)  # tasks completed in the batch too


def test_stepping_some_worlds_leaves_the_others_as_they_were() -> None:
    spec = scenario("plain")
    batched = [build_world(spec, s) for s in range(3)]
    alone = [build_world(spec, s) for s in range(3)]
    batch = WorldBatch(batched)
    rng = np.random.default_rng(1)
    for t in range(60):
        some = np.array([e for e in range(3) if (t + e) % 3])  # each world skips some steps
        v = velocities(rng, (len(some), spec.robots.n_robots, 2))
        events = batch.step(v, some)
        for k, e in enumerate(some):
            ev = alone[e].step(v[k])
            np.testing.assert_array_equal(events[k]["cells_gained"], ev["cells_gained"])
        for e in range(3):
            assert_same_world(batched[e], alone[e])


def test_replace_puts_a_new_world_in_the_row_and_detaches_the_old_one() -> None:
    spec = scenario("plain")
    worlds = [build_world(spec, s) for s in range(2)]
    batch = WorldBatch(worlds)
    batch.step(np.ones((2, spec.robots.n_robots, 2)))
    old, new, twin = worlds[1], build_world(spec, 9), build_world(spec, 9)
    before = copy.deepcopy(old)
    batch.replace(1, new)
    assert batch.worlds[1] is new and new.positions.base is not None
    assert_same_world(old, before)  # its state survives, in a batch of its own
    old.step(np.zeros((spec.robots.n_robots, 2)))  # and it steps alone
    for _ in range(20):
        v = np.full((2, spec.robots.n_robots, 2), 1.5)
        batch.step(v)
        twin.step(v[1])
    assert_same_world(new, twin)


def test_a_world_of_a_batch_refuses_to_step_alone_and_copies_step_alone() -> None:
    spec = scenario("plain")
    worlds = [build_world(spec, s) for s in range(2)]
    WorldBatch(worlds)
    with pytest.raises(RuntimeError, match="row 0 of a batch of 2"):
        worlds[0].step(np.zeros((spec.robots.n_robots, 2)))
    for clone in (copy.deepcopy(worlds[0]), pickle.loads(pickle.dumps(worlds[0]))):
        assert_same_world(clone, worlds[0])
        clone.step(np.ones((spec.robots.n_robots, 2)))  # its own batch: the original stays
        assert worlds[0].steps == 0 and clone.steps == 1


def test_worlds_of_other_shapes_cannot_join() -> None:
    a = build_world(scenario("plain"), 0)
    b = build_world(make_scenario("multi_task", n_robots=3, width=20.0, height=20.0), 0)
    with pytest.raises(ValueError, match=r"\(robots, grid, tasks\) = \(3,"):
        WorldBatch([a, b])


def test_components_of_a_stack_equal_each_graphs_components() -> None:
    rng = np.random.default_rng(7)
    for n in (1, 2, 3, 5, 8, 13):
        # Sparse random graphs and paths in shuffled order (the longest hop chains).
        graphs = []
        for _ in range(40):
            a = rng.random((n, n)) < 0.15
            graphs.append((a | a.T) & ~np.eye(n, dtype=bool))
            order, chain = rng.permutation(n), np.zeros((n, n), dtype=bool)
            chain[order[:-1], order[1:]] = True
            graphs.append(chain | chain.T)
        stacked = comm.components_many(np.stack(graphs))
        for adj, labels in zip(graphs, stacked, strict=True):
            np.testing.assert_array_equal(labels, comm.components(adj))


def test_cached_partitions_and_pairs_equal_a_fresh_computation() -> None:
    """A single world's merge reads its components, groups and same/apart pairs from a
    cache keyed by the link pattern: every answer, first asked or repeated, must be
    the one computed afresh, and the shared arrays read-only (no caller can corrupt
    the next world's answer)."""
    rng = np.random.default_rng(3)
    for n in (1, 2, 3, 5, 8):
        for _ in range(60):
            a = rng.random((n, n)) < 0.3
            adj = (a | a.T) & ~np.eye(n, dtype=bool)
            for _ in range(2):  # the second time from the cache
                labels, groups = comm.partition(adj)
                np.testing.assert_array_equal(labels, comm.components(adj))
                want = comm.groups(comm.components(adj))
                assert [g.tolist() for g in groups] == [g.tolist() for g in want]
                same, apart = comm.component_pairs(labels)
                np.testing.assert_array_equal(same, labels[:, None] == labels[None, :])
                np.testing.assert_array_equal(apart, ~same)
                for arr in (labels, *groups, same, apart):
                    assert not arr.flags.writeable
    # Labels of other widths or lengths with the same bytes are other keys.
    same4, _ = comm.component_pairs(np.array([0, 0, 1, 0], dtype=np.int32))
    same2, _ = comm.component_pairs(np.array([0, 1], dtype=np.int64))
    assert same4.shape == (4, 4) and same2.shape == (2, 2) and not same2[0, 1]


def test_fastnp_helpers_equal_the_numpy_calls_they_replace() -> None:
    rng = np.random.default_rng(4)
    for shape in ((0,), (5,), (3, 4), (2, 3, 4)):
        b = rng.random(shape) < 0.4
        x = rng.normal(size=shape)
        assert fastnp.any_true(b) is bool(b.any())
        assert fastnp.all_true(b) is bool(b.all())
        assert fastnp.all_true(np.ones(shape, dtype=bool)) is True
        np.testing.assert_array_equal(fastnp.flat_nonzero(b), np.flatnonzero(b))
        for axis in range(-len(shape), 0):
            for got, want in ((fastnp.total(x, axis), x.sum(axis=axis)),
                              (fastnp.total(b, axis), b.sum(axis=axis)),
                              (fastnp.any_along(b, axis), b.any(axis=axis)),
                              (fastnp.all_along(b, axis), b.all(axis=axis))):
                assert got.dtype == want.dtype
                np.testing.assert_array_equal(got, want)  # bit for bit
            if x.size:
                np.testing.assert_array_equal(fastnp.max_along(x, axis), x.max(axis=axis))
    assert not fastnp.index_range(4).flags.writeable
    assert not fastnp.zeros_of((2, 3)).flags.writeable


@pytest.mark.parametrize("cell_size", [1.0, 0.5, 2.0, 0.25, 0.3, 0.7])
def test_cells_of_equals_clipped_floor_division(cell_size: float) -> None:
    # Powers of two take the truncation route, the others floor_divide: both must give
    # the cells of clip(x // cell_size), at cell borders and below 0 too.
    rng = np.random.default_rng(5)
    borders = np.arange(-20, 120) * cell_size
    x = np.concatenate([rng.uniform(-5.0, 60.0, 20_000), borders, borders + 1e-12,
                        borders - 1e-12, [-0.0, -1e-300, 1e-300]])
    x = x[:len(x) // 2 * 2].reshape(-1, 2)
    for last in (49, np.array([49, 39])):
        want = np.clip((x // cell_size).astype(int), 0, last)
        np.testing.assert_array_equal(fastnp.cells_of(x, cell_size, last), want)


def test_batched_merges_carry_the_registered_knowledge_columns() -> None:
    """Columns registered in ``kb_extra`` (the epistemic layer's plans, arcs, macros)
    merge with the same newest-wins rule in a batch as in a world alone."""
    spec, seeds = scenario("plain"), [11, 12, 13]
    n = spec.robots.n_robots
    batched = [build_world(spec, s) for s in seeds]
    alone = [build_world(spec, s) for s in seeds]
    rng = np.random.default_rng(3)
    for a, b in zip(batched, alone, strict=True):
        for col in (rng.integers(0, 50, size=(n, n)), rng.random((n, n))):
            a.kb_extra.append(col.copy())
            b.kb_extra.append(col.copy())
    batch = WorldBatch(batched)
    merged = 0
    for t in range(80):
        v = velocities(rng, (len(seeds), n, 2)) * (0.2 if t % 20 < 10 else 1.0)
        batch.step(v)
        for e, w in enumerate(alone):
            w.step(v[e])
            assert_same_world(batched[e], w)
            for x, y in zip(batched[e].kb_extra, w.kb_extra, strict=True):
                np.testing.assert_array_equal(x, y)
            merged += len(w.groups)
            for col in w.kb_extra:  # new values each step, so merges move them around
                col[np.arange(n), np.arange(n)] += 1
            for col in batched[e].kb_extra:
                col[np.arange(n), np.arange(n)] += 1
    assert merged > 0


class _Owner:
    def __init__(self, value: np.ndarray) -> None:
        self.value = value


def test_row_stacks_hand_back_their_stack_only_while_the_owners_hold_its_rows() -> None:
    owners = [_Owner(np.full(3, float(k))) for k in range(4)]
    rows = RowStacks()
    first = rows.stack("v", [o.value for o in owners])
    assert first.shape == (4, 3) and not np.shares_memory(first, owners[0].value)
    rows.adopt("v", first, owners, "value")
    assert all(np.shares_memory(o.value, first) for o in owners)
    assert rows.stack("v", [o.value for o in owners]) is first
    assert rows.reusable("v", [o.value for o in owners], (4, 3)) is first
    owners[0].value[:] = 9.0  # an owner writing into its row writes into the stack
    assert (first[0] == 9.0).all()
    assert rows.reusable("v", [o.value for o in owners], (4, 4)) is not first  # shape
    owners[2].value = np.zeros(3)  # an owner that replaced its array: a new stack
    fresh = rows.reusable("v", [o.value for o in owners], (4, 3))
    assert fresh is not first and not np.shares_memory(fresh, first)
    again = rows.stack("v", [o.value for o in owners])
    assert again is not first and (again[2] == 0.0).all() and (again[0] == 9.0).all()
    assert not same_objects([1, 2], [1]) and same_objects([], [])


@pytest.mark.parametrize("std", [0.1, 0.05 * np.sqrt(0.5), 1e-3, 0.0])
def test_noise_drawn_into_rows_equals_each_worlds_normal_draws(std: float) -> None:
    # WorldBatch.step draws each world's standard normals into its row and scales them:
    # the same floats, and the same streams, as Generator.normal(0, std) world by world.
    streams = [np.random.default_rng(seed) for seed in range(6)]
    copies = [np.random.default_rng(seed) for seed in range(6)]
    for _ in range(30):
        rows = np.empty((6, 4, 2))
        for rng, row in zip(copies, rows, strict=True):
            rng.standard_normal(out=row)
        want = np.stack([rng.normal(0.0, std, size=(4, 2)) for rng in streams])
        assert (rows * std + 0.0).tobytes() == want.tobytes()
    assert [r.random() for r in streams] == [r.random() for r in copies]
