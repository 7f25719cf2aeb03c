"""The Ch. 5 mTSP GA: encoding, operators and refinements on hand-worked instances.

OR-Tools is not needed here (the ``ref`` comparison lives in ``bench/mtsp_ga.py``);
the optimum of tiny instances comes from brute force.
"""

import itertools

import numpy as np
import pytest

from epizoo.policies import mtsp_ga as ga


def _line_instance():
    # Tasks on the x axis at 1, 2, 3, 4; robot 0 from (0,0) to (5,0); robot 1 from and to (0,1).
    tasks = np.array([[1.0, 0], [2, 0], [3, 0], [4, 0]])
    return ga.Instance.euclidean([[0, 0], [0, 1]], [[5, 0], [0, 1]], tasks)


def test_encoding_is_the_successor_chain_of_fig_5_3():
    inst = _line_instance()  # m = 4, n = 2: END = 6
    routes = [[2, 0], []]
    succ = ga.encode(inst, routes)
    assert succ.tolist() == [6, 6, 0, 6, 2, 6]  # robot 0 (column 4) -> 2 -> 0 -> END
    assert ga.decode(inst, succ) == routes
    with pytest.raises(ValueError, match="cycle"):
        ga.decode(inst, np.array([1, 0, 6, 6, 0, 6]))


def test_route_lengths_and_makespan_by_hand():
    inst = _line_instance()
    routes = [[0, 1, 2, 3], []]
    assert ga.route_length(inst, 0, routes[0]) == pytest.approx(5.0)
    assert ga.route_length(inst, 1, []) == 0.0  # start = end, no task: stays
    assert ga.makespan(inst, routes) == pytest.approx(5.0)
    slow = ga.Instance(inst.dist, 2, 4, np.array([0.5, 1.0]))
    assert ga.makespan(slow, routes) == pytest.approx(10.0)  # tour time = length / speed


def test_nearest_neighbour_and_two_opt_untangle_a_route():
    inst = _line_instance()
    assert ga.nearest_neighbour(inst, 0, [3, 1, 0, 2]) == [0, 1, 2, 3]
    # 0 -> 2 -> 1 -> 3: length 1 + 2 + 1 + 2 + 1 = 7; 2-opt reverses [2, 1] to reach 5.
    assert ga.two_opt(inst, 0, [0, 2, 1, 3]) == [0, 1, 2, 3]
    assert ga.refine_route(inst, 0, [3, 2, 1, 0]) == [0, 1, 2, 3]


def test_balance_moves_work_off_the_critical_route():
    # Two robots at the same depot (0,0) -> (0,0); tasks at (10,0) and (0,10).
    inst = ga.Instance.euclidean([[0, 0], [0, 0]], [[0, 0], [0, 0]], [[10, 0], [0, 10]])
    out = ga.balance(inst, [[0, 1], []])
    assert sorted(map(len, out)) == [1, 1]
    assert ga.makespan(inst, out) == pytest.approx(20.0)
    # A robot that may not take tasks keeps none.
    out = ga.balance(inst, [[0, 1], []], eligible=np.array([True, False]))
    assert out[1] == []


def test_erx_child_of_identical_parents_is_that_parent_and_children_are_valid():
    inst = ga.Instance.euclidean(*np.random.default_rng(0).uniform(0, 10, (3, 3, 2))[:2],
                                 np.random.default_rng(1).uniform(0, 10, (9, 2)))
    rng = np.random.default_rng(2)
    a = ga.random_routes(inst, rng)
    b = ga.random_routes(inst, rng)
    for _ in range(20):
        assert ga.erx_crossover(inst, a, a, rng) == a
        child = ga.erx_crossover(inst, a, b, rng)
        ga.check_routes(inst, child)


def test_mutations_move_tasks_within_or_across_robots():
    rng = np.random.default_rng(0)
    routes = [[0, 1, 2], [3, 4], []]
    for _ in range(30):
        inside = ga.jump_mutation(routes, rng, across=False)
        assert list(map(sorted, inside)) == list(map(sorted, routes))  # same owners
        across = ga.jump_mutation(routes, rng, across=True)
        assert sum(map(len, across)) == 5 and across != routes
        assert list(map(len, across)) != [3, 2, 0]
        s_in = ga.swap_mutation(routes, rng, across=False)
        assert list(map(sorted, s_in)) == list(map(sorted, routes))
        s_x = ga.swap_mutation(routes, rng, across=True)
        assert list(map(len, s_x)) == [3, 2, 0] and s_x[:2] != routes[:2]
        kept = ga.jump_mutation(routes, rng, across=True, eligible=np.array([True, True, False]))
        assert kept[2] == []


def _brute_force(inst):
    """Exact min-max over 2 robots: every task order split at every point."""
    best = np.inf
    m = inst.n_tasks
    for perm in itertools.permutations(range(m)):
        for k in range(m + 1):
            best = min(best, ga.makespan(inst, [list(perm[:k]), list(perm[k:])]))
    return best


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_ga_finds_the_optimum_of_tiny_instances(seed):
    rng = np.random.default_rng(seed)
    inst = ga.Instance.euclidean(rng.uniform(0, 20, (2, 2)), rng.uniform(0, 20, (2, 2)),
                                 rng.uniform(0, 20, (6, 2)))
    res = ga.ga_plan(inst, np.random.default_rng(seed), population=8, generations=5)
    ga.check_routes(inst, res.routes)
    assert res.makespan == pytest.approx(_brute_force(inst), rel=1e-9)
    assert res.history == sorted(res.history, reverse=True)  # elitism: never worse


def test_ga_is_deterministic_given_the_rng_and_respects_eligibility():
    rng = np.random.default_rng(5)
    inst = ga.Instance.euclidean(rng.uniform(0, 30, (3, 2)), rng.uniform(0, 30, (3, 2)),
                                 rng.uniform(0, 30, (12, 2)))
    a = ga.ga_plan(inst, np.random.default_rng(1), population=6, generations=4)
    b = ga.ga_plan(inst, np.random.default_rng(1), population=6, generations=4)
    assert a.routes == b.routes
    c = ga.ga_plan(inst, np.random.default_rng(1), population=6, generations=4,
                   eligible=np.array([True, False, True]))
    assert c.routes[1] == [] and sorted(sum(c.routes, [])) == list(range(12))
    warm = ga.ga_plan(inst, np.random.default_rng(1), population=6, generations=0,
                      warm_start=[a.routes])
    assert warm.makespan <= a.makespan + 1e-9


def test_bad_inputs_are_named():
    inst = _line_instance()
    with pytest.raises(ValueError, match="population=1"):
        ga.ga_plan(inst, np.random.default_rng(0), population=1)
    with pytest.raises(ValueError, match="p_mutation=2"):
        ga.ga_plan(inst, np.random.default_rng(0), p_mutation=2)
    with pytest.raises(ValueError, match="speed"):
        ga.Instance.euclidean([[0, 0]], [[1, 1]], [[2, 2]], speed=0.0)
    with pytest.raises(ValueError, match="visit tasks"):
        ga.check_routes(inst, [[0, 1], [1]])
