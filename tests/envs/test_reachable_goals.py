"""Exploration goals are reachable on the robot's own map (issue 15, item 4).

With ``prior="unknown"`` the lidar (no line of sight) reveals free cells behind
walls; a frontier there has no path. Before the fix greedy_frontier, del's
EXPLORE and flock picked such a goal by straight-line distance and the robot
stood still for the rest of the mission.
"""

from __future__ import annotations

import numpy as np
import pytest

from epizoo.core import paths, planning
from epizoo.envs.actions import traversable
from epizoo.envs.gossip import GossipEnv
from epizoo.envs.macros import EXPLORE
from epizoo.policies import make_env, make_team, run_episode
from tests.conftest import place

# A box (columns 8-19) the robot at x=7.5 half-sees through its wall; its only door
# (row 1, column 19) opens on a corridor the robot has not seen yet.
LAYOUT = ("H.......############..",
          "........#.............",
          "........#..........#..",
          "........#..........#..",
          "........#..........#..",
          "........#..........#..",
          "........#..........#..",
          "........############..",
          "......................")


@pytest.fixture
def env() -> GossipEnv:
    e = GossipEnv("multi_task", action_mode="macro", layout=LAYOUT, prior="unknown",
                  n_robots=1, n_tasks=0, max_tasks=1, required_robots=(1, 1),
                  total_required_max=None, noise_std=0.0, n_faults=0, sensing_radius=5.0)
    e.reset(seed=0)
    place(e.world, [[7.5, 3.5]])
    return e


def _has_path(world, xy) -> bool:
    trav = traversable(world, 0).copy()
    trav[tuple(planning.cell_of(world.positions[0], world.cell_size, trav.shape))] = True
    return paths.shortest_path(trav, world.positions[0], xy, world.cell_size) is not None


def test_the_box_interior_is_a_frontier_but_not_a_goal(env):
    w = env.world
    raw = planning.frontier_points(w.known[0], w.cell_size)
    assert (raw[:, 0] > 9).any()  # the lidar saw into the box: unreachable frontier exists
    assert not all(_has_path(w, p) for p in raw)
    goals = env.agent_view("robot_0").frontier()
    assert len(goals) and all(_has_path(w, p) for p in goals)
    assert not (goals[:, 0] > 8).any()


def test_the_explore_macro_drives_to_a_reachable_frontier(env):
    w, ctl = env.world, env._controller
    ctl._frontiers.clear()
    ctl.start(w, 0, EXPLORE, env._slots)
    goal = ctl.goal[0]
    assert goal[0] < 8 and _has_path(w, goal)  # before: a cell inside the box, no path
    v = ctl.velocities(w)
    assert np.hypot(*v[0]) > 0  # it drives; before, it stood still


@pytest.mark.parametrize("policy", ["greedy_frontier", "del", "flock"])
def test_a_single_explorer_no_longer_freezes(policy):
    # Seed 0 of `explore` with one robot: before the fix the robot stood still ~875 of 900 s
    # and the map stayed 18 % covered; now it covers the map and returns home.
    env = make_env(policy, "explore", n_robots=1, max_time=900.0)
    m = run_episode(env, make_team(policy, env), seed=0)
    assert m["success"] and np.isfinite(m["coverage_time"])
