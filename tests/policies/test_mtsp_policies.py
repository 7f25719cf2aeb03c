"""Ch. 5 replanners: team reasoning by hand, determinism, information flow and completion.

(The honesty replay in ``test_honesty.py`` covers these policies too.) The
completion grid here runs the two 30x30 settings; ``bench/completion.py mtsp``
runs all four.
"""

import subprocess
import sys
import types
from pathlib import Path

import numpy as np
import pytest

from epizoo import policies
from epizoo.policies import mtsp_team as team
from tests.epistemic.test_information_flow import _spread

MTSP_POLICIES = ("mtsp_backtrack", "mtsp_epistemic", "mcts")
ROOT = Path(__file__).resolve().parents[2]


def test_alg5_gives_each_task_to_the_bidder_whose_tour_it_lengthens_least():
    tasks = np.array([[10.0, 0.0], [0.0, 10.0], [12.0, 0.0]])
    pos = np.array([[0.0, 0.0], [0.0, 0.0]])
    ends = np.array([[20.0, 0.0], [0.0, 0.0]])
    # Robot 0 already has task 0 on its way to (20,0) (a 20 m tour); robot 1 has nothing.
    tours = team.balanced_partition([0, 1], pos, np.array([1.0, 1.0]), ends, tasks,
                                    {0: [0], 1: []}, [1, 2])
    # Task 1 (0,10): robot 0 would need 10 + 14.1 + 10 = 34.1 s, robot 1 20 s -> robot 1.
    # Task 2 (12,0): robot 0 20 s (on its way, after task 0); robot 1 10 + 15.6 + 12 = 37.6 s.
    assert tours == {0: [0, 2], 1: [1]}


def test_interception_5_13_by_hand():
    # A particle parked 10 m away; my reach grows at 1 m/s; r_c = 5 m: meet at t = 5 s.
    pts = np.array([[10.0, 0.0], [10.0, 0.0]])
    t, where = team.intercept_time(np.zeros(2), 1.0, pts, 0.0, 0.0, 5.0, step=0.5)
    assert t == 5.0 and where.tolist() == [10.0, 0.0]
    # It drives away along x at 0.5 m/s: gap = 10 + 0.5 t - t <= 5 -> t = 10 s.
    pts = np.array([[10.0, 0.0], [100.0, 0.0]])
    t, where = team.intercept_time(np.zeros(2), 1.0, pts, 0.0, 0.5, 5.0, step=0.5)
    assert t == 10.0 and where.tolist() == [15.0, 0.0]


def test_along_and_the_plan_is_the_same_for_every_robot():
    pts = np.array([[0.0, 0.0], [3.0, 4.0], [3.0, 10.0]])
    assert team.along(pts, [0.0, 2.5, 5.0, 8.0, 99.0]).tolist() == [
        [0, 0], [1.5, 2.0], [3, 4], [3, 7], [3, 10]]
    env = policies.make_env("mtsp_epistemic", "mtsp", n_robots=3)
    env.reset(seed=0)
    team_ = policies.make_team("mtsp_epistemic", env)
    for a, p in team_.items():
        p.reset(0)
        p.act(None, env.agent_view(a))
    plans = [p.plan0 for p in team_.values()]
    assert all(pl == plans[0] for pl in plans)
    assert sorted(sum(plans[0], [])) == list(range(10))


@pytest.mark.parametrize("name", MTSP_POLICIES)
def test_same_seed_same_episode(name):
    runs = []
    for _ in range(2):
        env = policies.make_env(name, "mtsp", n_robots=3, n_faults=1)
        m = policies.run_episode(env, policies.make_team(name, env), seed=4)
        runs.append((m["mission_time"], m["distance"], m["task_times"],
                     env.world.positions.tobytes()))
    assert runs[0] == runs[1]


_SCRIPT = """
import sys
from epizoo import policies
env = policies.make_env(sys.argv[1], "mtsp", n_robots=3, n_faults=2)
m = policies.run_episode(env, policies.make_team(sys.argv[1], env), seed=6)
print(m["mission_time"], m["distance"], env.world.positions.tobytes().hex())
"""


def test_same_seed_same_episode_across_processes():
    outs = [subprocess.run([sys.executable, "-c", _SCRIPT, "mcts"], capture_output=True,
                           text=True, cwd=ROOT, check=True).stdout for _ in range(2)]
    assert outs[0] == outs[1] and outs[0].strip()


