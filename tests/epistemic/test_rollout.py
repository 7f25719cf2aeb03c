"""The common-belief rollout of the team convention, and what is read from it (issue 10)."""

import dataclasses
import math

import numpy as np
import pytest

from epizoo.epistemic.knowledge import SyncRecord
from epizoo.epistemic.rollout import EXPLORING, ConventionRollout
from epizoo.policies import make_env, make_team, run_episode


def _disconnected_del_env(seed=3, n=4, steps=12, **kw):
    """A del team stepped until it split up after a sync (macro mode: the rollout model)."""
    env = make_env("del", "multi_task", n_robots=n, **kw)
    obs, infos = env.reset(seed=seed)
    team = make_team("del", env)
    for p in team.values():
        p.reset(0)
    for _ in range(200):
        acts = {a: team[a].act(obs[a], env.agent_view(a) if infos[a]["decision"] else None)
                for a in env.agents}
        obs, _, _, _, infos = env.step(acts)
        steps -= env.world.labels.any()
        if steps <= 0 and env.world.labels.any():
            return env, team, obs, infos
    raise AssertionError("the team never split up")


def _record_rows(env):
    """Each robot's own copy of the sync record it holds (they were merged: identical)."""
    rec = env._epi.knowledge.syncs[float(env.world.sync_time[0])]
    return [SyncRecord(rec.time, rec.pos.copy(), rec.plan.copy(), rec.arc.copy(),
                       rec.factor.copy(), rec.known.copy(),
                       None if rec.macro is None else rec.macro.copy(),
                       None if rec.goal is None else rec.goal.copy())
            for _ in range(env.world.n_robots)]


def test_robots_sharing_a_record_compute_bit_identical_rollouts():
    env, *_ = _disconnected_del_env()
    w = env.world
    rolls = [ConventionRollout(r, env.spec, w.kinds, w.home, 120.0) for r in _record_rows(env)]
    t = w.time + 40.0
    hyp = np.asarray(env.spec.faults.hypotheses)
    first = rolls[0].hypotheses(t, hyp)
    for r in rolls[1:]:
        assert np.array_equal(r.hypotheses(t, hyp), first)
        assert np.array_equal(r.map, rolls[0].map)
    # The env keeps one rollout per record, shared by every robot that holds it.
    shared = {id(env._epi.rollout(w, i)) for i in range(w.n_robots)}
    assert len(shared) == 1
    assert not np.array_equal(first[:, 0], rolls[0].positions(rolls[0].t0))  # it moved


def test_hypotheses_are_the_positions_at_each_hypothesis():
    env, *_ = _disconnected_del_env()
    w = env.world
    rec = dataclasses.replace(_record_rows(env)[0],  # known faults: f / known > 1 too
                              factor=np.array([1.0, 0.5, 0.25, 0.0][:w.n_robots]))
    roll = ConventionRollout(rec, env.spec, w.kinds, w.home, 120.0)
    hyp = np.array([1.0, 0.75, 0.5, 0.3, 0.0])
    for t in (w.time, w.time + 7.3, w.time + 61.0):
        got = roll.hypotheses(t, hyp)
        want = np.stack([roll.positions(t, f) for f in hyp], axis=1)
        assert got.shape == (w.n_robots, len(hyp), 2)
        np.testing.assert_array_equal(got, want)  # bit for bit


def test_incremental_advance_equals_one_long_advance():
    env, *_ = _disconnected_del_env()
    w = env.world
    rec = _record_rows(env)
    a = ConventionRollout(rec[0], env.spec, w.kinds, w.home, 30.0)
    b = ConventionRollout(rec[1], env.spec, w.kinds, w.home, 30.0)
    t_end = a.t0 + 80.0
    for t in np.arange(a.t0, t_end + 1e-9, env.spec.world.dt):
        a.advance_to(float(t))
    b.advance_to(t_end)
    assert a.steps == b.steps
    assert np.array_equal(a.positions(t_end), b.positions(t_end))
    assert np.array_equal(a.status, b.status)


def test_rollout_explores_the_believed_map_and_meets_after_the_threshold():
    env, *_ = _disconnected_del_env()
    w = env.world
    rec = _record_rows(env)[0]
    roll = ConventionRollout(rec, env.spec, w.kinds, w.home, rendezvous_time=20.0)
    unknown0 = int((roll.map == -1).sum())
    roll.advance_to(roll.t0 + 10.0)
    assert (roll.map == -1).sum() < unknown0  # simulated sensing marks the believed map
    assert (roll.swept >= 0).sum() == (rec.known == -1).sum() - (roll.map == -1).sum()
    # Slower hypotheses lag behind along the same route (time-dilated).
    t = roll.t0 + 10.0
    half = roll.positions(t, 0.5)
    assert np.allclose(half, roll.positions(roll.t0 + 5.0))
    roll.advance_to(roll.t0 + 200.0)
    assert roll.met_by(roll.t0 + 200.0)  # (3.7): they met once the threshold passed


