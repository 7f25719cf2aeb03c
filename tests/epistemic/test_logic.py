"""Dynamic epistemic logic: hand-derived truth values and factored-vs-explicit agreement."""

from __future__ import annotations

import functools
import itertools

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from epizoo.epistemic.factored import FactoredBeliefs
from epizoo.epistemic.logic import (
    CB,
    ActionModel,
    And,
    Atom,
    B,
    C,
    EpistemicModel,
    Event,
    Implies,
    K,
    Not,
    Or,
    Relation,
    Top,
    complete,
    perceive,
    private_assignment,
    private_change,
    product_update,
    public_announcement,
    semi_private_announcement,
    set_status,
    status,
    status_rank,
)

P, Q = Atom("p"), Atom("q")


def kw(agent: int, f) -> Or:
    """Agent knows whether f."""
    return Or(K(agent, f), K(agent, Not(f)))


def ignorant(atoms: list[Atom], agents: int, actual: int = 0) -> EpistemicModel:
    """All valuations of ``atoms``, nobody able to tell any of them apart."""
    worlds = list(itertools.product([False, True], repeat=len(atoms)))
    valuation = [{a.name for a, v in zip(atoms, w, strict=True) if v} for w in worlds]
    return EpistemicModel(valuation, [Relation.from_classes([0] * len(worlds))] * agents, [actual])


# -- formulas and models -------------------------------------------------------------------

def test_formulas_are_hashable_values() -> None:
    assert And(P, Q) == P & Q and hash(And(P, Q)) == hash(And(P, Q))
    assert And(P) != Or(P) and C({0, 1}, P) == C(frozenset({0, 1}), P) != CB({0, 1}, P)
    assert status(2, 1) == Atom("s2=1")
    with pytest.raises(TypeError):
        And([P, Q])
    with pytest.raises(TypeError):
        K(0, "p")


def test_single_relation_is_belief_and_its_closure_is_knowledge() -> None:
    # Agent 0 believes world 1 from both worlds; K_0 is then the full class {0, 1}.
    m = EpistemicModel([{"p"}, set()], [[(0, 1), (1, 1)]], [0])
    assert m.holds_designated(B(0, Not(P))) and not m.holds_designated(K(0, Not(P)))
    assert m.holds_designated(Not(K(0, P))) and m.holds_designated(P)
    with pytest.raises(ValueError, match="inside"):
        EpistemicModel([{"p"}, set()], [[(0, 0), (1, 1)]], [0], beliefs=[[(0, 1), (1, 1)]])
    with pytest.raises(ValueError, match="serial"):
        EpistemicModel([{"p"}, set()], [[(0, 0), (0, 1)]], [0])


def test_common_knowledge_uses_paths_of_length_at_least_one() -> None:
    # 0 -a-> 1 -b-> 2; p fails only at 2 and at 0 itself.
    m = EpistemicModel([set(), {"p"}, set()], [[(0, 1), (1, 1), (2, 2)], [(0, 0), (1, 2), (2, 2)]],
                       [0], beliefs=[[(0, 1), (1, 1), (2, 2)], [(0, 0), (1, 2), (2, 2)]])
    assert m.holds(K(0, P), 0) and not m.holds(C({0, 1}, P), 0)  # via 1 -> 2
    assert m.holds(C({0}, P), 0)  # paths along agent 0 only: 0 -> 1 -> 1 ...


# -- product update basics -----------------------------------------------------------------

def test_public_announcement_removes_the_refuted_worlds() -> None:
    m = product_update(ignorant([P, Q], 2, actual=3), public_announcement(P, 2))
    assert m.n_worlds == 2 and all(m.holds(P, w) for w in range(m.n_worlds))
    assert m.holds_designated(K(0, P) & K(1, P) & C({0, 1}, P) & Not(kw(0, Q)))


def test_common_knowledge_after_public_but_not_semi_private_announcement() -> None:
    m = ignorant([P], 3, actual=1)
    pub = product_update(m, public_announcement(P, 3))
    assert pub.holds_designated(C({0, 1, 2}, P))
    semi = product_update(m, semi_private_announcement(P, {0, 1}, 3))
    assert semi.holds_designated(K(0, P) & K(1, P) & K(0, K(1, P)))
    assert not semi.holds_designated(C({0, 1, 2}, P))  # agent 2 is an outsider
    assert not semi.holds_designated(kw(2, P)) and not semi.holds_designated(K(0, K(2, P)))
    # The insiders' own common knowledge is intact: paths along K_0, K_1 never leave the
    # announcement.
    assert semi.holds_designated(C({0, 1}, P) & CB({0, 1}, P))
    assert semi.holds_designated(B(2, Not(K(0, P))))  # 2 believes nothing happened


