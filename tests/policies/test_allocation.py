"""Tests for epizoo.policies.allocation and epizoo.policies.ga with hand-worked expectations."""

from __future__ import annotations

import math

import numpy as np
import pytest

from epizoo.policies import allocation as alloc
from epizoo.policies.allocation import (
    Problem,
    auction,
    bundle_cost,
    gossip_auction,
    gossip_delays,
    minimize_makespan,
    schedule,
    split_robots,
    ssi_bundle,
)
from epizoo.policies.ga import (
    GAResult,
    brute_force_allocate,
    feasible_solution,
    ga_allocate,
    val,
)

UGV, UAV = 0, 1


def sync_problem() -> Problem:
    """3 robots, 3 tasks, explicit (non-Euclidean) distances; robot 2 idles, task 2 is free."""
    return Problem(start_dist=[[2, 5, 9], [4, 1, 9], [1, 1, 1]],
                   task_dist=[[0, 3, 9], [3, 0, 9], [9, 9, 0]],
                   speed=[1, 2, 1], kinds=[UGV, UAV, UGV],
                   requirement=[[1, 1], [1, 0], [1, 0]], work=[1, 2, 0], reward=[1, 1, 1],
                   ready=[0, 1, 5])


def line_problem(xs, kinds, task_xs, requirement, **kw) -> Problem:
    """Robots and tasks on the x axis, speed 1 unless given."""
    robot_pos = np.c_[np.asarray(xs, float), np.zeros(len(xs))]
    task_pos = np.c_[np.asarray(task_xs, float), np.zeros(len(task_xs))]
    speed = kw.pop("speed", np.ones(len(xs)))
    return Problem.euclidean(robot_pos, task_pos, speed, kinds, requirement, **kw)


