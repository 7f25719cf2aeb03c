"""Waypoint mode: shortest paths on the robot's own map; UAVs fly, UGVs go around."""

import numpy as np
import pettingzoo

from epizoo.core import planning

WALL = ["H.........#.........",
        "..........#.........",
        "..........#.........",
        "..........#.........",
        "..........#.........",
        "..........#.........",
        "..........#.........",
        "...................."]


def test_uav_crosses_an_obstacle_a_ugv_must_go_around():
    env = pettingzoo.make("parallel", "epizoo/gossip-v0", scenario="multi_task",
                          layout=tuple(WALL), n_robots=2, kinds=("ugv", "uav"), ugv_speed=2.0,
                          uav_speed=2.0, noise_std=0.0, n_tasks=0, action_mode="waypoint",
                          required_robots=(1, 1), total_required_max=None, prior="free",
                          max_time=200.0)
    env.reset(seed=0)
    w = env.world
    goal = np.array([15.5, 3.5], dtype=np.float32)
    crossed_over_wall = False
    for _ in range(200):
        env.step({a: goal for a in env.agents})
        cells = (w.positions[:, ::-1] // w.cell_size).astype(int)
        assert not w.occupancy[cells[0, 0], cells[0, 1]]  # the UGV never enters the wall
        crossed_over_wall |= bool(w.occupancy[cells[1, 0], cells[1, 1]])
    assert np.hypot(*(w.positions[1] - goal)) < 0.5 and crossed_over_wall
    assert np.hypot(*(w.positions[0] - goal)) < 0.5
    straight = np.hypot(*(goal - [0.5 + 0.5, 0.5]))
    assert w.distance[0] > straight + 4.0  # down round the wall's end and back up
    assert w.distance[1] < w.distance[0]


def test_ugv_reaches_reachable_targets_with_noise():
    for seed in range(4):
        env = pettingzoo.make("parallel", "epizoo/gossip-v0", scenario="multi_task",
                              action_mode="waypoint", max_time=400.0)
        env.reset(seed=seed)
        w = env.world
        rng = np.random.default_rng(seed)
        free = np.argwhere(~w.occupancy)
        goals = {a: planning.center_of(free[rng.integers(len(free))], w.cell_size)
                 for a in env.agents}
        for _ in range(400):
            env.step(goals)
        for i, a in enumerate(env.possible_agents):
            assert np.hypot(*(w.positions[i] - goals[a])) < 1.0, (seed, a)


def test_controller_plans_on_the_robots_own_map_only():
    """With prior "free", a robot that has not sensed the wall plans straight into it."""
    env = pettingzoo.make("parallel", "epizoo/gossip-v0", scenario="multi_task",
                          layout=tuple(WALL), n_robots=1, noise_std=0.0, n_tasks=0,
                          action_mode="waypoint", required_robots=(1, 1),
                          total_required_max=None, prior="free", sensing_radius=2.0)
    env.reset(seed=0)
    env.step({"robot_0": np.array([15.5, 3.5], dtype=np.float32)})
    path = env._controller.paths[0]
    assert len(path) == 2  # believed-free straight line: the wall is unknown to it


def test_blocked_tests_of_all_robots_equal_each_robots_own():
    """The controller tests every robot's path cells against its own map in one gather;
    each answer must be that robot's alone: no path, or a path cell now believed occupied
    (through replans, new obstacles on the maps, and UAVs, which have no path cells)."""
    from epizoo.core.sensing import OCCUPIED

    env = pettingzoo.make("parallel", "epizoo/gossip-v0", scenario="hetero", n_robots=4,
                          action_mode="waypoint", max_time=1e6)
    env.reset(seed=3)
    w, ctrl = env.world, env._controller
    rng = np.random.default_rng(3)
    high = env.action_space(env.agents[0]).high
    goals, checked = {}, {True: 0, False: 0}
    for step in range(300):
        if step % 15 == 0:
            goals = {a: rng.uniform(0, high).astype(np.float32) for a in env.agents}
        want = [ctrl.paths[i] is None or bool(
                    (w.known[i][ctrl.checks[i][:, 0], ctrl.checks[i][:, 1]] == OCCUPIED).any())
                for i in range(w.n_robots)]
        got = ctrl._all_blocked(w)
        assert got == want, step
        for i, g in enumerate(got):
            if ctrl.paths[i] is not None and len(ctrl.checks[i]):
                checked[g] += 1
        env.step(goals)
    assert checked[True] > 5 and checked[False] > 100, checked
