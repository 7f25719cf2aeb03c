"""Belief, empathy and common-belief particles against hand-built situations."""

import numpy as np
import pettingzoo

from epizoo.core.world import Faults
from epizoo.epistemic.knowledge import SyncRecord
from epizoo.epistemic.particles import CommonBelief

STRIP = tuple(["H" + "." * 49] + ["." * 50 for _ in range(9)])  # 50 x 10 m, open


def strip_env(**kw):
    base = dict(scenario="multi_task", layout=STRIP, n_tasks=0, max_tasks=1,
                required_robots=(1, 1), total_required_max=None, action_mode="waypoint",
                max_time=1e4, n_faults=0, hypotheses=(1.0, 0.5, 0.25))
    return pettingzoo.make("parallel", "epizoo/gossip-v0", **{**base, **kw})


def test_connected_teammates_particles_are_their_true_positions():
    env = pettingzoo.make("parallel", "epizoo/gossip-v0", scenario="multi_task",
                          action_mode="waypoint")
    env.reset(seed=2)
    rng = np.random.default_rng(0)
    space = env.action_space("robot_0")
    checked = 0
    for t in range(120):
        if t % 15 == 0:
            goals = {a: rng.uniform(space.low, space.high) for a in env.agents}
        env.step(goals)
        w, p = env.world, env._epi.particles
        for i in range(w.n_robots):
            for j in np.flatnonzero(w.labels == w.labels[i]):
                assert np.array_equal(p.belief[i, j], np.repeat(w.positions[j][None], 3, 0))
                checked += 1
    assert checked > 120 * w.n_robots  # some pairs really were connected


def test_nominal_teammate_stays_near_its_nominal_particle_while_disconnected():
    env = strip_env(n_robots=2, comm_radius=6.0, noise_std=0.2, ugv_speed=2.0, dt=0.5)
    env.reset(seed=0)
    w, p = env.world, env._epi.particles
    goals = {"robot_0": np.array([1.0, 1.0]), "robot_1": np.array([48.5, 5.5])}
    disconnected = 0
    for _ in range(60):
        env.step(goals)
        if w.labels[0] != w.labels[1]:
            disconnected += 1
            age = w.time - w.kb_time[0, 1]
            steps = age / w.scenario.world.dt
            bound = 2.0 * 0.5 + 4 * 0.2 * np.sqrt(0.5 * steps) + 0.3
            assert np.hypot(*(p.belief[0, 1, 0] - w.positions[1])) <= bound
    assert disconnected > 20


def test_faulted_teammates_nominal_particle_is_refuted_and_the_true_one_survives():
    # robot_0: a fast UAV that flies ahead to x = 30; robot_1: a UGV that announced
    # the same line to x = 48 before they lost touch, then drops to 0.25 speed.
    env = strip_env(n_robots=2, kinds=("uav", "ugv"), uav_speed=6.0, ugv_speed=2.0,
                    comm_radius=10.0, sensing_radius=5.0, noise_std=0.0)
    env.reset(seed=0)
    w, p = env.world, env._epi.particles
    w.faults = Faults(robot=np.array([1]), time=np.array([8.0]), factor=np.array([0.25]))
    goals = {"robot_0": np.array([30.5, 1.5]), "robot_1": np.array([48.5, 1.5])}
    nominal_refuted_at = None
    for _ in range(80):
        env.step(goals)
        if w.labels[0] == w.labels[1] and w.time > 8.0:
            break  # back in touch: beliefs are fresh again
        if p.refuted[0, 1, 0] and nominal_refuted_at is None:
            nominal_refuted_at = w.time
            assert w.kb_factor[0, 1] == 1.0  # never told: it inferred the fault by sensing
        if nominal_refuted_at is not None:
            assert p.refuted[0, 1, 0] and not p.refuted[0, 1, 2]
    assert nominal_refuted_at is not None and nominal_refuted_at > 8.0


def test_faulted_robot_tracks_the_empathy_particle_of_its_own_fault():
    env = strip_env(n_robots=2, comm_radius=3.0, noise_std=0.0)
    env.reset(seed=0)
    w, p = env.world, env._epi.particles
    w.faults = Faults(robot=np.array([1]), time=np.array([0.0]), factor=np.array([0.5]))
    env.step({"robot_0": np.array([1.0, 1.0]), "robot_1": np.array([40.5, 1.5])})
    assert p.own_hypothesis(w).tolist() == [0, 1]
    assert np.array_equal(p.tracked_empathy(w)[1], p.empathy[1, :, 1])


def test_robots_sharing_a_sync_roll_out_identical_common_beliefs_without_talking():
    env = strip_env(n_robots=3, comm_radius=12.0, noise_std=0.2)
    env.reset(seed=0)
    w, kb = env.world, env._epi.knowledge
    goals = {"robot_0": np.array([48.5, 1.5]), "robot_1": np.array([25.5, 8.5]),
             "robot_2": np.array([1.0, 8.5])}
    rows, ts = None, None
    for _ in range(40):
        env.step(goals)
        if not w.labels.any():  # all together: each robot's own record of this sync
            ts = float(w.time)
            rows = [SyncRecord(ts, w.kb_pos[i].copy(), kb.kb_plan[i].copy(),
                               kb.kb_arc[i].copy(), w.kb_factor[i].copy()) for i in range(3)]
    assert rows is not None and (kb.kb_plan[0] >= 0).all()  # plans were announced
    assert w.labels.any() and (w.sync_time == ts).all()  # split since, no new sync
    beliefs = [CommonBelief(r, env._epi.plans, w).positions(w.time) for r in rows]
    assert all(np.array_equal(beliefs[0], b) for b in beliefs[1:])
    views = [env.agent_view(a).common_belief for a in env.agents]
    assert all(np.array_equal(views[0], v) for v in views)
    assert not np.array_equal(beliefs[0], w.positions)  # a belief, not the truth