def random_problem(rng: np.random.Generator, n_robots=4, n_tasks=3) -> Problem:
    kinds = np.array([UGV, UAV] * (n_robots // 2) + [UGV] * (n_robots % 2))
    req = rng.integers(0, 2, size=(n_tasks, 2))
    req[req.sum(axis=1) == 0, UGV] = 1
    return Problem.euclidean(rng.random((n_robots, 2)) * 10, rng.random((n_tasks, 2)) * 10,
                             rng.uniform(0.5, 2.0, n_robots), kinds, req,
                             work=rng.random(n_tasks) * 3, reward=np.full(n_tasks, 20.0))


def random_bundles(rng: np.random.Generator, p: Problem) -> list[list[int]]:
    held = [[t for t in range(p.n_tasks) if rng.random() < 0.5] for _ in range(p.n_robots)]
    return [list(rng.permutation(h).astype(int)) for h in held]


def assert_valid(p: Problem, bundles) -> None:
    """Capabilities met exactly, no robot twice on a task, and a deadlock-free schedule."""
    for b in bundles:
        assert len(set(b)) == len(b)
    for t in range(p.n_tasks):
        holders = [r for r, b in enumerate(bundles) if t in b]
        counts = np.bincount(p.kinds[holders], minlength=2)[:2]
        assert counts.tolist() == p.requirement[t].tolist(), (t, bundles)
    assert schedule(p, bundles).feasible


# --- Problem ------------------------------------------------------------------------------

def test_euclidean_builds_distances_and_defaults():
    p = Problem.euclidean([[0, 0], [3, 4]], [[0, 0], [6, 8]], 2.0, [UGV, UAV], [[1, 0], [0, 1]])
    # |(3,4)-(6,8)| = 5, |(0,0)-(6,8)| = 10.
    np.testing.assert_allclose(p.start_dist, [[0, 10], [5, 5]])
    np.testing.assert_allclose(p.task_dist, [[0, 10], [10, 0]])
    assert p.speed.tolist() == [2, 2] and p.work.tolist() == [0, 0]
    assert p.reward.tolist() == [1, 1] and p.ready.tolist() == [0, 0]
    assert (p.n_robots, p.n_tasks) == (2, 2)


@pytest.mark.parametrize("field, value", [
    ("task_dist", np.zeros((2, 3))), ("speed", [1.0, 0.0]), ("kinds", [0.5, 1]),
    ("requirement", [[1, -1], [0, 1]]), ("work", [1.0]), ("ready", [0.0, np.inf]),
    ("start_dist", np.zeros(3)),
])
def test_problem_rejects_bad_fields(field, value):
    good = dict(start_dist=np.ones((2, 2)), task_dist=np.zeros((2, 2)), speed=[1, 1],
                kinds=[0, 1], requirement=[[1, 0], [0, 1]], work=[0, 0], reward=[1, 1])
    with pytest.raises(ValueError, match=field):
        Problem(**{**good, field: value})


def test_problem_arrays_are_read_only():
    p = sync_problem()
    with pytest.raises(ValueError):
        p.speed[0] = 5.0


# --- schedule -----------------------------------------------------------------------------

def test_schedule_synchronises_arrivals():
    p = sync_problem()
    s = schedule(p, [[0, 1], [0], []])
    # Task 0 needs robots 0 and 1: r0 arrives 0 + 2/1 = 2, r1 arrives 1 + 4/2 = 3 -> starts 3,
    # ends 3 + 1 = 4. r1 is done at 4. r0 reaches task 1 at 4 + 3/1 = 7, ends 7 + 2 = 9.
    # Robot 2 holds nothing: finishes at ready = 5. Nobody holds task 2: nan.
    np.testing.assert_allclose(s.start, [3, 7, np.nan])
    np.testing.assert_allclose(s.finish, [4, 9, np.nan])
    np.testing.assert_allclose(s.robot_finish, [9, 4, 5])
    assert s.makespan == 9 and s.feasible


def test_schedule_deadlock_is_infeasible():
    p = sync_problem()
    s = schedule(p, [[0, 1], [1, 0], [2]])
    # r0 waits at task 0 for r1, r1 waits at task 1 for r0. Robot 2 is unaffected:
    # 5 + 1/1 = 6 with no work.
    assert not s.feasible and s.makespan == math.inf
    assert s.start[:2].tolist() == [math.inf, math.inf]
    assert s.robot_finish.tolist() == [math.inf, math.inf, 6.0]
    assert s.start[2] == 6.0


def test_schedule_empty_and_bad_bundles():
    p = sync_problem()
    s = schedule(p, [[], [], []])
    assert s.robot_finish.tolist() == [0, 1, 5] and s.makespan == 5 and s.feasible
    with pytest.raises(ValueError, match="bundles"):
        schedule(p, [[0, 0], [], []])
    with pytest.raises(ValueError, match="bundles"):
        schedule(p, [[3], [], []])
    with pytest.raises(ValueError, match="bundles"):
        schedule(p, [[0], []])


def test_bundle_cost():
    p = sync_problem()
    # Robot 1 alone: ready 1 + (4 + 3) / 2 travel + work 1 + 2 = 7.5; S(empty) = 0.
    assert bundle_cost(p, 1, [0, 1]) == pytest.approx(7.5)
    assert bundle_cost(p, 1, []) == 0.0
    with pytest.raises(ValueError, match="r=3"):
        bundle_cost(p, 3, [0])


# --- Alg. 1 -------------------------------------------------------------------------------

def test_ssi_picks_best_bidders_per_kind():
    # UGVs at x = 0, 3, 10, the UAV at 5. Task 0 at x=2 needs 2 UGVs; task 1 at x=9 needs a UGV
    # and a UAV; reward 10, speed 1, no work.
    p = line_problem([0, 3, 10, 5], [UGV, UGV, UGV, UAV], [2, 9], [[2, 0], [1, 1]],
                     reward=[10, 10])
    bundles, unassigned = ssi_bundle(p)
    # Task 0 bids: r0 10-2 = 8, r1 10-1 = 9, r2 10-8 = 2 -> r1, r0.
    # Task 1 UGV bids: r0 10-(2+7) = 1, r1 10-(1+7) = 2, r2 10-1 = 9 -> r2; UAV: r3 only.
    assert bundles == [[0], [0], [1], [1]] and unassigned == []


def test_ssi_ties_eligibility_and_initial_bundles():
    p = line_problem([-1, 1, 0], [UGV, UGV, UAV], [0], [[1, 0]])
    # r0 and r1 bid the same (1 - 1 = 0): the lower index wins; the UAV never bids for a UGV.
    assert ssi_bundle(p)[0] == [[0], [], []]
    assert ssi_bundle(p, eligible=[False, True, True])[0] == [[], [0], []]
    # A robot already holding the task counts towards the requirement.
    initial = [[], [0], []]
    assert ssi_bundle(p, bundles=initial)[0] == [[], [0], []]
    assert initial == [[], [0], []]  # not mutated


def test_ssi_unassigned_when_too_few_robots():
    p = line_problem([0, 1, 2], [UGV, UGV, UAV], [0, 5, 9], [[1, 1], [0, 2], [1, 0]])
    bundles, unassigned = ssi_bundle(p)
    # Task 1 needs 2 UAVs but there is one: nobody gets it.
    assert unassigned == [1] and all(1 not in b for b in bundles)
    # With the UAV refuted, task 0 cannot be staffed either; task 2 goes to the nearer UGV r1.
    bundles, unassigned = ssi_bundle(p, eligible=[True, True, False], order=[2, 1, 0])
    assert unassigned == [1, 0] and bundles == [[], [2], []]
    with pytest.raises(ValueError, match="order"):
        ssi_bundle(p, order=[0, 0])
    with pytest.raises(ValueError, match="eligible"):
        ssi_bundle(p, eligible=[True])


# --- Alg. 2 -------------------------------------------------------------------------------

def test_minimize_makespan_improves_a_hand_instance():
    # One robot at x=0, tasks at x=1 and x=10. Order [1, 0]: 10 + 9 = 19; order [0, 1]: 1 + 9.
    p = line_problem([0], [UGV], [1, 10], [[1, 0], [1, 0]])
    assert schedule(p, [[1, 0]]).makespan == 19
    out = minimize_makespan(p, [[1, 0]])
    assert out == [[0, 1]] and schedule(p, out).makespan == 10
    assert minimize_makespan(p, [[1, 0]], frozen=[0]) == [[1, 0]]
    with pytest.raises(ValueError, match="frozen"):
        minimize_makespan(p, [[1, 0]], frozen=[1])


def test_minimize_makespan_resolves_a_deadlock():
    p = sync_problem()
    out = minimize_makespan(p, [[0, 1], [1, 0], []], frozen=[0])
    # Robot 0 is frozen, so robot 1 must take task 0 first.
    assert out == [[0, 1], [0, 1], []] and schedule(p, out).feasible


def test_minimize_makespan_never_worse_and_keeps_frozen():
    rng = np.random.default_rng(7)
    for _ in range(60):
        p = random_problem(rng, n_robots=int(rng.integers(1, 5)), n_tasks=int(rng.integers(1, 5)))
        bundles = random_bundles(rng, p)
        frozen = [r for r in range(p.n_robots) if rng.random() < 0.3]
        before = [list(b) for b in bundles]
        out = minimize_makespan(p, bundles, frozen=frozen)
        assert bundles == before  # inputs untouched
        assert schedule(p, out).makespan <= schedule(p, bundles).makespan
        for r in range(p.n_robots):
            assert sorted(out[r]) == sorted(bundles[r])
            if r in frozen:
                assert out[r] == bundles[r]


# --- Alg. 3 -------------------------------------------------------------------------------

def test_gossip_cascade():
    # Robot 1 is 1 m from robot 0; robot 2 is 9 m beyond robot 1. Round 1: 0 tells 1 (t=1).
    # Round 2: both could reach 2 at 1 + 9 = 10; the tie goes to the shorter gossip list: 1.
    pos, speed = [[0, 0], [1, 0], [10, 0]], [1, 1, 1]
    gossip = gossip_auction({0}, {1, 2}, pos, speed)
    assert gossip == {0: [1], 1: [2]}
    np.testing.assert_allclose(gossip_delays({0}, gossip, pos, speed), [0, 1, 10])


def test_gossip_parallel_rounds_and_teller_moves():
    # 1 at (1,0), 2 at (1,5), 3 at (1,-5). Round 1: 0 tells 1 at t=1 (closest).
    # Round 2: 0 (now at (1,0), free at 1) and 1 both reach 2 or 3 at 1 + 5 = 6; both pick the
    # lower id 2, which goes to 1 (shorter list). Round 3: 0 reaches 3 at 6, robots 1 and 2
    # (at (1,5), free at 6) at 6 + 10 = 16: 0 tells 3.
    pos = [[0, 0], [1, 0], [1, 5], [1, -5]]
    gossip = gossip_auction([0], [1, 2, 3], pos, np.ones(4))
    assert gossip == {0: [1, 3], 1: [2]}
    np.testing.assert_allclose(gossip_delays([0], gossip, pos, np.ones(4)), [0, 1, 6, 6])


def test_gossip_covers_every_required_robot():
    rng = np.random.default_rng(3)
    for _ in range(50):
        R = int(rng.integers(2, 9))
        pos, speed = rng.random((R, 2)) * 20, rng.uniform(0.5, 2, R)
        informed = {int(i) for i in rng.choice(R, int(rng.integers(1, R)), replace=False)}
        required = {r for r in range(R) if rng.random() < 0.6}
        gossip = gossip_auction(informed, required, pos, speed)
        told = [g for targets in gossip.values() for g in targets]
        assert sorted(told) == sorted(required - informed)  # each told once, informed never
        assert all(targets for targets in gossip.values())
        delays = gossip_delays(informed, gossip, pos, speed)
        assert np.all(np.isfinite(delays[sorted(required | informed)]))
        assert np.all(delays[sorted(informed)] == 0)


def test_gossip_custom_bid_and_bad_inputs():
    # A bid preferring the higher id: 0 tells 2 first, then 0 and 2 both pick 1; bids tie at
    # 1.0, the shorter list (robot 2) wins.
    gossip = gossip_auction([0], [1, 2], [[0, 0]] * 3, [1, 1, 1], bid=lambda v, g: float(g))
    assert gossip == {0: [2], 2: [1]}
    assert gossip_auction([0, 1], [1], [[0, 0]] * 2, [1, 1]) == {}
    with pytest.raises(ValueError, match="informed"):
        gossip_auction([], [1], [[0, 0]] * 2, [1, 1])
    with pytest.raises(ValueError, match="required"):
        gossip_auction([0], [5], [[0, 0]] * 2, [1, 1])
    with pytest.raises(ValueError, match="speed"):
        gossip_auction([0], [1], [[0, 0]] * 2, [1, 0])
    # Robots nobody tells are inf in the delays.
    assert gossip_delays([0], {}, [[0, 0]] * 2, [1, 1]).tolist() == [0, math.inf]


# --- Alg. 4 and the GA ---------------------------------------------------------------------

def test_feasible_solution_is_always_valid():
    rng = np.random.default_rng(11)
    for i in range(40):
        p = random_problem(rng, n_robots=int(rng.integers(2, 6)), n_tasks=int(rng.integers(1, 5)))
        informed = None if i % 2 else [int(rng.integers(p.n_robots))]
        assert_valid(p, feasible_solution(p, rng, informed=informed, threshold=0.5))


def test_feasible_solution_skips_unstaffable_tasks():
    p = line_problem([0, 1], [UGV, UGV], [0, 1], [[1, 0], [0, 1]])
    for seed in range(5):
        b = feasible_solution(p, np.random.default_rng(seed), informed=[], threshold=0.9)
        assert all(1 not in x for x in b) and sum(x.count(0) for x in b) == 1


def test_val_counts_violations():
    p = line_problem([0, 2], [UGV, UAV], [1], [[1, 1]], work=[3])
    # Both arrive at t=1, work 3: finishes 4 + 4 = 8.
    assert val(p, [[0], [0]]) == pytest.approx(8)
    # The UAV missing: one violation; robot 0 finishes 1 + 3 = 4.
    assert val(p, [[0], []], penalty=100) == pytest.approx(104)
    with pytest.raises(ValueError, match="penalty"):
        val(p, [[0], [0]], penalty=0)


def test_brute_force_hand_instance():
    # Two UGVs at x=0 and x=10, tasks at x=1 and x=9 needing one UGV each: nearest each.
    p = line_problem([0, 10], [UGV, UGV], [1, 9], [[1, 0], [1, 0]])
    bundles, best = brute_force_allocate(p)
    assert bundles == [[0], [1]] and best == pytest.approx(2)
    with pytest.raises(ValueError, match="n_robots"):
        brute_force_allocate(random_problem(np.random.default_rng(0), n_robots=5))


@pytest.mark.parametrize("seed", range(6))
def test_ga_is_feasible_and_reaches_brute_force_optimum(seed):
    p = random_problem(np.random.default_rng(100 + seed))
    _, best = brute_force_allocate(p)
    res = ga_allocate(p, np.random.default_rng(seed), generations=80, mutation_rate=0.5)
    assert isinstance(res, GAResult)
    assert_valid(p, res.bundles)
    assert res.cost <= res.warm_cost
    assert res.cost == pytest.approx(val(p, res.bundles))
    assert res.cost == pytest.approx(best)


def test_ga_never_worse_than_warm_start_and_deterministic():
    rng = np.random.default_rng(5)
    for _ in range(5):
        p = random_problem(rng, n_robots=5, n_tasks=4)
        warm = minimize_makespan(p, ssi_bundle(p)[0])
        a = ga_allocate(p, np.random.default_rng(1), population=10, generations=10,
                        warm_start=warm)
        b = ga_allocate(p, np.random.default_rng(1), population=10, generations=10,
                        warm_start=warm)
        assert a == b and a.generations_run == 10
        assert a.warm_cost == pytest.approx(val(p, warm)) and a.cost <= a.warm_cost
        assert_valid(p, a.bundles)
    with pytest.raises(ValueError, match="population"):
        ga_allocate(p, rng, population=1)
    with pytest.raises(ValueError, match="mutation_rate"):
        ga_allocate(p, rng, mutation_rate=2)


def test_ga_lazy_reexport():
    assert alloc.ga_allocate is ga_allocate and alloc.val is val
    with pytest.raises(AttributeError):
        _ = alloc.no_such_name


# --- Ch. 2 --------------------------------------------------------------------------------

def test_auction_cheapest_first_with_ties():
    # (1,1)=0 is cheapest -> r1:c1; then (0,0)=1 beats (2,0)=2 -> r0:c0; r2 is left over.
    assert auction([[1, 1], [1, 0], [2, 2]]).tolist() == [0, 1, -1]
    # All equal: lower robot first, then lower cluster.
    assert auction(np.full((2, 3), 3.0)).tolist() == [0, 1]
    # (0,1) and (1,0) tie at 1: robot 0 goes first and takes cluster 1.
    assert auction([[5, 1], [1, 5]]).tolist() == [1, 0]
    with pytest.raises(ValueError, match="cost"):
        auction([[np.nan]])


def test_split_robots_hand_example():
    # 3 robots, tasks of length 30 and 6, beta (tau_e - q) = 1 * (10 - 4) = 6, alpha = 1:
    # A = 6 z0 - 30/(z1+1) - 6/(z2+1). (2,1,0): 12 - 15 - 6 = -9; the runners-up are
    # (1,2,0): 6 - 10 - 6 = -10, (1,1,1): 6 - 15 - 3 = -12, (0,2,1): -10 - 3 = -13.
    assert split_robots(3, [30, 6], 10, 4, 1, 1) == ((2, 1, 0), pytest.approx(-9))
    # Tie: 3 z0 - 6/(z1+1): (0,1) -> -3 and (1,0) -> 3 - 6 = -3; the first, (0,1), wins.
    assert split_robots(1, [6], 4, 1, 1, 1) == ((0, 1), pytest.approx(-3))
    # No tasks: everyone explores, A = 2 * (5 - 1) * 4 = 32.
    assert split_robots(4, [], 5, 1, 0, 2) == ((4,), pytest.approx(32))
    with pytest.raises(ValueError, match="n_available"):
        split_robots(-1, [1], 1, 0, 1, 1)
    with pytest.raises(ValueError, match="task_lengths"):
        split_robots(2, [-1], 1, 0, 1, 1)