def test_empty_connectives_and_a_change_that_did_not_happen() -> None:
    m = product_update(ignorant([P], 2), public_announcement(Not(P), 2))
    assert m.holds_designated(And()) and not m.holds_designated(Or())
    out = product_update(m, private_change({"p": True}, {0}, 2, happened=False))
    assert out.holds_designated(Not(P) & K(0, Not(P)) & B(1, Not(P)) & Not(K(1, Not(P))))


def test_unreachable_worlds_are_dropped() -> None:
    m = EpistemicModel([{"p"}, set(), {"q"}], [[(0, 0), (1, 1), (2, 2)]], [0])
    out = product_update(m, public_announcement(Top(), 1))
    assert out.n_worlds == 1 and out.holds_designated(P)


def test_refuted_belief_is_revised_to_the_most_plausible_known_world() -> None:
    # Robot 0 considers robot 1 in status 0, 1 or 2 and believes 0; it then sees that 1 is not
    # nominal (the actual status is 2). Plain Def. 2 would leave B_0 with no worlds.
    vals = [{"s0=0", f"s1={b}"} for b in range(3)]
    m = EpistemicModel(vals, [Relation.from_classes([0, 0, 0])], [2],
                       beliefs=[[(w, 0) for w in range(3)]], rank=status_rank)
    out = product_update(m, perceive(0, status(1, 0), 1))
    assert out.holds_designated(K(0, Not(status(1, 0))) & B(0, status(1, 1)))
    no_rank = EpistemicModel(vals, m.k_rel, [2], m.b_rel)
    out = product_update(no_rank, perceive(0, status(1, 0), 1))
    assert out.holds_designated(Not(B(0, status(1, 1))) & B(0, Not(status(1, 0))))


def test_complete_follows_the_plan_for_non_observers() -> None:
    m = EpistemicModel([set()], [[(0, 0)]] * 3, [0])
    done = product_update(m, complete("task0", 3, {0}))
    assert done.holds_designated(K(0, Atom("task0")) & B(1, Atom("task0")))
    assert not done.holds_designated(K(1, Atom("task0")))
    unseen = product_update(m, complete(Atom("task0"), 3, {0}, expected=False))
    assert unseen.holds_designated(B(1, Not(Atom("task0"))) & B(0, B(1, Not(Atom("task0")))))


def test_action_model_validates_agents() -> None:
    with pytest.raises(ValueError, match="agents"):
        product_update(ignorant([P], 2), public_announcement(P, 3))
    with pytest.raises(ValueError, match="cannot happen"):
        product_update(ignorant([P], 1, actual=0), public_announcement(P, 1))
    with pytest.raises(ValueError, match="group"):
        semi_private_announcement(P, {5}, 2)


# -- Sally-Anne ----------------------------------------------------------------------------

def test_sally_anne_false_belief() -> None:
    sally, anne, box = 0, 1, Atom("box")
    m = ignorant([box], 2, actual=0)  # before anything: the marble could be anywhere
    m = product_update(m, public_announcement(Not(box), 2))  # both see it go in the basket
    assert m.holds_designated(C({sally, anne}, Not(box)))
    m = product_update(m, private_assignment(box, True, {anne}, 2))  # sally is out
    assert m.holds_designated(box & K(anne, box) & B(sally, Not(box)))
    assert m.holds_designated(B(anne, B(sally, Not(box))))
    assert not m.holds_designated(K(sally, Not(box)))
    assert m.holds_designated(K(anne, Not(K(sally, box))))
    # Sally comes back and looks in the box (in front of anne).
    m = product_update(m, perceive(sally, box, 2))
    assert m.holds_designated(K(sally, box) & K(anne, K(sally, box)))


# -- muddy children ------------------------------------------------------------------------

def muddy(actual: tuple[bool, ...]) -> EpistemicModel:
    """Each child sees every forehead but its own."""
    worlds = list(itertools.product([False, True], repeat=len(actual)))
    valuation = [{f"m{i}" for i, v in enumerate(w) if v} for w in worlds]
    rels = [Relation.from_classes([w[:i] + w[i + 1:] for w in worlds]) for i in range(len(actual))]
    return EpistemicModel(valuation, rels, [worlds.index(actual)])


