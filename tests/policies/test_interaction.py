"""The interaction reward (5.3)–(5.8) on hand-worked instances."""

import numpy as np
import pytest

from epizoo.policies import interaction as ia
from epizoo.policies import mtsp_ga as ga


def _passing():
    """Robot 0 drives (0,0) -> (5,0) -> (15,0) -> (20,0) at 1 m/s (t_max = 20 s); robot 1
    waits at (10,3) with no task. They are within 5 m while |t - 10| <= 4: t in [6, 14]."""
    inst = ga.Instance.euclidean([[0, 0], [10, 3]], [[20, 0], [10, 3]], [[5, 0], [15, 0]])
    return inst, [[0, 1], []]


def test_potential_5_3():
    u = ia.potential(np.array([-1.0, 0.0, 2.0, 4.0, 6.0, 8.0, 8.1]), phi=4.0)
    assert u.tolist() == [0.0, 0.0, 2.0, 4.0, 4.0, 4.0, 0.0]


def test_rho_is_half_the_mean_inter_task_distance():
    inst, _ = _passing()
    assert ia.rho_of(inst) == pytest.approx(5.0)  # one pair, 10 m apart


def test_trajectories_follow_the_tours_then_wait_at_the_depot():
    inst, routes = _passing()
    xy = ia.trajectories(inst, routes, np.array([0.0, 2.5, 7.0, 20.0, 25.0]))
    assert xy[:, 0].tolist() == [[0, 0], [2.5, 0], [7, 0], [20, 0], [20, 0]]
    assert (xy[:, 1] == [10, 3]).all()


def test_reward_and_penalty_by_hand():
    inst, routes = _passing()
    p = ia.InteractionParams(comm_radius=5.0, dt=1.0, window=(0.0, 0.9), sigma=0.5)
    s = ia.score(inst, routes, p)
    # Robot 0: window [0, 18], Φ = 9, t_lr = 0. Contacts at t = 6, 7, ..., 14:
    # U(6) = 6, then U(1) = 1 eight times: 14; times ρ = 5.
    assert s.rewards[0] == pytest.approx(70.0)
    # Robot 1's tour lasts 0 s: its window is [0, 0], and it is not in contact at t = 0.
    assert s.rewards[1] == 0.0
    assert s.first_contact[0] == 6.0 and s.penalties.tolist() == [0.0, 0.0]  # 6 <= 0.5 * 20
    late = ia.score(inst, routes, ia.InteractionParams(comm_radius=5.0, dt=1.0, sigma=0.25))
    assert late.penalties[0] == pytest.approx((6.0 - 5.0) * 5.0)  # (5.6)
    assert s.makespan == pytest.approx(20.0)
    # (5.7): Q - R + P
    assert ia.weighted_objective(inst, p)(routes, ga.route_times(inst, routes)) == (
        pytest.approx(20.0 - 70.0))


def test_a_robot_that_never_meets_anyone_is_penalised_from_sigma_t_max():
    inst = ga.Instance.euclidean([[0, 0], [0, 50]], [[20, 0], [0, 50]], [[5, 0], [15, 0]])
    s = ia.score(inst, [[0, 1], []], ia.InteractionParams(dt=1.0, sigma=0.5))
    assert s.reward == 0.0
    assert s.first_contact[0] == 20.0 and s.penalties[0] == pytest.approx((20 - 10) * 5.0)


def test_bilevel_objective_keeps_the_makespan_within_delta():
    inst, routes = _passing()
    p = ia.InteractionParams(dt=1.0)
    obj = ia.bilevel_objective(inst, p, q_star=16.0, delta=0.3)  # bound: Q <= 20.8
    times = ga.route_times(inst, routes)  # Q = 20: ΔQ = 4
    assert obj(routes, times) == pytest.approx(-(70.0 - 0.0 - 4.0))
    tight = ia.bilevel_objective(inst, p, q_star=16.0, delta=0.2)  # bound 19.2 < 20
    assert tight(routes, times) >= 1e6
    with pytest.raises(ValueError, match="delta=2"):
        ia.bilevel_objective(inst, p, 16.0, delta=2)


def test_bilevel_plan_trades_bounded_makespan_for_interactions():
    rng = np.random.default_rng(3)
    inst = ga.Instance.euclidean(rng.uniform(0, 30, (3, 2)), rng.uniform(0, 30, (3, 2)),
                                 rng.uniform(0, 30, (10, 2)), speed=5.0)
    p = ia.InteractionParams()
    base = ia.plan(inst, np.random.default_rng(0), "makespan", p, population=8, generations=6)
    bi = ia.plan(inst, np.random.default_rng(0), "bilevel", p, population=8, generations=6)
    ga.check_routes(inst, bi.routes)
    assert bi.makespan <= 1.3 * base.makespan + 1e-9
    s_base, s_bi = ia.score(inst, base.routes, p), ia.score(inst, bi.routes, p)
    # The second level starts from the base plan, so it can only gain on its own objective.
    assert (s_bi.reward - s_bi.penalty - (bi.makespan - base.makespan)
            >= s_base.reward - s_base.penalty - 1e-9)
    with pytest.raises(ValueError, match="variant='nope'"):
        ia.plan(inst, np.random.default_rng(0), "nope")
