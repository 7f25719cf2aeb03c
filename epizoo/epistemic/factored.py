"""Belief queries about robot statuses (and other facts) straight from the particle layer.

Inputs (N robots, H status hypotheses, index 0 nominal, higher = less likely):

* ``own[j]``: robot j's true status (a robot knows its own status).
* ``alive[i, j, b]``: robot i has not refuted hypothesis b for robot j.
* ``alive2[i, j, k, b]``: robot i's belief about ``alive[j, k, b]``.
* optionally :class:`Facts`: F Boolean propositions besides statuses (a task is there, a
  robot found a task), each with its truth value, the values every robot considers possible
  and the one it believes, and robot i's belief about those of robot j.

Semantics. Robot i's information is a product: it considers possible every valuation in
Π_v alive[i, v] over the variables v (the N statuses, then the F facts), and believes one,
``believed[i, v]``: for a status the lowest alive index (the most likely hypothesis), for a
fact the value it was given. In that believed world, robot j's information is
Π_v alive2[i, j, v] and j believes ``believed2[i, j, v]``. The arrays must be consistent
(checked, ValueError otherwise):

1. alive[i, i] is the one-hot of own[i] (a robot knows its own status; not asked of facts);
2. the actual value of every variable is in alive[i, v]: knowledge is veridical;
3. alive2[i, i] = alive[i] (and for facts believed2[i, i] = believed[i]): introspection;
4. alive2[i, j, j] is the one-hot of believed[i, j]: i believes j knows the status i
   believes j has (statuses only);
5. believed[i, v] ∈ alive2[i, j, v]: i does not believe j ruled out what i believes true;
   also believed[i, v] ∈ alive[i, v] and believed2[i, j, v] ∈ alive2[i, j, v] for facts.

Queries (:meth:`FactoredBeliefs.holds`) take propositional formulas (atoms, ¬, ∧, ∨, →, Top),
K_i ψ and B_i χ with ψ propositional and χ a Boolean combination of atoms, K_j ψ and B_j ψ,
and Boolean combinations of those. B_i is one world, so B_i χ costs O(|χ|) after the
O(input) precomputation; K_i ψ splits ψ's conjuncts and checks each over the alive sets of
the variables it mentions: O(H) for one status atom, O(H^m) for a conjunct about m robots
(never H^N).

Explicit construction (:meth:`FactoredBeliefs.to_explicit`), worlds labelled by valuations:

* w*: the actual world, statuses ``own`` and the facts' values, designated.
* for each i a class X_i = {w*} ∪ {x_i(s) : s ∈ Π_v alive[i, v]} of K_i, with
  B_i(X_i) = {t_i}, t_i = x_i(believed[i]) (a copy even when believed[i] is the actual
  valuation: t_i carries i's *beliefs about others*, which differ from their actual sets);
* for each i ≠ j a class Y_ij = {t_i} ∪ {y_ij(s) : s ∈ Π_v alive2[i, j, v]} of K_j, with
  B_j(Y_ij) = {y_ij(believed2[i, j])};
* every (agent, world) not placed in a class so far is a singleton class believing itself.
  These only make the model total: outside the supported fragment (e.g. K_i B_j) the explicit
  model answers, but its answers there mean nothing, since the alive sets say nothing about
  j's beliefs in i's non-believed worlds.

Each world lies in exactly one class per agent, so every K is an equivalence, B ⊆ K is serial
and constant on each K-class (KD45), and every world is reachable from w*. Agreement with the
factored answers, clause by clause: at w*, atoms read the actual values; the K_i class of w*
has valuation set Π alive[i] (the actual one is in it by 2), so K_i ψ matches;
B_i(w*) = {t_i}, valuation believed[i], so B_i χ evaluates χ at t_i. At t_i, for j ≠ i, the
K_j class is Y_ij with valuation set Π alive2[i, j] (believed[i] ∈ it by 5) and B_j gives
believed2[i, j]; for j = i, t_i ∈ X_i gives Π alive[i] = Π alive2[i, i] (by 3) and
B_i(t_i) = t_i gives believed[i] = believed2[i, i]. These are exactly the sets the factored
evaluator uses.
"""

from __future__ import annotations

import itertools
from collections.abc import Callable, Hashable, Sequence
from dataclasses import dataclass