@pytest.mark.parametrize("name", MTSP_POLICIES)
def test_a_robot_acts_alike_until_news_of_a_teammates_difference_can_reach_it(name):
    """Two episodes, same seed; in B robot j is stopped from the start (its own actions are
    overridden). A robot no news of j has reached must choose the same waypoints in A and B."""
    # One fault in the scenario: with none, an epistemic robot knows every teammate is
    # healthy (the count is public) and would not react to j at all.
    envs = [policies.make_env(name, "mtsp_90", n_robots=4, n_faults=1) for _ in range(2)]
    teams = [policies.make_team(name, e) for e in envs]
    obs = [e.reset(seed=1)[0] for e in envs]
    for t in teams:
        for k, p in enumerate(t.values()):
            p.reset(100 + k)
    wa, wb = envs[0].world, envs[1].world
    agents = envs[0].possible_agents
    j = 3
    taint = np.zeros(4, dtype=bool)
    taint[j] = True
    compared, differed = 0, False
    for _ in range(160):
        acts = [{a: t[a].act(o[a], e.agent_view(a)) for a in agents}
                for t, o, e in zip(teams, obs, envs, strict=True)]
        acts[1][agents[j]] = wb.positions[j].astype(np.float32)  # j holds still in B
        for i in np.flatnonzero(~taint):
            assert np.array_equal(acts[0][agents[i]], acts[1][agents[i]]), (i, wa.time)
            compared += 1
        differed |= any(not np.array_equal(acts[0][agents[i]], acts[1][agents[i]])
                        for i in np.flatnonzero(taint) if i != j)
        if not envs[0].agents or not envs[1].agents:
            break
        obs = [e.step(a)[0] for e, a in zip(envs, acts, strict=True)]
        # News of j spreads by sensing j or a task whose progress differs, and by merges.
        # (mTSP tasks have no work: a visit completes them, so compare ``done`` too.)
        done_differs = wa.tasks.done != wb.tasks.done
        for w in (wa, wb):
            d2 = ((w.positions[:, None] - w.tasks.pos[None, done_differs]) ** 2).sum(-1)
            taint |= (d2 <= w.sensing_radius ** 2).any(axis=1)
        taint = _spread(taint, wa, wb)
    assert compared > 50
    if taint.sum() > 1 and name != "mtsp_backtrack":
        assert differed  # the epistemic policies do react to news of j (test is sensitive)


def _grid(name, preset, seeds):
    failures = []
    for n in (2, 3, 4, 5):
        for faults in (0, 1, 2):
            if faults >= n:
                continue  # every robot could stop: no one would be left to find them
            for seed in seeds:
                env = policies.make_env(name, preset, n_robots=n, n_faults=faults)
                m = policies.run_episode(env, policies.make_team(name, env), seed=seed)
                if not (m["success"] and m["mission_time"] < env.spec.world.max_time):
                    failures.append((n, faults, seed, m["mission_time"], m["tasks_done"]))
    return failures


@pytest.mark.parametrize("name", ["mcts", "mtsp_epistemic"])
@pytest.mark.parametrize("preset", ["mtsp_30a", "mtsp_30b"])
def test_replanners_finish_every_mission_of_the_30m_settings(name, preset):
    assert not _grid(name, preset, range(5))


def _planned_team(name, preset, n, n_faults, seed):
    env = policies.make_env(name, preset, n_robots=n, n_faults=n_faults)
    obs, _ = env.reset(seed=seed)
    team_ = policies.make_team(name, env)
    for a, p in team_.items():
        p.reset(0)
        p.act(obs[a], env.agent_view(a))
    return env, team_


def test_the_last_resort_sweep_passes_within_sensing_range_of_every_point_of_the_area():
    env, team_ = _planned_team("mcts", "mtsp_90", 3, 1, seed=0)
    p, view = team_["robot_1"], env.agent_view("robot_1")
    path = p.sweep_path(view, 2)
    pts = np.vstack([p.starts[2], p.ends[2], p.tasks[p.plan0[2]]])
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    gx, gy = np.meshgrid(np.linspace(lo[0], hi[0], 40), np.linspace(lo[1], hi[1], 40))
    grid = np.stack([gx.ravel(), gy.ravel()], axis=1)
    gap = np.hypot(*(grid[:, None] - path[None]).transpose(2, 0, 1)).min(axis=1)
    assert gap.max() <= p.r_s  # a robot stopped anywhere there is sensed


def test_a_stopped_robot_the_backtracking_missed_is_found_by_the_sweep():
    # mtsp_90, 3 robots, robots 0 and 2 stopped early (seed 4); 2 stopped off its own area,
    # where it had gone to find robot 1. Robot 1 found 0, but its backtracking along 2's
    # planned route, then its sweep of 2's area, missed 2, and it waited at its depot until
    # the 600 s cap. The whole-map sweep finds 2, whose remaining tasks are then
    # re-auctioned to robot 1.
    env = policies.make_env("mcts", "mtsp_90", n_robots=3, n_faults=2)
    team_ = policies.make_team("mcts", env)
    m = policies.run_episode(env, team_, seed=4)
    assert m["success"] and team_["robot_1"].swept.get(2) == 2
    assert env.world.factor[[0, 2]].tolist() == [0.0, 0.0]  # the case described above