FATHER = public_announcement(Or(Atom("m0"), Atom("m1"), Atom("m2")), 3)  # someone is muddy


def questioning(m: EpistemicModel, n: int) -> tuple[list[bool], EpistemicModel]:
    """Every child answers whether it knows; the true answers are announced publicly."""
    kws = [kw(i, Atom(f"m{i}")) for i in range(n)]
    answers = [m.holds_designated(f) for f in kws]
    said = And(*(f if a else Not(f) for f, a in zip(kws, answers, strict=True)))
    return answers, product_update(m, public_announcement(said, n))


def test_muddy_children_two_muddy() -> None:
    m = product_update(muddy((True, True, False)), FATHER)
    first, m = questioning(m, 3)
    assert first == [False, False, False]  # so "nobody knows" is announced once
    second, m = questioning(m, 3)
    assert second == [True, True, False]  # the muddy children know, the clean one not yet
    assert m.holds_designated(K(0, Atom("m0")) & K(1, Atom("m1")))
    third, m = questioning(m, 3)
    assert third == [True, True, True] and m.holds_designated(K(2, Not(Atom("m2"))))


def test_muddy_children_three_muddy_need_two_rounds() -> None:
    m = product_update(muddy((True, True, True)), FATHER)
    answers = [questioning(m, 3)[0]]
    for _ in range(2):
        m = questioning(m, 3)[1]
        answers.append(questioning(m, 3)[0])
    assert answers == [[False] * 3, [False] * 3, [True] * 3]


def test_without_the_father_nobody_ever_learns() -> None:
    m = muddy((True, True, False))
    for _ in range(3):
        answers, m = questioning(m, 3)
        assert answers == [False] * 3


# -- the seed's Fig. 3.4 (L790-L812): A_3 fails while disconnected ---------------------------

def three_robots_connected(h: int = 4) -> EpistemicModel:
    """f_0: every status vector, each robot knowing its own and believing the others nominal,
    then announce(Omega) (5.9) of everyone tracking particle 1 (index 0)."""
    vecs = list(itertools.product(range(h), repeat=3))
    valuation = [{f"s{r}={b}" for r, b in enumerate(s)} for s in vecs]
    k_rel = [Relation.from_classes([s[i] for s in vecs]) for i in range(3)]
    b_rel = [[(w, vecs.index(tuple(s[i] if r == i else 0 for r in range(3))))
              for w, s in enumerate(vecs)] for i in range(3)]
    m = EpistemicModel(valuation, k_rel, [0], b_rel, rank=status_rank)
    return product_update(m, public_announcement(And(*(status(r, 0) for r in range(3))), 3))


def disconnect(actual: tuple[int, ...], h: int = 4) -> ActionModel:
    """f_0 -> f_0': any robot may fail privately; each knows its own status, and believes
    the others still track particle 1."""
    vecs = list(itertools.product(range(h), repeat=3))
    events = [Event(Top(), {k: v for r in range(3) for k, v in set_status(r, s[r], h).items()},
                    str(s)) for s in vecs]
    k_rel = [Relation.from_classes([s[i] for s in vecs]) for i in range(3)]
    b_rel = [[(e, vecs.index(tuple(s[i] if r == i else 0 for r in range(3))))
              for e, s in enumerate(vecs)] for i in range(3)]
    return ActionModel(events, k_rel, [vecs.index(actual)], b_rel)


def test_fig_3_4_connected_state() -> None:
    m = three_robots_connected()
    assert m.n_worlds == 1
    # K_1 track(A_1, p_11,1), B_1 track(A_j, p_1j,1), B_1 B_j track(A_1, p_j1,1); also (4.7).
    assert m.holds_designated(K(0, status(0, 0)))
    assert m.holds_designated(And(*(B(0, status(j, 0)) & B(0, B(j, status(0, 0))) for j in (1, 2))))
    assert m.holds_designated(And(*(K(0, K(j, status(j, 0))) for j in range(3))))