import numpy as np

from epizoo.epistemic.logic import (
    And,
    Atom,
    B,
    EpistemicModel,
    Formula,
    Implies,
    K,
    Not,
    Or,
    Relation,
    Top,
    parse_status,
)

_SUPPORTED = ("atoms (robot statuses s<robot>=<hyp> and the model's facts), Top, ¬, ∧, ∨, →, "
              "K_i ψ, B_i χ with ψ propositional and χ a Boolean combination of atoms, K_j ψ "
              "and B_j ψ")


@dataclass(frozen=True, eq=False)
class Facts:
    """F Boolean propositions besides robot statuses (value index 0 = false, 1 = true).

    ``possible[i, f, v]``: robot i considers f = v possible; ``believed[i, f]``: the value
    it believes; ``possible2`` / ``believed2`` [i, j, f]: robot i's belief about robot j's.
    """

    names: tuple[str, ...]  # (F,) atom names, none of the form s<robot>=<hyp>
    value: np.ndarray  # (F,) bool: truth in the actual world
    possible: np.ndarray  # (N, F, 2) bool
    believed: np.ndarray  # (N, F) bool
    possible2: np.ndarray  # (N, N, F, 2) bool
    believed2: np.ndarray  # (N, N, F) bool


@dataclass(frozen=True, eq=False)
class _View:
    """A world the evaluator stands in: the actual one, or robot i's believed one."""

    values: np.ndarray  # (V,) value of every variable here
    alive: np.ndarray | None = None  # (N, V, D) alive[j]: robot j's possible values here
    believed: np.ndarray | None = None  # (N, V) believed[j]: the values j believes here
    inner: Callable[[int], _View] | None = None  # robot -> its believed world; None past depth 1


