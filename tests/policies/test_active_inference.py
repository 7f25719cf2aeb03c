"""Hand-worked two- and three-robot cases of the Ch. 6 inference, and the aif policies' runs.

Expected numbers are computed here from the formulas (6.18)–(6.25) by hand
(plain arithmetic on the stated geometry), not by calling the code under test.
"""

import math

import numpy as np
import pytest

from epizoo.envs.converge import ConvergeEnv
from epizoo.epistemic.belief_filter import ConvergeBelief
from epizoo.epistemic.intent import IntentModel
from epizoo.policies import make_env, make_team, run_episode

ETA = 0.25
DIAG = math.hypot(30.0, 30.0)
G0, G1 = (5.0, 15.0), (25.0, 15.0)
RENDEZVOUS_2 = np.array([(0, 0), (1, 1)])


def model(me, sensors, order, configs=RENDEZVOUS_2, goals=(G0, G1)):
    return IntentModel(me, np.array(sensors), np.array(goals), configs, (30.0, 30.0), 1.5,
                       1.0, 1.0, order=order, eta=ETA)


def dists(m, pos, vel, **kw):
    pos, vel = np.asarray(pos, float), np.asarray(vel, float)
    geom = m.geometry(pos[:, None], vel[:, None], np.ones((len(pos), 1)), pos)
    return m.goal_distributions(geom, **kw)


def evidence(h):
    """(6.18) on relative ``h`` (the best-aligned goal at 0), as the module docstring states."""
    h = np.asarray(h, float)
    return np.exp(-(h - h.min()) / ETA)


def softmax(x):
    z = np.exp(np.asarray(x) - np.max(x))
    return z / z.sum()


def los(observer, target, goal):
    bt = math.atan2(target[1] - observer[1], target[0] - observer[0])
    bg = math.atan2(goal[1] - observer[1], goal[0] - observer[0])
    return (1 - math.cos(bt - bg)) / 2


def test_posterior_moves_toward_the_goal_a_teammate_visibly_heads_for():
    # Me (range) at (15, 15), standing still, equidistant from both goals; the
    # teammate at (15, 5), equidistant too, heads at G1 along (1, 1)/√2.
    me, mate = (15.0, 15.0), (15.0, 5.0)
    v = (1 / math.sqrt(2), 1 / math.sqrt(2))
    m = model(0, [1, 1], order=1)
    q = m.update(np.array([[me], [mate]]), np.array([[(0.0, 0.0)], [v]]), np.ones((2, 1)))
    # My row: no heading (1/2 each), same distance -> uniform. Teammate: heading
    # term 0 for G1, 1/2 for G0 (perpendicular); sight line and distance equal.
    d = math.hypot(10, 10) / DIAG
    l0, l1 = los(me, mate, G0), los(me, mate, G1)
    assert l0 == pytest.approx(l1)
    e = evidence([0.5 + l0 + d, 0.0 + l1 + d])
    assert e.tolist() == pytest.approx([math.exp(-2), 1.0])
    p_mate = softmax(e)
    # (6.22)-(6.23) with my uniform row, then (6.15) from a uniform prior.
    expected = p_mate / p_mate.sum()
    np.testing.assert_allclose(q, expected, rtol=1e-12)
    assert q[1] > q[0]


@pytest.mark.parametrize("target", [0, 1])
def test_in_the_env_my_posterior_follows_a_teammate_driving_to_a_goal(target):
    # I stand still, equidistant from both goals; only the teammate's motion can tell.
    goals = (G0, G1)
    env = ConvergeEnv("rendezvous", n_robots=2, n_goals=2, action_mode="heading",
                      sensors=("range", "range"), goal_positions=goals,
                      start_positions=((15.0, 15.0), (15.0, 5.0)))
    obs, _ = env.reset(seed=1000)
    belief = ConvergeBelief(0, env.spec, order=3, seed=0)
    belief.observe(obs["robot_0"])
    for _ in range(12):  # the tracks need a few fixes to pick up the teammate's velocity
        to_goal = np.array(goals[target]) - env.positions[1]
        obs, *_ = env.step({"robot_0": np.zeros(2, np.float32),
                            "robot_1": (to_goal / np.linalg.norm(to_goal)).astype(np.float32)})
        q = belief.observe(obs["robot_0"])
    assert q[target] > 0.9


