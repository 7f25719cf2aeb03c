"""Ch. 2 heuristic planner: its pure rules on hand-made maps, and whole episodes."""

from __future__ import annotations

import numpy as np
import pytest

from epizoo.core import planning
from epizoo.policies import heuristic_rules as rules
from epizoo.policies.base import make, make_env, make_team, names, run_episode
from epizoo.policies.heuristic import HeuristicPlanner, RendezvousPlanner

U, F, O = rules.UNKNOWN, rules.FREE, rules.OCCUPIED


# -- rendezvous point (2.8) and its Moore validation -------------------------------------
def test_moore_validate_keeps_a_valid_cell_and_searches_rings_outward():
    valid = np.zeros((9, 9), bool)
    valid[0, 0] = valid[4, 7] = valid[6, 4] = valid[2, 4] = True
    assert rules.moore_validate(valid, (0, 0)) == (0, 0)
    # From (4, 4): (2, 4) and (6, 4) are on ring 2, (4, 7) on ring 3, (0, 0) on ring 4.
    assert rules.moore_validate(valid, (4, 4)) == (2, 4)  # row-major inside the ring
    score = np.zeros((9, 9))
    score[2, 4] = 1.0
    assert rules.moore_validate(valid, (4, 4), score) == (6, 4)  # lowest score in the ring
    assert rules.moore_validate(np.zeros((3, 3), bool), (1, 1)) is None


def test_rendezvous_point_moves_off_unknown_and_occupied_cells():
    known = np.full((11, 11), U, np.int8)
    known[:, :4] = F  # only the four left columns are known free
    valid = rules.reachable_mask(known, np.array([[5, 1]]))
    cents = np.array([[8.5, 5.5], [8.5, 5.5]])
    # The median (8.5, 5.5) is unknown; ring 5 reaches column 3, best score on row 5.
    xr = rules.rendezvous_point(cents, np.array([1, 1]), valid, 1.0)
    np.testing.assert_allclose(xr, [3.5, 5.5])
    known[5, 3] = O
    valid = rules.reachable_mask(known, np.array([[5, 1]]))
    xr = rules.rendezvous_point(cents, np.array([1, 1]), valid, 1.0)
    np.testing.assert_allclose(xr, [3.5, 4.5])  # rows 4 and 6 tie: row-major


def test_rendezvous_point_is_weighted_by_cluster_size():
    valid = np.ones((11, 11), bool)
    cents = np.array([[1.5, 5.5], [9.5, 5.5]])
    np.testing.assert_allclose(rules.rendezvous_point(cents, [3, 1], valid, 1.0), [1.5, 5.5])
    np.testing.assert_allclose(rules.rendezvous_point(cents, [1, 3], valid, 1.0), [9.5, 5.5])


def test_reachable_mask_excludes_known_free_pockets_behind_walls():
    known = np.full((5, 7), F, np.int8)
    known[:, 3] = O
    mask = rules.reachable_mask(known, np.array([[2, 0]]))
    assert mask[:, :3].all() and not mask[:, 3:].any()


# -- risk-aware route (2.9) --------------------------------------------------------------
def _unknown_shortcut_map() -> np.ndarray:
    known = np.full((5, 11), F, np.int8)
    known[0:3, 3:8] = U  # straight line crosses 5 unknown cells; the detour goes above
    return known


def test_route_choice_flips_with_gamma():
    known = _unknown_shortcut_map()
    start, goal = np.array([1.5, 1.5]), np.array([9.5, 1.5])
    bold = rules.route_choice(known, start, goal, 1.0, gamma=0.0)
    safe = rules.route_choice(known, start, goal, 1.0, gamma=1.0)
    assert bold.p_m == pytest.approx(8.0) and bold.n_unk == 5
    assert bold.p_m < bold.p_k < bold.p_m + 1.0 * bold.n_unk
    assert bold.risky and bold.length == pytest.approx(bold.p_m)
    assert not safe.risky and safe.length == pytest.approx(safe.p_k)
    cells = planning.cell_of(rules.path_samples(safe.path, 1.0), 1.0, known.shape)
    assert (known[cells[:, 0], cells[:, 1]] == F).all()
    # The risky route is fed as the last point the robot can already plan to.
    reach = rules.reachable_mask(known, np.array([[1, 1]]))
    fed = rules.known_prefix(bold.path, reach, 1.0)
    assert 2.0 < fed[0] < 3.0 and reach[tuple(planning.cell_of(fed, 1.0, known.shape))]


def test_route_choice_without_any_known_route_takes_the_unknown_one():
    known = _unknown_shortcut_map()
    known[3:, :] = O  # no detour
    r = rules.route_choice(known, np.array([1.5, 1.5]), np.array([9.5, 1.5]), 1.0, gamma=1.0)
    assert r.risky and r.p_k == np.inf and r.path is not None


# -- frontier cost (2.6) and the stay decision (2.10) ------------------------------------
def test_frontier_cost_prefers_a_frontier_in_my_partition():
    pts = np.array([[5.0, 0.0], [15.0, 0.0]])  # nearest centroids: c_0, c_1
    cents = np.array([[0.0, 0.0], [20.0, 0.0]])
    travel = np.array([10.0, 6.0])  # the outside one is nearer
    cost = rules.frontier_cost(pts, travel, cents, mine=0, delta=1.0)
    np.testing.assert_allclose(cost, [10.0, 6.0 + 15.0])
    assert int(np.argmin(cost)) == 0
    assert int(np.argmin(rules.frontier_cost(pts, travel, cents, 0, delta=0.0))) == 1
    assert int(np.argmin(rules.frontier_cost(pts, travel, cents, 1, delta=1.0))) == 1
    np.testing.assert_allclose(rules.frontier_cost(pts, travel, None, -1, 1.0), travel)