def test_a_second_checker_steps_in_only_while_two_faults_may_be_unknown():
    # mtsp_150, 3 robots, 2 faults, seed 4: robots 0 and 2 are each other's first checker
    # (their depots are nearest each other), so if both stop nobody else looks for them
    # unless robot 1, second in line for each, steps in a period later. (The baseline:
    # its checks start a period after j's planned finish, L1516.)
    env, team_ = _planned_team("mtsp_backtrack", "mtsp_150", 3, 2, seed=4)
    p0, p1 = team_["robot_0"], team_["robot_1"]
    v0, v1, v2 = (env.agent_view(a) for a in ("robot_0", "robot_1", "robot_2"))
    assert p1._checkers(0, set()) == [2, 1] and p1._checkers(2, set()) == [0, 1]
    period = p1.finish0[0] / p1.slowest
    dt = env.spec.world.dt
    assert p1._check_after(v1, 0, set(), unknown=2) == pytest.approx(2 * period + dt)
    assert p1._check_after(v1, 0, set(), unknown=1) == float("inf")  # one fault: 2 is healthy
    # Mutual first checkers: the higher id (2) waits for 0's round trip between depots.
    d = float(np.hypot(*(p0.ends[0] - p0.ends[2])))
    assert team_["robot_2"]._check_after(v2, 0, set(), 2) == pytest.approx(
        period + dt + 2 * d / p0.nominal[0])
    assert p0._check_after(v0, 2, set(), 2) == pytest.approx(p0.finish0[2] / p0.slowest + dt)


def test_an_epistemic_checker_starts_once_only_the_slower_hypotheses_are_left():
    # Same team, epistemic: robot 0 checks on 2 once 2's 0.8 particle would be home (and
    # 2 was not seen there), before the baseline's slowest-hypothesis wait.
    env, team_ = _planned_team("mtsp_epistemic", "mtsp_150", 3, 2, seed=4)
    p0, view = team_["robot_0"], env.agent_view("robot_0")
    start = p0._check_after(view, 2, set(), 2)
    assert p0.finish0[2] / 0.8 < start < p0.finish0[2] / p0.slowest


def _search_log(name, preset, n, n_faults, seed):
    """Every search an ``name`` team starts: (robot, teammate, faults it knew of, time)."""
    env = policies.make_env(name, preset, n_robots=n, n_faults=n_faults)
    team_ = policies.make_team(name, env)
    log = []
    for p in team_.values():
        start = p._start_search

        def spy(j, waypoints, p=p, start=start):
            view = env.agent_view(p.agent)
            log.append((p.index, j, int((np.asarray(view.kb_factor) < 1).sum()), view.time,
                        float(view.kb_factor[j])))
            start(j, waypoints)
        p._start_search = spy
    m = policies.run_episode(env, team_, seed=seed)
    return m, log


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_no_epistemic_search_for_a_teammate_once_every_fault_is_known_or_it_is_slowed(seed):
    # mtsp_90, 3 robots, 1 fault: once a robot knows of the one fault, the others are healthy
    # (the count is public); a teammate known slowed has had its fault and comes home.
    m, log = _search_log("mtsp_epistemic", "mtsp_90", 3, 1, seed)
    assert m["success"]
    for robot, j, known, t, factor in log:
        assert known < 1 or factor == 0.0, (robot, j, t)
        assert not 0.0 < factor < 1.0, (robot, j, t)


def test_a_teammate_seen_moving_is_checked_again_if_it_never_comes_home():
    # 90x90 m, 2 robots, seed 200 (the study's map 1003): robot 0 sensed robot 1 moving
    # while searching for it and marked it checked; robot 1 stopped later. The mark was
    # permanent, so robot 0 waited at its depot until the 600 s cap; now it checks again
    # once robot 1 is still not home a period later.
    env = policies.make_env("mcts", "mtsp", n_robots=2, n_faults=1, width=90.0, height=90.0,
                            cell_size=2.0, n_tasks=30, max_tasks=30, max_time=600.0,
                            map_seed=1003)
    m = policies.run_episode(env, policies.make_team("mcts", env), seed=200)
    assert env.world.factor.tolist() == [1.0, 0.0]  # the case described above
    assert m["success"] and m["mission_time"] < 300.0


def test_a_sweep_that_cannot_end_before_the_time_limit_is_not_started():
    env, team_ = _planned_team("mcts", "mtsp_90", 3, 1, seed=0)
    p, view = team_["robot_1"], env.agent_view("robot_1")
    path = p.sweep_path(view, 2, whole_map=True)
    legs = np.vstack([view.position, path, p.ends[1]])
    drive = team.path_length(legs) / p.nominal[1]
    assert drive < env.spec.world.max_time and p._ends_in_time(view, path)
    late = types.SimpleNamespace(position=view.position, speed_factor=view.speed_factor,
                                 time=env.spec.world.max_time - 0.5 * drive)
    assert not p._ends_in_time(late, path)
