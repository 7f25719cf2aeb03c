"""Contact rollouts: a teammate learned of after the sync is rolled out from that knowledge."""

import numpy as np

from epizoo.epistemic.rollout import EXPLORING, ConventionRollout
from epizoo.epistemic.state import _contact_keys
from epizoo.policies import make_env, make_team


def _stepped_del_env(seed=3, n=5, **kw):
    """A del team in macro mode (default tracking: contact rollouts on), and its policies."""
    env = make_env("del", "multi_task", n_robots=n, **kw)
    obs, infos = env.reset(seed=seed)
    team = make_team("del", env)
    for p in team.values():
        p.reset(0)
    return env, team, obs, infos


def _step(env, team, obs, infos):
    acts = {a: team[a].act(obs[a], env.agent_view(a) if infos[a]["decision"] else None)
            for a in env.agents}
    return env.step(acts)[0::4]


def _contacts_after_sync(w):
    """(i, j) pairs apart now whose knowledge of j is newer than i's sync."""
    apart = w.labels[:, None] != w.labels[None, :]
    return np.argwhere(apart & (w.kb_time > w.sync_time[:, None] + 1e-9))


def test_a_teammate_just_left_is_believed_near_where_it_is():
    env, team, obs, infos = _stepped_del_env()
    w, p, epi = env.world, env._epi.particles, env._epi
    contact_err, sync_err, bound = [], [], []
    for _ in range(150):
        obs, infos = _step(env, team, obs, infos)
        if not env.agents:
            break
        for i, j in _contacts_after_sync(w):
            age = w.time - w.kb_time[i, j]
            if age > 1.5:
                continue
            true = w.positions[j]
            contact_err.append(float(np.hypot(*(p.belief[i, j, 0] - true))))
            sync = epi.rollout(w, int(i)).particle(int(j), w.time, p.hyp)[0]
            sync_err.append(float(np.hypot(*(sync - true))))
            # Both j and its particle moved at most v·age from where i last knew j was.
            bound.append(2.0 * float(w.max_speed[j]) * age + 1e-6)
    assert len(contact_err) >= 5
    assert (np.array(contact_err) <= np.array(bound)).all()
    assert np.mean(sync_err) > 2 * np.mean(contact_err)  # the sync's rollout knows less


def test_holders_of_the_same_knowledge_share_one_contact_rollout():
    env, team, obs, infos = _stepped_del_env()
    w, epi, p = env.world, env._epi, env._epi.particles
    checked = 0
    for _ in range(150):
        obs, infos = _step(env, team, obs, infos)
        if not env.agents:
            break
        assert set(epi._contacts) <= _contact_keys(w, epi.knowledge.empathy_source()[0])  # pruned
        pairs = _contacts_after_sync(w)
        for i, j in pairs:
            for k, jj in pairs:
                if jj != j or k <= i or w.kb_time[k, j] != w.kb_time[i, j] \
                        or w.sync_time[k] != w.sync_time[i]:
                    continue
                assert np.array_equal(p.belief[i, j], p.belief[k, j])
                kb = epi.knowledge
                state = [(w.kb_pos[r, j], kb.kb_plan[r, j], kb.kb_arc[r, j],
                          w.kb_factor[r, j], kb.kb_macro[r, j]) for r in (i, k)]
                built = [epi._reanchor(w, int(r), int(j), float(w.kb_time[r, j]), s)
                         for r, s in zip((i, k), state, strict=True)]
                later = w.time + 15.0
                assert np.array_equal(built[0].hypotheses(later, p.hyp),
                                      built[1].hypotheses(later, p.hyp))
                checked += 1
    assert checked > 0


def test_empathy_is_the_contact_rollout_the_teammate_holds_of_me():
    env, team, obs, infos = _stepped_del_env()
    w, p, kb = env.world, env._epi.particles, env._epi.knowledge
    checked = 0
    for _ in range(150):
        obs, infos = _step(env, team, obs, infos)
        if not env.agents:
            break
        apart = w.labels[:, None] != w.labels[None, :]
        snap = kb.snap_time[:, :, 0]
        for i, j in np.argwhere(apart & (snap > w.sync_time[:, None] + 1e-9)):
            if w.kb_time[j, i] == snap[i, j] and w.sync_time[j] == w.sync_time[i]:
                # j learned nothing newer of me: my empathy particle is its belief of me.
                assert np.array_equal(p.empathy[i, j], p.belief[j, i])
                checked += 1
    assert checked > 0


def test_always_tracking_keeps_the_sync_rollout():
    env, *_ = _stepped_del_env(empathy_tracking="always")
    assert env._epi.particles.contact_of is None


def test_a_reanchored_copy_leaves_its_parent_alone():
    env, team, obs, infos = _stepped_del_env()
    for _ in range(10):
        obs, infos = _step(env, team, obs, infos)
    w = env.world
    rec = env._epi.knowledge.syncs[float(w.sync_time[0])]
    parent = ConventionRollout(rec, env.spec, w.kinds, w.home, 120.0)
    twin = ConventionRollout(rec, env.spec, w.kinds, w.home, 120.0)
    t = rec.time + 20.0
    pos = w.positions[1].copy()
    assert not np.allclose(pos, parent.positions(t)[1])
    copy_ = parent.reanchored(1, t, pos, None, EXPLORING, 1.0)
    assert np.array_equal(copy_.positions(t)[1], pos)
    others = [k for k in range(w.n_robots) if k != 1]
    assert np.array_equal(copy_.positions(t)[others], parent.positions(t)[others])
    copy_.advance_to(t + 30.0)
    parent.advance_to(t + 30.0)
    twin.advance_to(t + 30.0)
    assert np.array_equal(parent.positions(t + 30.0), twin.positions(t + 30.0))
    assert np.array_equal(parent.map, twin.map)
    # The copy's robot 1 went its own way (from where it restarted), the parent's did not.
    soon = t + 2.0
    assert not np.array_equal(copy_.positions(soon)[1], parent.positions(soon)[1])