def test_stay_decision():
    assert rules.stay_at_task(go_cost=30.0, p_e=10.0, mu_nu=100.0, mu_L=100.0)
    assert not rules.stay_at_task(go_cost=5.0, p_e=10.0, mu_nu=100.0, mu_L=100.0)
    assert not rules.stay_at_task(go_cost=30.0, p_e=10.0, mu_nu=500.0, mu_L=100.0)


# -- the policy ---------------------------------------------------------------------------
def test_registered_with_parameters():
    assert {"heuristic", "rendezvous"} <= set(names())
    env = make_env("heuristic", "explore", n_robots=2)
    assert HeuristicPlanner.action_mode == RendezvousPlanner.action_mode == "waypoint"
    p = make("heuristic", "robot_1", env.spec, tau_e=30.0, gamma=0.5)
    assert p.tau_e == 30.0 and p.gamma == 0.5 and p.delta == 1.0
    assert set(HeuristicPlanner.parameters()) >= {"tau_e", "gamma", "alpha", "beta", "delta",
                                                  "mu_L"}
    with pytest.raises(TypeError, match="allowed"):
        make("heuristic", "robot_0", env.spec, tau=3)
    with pytest.raises(ValueError):
        make("heuristic", "robot_0", env.spec, tau_e=0)


@pytest.mark.parametrize("name,n,seed", [("heuristic", 3, 0), ("heuristic", 2, 1),
                                         ("rendezvous", 2, 0)])
def test_finishes_explore(name, n, seed):
    env = make_env(name, "explore", n_robots=n)
    team = make_team(name, env)
    space = env.action_space("robot_0")
    targets = []
    m = run_episode(env, team, seed,
                    recorder=lambda a, o, v, act: targets.append(space.contains(act)))
    assert m["success"], m
    assert m["mission_time"] < env.spec.world.max_time
    assert all(targets)
    # Decentralized agreement: every global sync was taken by all members of its group,
    # identically. (time, kind, group, split, my slot, x_r): all but my slot must match.
    # (The baseline's lone task worker leaves the group: it logs "keep_task" instead.)
    syncs = [{e[0]: e[:4] + e[5:] for e in p.events if e[1] == "sync"}
             for p in team.values()]
    assert all(0.0 in s for s in syncs)  # all start connected: everyone takes the first
    for mine in syncs:
        for t, event in mine.items():
            assert all(syncs[r].get(t) == event for r in event[2])


def _finder_trace(name: str, n: int, seed: int):
    """Play ``name`` on explore; return (team, metrics, the finder's index, its found time,
    the task position, [(time, distance of the finder to the task, task progress)])."""
    env = make_env(name, "explore", n_robots=n)
    team = make_team(name, env)
    trace: dict[str, list] = {a: [] for a in team}

    def record(agent, obs, view, act):
        prog = [k.progress for k in view.tasks]
        trace[agent].append((view.time, np.asarray(view.position, float).copy(), prog))

    m = run_episode(env, team, seed, recorder=record)
    finders = [(p.index, e) for p in team.values() for e in p.events if e[1] == "found"]
    assert len(finders) == 1, finders  # one finder per task
    i, found = finders[0]
    at = np.array(found[2])
    rows = [(t, float(np.hypot(*(pos - at))), max(prog) if prog else 0.0)
            for t, pos, prog in trace[f"robot_{i}"]]
    return team, m, i, found, rows


@pytest.fixture(scope="module")
def baseline_trace():
    return _finder_trace("rendezvous", 3, 1000)


def test_rendezvous_baseline_finder_works_the_task_alone_until_done(baseline_trace):
    # L615: in the baseline "agents complete tasks alone": after reaching the task, the
    # finder never leaves it (no meetings) until its progress is complete.
    team, m, i, found, rows = baseline_trace
    assert m["success"]
    r_t = team[f"robot_{i}"].r_t
    arrived = next(t for t, d, _ in rows if t >= found[0] and d <= r_t)
    during = [d for t, d, p in rows if t >= arrived and p < 1.0 - 1e-9]
    assert during and max(during) <= r_t + 0.5
    # the others explored on without it: syncs it kept out of
    assert any(e[1] == "keep_task" for e in team[f"robot_{i}"].events)


def test_heuristic_finder_follows_2_10_and_leaves_for_the_meeting(baseline_trace):
    # Same map: (2.10) chooses to rendezvous (psi = 1), so the heuristic's finder leaves
    # the unfinished task, and the team explores with every robot: faster coverage.
    team, m, i, found, rows = _finder_trace("heuristic", 3, 1000)
    assert m["success"] and found[3] is False  # found[3]: stays (psi = 0)?
    r_t = team[f"robot_{i}"].r_t
    assert any(d > 3 * r_t for t, d, p in rows if t > found[0] and p < 1.0 - 1e-9)
    assert m["coverage_time"] < baseline_trace[1]["coverage_time"]
