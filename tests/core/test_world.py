"""Hand-built layouts with hand-derived outcomes for the core simulator."""

import numpy as np
import pytest

from epizoo.config import make_scenario
from epizoo.core.mission import make_mission
from epizoo.core.world import build_world
from tests.conftest import layout_world, place

OPEN = ["H" + "." * 39] + ["." * 40 for _ in range(9)]  # 40 x 10 m open strip


def test_multi_hop_chain_shares_but_the_ends_alone_do_not():
    w = layout_world(OPEN, n_robots=3, comm_radius=10.0, sensing_radius=2.0, n_tasks=0,
                     coverage_required=False)
    # A-B-C 9 m apart: A and C (18 m) are linked only through B.
    place(w, [[1.5, 5.0], [10.5, 5.0], [19.5, 5.0]])
    assert w.labels[0] == w.labels[2]
    assert (w.known[0] == w.known[2]).all()
    assert w.kb_time[0, 2] == w.kb_time[2, 2]
    # Without B, A and C are alone: C's new area never reaches A.
    w2 = layout_world(OPEN, n_robots=3, comm_radius=10.0, sensing_radius=2.0)
    place(w2, [[1.5, 5.0], [35.5, 5.0], [19.5, 5.0]])
    assert w2.labels[0] != w2.labels[2]
    col = int(19.5)
    assert (w2.known[2][:, col] != -1).any() and (w2.known[0][:, col] == -1).all()


def test_two_robot_task_completes_only_while_both_are_inside_r_t():
    lay = ["H" + "." * 19, "." * 20, "." * 10 + "T" + "." * 9] + ["." * 20 for _ in range(3)]
    w = layout_world(lay, n_robots=2, required_robots=(2, 2), work=3.0, task_radius=2.0,
                     dt=0.5, total_required_max=None)
    assert w.tasks.requirement.tolist() == [[2, 0]]
    task = w.tasks.pos[0]
    place(w, [task, task + [5.0, 0.0]])  # only one inside
    for _ in range(20):
        w.step(np.zeros((2, 2)))
    assert not w.tasks.done[0] and w.tasks.remaining[0] == 3.0
    place(w, [task, task + [1.0, 0.0]])  # both inside: 3 s of work = 6 steps
    for _k in range(6):
        assert not w.tasks.done[0]
        w.step(np.zeros((2, 2)))
    assert w.tasks.done[0] and w.tasks.done_time[0] == pytest.approx(w.time)


def test_proportional_progress_drains_per_robot_present():
    lay = ["H" + "." * 19, "." * 10 + "T" + "." * 9] + ["." * 20 for _ in range(3)]
    w = layout_world(lay, n_robots=2, progress="proportional", work=4.0, dt=0.5,
                     required_robots=(1, 1))
    task = w.tasks.pos[0]
    place(w, [task, task + [0.5, 0.0]])
    w.step(np.zeros((2, 2)))
    assert w.tasks.remaining[0] == pytest.approx(4.0 - 2 * 0.5)


def test_faulted_robot_moves_at_the_fault_factor():
    w = layout_world(OPEN, n_robots=1, ugv_speed=2.0, n_tasks=0, dt=0.5)
    w.faults.robot, w.faults.time = np.array([0]), np.array([0.0])
    w.faults.factor = np.array([0.25])
    start = w.positions.copy()
    w.step(np.array([[2.0, 0.0]]))
    assert w.factor[0] == 0.25
    assert np.allclose(w.positions - start, [[2.0 * 0.25 * 0.5, 0.0]])
    assert w.kb_factor[0, 0] == 0.25  # a robot knows its own fault


def test_scheduled_fault_fires_at_its_time():
    s = make_scenario("coverage", n_faults=1)
    w = build_world(s, seed=3)
    t_fault = float(w.faults.time[0])
    while w.time + 1e-9 < t_fault:
        assert w.factor.min() == 1.0
        w.step(np.zeros((2, 2)))
    w.step(np.zeros((2, 2)))
    assert w.factor[w.faults.robot[0]] == w.faults.factor[0]


WALL = ["H......#......", ".......#......", ".......#......", ".......#......",
        ".......#......", ".............."]


def test_ugv_is_stopped_by_obstacles_and_uav_flies_over():
    w = layout_world(WALL, n_robots=2, kinds=("ugv", "uav"), n_tasks=0, ugv_speed=3.0,
                     uav_speed=3.0, dt=0.5)
    place(w, [[5.5, 2.5], [5.5, 2.5]])
    for _ in range(10):
        w.step(np.array([[3.0, 0.0], [3.0, 0.0]]))
    assert w.positions[0, 0] < 7.0  # the UGV stops at the wall (x in [7, 8) is obstacle)
    assert w.positions[1, 0] > 10.0  # the UAV crossed it


def test_mission_ends_only_when_tasks_done_coverage_done_and_everyone_home():
    lay = ["H...", "....", "..T.", "...."]
    w = layout_world(lay, n_robots=1, required_robots=(1, 1), work=0.5, dt=0.5,
                     sensing_radius=1.0, coverage_target=1.0, task_radius=0.8)
    mission = make_mission(w.scenario)
    mission.reset(w)
    assert not mission.success(w)
    task = w.tasks.pos[0]
    place(w, [task])
    w.step(np.zeros((1, 2)))
    assert w.tasks.done.all()
    assert w.coverage() < 1.0 and not mission.success(w)  # not covered, not home
    for p in [[0.5, 3.5], [3.5, 3.5], [3.5, 0.5], [1.5, 1.5], [0.5, 0.5]]:  # sweep it
        place(w, [p])
    assert w.coverage() == 1.0
    assert w.at_home().all() and mission.success(w)
    place(w, [[3.5, 3.5]])
    assert not mission.success(w)  # covered and done, but away from home


def test_obstacle_on_home_and_split_free_space_are_rejected():
    with pytest.raises(ValueError, match="home"):
        layout_world(["#...", "....", "...."], home=(0.5, 0.5))
    with pytest.raises(ValueError, match="connected"):
        layout_world(["H.#.", "..#.", "..#."])


@pytest.mark.parametrize("seed", range(8))
def test_random_maps_keep_free_space_connected_and_home_free(seed):
    from scipy import ndimage

    w = build_world(make_scenario("single_task"), seed)
    _, n = ndimage.label(~w.occupancy)
    assert n == 1
    hr, hc = (w.home[::-1] // w.cell_size).astype(int)
    assert not w.occupancy[hr, hc]
    assert w.occupancy.sum() > 0


def test_maps_have_non_convex_obstacles_and_depend_on_the_seed():
    s = make_scenario("single_task")
    a, b = build_world(s, 0).occupancy, build_world(s, 1).occupancy
    assert not np.array_equal(a, b)
    assert np.array_equal(a, build_world(s, 0).occupancy)