class FactoredBeliefs:
    """K/B answers about robot statuses and facts, polynomial in N (module docstring)."""

    def __init__(self, own: np.ndarray, alive: np.ndarray, alive2: np.ndarray,
                 facts: Facts | None = None) -> None:
        own, alive, alive2 = np.asarray(own), np.asarray(alive), np.asarray(alive2)
        _validate(own, alive, alive2)
        self.own = own.astype(np.int64)
        self.alive = alive.astype(bool)
        self.alive2 = alive2.astype(bool)
        self.n, self.h = self.alive.shape[0], self.alive.shape[2]
        # argmax of a bool row is its first True: the lowest alive, i.e. most likely, index.
        self.believed = self.alive.argmax(-1)
        self.believed2 = self.alive2.argmax(-1)
        for a in (self.own, self.alive, self.alive2, self.believed, self.believed2):
            a.setflags(write=False)
        self.facts = _validate_facts(facts, self.n)
        self._fact_var = {name: self.n + f for f, name in enumerate(self.facts.names)}
        self._unify()

    def _unify(self) -> None:
        """One variable axis: statuses 0..N-1, then facts; values padded to D = max(H, 2)."""
        n, h, fc = self.n, self.h, self.facts
        f, d = len(fc.names), max(self.h, 2)
        self._n_vars, self._d = n + f, d
        own = np.concatenate([self.own, fc.value.astype(np.int64)])
        alive = np.zeros((n, n + f, d), dtype=bool)
        alive[:, :n, :h] = self.alive
        alive[:, n:, :2] = fc.possible
        alive2 = np.zeros((n, n, n + f, d), dtype=bool)
        alive2[:, :, :n, :h] = self.alive2
        alive2[:, :, n:, :2] = fc.possible2
        bel = np.concatenate([self.believed, fc.believed.astype(np.int64)], axis=1)
        bel2 = np.concatenate([self.believed2, fc.believed2.astype(np.int64)], axis=2)
        self._own, self._alive, self._alive2, self._bel, self._bel2 = own, alive, alive2, bel, bel2

    def knows(self, i: int, j: int, b: int) -> bool:
        """K_i s_j=b: b is the only hypothesis i has left for j."""
        self._idx(i, j, b=b)
        return bool(self.alive[i, j, b] and self.alive[i, j].sum() == 1)

    def knows_not(self, i: int, j: int, b: int) -> bool:
        """K_i ¬s_j=b: i has refuted b for j."""
        self._idx(i, j, b=b)
        return not self.alive[i, j, b]

    def believes(self, i: int, j: int, b: int) -> bool:
        """B_i s_j=b: b is the lowest hypothesis i has left for j."""
        self._idx(i, j, b=b)
        return bool(self.believed[i, j] == b)

    def believes_believes(self, i: int, j: int, k: int, b: int) -> bool:
        """B_i B_j s_k=b: in i's believed world, b is the lowest hypothesis j has left for k."""
        self._idx(i, j, k, b=b)
        return bool(self.believed2[i, j, k] == b)

    def holds(self, f: Formula) -> bool:
        """Whether f holds in the actual world; ValueError naming an unsupported construct."""
        self._check(f, 2)  # whole formula first, so short-circuiting never hides an error
        return self._eval(f, _View(self._own, self._alive, self._bel, self._believed_view))

    def to_explicit(self, max_worlds: int = 4096) -> EpistemicModel:
        """The equivalent explicit model (construction and proof in the module docstring)."""
        if self.h ** self.n > max_worlds:
            raise ValueError(
                f"to_explicit enumerates status vectors: H**N = {self.h}**{self.n} = "
                f"{self.h ** self.n} per perspective exceeds max_worlds = {max_worlds}; "
                "use the factored queries instead")
        count = 1 + sum(_n_vectors(self._alive[i]) for i in range(self.n)) + sum(
            _n_vectors(self._alive2[i, j]) for i in range(self.n) for j in range(self.n)
            if i != j)
        if count > max_worlds:
            raise ValueError(f"to_explicit would build {count} worlds (1 + one per valuation "
                             f"of each of the N**2 perspectives), over max_worlds = {max_worlds}")
        build = _Builder(self.n, self.facts.names)
        star = build.world(self._own, ("actual",))
        for i in range(self.n):
            t_i = build.cluster(i, star, self._alive[i], self._bel[i], ("K", i))
            for j in range(self.n):
                if j != i:
                    build.cluster(j, t_i, self._alive2[i, j], self._bel2[i, j], ("B", i, j))
        return build.model(star)

    def _believed_view(self, i: int) -> _View:
        # alive2[i, i] = alive[i] and believed2[i, i] = believed[i], so j = i needs no case.
        return _View(self._bel[i], self._alive2[i], self._bel2[i], None)

    def _eval(self, f: Formula, view: _View) -> bool:
        match f:
            case Top():
                return True
            case Atom():
                var, value = self._atom(f)
                return bool(view.values[var] == value)
            case Not(g):
                return not self._eval(g, view)
            case And(fs):
                return all(self._eval(g, view) for g in fs)
            case Or(fs):
                return any(self._eval(g, view) for g in fs)
            case Implies(a, b):
                return not self._eval(a, view) or self._eval(b, view)
            case K(agent, g):
                return self._valid(g, view.alive[agent])
            case B(agent, g) if view.inner is None:
                return self._eval(g, _View(view.believed[agent]))  # g is propositional
            case B(agent, g):
                return self._eval(g, view.inner(agent))
        raise AssertionError(f"unchecked formula {f!r}")  # _check rejects everything else

    def _valid(self, psi: Formula, sets: np.ndarray) -> bool:
        """ψ holds at every valuation of Π_v sets[v] (K_i distributes over ∧)."""
        if isinstance(psi, And):
            return all(self._valid(g, sets) for g in psi.fs)
        variables = sorted(self._vars(psi))
        vec = np.zeros(self._n_vars, dtype=np.int64)  # variables ψ does not mention: unread
        for combo in itertools.product(*(np.flatnonzero(sets[v]).tolist() for v in variables)):
            vec[variables] = combo
            if not self._eval(psi, _View(vec)):
                return False
        return True

    def _vars(self, f: Formula) -> set[int]:
        """Variables a propositional formula mentions."""
        match f:
            case Atom():
                return {self._atom(f)[0]}
            case Not(g):
                return self._vars(g)
            case And(fs) | Or(fs):
                return set().union(*map(self._vars, fs))
            case Implies(a, b):
                return self._vars(a) | self._vars(b)
        return set()

    def _check(self, f: Formula, depth: int) -> None:
        """Raise unless f is in the fragment with at most ``depth`` nested modalities."""
        match f:
            case Top():
                return
            case Atom():
                self._atom(f)
            case Not(g):
                self._check(g, depth)
            case And(fs) | Or(fs):
                for g in fs:
                    self._check(g, depth)
            case Implies(a, b):
                self._check(a, depth)
                self._check(b, depth)
            case K(agent, g) | B(agent, g) if depth > 0:
                self._idx(agent)
                # K_i only takes propositional formulas: its other worlds have no belief
                # structure.
                self._check(g, 0 if isinstance(f, K) else depth - 1)
            case K() | B():
                raise ValueError(f"FactoredBeliefs.holds: unsupported construct {f!r} (modal "
                                 f"nesting too deep or under K); supported: {_SUPPORTED}")
            case _:
                raise ValueError(f"FactoredBeliefs.holds: unsupported construct "
                                 f"{type(f).__name__} in {f!r}; supported: {_SUPPORTED}")

    def _atom(self, atom: Atom) -> tuple[int, int]:
        """(variable, value) an atom asserts: a status s<robot>=<hyp>, or a fact (value 1)."""
        var = self._fact_var.get(atom.name)
        if var is not None:
            return var, 1
        parsed = parse_status(atom.name)
        if parsed is None:
            raise ValueError(f"FactoredBeliefs.holds: unsupported construct: atom {atom.name!r} "
                             "is not a robot status s<robot>=<hyp> nor a fact of this model "
                             f"(facts: {list(self.facts.names)[:8]}…)")
        if parsed[0] >= self.n:
            raise ValueError(f"atom {atom.name!r} names robot {parsed[0]} of {self.n}")
        return parsed  # a hypothesis index >= H is simply never a robot's status

    def _idx(self, *robots: int, b: int = 0) -> None:
        if not all(0 <= r < self.n for r in robots) or not 0 <= b < self.h:
            raise ValueError(f"robots {robots} / hypothesis {b} out of range N={self.n}, "
                             f"H={self.h}")


