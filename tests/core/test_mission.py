"""Mission objects: the open-mTSP rules (Ch. 5), depots, fixed instances and the fault clock."""

import numpy as np
import pytest

from epizoo.config import MTSP_SETTINGS, make_scenario
from epizoo.core.mission import ExploreMission, OpenMTSPMission, make_mission
from epizoo.core.world import Faults, build_world, makespan_estimate
from tests.conftest import place


def _mtsp_world(**overrides):
    s = make_scenario("mtsp", **{"n_robots": 2, "n_faults": 0, "noise_std": 0.0, "n_tasks": 2,
                                 "max_tasks": 2, **overrides})
    return build_world(s, seed=0)


def _no_events(w):
    return {"newly_done": np.zeros(w.tasks.n, dtype=bool)}


def test_scenarios_name_their_mission():
    assert isinstance(make_mission(make_scenario("coverage")), ExploreMission)
    for name in ("mtsp", *MTSP_SETTINGS):
        assert isinstance(make_mission(make_scenario(name)), OpenMTSPMission)
    with pytest.raises(ValueError, match="mission='nope'.*allowed"):
        make_scenario("mtsp", mission="nope")


def test_open_mtsp_needs_tasks_done_and_every_robot_at_its_own_end_depot():
    w = _mtsp_world()
    m = make_mission(w.scenario)
    m.reset(w)
    assert not np.allclose(w.starts, w.ends)
    place(w, w.tasks.pos)  # robot k on task k: both done next step
    m.update(w, _no_events(w))
    w.step(np.zeros((2, 2)))
    assert w.tasks.done.all() and not m.success(w)  # nobody at an end depot
    place(w, w.ends[::-1])  # each at the *other's* end depot
    assert not m.success(w)
    place(w, w.ends)
    assert m.success(w)


def test_a_stopped_robot_must_be_found_and_is_excused_from_its_depot():
    w = _mtsp_world()
    m = make_mission(w.scenario)
    m.reset(w)
    w.tasks.done[:] = True
    w.faults = Faults(robot=np.array([1]), time=np.array([0.0]), factor=np.array([0.0]))
    corners = np.array([[3.0, 3.0], [3.0, 27.0], [27.0, 3.0], [27.0, 27.0]])
    q = corners[np.argmax(np.hypot(*(corners - w.ends[0]).T))]  # >= 15 m from robot 0
    place(w, [w.ends[0], q])
    w.step(np.zeros((2, 2)))  # the fault strikes: robot 1 stops at q
    reward = m.update(w, _no_events(w))
    assert w.factor[1] == 0.0 and not m.found[1] and not m.success(w)
    assert reward == pytest.approx(-w.scenario.rewards.time_penalty * w.scenario.world.dt)
    # Robot 0 comes within r_c = 5 m of it: found (a one-off reward), not yet back at its depot.
    toward = (w.ends[0] - q) / np.hypot(*(w.ends[0] - q))
    place(w, [q + 4.5 * toward, q])
    reward = m.update(w, _no_events(w))
    assert m.found[1] and reward > 0
    assert m.update(w, _no_events(w)) < 0  # found once, rewarded once
    assert not m.success(w)
    place(w, [w.ends[0], q])
    assert m.success(w)  # robot 1 never reached its depot: a stopped robot is excused


def test_depots_and_tasks_follow_map_seed_while_faults_follow_the_episode_seed():
    s = make_scenario("mtsp_30a", n_faults=2)
    a, b = build_world(s, seed=1), build_world(s, seed=2)
    assert np.array_equal(a.tasks.pos, b.tasks.pos) and np.array_equal(a.ends, b.ends)
    assert np.array_equal(a.positions, a.starts) and np.array_equal(a.starts, b.starts)
    assert not np.array_equal(a.faults.time, b.faults.time)
    c = build_world(make_scenario("mtsp_30b"), seed=1)
    assert not np.array_equal(a.tasks.pos, c.tasks.pos)  # the second 30x30 map
    d = build_world(make_scenario("mtsp"), seed=1)  # no map_seed: a fresh instance per seed
    assert not np.array_equal(d.tasks.pos, build_world(make_scenario("mtsp"), seed=2).tasks.pos)
    pts = np.vstack([a.starts, a.ends])
    assert len(np.unique(pts, axis=0)) == len(pts)
    assert (pts >= 2.0).all() and (pts <= 28.0).all()


@pytest.mark.parametrize("name", MTSP_SETTINGS)
def test_mtsp_faults_strike_within_the_window_of_the_estimated_makespan(name):
    s = make_scenario(name, n_robots=4, n_faults=2)
    for seed in range(5):
        w = build_world(s, seed)
        est = makespan_estimate(s, w.tasks.pos, w.starts, w.ends)
        lo, hi = s.faults.fault_window
        assert ((w.faults.time >= lo * est) & (w.faults.time <= hi * est)).all()
        assert est < s.world.max_time / 2
        assert set(w.faults.factor) <= {0.8, 0.6, 0.0}


def test_makespan_estimate_by_hand():
    s = make_scenario("mtsp", n_robots=2)
    starts = np.array([[0.0, 0.0], [0.0, 0.0]])
    ends = np.array([[3.0, 4.0], [0.0, 0.0]])  # legs 5 and 0 m: mean 2.5 m
    tasks = np.zeros((8, 2))
    # 0.7124 * sqrt(8 * 900) / 2 = 30.224... m, + 2.5 m, at 5 m/s
    assert makespan_estimate(s, tasks, starts, ends) == pytest.approx(
        (0.7124 * np.sqrt(7200) / 2 + 2.5) / 5.0)
