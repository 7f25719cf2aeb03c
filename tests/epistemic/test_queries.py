"""The DEL queries: exact on facts, in agreement with the particle sets, and the (3.9) anchor."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from epizoo import policies
from epizoo.epistemic import queries
from epizoo.epistemic.factored import FactoredBeliefs, Facts
from epizoo.epistemic.logic import CB, Atom, B, K, Not, Or, status

H = 2


def _random_facts(n: int, f: int, rng: np.random.Generator) -> Facts:
    """Random facts meeting the consistency conditions (values 0 = false, 1 = true)."""
    value = rng.random(f) < 0.5
    possible = rng.random((n, f, 2)) < 0.5
    possible[:, np.arange(f), value.astype(int)] = True  # veridical
    believed = np.where(possible.all(-1), rng.random((n, f)) < 0.5, possible[..., 1])
    possible2 = rng.random((n, n, f, 2)) < 0.5
    believed2 = rng.random((n, n, f)) < 0.5
    possible2[np.arange(n)[:, None, None], np.arange(n)[None, :, None], np.arange(f),
              believed2.astype(int)] = True
    possible2 |= np.eye(2, dtype=bool)[believed.astype(int)][:, None]
    r = np.arange(n)
    possible2[r, r], believed2[r, r] = possible, believed
    return Facts(tuple(f"fact{k}" for k in range(f)), value, possible, believed, possible2,
                 believed2)


def _random_model(n: int, f: int, rng: np.random.Generator) -> FactoredBeliefs:
    from tests.epistemic.test_logic import consistent

    base = consistent(rng.integers(0, H, n), rng.random((n, n, H)) < 0.5,
                      rng.random((n, n, n, H)) < 0.5)
    return FactoredBeliefs(base.own, base.alive, base.alive2, _random_facts(n, f, rng))


@pytest.mark.parametrize("seed", range(25))
def test_factored_facts_match_the_explicit_model(seed: int) -> None:
    rng = np.random.default_rng(seed)
    n, f = int(rng.integers(2, 4)), int(rng.integers(1, 3))
    fb = _random_model(n, f, rng)
    m = fb.to_explicit()
    facts = [Atom(name) for name in fb.facts.names]
    for i, j in itertools.product(range(n), range(n)):
        for p in facts + [status(j, b) for b in range(H)]:
            for g in (K(i, p), B(i, p), K(i, Not(p)), B(i, Not(K(j, p))), B(i, B(j, p)),
                      B(i, K(j, Or(p, facts[0])))):
                assert fb.holds(g) == m.holds_designated(g), g


def test_facts_are_checked() -> None:
    fb = _random_model(2, 1, np.random.default_rng(0))
    bad = fb.facts.possible.copy()
    bad[0, 0, int(fb.facts.value[0])] = False
    with pytest.raises(ValueError, match="veridical"):
        FactoredBeliefs(fb.own, fb.alive, fb.alive2, Facts(
            fb.facts.names, fb.facts.value, bad, fb.facts.believed, fb.facts.possible2,
            fb.facts.believed2))
    with pytest.raises(ValueError, match="not statuses"):
        FactoredBeliefs(fb.own, fb.alive, fb.alive2, Facts(("s0=1",), *(
            getattr(fb.facts, k) for k in ("value", "possible", "believed", "possible2",
                                           "believed2"))))


def _old_taken(view, slot_pos: np.ndarray, near: float) -> int | None:
    """The array rule the L983 query replaced (believed position near, own Voronoi cell)."""
    j = int(view.partition(slot_pos[None])[0])
    free = view.alive.any(axis=1)
    if (j != view.index and not view.linked[j] and free[j]
            and np.hypot(*(view.believed_position(j) - slot_pos)) <= near):
        return j
    return None


@pytest.mark.parametrize("preset, n, faults", [("multi_task", 5, 1), ("hetero", 4, 2),
                                                ("coverage", 3, 2)])
def test_del_answers_agree_with_the_particle_sets(preset, n, faults) -> None:
    env = policies.make_env("del", preset, n_robots=n, n_faults=faults, comm_radius=8.0,
                            max_time=300.0)
    seen = {"views": 0, "refuted_all": 0, "tell": 0, "taken": 0}

    def check(agent, obs, view, action):
        if view is None:
            return
        model, me, h = view.del_model(), view.index, len(view.hypotheses)
        near = 2.0 * view.sensing_radius
        for j in range(len(view.alive)):
            refuted_all = j != me and not view.alive[j].any()
            assert queries.excluded(model, me, j, h) == refuted_all
            seen["refuted_all"] += refuted_all
            for t in view.tasks:
                told = j == me or bool(view.linked[j] or t.believed_known_by[j])
                assert queries.must_tell(model, me, j, t.slot) == (not told)
                seen["tell"] += not told
        for t in view.tasks:
            by = queries.assumed_taken_by(model, me, t.slot, h)
            assert by == _old_taken(view, t.pos, near)
            seen["taken"] += by is not None
        assert queries.common_anchor(view.anchor_model(), h) == view.anchor
        seen["views"] += 1

    # Episodes until every kind of answer has been non-trivial at least once (one
    # episode rarely has a robot refute every particle of a teammate).
    for seed in range(1000, 1006):
        policies.run_episode(env, policies.make_team("del", env), seed=seed, recorder=check)
        if min(seen.values()) > 0:
            break
    assert seen["views"] > 10 and min(seen.values()) > 0, seen  # answers not all trivial


# -- (3.9) anchor consensus ----------------------------------------------------------------
def _common(comm_radius: float):
    """A real common belief at t = 0: nothing announced yet, so its particles stay put
    (the plan model; the rollout model's particles explore, see test_rollout_anchor_*)."""
    env = policies.make_env("del", "multi_task", n_robots=3, comm_radius=comm_radius,
                            belief_model="plan")
    env.reset(seed=0)
    return env._epi.common_belief(env.world, 0), env._epi.particles.hyp


def test_anchor_switches_by_public_announcement_when_particles_met_but_team_did_not() -> None:
    common, hyp = _common(10.0)
    cons = queries.AnchorConsensus(common, hyp, radius=10.0, dt=0.5, rendezvous_time=20.0,
                                   grace=5.0)
    assert cons.at(19.5) == 0 and not cons.switches  # before τ nothing counts
    assert cons.at(25.0) == 1 and cons.switches == [25.0]  # met from τ on, for grace
    group = frozenset(range(3))
    assert cons.model.holds_designated(CB(group, queries.anchor_atom(1)))
    assert not cons.model.holds_designated(CB(group, queries.anchor_atom(0)))
    assert cons.model.n_worlds == len(hyp) - 1  # anchor(0) eliminated by the update
    assert cons.at(100.0) == len(hyp) - 1 and cons.switches == [25.0, 30.5]
    again = queries.AnchorConsensus(common, hyp, radius=10.0, dt=0.5, rendezvous_time=20.0,
                                    grace=5.0)
    assert again.at(100.0) == cons.anchor and again.switches == cons.switches  # path-free


def test_anchor_stays_while_particles_are_apart() -> None:
    common, hyp = _common(0.0)
    cons = queries.AnchorConsensus(common, hyp, radius=0.0, dt=0.5, rendezvous_time=0.0)
    assert cons.at(500.0) == 0 and not cons.switches
    met = queries.AnchorConsensus(common, hyp, radius=0.0, dt=0.5, rendezvous_time=0.0,
                                  met=lambda t, b: t >= 40.0)  # a re-pointed "should have met"
    assert met.at(500.0) == len(hyp) - 1 and met.switches == [45.0, 50.5]


def test_should_have_met_is_multi_hop() -> None:
    pts = np.array([[0.0, 0.0], [9.0, 0.0], [18.0, 0.0]])
    assert queries.should_have_met(pts, 10.0)
    assert not queries.should_have_met(pts, 8.0)


# -- rollout model (m10 merge of rollout + delq) -------------------------------------------
def test_rollout_anchor_reads_the_convention_rollout() -> None:
    """Under belief_model="rollout" the common-belief particles of every hypothesis are the
    convention rollout's, and the (3.9) anchor switches on the rollout's own meeting."""
    import pickle

    from epizoo.epistemic.state import RolloutMeeting

    env = policies.make_env("del", "multi_task", n_robots=3, comm_radius=10.0,
                            belief_model="rollout", rendezvous_time=30.0)
    env.reset(seed=0)
    epi, w = env._epi, env.world
    common, roll, hyp = epi.common_belief(w, 0), epi.rollout(w, 0), epi.particles.hyp
    assert common.rollout is roll
    t = roll.t0 + 40.0
    parts = queries.common_particles(common, hyp, t)
    assert np.array_equal(parts, roll.hypotheses(t, hyp).transpose(1, 0, 2))
    assert np.array_equal(parts[0], common.positions(t))
    cons = epi.anchor(w, 0)
    assert isinstance(cons.met, RolloutMeeting) and cons.tau == 30.0
    roll.advance_to(roll.t0 + 600.0)  # find the rollout's first simulated meeting
    first = roll.first_met
    assert np.isfinite(first) and first >= roll.t0 + 30.0 - 1e-9
    assert roll.met_by(first) and not roll.met_by(first - cons.dt)  # exact at earlier t
    assert cons.at(first + cons.grace - cons.dt) == 0  # met, but not yet for grace seconds
    assert cons.at(first + cons.grace) == 1 and cons.switches[0] == first + cons.grace
    pickle.loads(pickle.dumps(env))  # the met predicate is no lambda: the env still pickles