def _n_vectors(sets: np.ndarray) -> int:
    return int(np.prod(sets.sum(-1), dtype=object))


class _Builder:
    """Collects worlds, K-classes and believed worlds for :meth:`FactoredBeliefs.to_explicit`."""

    def __init__(self, n_agents: int, fact_names: Sequence[str]) -> None:
        self.n, self.fact_names = n_agents, tuple(fact_names)
        self.valuation: list[frozenset[str]] = []
        self.names: list[Hashable] = []
        self.cls: list[dict[int, int]] = [{} for _ in range(n_agents)]  # world -> class id
        self.target: list[dict[int, int]] = [{} for _ in range(n_agents)]  # world -> believed
        self.n_classes = 0

    def world(self, values: np.ndarray, name: tuple) -> int:
        s = tuple(int(x) for x in values)
        atoms = {f"s{r}={b}" for r, b in enumerate(s[:self.n])}
        atoms |= {nm for nm, v in zip(self.fact_names, s[self.n:], strict=True) if v}
        self.valuation.append(frozenset(atoms))
        self.names.append(name + (s,))
        return len(self.valuation) - 1

    def cluster(self, agent: int, anchor: int, sets: np.ndarray, believed: np.ndarray,
                tag: tuple) -> int:
        """K_agent class: ``anchor`` plus one world per valuation; returns its B world."""
        goal = tuple(int(x) for x in believed)
        members, top = [anchor], -1
        for s in itertools.product(*(np.flatnonzero(row).tolist() for row in sets)):
            members.append(self.world(np.array(s), tag))
            top = members[-1] if s == goal else top
        self.n_classes += 1
        for m in members:
            if m in self.cls[agent]:
                raise AssertionError("world placed twice for one agent")  # construction bug
            self.cls[agent][m], self.target[agent][m] = self.n_classes, top
        return top

    def model(self, star: int) -> EpistemicModel:
        n = len(self.valuation)
        k_rel = [Relation.from_classes([c.get(w, -1 - w) for w in range(n)]) for c in self.cls]
        b_rel = [Relation.from_arrays(n, np.arange(n), [t.get(w, w) for w in range(n)])
                 for t in self.target]
        return EpistemicModel(self.valuation, k_rel, [star], b_rel, names=self.names)