def test_fig_3_4_failure_false_beliefs_and_relay() -> None:
    a1, a2, a3 = 0, 1, 2
    m = product_update(three_robots_connected(), disconnect((0, 0, 1)))
    track2 = status(a3, 1)  # track(A_3, p_33,2): A_3 failed (w_1)
    assert m.holds_designated(K(a3, track2))
    # A_3 reasons that A_1 and A_2 falsely believe it still tracks particle 1 (and knows it).
    assert m.holds_designated(K(a3, B(a1, status(a3, 0)) & B(a2, status(a3, 0))))
    assert m.holds_designated(B(a1, status(a3, 0)) & Not(K(a1, status(a3, 0))))
    # ... so its anchor for itself mirrors the initial proposition (w_2): common belief of the
    # other two.
    assert m.holds_designated(B(a3, CB({a1, a2}, status(a3, 0))))
    # Nobody knows the true system state any more.
    ok12 = status(a1, 0) & status(a2, 0)
    assert m.holds_designated(B(a3, ok12) & Not(K(a3, ok12)))
    # A_1 sees that A_3 is not at p_13,1, (5.11): a private perceive.
    m = product_update(m, perceive(a1, status(a3, 0), 3, private=True))
    assert m.holds_designated(K(a1, Not(status(a3, 0))) & B(a1, track2))
    assert m.holds_designated(B(a2, status(a3, 0)) & B(a3, B(a1, status(a3, 0))))
    # A_1 relays to the connected A_2; A_3 cannot observe it.
    m = product_update(m, semi_private_announcement(Not(status(a3, 0)), {a1, a2}, 3))
    assert m.holds_designated(K(a2, Not(status(a3, 0))) & B(a1, B(a2, Not(status(a3, 0)))))
    assert m.holds_designated(B(a3, B(a1, status(a3, 0)) & B(a2, status(a3, 0))))
    assert m.holds_designated(Not(K(a3, K(a1, Not(status(a3, 0))))))
    assert m.holds_designated(Not(K(a3, ok12)))
    # All three now place A_3 on particle 2 (its component of anchor(A_i, ., ., p_i3,2)).
    assert m.holds_designated(B(a1, track2) & B(a2, track2) & K(a3, track2))


# -- factored beliefs ----------------------------------------------------------------------

H = 3


def consistent(own: np.ndarray, alive: np.ndarray, alive2: np.ndarray) -> FactoredBeliefs:
    """Repair arbitrary masks into alive/alive2 meeting the adapter's consistency conditions."""
    n, h = alive.shape[0], alive.shape[2]
    r, eye = np.arange(n), np.eye(h, dtype=bool)
    alive, alive2 = alive.copy(), alive2.copy()
    alive[:, r, own] = True
    alive[r, r] = eye[own]
    believed = alive.argmax(-1)
    alive2[r[:, None, None], r[None, :, None], r[None, None, :], believed[:, None, :]] = True
    alive2[:, r, r] = eye[believed]
    alive2[r, r] = alive
    return FactoredBeliefs(own, alive, alive2)


def random_beliefs(n: int, h: int, rng: np.random.Generator, p: float = 0.5) -> FactoredBeliefs:
    return consistent(rng.integers(0, h, n), rng.random((n, n, h)) < p,
                      rng.random((n, n, n, h)) < p)


def combos(base: st.SearchStrategy, leaves: int) -> st.SearchStrategy:
    return st.recursive(base, lambda c: st.one_of(
        st.builds(Not, c), st.builds(And, c, c), st.builds(Or, c, c),
        st.builds(Implies, c, c), st.builds(And, c, c, c)), max_leaves=leaves)


@functools.cache  # building recursive strategies is slow; reuse one per team size
def fragment(n: int) -> st.SearchStrategy:
    agent = st.integers(0, n - 1)
    atom = st.builds(status, agent, st.integers(0, H - 1))
    prop = combos(st.one_of(atom, st.just(Top())), 3)
    inner = combos(st.one_of(atom, st.builds(K, agent, prop), st.builds(B, agent, prop)), 2)
    return combos(st.one_of(atom, st.builds(K, agent, prop), st.builds(B, agent, inner)), 3)


@st.composite
def instances(draw: st.DrawFn) -> tuple[FactoredBeliefs, list]:
    n = draw(st.integers(2, 4))
    own = draw(arrays(np.int64, n, elements=st.integers(0, H - 1)))
    def mask(shape: tuple[int, ...]) -> np.ndarray:  # no fill: every entry drawn on its own
        return draw(arrays(bool, shape, elements=st.booleans(), fill=st.nothing()))

    fb = consistent(own, mask((n, n, H)), mask((n, n, n, H)))
    return fb, draw(st.lists(fragment(n), min_size=1, max_size=4))