def test_a_zeroed_perspective_adds_nothing():
    # Three robots; I (robot 0) only take bearings, both teammates range: ω_a ≻ ω_i for
    # both, so every higher-order term is zeroed (e = 1, a uniform vote) and my
    # belief is exactly my first-order one (L1702).
    pos = [(12.0, 14.0), (20.0, 9.0), (8.0, 22.0)]
    vel = [(0.6, 0.1), (0.5, 0.8), (-0.7, -0.2)]
    configs = np.array([(0, 1, 1), (1, 0, 1), (1, 1, 0)])
    first, higher = model(0, [0, 1, 1], 1, configs), model(0, [0, 1, 1], 3, configs)
    np.testing.assert_allclose(dists(higher, pos, vel), dists(first, pos, vel), atol=1e-15)
    # The control: once robot 1 has my sensor, its perspective is computable and counts.
    first, higher = model(0, [0, 0, 1], 1, configs), model(0, [0, 0, 1], 3, configs)
    assert not np.allclose(dists(higher, pos, vel), dists(first, pos, vel))


def test_higher_order_differs_where_the_teammate_cannot_measure_what_i_measure():
    # I range at (10, 15) and drive at G1 although G0 is nearer; my teammate at
    # (15, 5) only takes bearings: it cannot see that G0 is nearer to me.
    me, mate = (10.0, 15.0), (15.0, 5.0)
    pos, vel = [me, mate], [(1.0, 0.0), (0.0, 0.0)]
    p1 = dists(model(0, [1, 0], 1), pos, vel)
    p2 = dists(model(0, [1, 0], 2), pos, vel)
    # Zero order, my exact state: heading term 1 for G0 (behind me), 0 for G1; distances 5, 15.
    e_me = evidence([1 + 5 / DIAG, 0 + 15 / DIAG])
    # The bearing teammate's view of me: heading and sight line only, no distance.
    e_mate = evidence([1 + los(mate, me, G0), 0 + los(mate, me, G1)])
    np.testing.assert_allclose(p1[0], softmax(e_me), rtol=1e-12)
    np.testing.assert_allclose(p2[0], softmax(e_me + softmax(e_mate)), rtol=1e-12)
    assert p2[0, 1] > p1[0, 1]  # the higher-order belief about me leans to what it sees
    np.testing.assert_allclose(p2[1], p1[1], rtol=1e-12)  # nobody else's view of it exists


def test_free_energy_heads_for_the_believed_configuration():
    m = model(0, [1, 1], order=1)
    m.q = np.array([0.1, 0.9])
    u = m.act(np.array([15.0, 20.0]), np.array([[15.0, 20.0], [15.0, 10.0]]), np.zeros((2, 2)))
    np.testing.assert_allclose(u, np.array([1.0, -0.5]) / math.hypot(1.0, 0.5) * 1.0, atol=1e-9)


def test_goal_subset_keeps_the_favoured_goals_only():
    goals = (G0, G1, (15.0, 28.0))
    configs = np.array([(0, 0), (1, 1), (2, 2)])
    m = model(0, [1, 1], order=3, configs=configs, goals=goals)
    m.update(np.array([[(10.0, 15.0)], [(20.0, 15.0)]]),
             np.array([[(-1.0, 0.0)], [(1.0, 0.0)]]), np.ones((2, 1)))
    assert m.chosen_goals().tolist() == [0, 1]  # (6.31): each robot's argmax
    assert m.candidates() == [0, 1]  # headings only toward configurations inside G_c


@pytest.mark.parametrize("name", ["aif_first", "aif_higher", "nearest_goal"])
def test_policies_run_in_the_team_runner_and_see_only_their_own_observation(name):
    env = make_env(name, "rendezvous", n_robots=3, n_goals=3)
    seen = []
    m = run_episode(env, make_team(name, env), seed=1001,
                    recorder=lambda a, obs, view, act: seen.append((a, view, act)))
    assert all(view is None for _, view, _ in seen)
    assert m["steps"] >= 1 and m["decisions"] == 3 * m["steps"]
    assert m["success"] == (m["occupied"] >= 0)
    assert math.isnan(m["convergence_time"]) != m["success"]


def test_an_aif_policy_is_a_function_of_its_own_observations_and_seed():
    env = make_env("aif_higher", "distinct", n_robots=3, n_goals=3)
    team_a, team_b = make_team("aif_higher", env), make_team("aif_higher", env)
    obs, _ = env.reset(seed=1002)
    for p in (*team_a.values(), *team_b.values()):
        p.reset(seed=7)
    for _ in range(10):
        acts = {a: team_a[a].act(obs[a], None) for a in env.agents}
        for a in env.agents:  # the twin, fed the same observation, acts the same
            np.testing.assert_array_equal(team_b[a].act(obs[a], None), acts[a])
        obs, *_ = env.step(acts)
        if not env.agents:
            break


def test_bad_parameters_raise_naming_the_value():
    env = make_env("aif_higher", "rendezvous")
    with pytest.raises(ValueError, match="eta=0"):
        make_team("aif_higher", env, eta=0)
    with pytest.raises(TypeError, match="unknown parameter"):
        make_team("aif_first", env, horizon=3)
    gossip = make_env("del", "multi_task")
    with pytest.raises(ValueError, match="plays 'epizoo/converge-v0'"):
        make_team("aif_higher", gossip)