def test_disconnected_particles_are_read_from_the_rollout():
    env, *_ = _disconnected_del_env(empathy_tracking="always")  # no contact rollouts
    w, p = env.world, env._epi.particles
    assert p.contact_of is None
    apart = np.argwhere(w.labels[:, None] != w.labels[None, :])
    assert len(apart)
    for i, j in apart:  # observer i reads the rollout of its own sync record
        roll = env._epi.rollout(w, int(i)).hypotheses(w.time, p.hyp)
        assert np.array_equal(p.belief[i, j], roll[j])
        assert np.array_equal(p.empathy[i, j], roll[i])
    view = env.agent_view("robot_0")
    assert view.tracking == bool(env._epi.rollout(w, 0).active(0, w.time))


def test_plan_model_keeps_the_announced_plan_particles():
    env, *_ = _disconnected_del_env(belief_model="plan")
    p = env._epi.particles
    assert env.belief_model == "plan" and p.rollout_of is None
    assert not env.agent_view("robot_0").tracking


def test_belief_model_defaults_and_bad_values():
    assert make_env("del", "multi_task").belief_model == "rollout"
    assert make_env("greedy_frontier", "multi_task").belief_model == "plan"
    with pytest.raises(ValueError, match="belief_model='oracle'"):
        make_env("del", "multi_task", belief_model="oracle")
    with pytest.raises(ValueError, match="rendezvous_time=0"):
        make_env("del", "multi_task", rendezvous_time=0)


@pytest.mark.parametrize("preset,over", [("multi_task", dict(n_robots=5)),
                                         ("hetero", dict(n_robots=5, n_faults=2)),
                                         ("coverage", dict(n_robots=3, n_faults=1))])
def test_connected_robots_hold_identical_alive_sets_of_outsiders(preset, over):
    env = make_env("del", preset, max_time=120.0, **over)
    checks = 0

    def hook(e):
        nonlocal checks
        w, alive = e.world, e._epi.particles.alive()
        for i in range(w.n_robots):
            for j in np.flatnonzero(w.labels == w.labels[i]):
                outsiders = w.labels != w.labels[i]
                assert np.array_equal(alive[i, outsiders], alive[j, outsiders])
                checks += int(i != j and outsiders.any())

    run_episode(env, make_team("del", env), seed=11, on_step=hook)
    assert checks > 0  # linked pairs with outsiders really were checked


def test_tracking_robot_heads_where_its_particle_heads():
    env = make_env("del", "multi_task", n_robots=3, max_time=300.0)
    seen = 0

    def hook(e):
        nonlocal seen
        c, w = e._controller, e.world
        for i in np.flatnonzero(c.tracking & ~c.deciding & (c.macro == 1)):
            roll = e._epi.rollout(w, i)
            f = float(e._epi.particles.hyp[e._epi.particles.own_hypothesis(w)[i]])
            options = [roll.goal_of(i, w.time - d, f) for d in (0.0, e.spec.world.dt)]
            options += [roll.positions(w.time - d, f)[i] for d in np.arange(0, 2.5, 0.5)]
            assert any(np.allclose(c.goal[i], o) for o in options)
            assert roll.status_of(i, w.time, f) != EXPLORING
            seen += 1

    run_episode(env, make_team("del", env), seed=5, on_step=hook)
    assert seen > 0


def test_belief_errors_are_measured_from_the_true_state():
    env, *_ = _disconnected_del_env()
    w, p = env.world, env._epi.particles
    belief, empathy = env.belief_errors()
    hi, hj = np.nonzero(w.labels[:, None] != w.labels[None, :])
    alive = p.alive()[hi, hj]
    b = np.where(alive.any(1), alive.argmax(1), 0)
    assert np.allclose(belief, np.hypot(*(p.belief[hi, hj, b] - w.positions[hj]).T))
    assert len(empathy) == len(hi)


def test_run_episode_reports_belief_error_and_exact_coverage_time():
    env = make_env("del", "multi_task", n_robots=3)
    steps = []  # (end time, coverage) of every env.step (a macro step spans many dt)
    m = run_episode(env, make_team("del", env), seed=4,
                    on_step=lambda e: steps.append((e.world.time, e.world.coverage())))
    for k in ("belief_error", "empathy_error"):
        assert set(m[k]) == {"median", "p90", "n"}
        assert m[k]["n"] == len(m[f"{k}_samples"])
    assert m["belief_error"]["n"] > 0 and math.isfinite(m["belief_error"]["median"])
    dt = env.spec.world.dt
    ct = m["coverage_time"]
    assert math.isfinite(ct) and abs(ct / dt - round(ct / dt)) < 1e-6  # on the dt grid
    target = env.spec.world.coverage_target
    k = next(k for k, (_, c) in enumerate(steps) if c >= target - 1e-12)
    assert (steps[k - 1][0] if k else 0.0) < ct <= steps[k][0]  # inside the step it crossed


def test_each_observer_asks_for_its_own_records_rollout():
    env, team, obs, infos = _disconnected_del_env()
    p, w = env._epi.particles, env.world
    asked = []

    def spy(world, i):
        asked.append(i)
        return env._epi.rollout(world, i)

    p.rollout_of = spy
    p.update(w)
    holders = [int(i) for i in np.flatnonzero((w.labels[:, None] != w.labels[None, :]).any(1))]
    # One rollout per distinct record, asked for by the first observer holding it.
    records = {float(w.sync_time[i]): i for i in reversed(holders)}
    assert sorted(asked) == sorted(records.values())