@settings(max_examples=300, deadline=None)
@given(instances())
def test_factored_matches_explicit(case: tuple[FactoredBeliefs, list]) -> None:
    fb, formulas = case
    m = fb.to_explicit()
    for f in formulas:
        assert fb.holds(f) == m.holds_designated(f), f


@settings(max_examples=40, deadline=None)
@given(st.integers(2, 4), st.integers(0, 2**32 - 1))
def test_factored_methods_and_explicit_structure(n: int, seed: int) -> None:
    fb = random_beliefs(n, H, np.random.default_rng(seed))
    m = fb.to_explicit()
    assert m.reachable() is m  # Def. 1: every world reachable from W_d
    for kr, br in zip(m.k_rel, m.b_rel, strict=True):
        assert np.array_equal(kr.closure().cols, kr.cols) and br.issubset(kr) and br.is_serial()
    for i, j, k, b in itertools.product(range(n), range(n), range(n), range(H)):
        s = status(k, b)
        assert fb.knows(i, k, b) == m.holds_designated(K(i, s))
        assert fb.knows_not(i, k, b) == m.holds_designated(K(i, Not(s)))
        assert fb.believes(i, k, b) == m.holds_designated(B(i, s))
        assert fb.believes_believes(i, j, k, b) == m.holds_designated(B(i, B(j, s)))
        assert fb.holds(B(i, B(j, s))) == fb.believes_believes(i, j, k, b)
        assert fb.holds(B(i, K(j, s))) == m.holds_designated(B(i, K(j, s)))
        assert fb.holds(K(i, s)) == fb.knows(i, k, b) and fb.holds(B(i, s)) == fb.believes(i, k, b)


def test_factored_scales_without_worlds() -> None:
    fb = random_beliefs(8, H, np.random.default_rng(0))
    two = Or(status(3, 0), status(4, 1)) & Not(status(5, 2))
    answers = [fb.holds(K(0, two)), fb.holds(B(1, B(2, two) & K(6, status(7, 0)))),
               fb.holds(B(0, status(1, 0)) >> K(0, status(0, int(fb.own[0]))))]
    assert answers[2] and all(isinstance(a, bool) for a in answers)
    assert fb.believes_believes(1, 2, 3, int(fb.believed2[1, 2, 3]))
    with pytest.raises(ValueError, match=r"H\*\*N = 3\*\*8 = 6561"):
        fb.to_explicit()
    big = random_beliefs(40, H, np.random.default_rng(1))
    assert big.holds(B(0, B(39, status(17, int(big.believed2[0, 39, 17])))))


@pytest.mark.parametrize("f, what", [
    (K(0, B(1, status(0, 0))), "under K"),
    (B(0, B(1, B(0, status(0, 0)))), "too deep"),
    (C({0, 1}, status(0, 0)), "C"),
    (B(0, Atom("task3")), "not a robot status"),
])
def test_factored_rejects_unsupported(f, what: str) -> None:
    fb = random_beliefs(2, H, np.random.default_rng(0))
    with pytest.raises(ValueError, match=what):
        fb.holds(f)
    # The whole formula is checked, even where evaluation would short-circuit.
    with pytest.raises(ValueError, match=what):
        fb.holds(Or(Top(), f))


def test_factored_rejects_inconsistent_arrays() -> None:
    fb = random_beliefs(3, H, np.random.default_rng(0))
    own, alive, alive2 = fb.own.copy(), fb.alive.copy(), fb.alive2.copy()
    bad = alive.copy()
    bad[0, 1, own[1]] = False
    with pytest.raises(ValueError, match="veridical"):
        FactoredBeliefs(own, bad, alive2)
    bad2 = alive2.copy()
    bad2[0, 1, 1] = ~bad2[0, 1, 1]
    with pytest.raises(ValueError, match="one-hot"):
        FactoredBeliefs(own, alive, bad2)
    with pytest.raises(ValueError, match="alive2"):
        FactoredBeliefs(own, alive, alive2[:, :, :2])


def test_updates_are_importable_from_logic_as_the_same_objects():
    # The action models moved to ``updates``; ``logic`` forwards their names (this file
    # imports them from there), and nothing else.
    from epizoo.epistemic import logic, updates

    for name in updates.__all__:
        assert getattr(logic, name) is getattr(updates, name)
    with pytest.raises(AttributeError, match="no_such_name"):
        logic.no_such_name  # noqa: B018