def _validate(own: np.ndarray, alive: np.ndarray, alive2: np.ndarray) -> None:
    """The consistency conditions 1–5 of the module docstring, ValueError on the first broken."""
    if alive.ndim != 3 or alive.shape[0] != alive.shape[1] or alive.shape[2] < 1:
        raise ValueError(f"alive must be (N, N, H), got {alive.shape}")
    n, h = alive.shape[0], alive.shape[2]
    if n < 1:
        raise ValueError("need at least one robot")
    if own.shape != (n,) or alive2.shape != (n, n, n, h):
        raise ValueError(f"own must be ({n},) and alive2 ({n}, {n}, {n}, {h}); got "
                         f"{own.shape} and {alive2.shape}")
    if not np.issubdtype(own.dtype, np.integer) or own.min() < 0 or own.max() >= h:
        raise ValueError(f"own must hold status indices in 0..{h - 1}")
    alive, alive2, r = alive.astype(bool), alive2.astype(bool), np.arange(n)
    eye = np.eye(h, dtype=bool)
    _require(alive[r, r] == eye[own], "alive[i, i] must be the one-hot of own[i]", axis=1)
    _require(alive[:, r, own], "alive[i, j] must contain own[j] (knowledge is veridical)")
    _require(alive2[r, r] == alive, "alive2[i, i] must equal alive[i]", axis=2)
    believed = alive.argmax(-1)
    _require(alive2[:, r, r] == eye[believed],
             "alive2[i, j, j] must be the one-hot of i's believed status of j", axis=2)
    _require(np.take_along_axis(alive2, believed[:, None, :, None], -1)[..., 0],
             "alive2[i, j, k] must contain i's believed status of k")


def _validate_facts(facts: Facts | None, n: int) -> Facts:
    """Facts as read-only bool arrays, checked against conditions 2, 3 and 5."""
    if facts is None:
        return Facts((), np.zeros(0, bool), np.zeros((n, 0, 2), bool), np.zeros((n, 0), bool),
                     np.zeros((n, n, 0, 2), bool), np.zeros((n, n, 0), bool))
    names = tuple(str(x) for x in facts.names)
    f = len(names)
    if len(set(names)) != f or any(parse_status(x) is not None for x in names):
        raise ValueError(f"fact names must be distinct and not statuses s<robot>=<hyp>: {names}")
    arrs = [np.asarray(a).astype(bool) for a in (facts.value, facts.possible, facts.believed,
                                                  facts.possible2, facts.believed2)]
    shapes = [(f,), (n, f, 2), (n, f), (n, n, f, 2), (n, n, f)]
    for name, a, s in zip(("value", "possible", "believed", "possible2", "believed2"), arrs,
                          shapes, strict=True):
        if a.shape != s:
            raise ValueError(f"Facts.{name} must have shape {s}, got {a.shape}")
        a.setflags(write=False)
    value, possible, believed, possible2, believed2 = arrs
    r, idx = np.arange(n), value.astype(np.int64)
    _require(possible[:, np.arange(f), idx], "Facts.possible[i, f] must contain the fact's "
             "actual value (knowledge is veridical)")
    _require(np.take_along_axis(possible, believed[..., None].astype(np.int64), -1),
             "Facts.believed[i, f] must be a value robot i considers possible")
    _require(np.take_along_axis(possible2, believed2[..., None].astype(np.int64), -1),
             "Facts.believed2[i, j, f] must be in Facts.possible2[i, j, f]")
    _require(possible2[r, r] == possible, "Facts.possible2[i, i] must equal possible[i]", axis=2)
    _require(believed2[r, r] == believed, "Facts.believed2[i, i] must equal believed[i]")
    _require(np.take_along_axis(possible2, np.broadcast_to(
        believed[:, None, :, None].astype(np.int64), (n, n, f, 1)), -1),
        "Facts.possible2[i, j, f] must contain i's believed value of f")
    return Facts(names, value, possible, believed, possible2, believed2)


def _require(ok: np.ndarray, message: str, axis: int | None = None) -> None:
    ok = ok.all(axis=axis) if axis is not None else ok
    if not ok.all():
        raise ValueError(f"{message}; fails at index {tuple(np.argwhere(~ok)[0].tolist())}")
