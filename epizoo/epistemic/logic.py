"""Exact dynamic epistemic logic on finite Kripke models (the seed's Def. 1 and Def. 2).

Language: the seed's φ ::= H(ω) | φ∧φ | ¬φ | K_iφ | B_iφ with atoms for H(ω), plus Top, Or,
Implies, common knowledge C_G and common belief CB_G. Robot statuses are the atoms
``s{robot}={hyp}`` (:func:`status`): hypothesis 0 is nominal, higher ones are less likely.

Models: Def. 1 has one R_i per agent; we keep two. ``K_rel[i]`` (normally an equivalence: what
i cannot tell apart) interprets K_i and ``B_rel[i] ⊆ K_rel[i]`` (serial: the worlds i finds most
plausible) interprets B_i. A model given one relation per agent uses it for B_i and its
reflexive-symmetric-transitive closure for K_i, so K_i is S5 and B_i ⊆ K_i. C_G φ holds at w
iff φ holds at every world reachable from w by a path of length ≥ 1 along ∪_{i∈G} K_i; CB_G
likewise along the B_i. Formulas are evaluated to their whole extension (a bool per world),
memoised per formula, which is the per-(formula, world) memo done for all worlds at once.

Updates: :func:`product_update` is Def. 2's s ⊗ a. On the doxastic relations the plain
product can lose seriality: when every world an agent believed fails the precondition of the
event it believes happened, (w, e) has no B-successor and the agent would believe ⊥. We
revise instead: its new B-successors are the pairs (v, f) with w K_i v and e B_i^L f (the
events it believes, over every world it considers possible), or if there are none its
K-successors; if the model has a ``rank`` (valuation -> plausibility, lower = more plausible,
e.g. :func:`status_rank`) only the most plausible of those are kept. With status_rank this
matches the particle layer, where a refuted belief moves to the next most likely hypothesis.
The result then keeps only worlds reachable from its designated ones (Def. 1).
"""

from __future__ import annotations

import re
from collections.abc import Callable, Hashable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from types import MappingProxyType

import numpy as np

_OPERANDS = ("f", "a", "b")


class Formula:
    """Base of all formulas; ``&``, ``|``, ``~`` and ``>>`` build And, Or, Not and Implies."""

    def __post_init__(self) -> None:
        # Catch And([a, b]) or K(0, "p") at construction rather than deep inside a model check.
        for name in _OPERANDS:
            if hasattr(self, name) and not isinstance(getattr(self, name), Formula):
                raise TypeError(f"{type(self).__name__}.{name} must be a Formula")

    def __and__(self, other: Formula) -> And:
        return And(self, other)

    def __or__(self, other: Formula) -> Or:
        return Or(self, other)

    def __invert__(self) -> Not:
        return Not(self)

    def __rshift__(self, other: Formula) -> Implies:
        return Implies(self, other)


@dataclass(frozen=True)
class Top(Formula):
    """The always-true formula."""


@dataclass(frozen=True)
class Atom(Formula):
    """An atomic proposition, true in the worlds whose valuation contains ``name``."""

    name: str


@dataclass(frozen=True)
class Not(Formula):
    f: Formula


@dataclass(frozen=True, init=False)
class _NAry(Formula):
    fs: tuple[Formula, ...]

    def __init__(self, *fs: Formula) -> None:
        if not all(isinstance(g, Formula) for g in fs):
            raise TypeError(f"{type(self).__name__} takes Formula arguments")
        object.__setattr__(self, "fs", tuple(fs))


@dataclass(frozen=True, init=False)
class And(_NAry):
    """n-ary conjunction; ``And()`` is true."""


@dataclass(frozen=True, init=False)
class Or(_NAry):
    """n-ary disjunction; ``Or()`` is false."""


@dataclass(frozen=True)
class Implies(Formula):
    a: Formula
    b: Formula


@dataclass(frozen=True)
class K(Formula):
    """K_i f: f holds in every world agent i cannot distinguish from the current one."""

    agent: int
    f: Formula


@dataclass(frozen=True)
class B(Formula):
    """B_i f: f holds in every world agent i finds most plausible."""

    agent: int
    f: Formula


@dataclass(frozen=True)
class C(Formula):
    """C_G f: common knowledge among ``group`` (paths of length ≥ 1 along the K_i, i ∈ G)."""

    group: frozenset[int]
    f: Formula

    def __post_init__(self) -> None:
        super().__post_init__()
        object.__setattr__(self, "group", frozenset(self.group))
        if not self.group:
            raise ValueError("C needs a non-empty group")


@dataclass(frozen=True)
class CB(C):
    """CB_G f: common belief among ``group`` (paths along the B_i, i ∈ G)."""


_STATUS = re.compile(r"s(\d+)=(\d+)")


def status(robot: int, hyp: int) -> Atom:
    """The atom "robot is in status hypothesis ``hyp``" (0 nominal, higher = less likely)."""
    return Atom(f"s{robot}={hyp}")


def parse_status(name: str) -> tuple[int, int] | None:
    """(robot, hyp) of a status atom name, None for any other atom."""
    m = _STATUS.fullmatch(name)
    return (int(m[1]), int(m[2])) if m else None


def set_status(robot: int, hyp: int, n_hyps: int) -> dict[str, bool]:
    """Postcondition moving ``robot`` to status ``hyp`` (its other status atoms become false)."""
    return {f"s{robot}={b}": b == hyp for b in range(n_hyps)}


def status_rank(valuation: Iterable[str]) -> int:
    """Plausibility of a valuation: the sum of its status indices (lower = more plausible)."""
    return sum(p[1] for p in map(parse_status, valuation) if p is not None)


@dataclass(frozen=True, eq=False)
class Relation:
    """A binary relation on 0..n-1 as sorted, duplicate-free edges (CSR layout)."""

    n: int
    rows: np.ndarray
    cols: np.ndarray
    indptr: np.ndarray

    @classmethod
    def from_arrays(cls, n: int, rows: Iterable[int], cols: Iterable[int]) -> Relation:
        r = np.asarray(rows, dtype=np.int64).ravel()
        c = np.asarray(cols, dtype=np.int64).ravel()
        if r.shape != c.shape:
            raise ValueError("rows and cols differ in length")
        if r.size and (min(r.min(), c.min()) < 0 or max(r.max(), c.max()) >= n):
            raise ValueError(f"relation mentions a world outside 0..{n - 1}")
        r, c = np.divmod(np.unique(r * n + c), max(n, 1))
        indptr = np.searchsorted(r, np.arange(n + 1))
        for a in (r, c, indptr):
            a.setflags(write=False)
        return cls(n, r, c, indptr)

    @classmethod
    def from_pairs(cls, n: int, pairs: Iterable[tuple[int, int]]) -> Relation:
        arr = np.array(list(pairs), dtype=np.int64).reshape(-1, 2)
        return cls.from_arrays(n, arr[:, 0], arr[:, 1])

    @classmethod
    def from_classes(cls, labels: Sequence[Hashable]) -> Relation:
        """The equivalence relating worlds with equal labels (the worlds one cannot tell apart)."""
        groups: dict[Hashable, list[int]] = {}
        for w, lab in enumerate(labels):
            groups.setdefault(lab, []).append(w)
        rows = [np.repeat(m, len(m)) for m in groups.values()]
        cols = [np.tile(m, len(m)) for m in groups.values()]
        empty = [np.empty(0, np.int64)]
        return cls.from_arrays(len(labels), np.concatenate(rows or empty),
                               np.concatenate(cols or empty))

    def successors(self, w: int) -> np.ndarray:
        return self.cols[self.indptr[w]:self.indptr[w + 1]]

    def box(self, ext: np.ndarray) -> np.ndarray:
        """Worlds all of whose successors lie in ``ext`` (vacuously those with none)."""
        return np.bincount(self.rows, weights=~ext[self.cols], minlength=self.n) == 0

    def is_serial(self) -> bool:
        return bool(np.all(np.diff(self.indptr) > 0))

    def issubset(self, other: Relation) -> bool:
        return bool(np.isin(self.rows * self.n + self.cols, other.rows * self.n + other.cols).all())

    def closure(self) -> Relation:
        """Reflexive-symmetric-transitive closure, by union-find over the edges."""
        parent = list(range(self.n))

        def find(x: int) -> int:
            while parent[x] != x:
                parent[x] = parent[parent[x]]
                x = parent[x]
            return x

        for a, b in zip(self.rows.tolist(), self.cols.tolist(), strict=True):
            parent[find(a)] = find(b)
        return Relation.from_classes([find(x) for x in range(self.n)])

    def restrict(self, keep: np.ndarray) -> Relation:
        """The relation on the kept worlds, renumbered in order."""
        new = np.cumsum(keep) - 1
        m = keep[self.rows] & keep[self.cols]
        return Relation.from_arrays(int(keep.sum()), new[self.rows[m]], new[self.cols[m]])


RelationLike = Relation | Iterable[tuple[int, int]]


def _as_relations(n: int, rels: Sequence[RelationLike]) -> tuple[Relation, ...]:
    out = tuple(r if isinstance(r, Relation) else Relation.from_pairs(n, r) for r in rels)
    if any(r.n != n for r in out):
        raise ValueError(f"every relation must be on {n} worlds")
    return out


def _relations(n: int, relations: Sequence[RelationLike], beliefs: Sequence[RelationLike] | None
               ) -> tuple[tuple[Relation, ...], tuple[Relation, ...]]:
    """(K, B) per agent from explicit pairs or Relations; one relation means B = it, K = closure."""
    given = _as_relations(n, relations)
    if beliefs is None:
        k_rel, b_rel = tuple(r.closure() for r in given), given
    else:
        k_rel, b_rel = given, _as_relations(n, beliefs)
        if len(b_rel) != len(k_rel):
            raise ValueError("one epistemic and one doxastic relation per agent")
    for i, (kr, br) in enumerate(zip(k_rel, b_rel, strict=True)):
        if not br.issubset(kr):
            raise ValueError(f"agent {i}: the doxastic relation must be inside the epistemic one")
        if not br.is_serial():
            raise ValueError(f"agent {i}: the doxastic relation must be serial")
    return k_rel, b_rel


def _designated(n: int, designated: Iterable[int]) -> frozenset[int]:
    out = frozenset(int(w) for w in designated)
    if not out or min(out) < 0 or max(out) >= n:
        raise ValueError(f"designated must be a non-empty subset of 0..{n - 1}")
    return out


class EpistemicModel:
    """An epistemic state s = (W, R_i, V, W_d) (Def. 1): worlds 0..n-1, K_i and B_i per agent."""

    def __init__(self, valuation: Sequence[Iterable[str]], relations: Sequence[RelationLike],
                 designated: Iterable[int], beliefs: Sequence[RelationLike] | None = None, *,
                 names: Sequence[Hashable] | None = None,
                 rank: Callable[[frozenset[str]], float] | None = None) -> None:
        self.valuation = tuple(frozenset(v) for v in valuation)
        if not self.valuation:
            raise ValueError("a model needs at least one world")
        self.k_rel, self.b_rel = _relations(len(self.valuation), relations, beliefs)
        self.designated = _designated(self.n_worlds, designated)
        self.names = tuple(names) if names is not None else tuple(range(self.n_worlds))
        if len(self.names) != self.n_worlds:
            raise ValueError("one name per world")
        self.rank = rank
        self._memo: dict[Formula, np.ndarray] = {}

    @property
    def n_worlds(self) -> int:
        return len(self.valuation)

    @property
    def n_agents(self) -> int:
        return len(self.k_rel)

    def holds(self, f: Formula, world: int) -> bool:
        if not 0 <= world < self.n_worlds:
            raise ValueError(f"no world {world}")
        return bool(self.extension(f)[world])

    def holds_designated(self, f: Formula) -> bool:
        """s ⊨ f: f holds in every designated world."""
        ext = self.extension(f)
        return all(ext[w] for w in self.designated)

    def extension(self, f: Formula) -> np.ndarray:
        """Read-only bool array: where f holds."""
        if f not in self._memo:
            ext = self._compute(f)
            ext.setflags(write=False)
            self._memo[f] = ext
        return self._memo[f]

    def _compute(self, f: Formula) -> np.ndarray:
        n = self.n_worlds
        match f:
            case Top():
                return np.ones(n, dtype=bool)
            case Atom(name):
                return np.fromiter((name in v for v in self.valuation), dtype=bool, count=n)
            case Not(g):
                return ~self.extension(g)
            case And(fs):
                return np.logical_and.reduce([np.ones(n, bool)] + [self.extension(g) for g in fs])
            case Or(fs):
                return np.logical_or.reduce([np.zeros(n, bool)] + [self.extension(g) for g in fs])
            case Implies(a, b):
                return ~self.extension(a) | self.extension(b)
            case K(agent, g):
                return self._rel(self.k_rel, agent).box(self.extension(g))
            case B(agent, g):
                return self._rel(self.b_rel, agent).box(self.extension(g))
            case CB(group, g):
                return self._common([self._rel(self.b_rel, i) for i in group], self.extension(g))
            case C(group, g):
                return self._common([self._rel(self.k_rel, i) for i in group], self.extension(g))
        raise TypeError(f"not a formula: {f!r}")

    def _rel(self, rels: tuple[Relation, ...], agent: int) -> Relation:
        if not 0 <= agent < len(rels):
            raise ValueError(f"no agent {agent} in a model of {len(rels)} agents")
        return rels[agent]

    def _common(self, rels: list[Relation], ext: np.ndarray) -> np.ndarray:
        """Where no path of length ≥ 1 along ``rels`` reaches a world outside ``ext``."""
        rows = np.concatenate([r.rows for r in rels])
        cols = np.concatenate([r.cols for r in rels])
        reach = np.zeros(self.n_worlds, dtype=bool)  # worlds with a path into ¬ext
        while True:
            nxt = np.bincount(rows, weights=(~ext | reach)[cols], minlength=self.n_worlds) > 0
            if np.array_equal(nxt, reach):
                return ~reach
            reach = nxt

    def reachable(self) -> EpistemicModel:
        """The part reachable from the designated worlds (Def. 1 asks W_d to reach all of W)."""
        seen = np.zeros(self.n_worlds, dtype=bool)
        stack = sorted(self.designated)
        seen[stack] = True
        while stack:
            w = stack.pop()
            for r in self.k_rel + self.b_rel:
                for v in r.successors(w).tolist():
                    if not seen[v]:
                        seen[v] = True
                        stack.append(v)
        if seen.all():
            return self
        new, keep = np.cumsum(seen) - 1, np.flatnonzero(seen)
        return EpistemicModel([self.valuation[w] for w in keep],
                              [r.restrict(seen) for r in self.k_rel],
                              [int(new[w]) for w in self.designated],
                              [r.restrict(seen) for r in self.b_rel],
                              names=[self.names[w] for w in keep], rank=self.rank)


@dataclass(frozen=True, eq=False)
class Event:
    """One event of an action model: precondition and atom assignments (postcondition)."""

    pre: Formula = Top()
    post: Mapping[str, bool] = field(default_factory=dict)
    name: str = ""

    def __post_init__(self) -> None:
        object.__setattr__(self, "post", MappingProxyType(dict(self.post)))


class ActionModel:
    """An action model L = (A, R_i^L, pre, post) (Def. 2) with designated events.

    Relations follow :class:`EpistemicModel`: one per agent (B^L = it, K^L = its closure)
    or epistemic ``relations`` plus doxastic ``beliefs``.
    """

    def __init__(self, events: Sequence[Event], relations: Sequence[RelationLike],
                 designated: Iterable[int], beliefs: Sequence[RelationLike] | None = None) -> None:
        self.events = tuple(events)
        if not self.events:
            raise ValueError("an action model needs at least one event")
        self.k_rel, self.b_rel = _relations(len(self.events), relations, beliefs)
        self.designated = _designated(len(self.events), designated)

    @property
    def n_agents(self) -> int:
        return len(self.k_rel)


def _pair_succ(index: dict[tuple[int, int], int], rw: Relation, re_: Relation,
               w: int, e: int) -> list[int]:
    """Product successors of (w, e): pairs (v, f) with w rw v, e re_ f and v ⊨ pre(f)."""
    return [k for v in rw.successors(w).tolist() for f in re_.successors(e).tolist()
            if (k := index.get((v, f))) is not None]


def _believed(model: EpistemicModel, action: ActionModel, index: dict[tuple[int, int], int],
              agent: int, pair: tuple[int, int], k_succ: list[int],
              valuation: list[frozenset[str]]) -> list[int]:
    """B-successors of a product world, revising a refuted belief (see the module docstring)."""
    w, e = pair
    succ = _pair_succ(index, model.b_rel[agent], action.b_rel[agent], w, e)
    if succ:
        return succ
    succ = _pair_succ(index, model.k_rel[agent], action.b_rel[agent], w, e) or k_succ
    if model.rank is None or not succ:
        return succ
    ranks = [model.rank(valuation[k]) for k in succ]
    return [k for k, r in zip(succ, ranks, strict=True) if r == min(ranks)]


def _from_lists(succ: list[list[int]]) -> Relation:
    rows = np.repeat(np.arange(len(succ)), [len(s) for s in succ])
    return Relation.from_arrays(len(succ), rows, [v for s in succ for v in s])


def product_update(model: EpistemicModel, action: ActionModel) -> EpistemicModel:
    """s ⊗ a: worlds (w, e) with w ⊨ pre(e), (w,e) R_i (v,f) iff w R_i v and e R_i^L f,
    valuations after the postconditions, designated pairs of designated w and e; the
    result keeps only the worlds reachable from its designated ones."""
    if model.n_agents != action.n_agents:
        raise ValueError(f"model has {model.n_agents} agents, action {action.n_agents}")
    pres = [model.extension(ev.pre) for ev in action.events]
    pairs = [(w, e) for w in range(model.n_worlds) for e in range(len(pres)) if pres[e][w]]
    index = {p: k for k, p in enumerate(pairs)}
    designated = [k for k, (w, e) in enumerate(pairs)
                  if w in model.designated and e in action.designated]
    if not designated:
        raise ValueError("the action cannot happen: no designated world meets the precondition "
                         "of a designated event")
    valuation = [_apply(model.valuation[w], action.events[e].post) for w, e in pairs]
    k_rels, b_rels = [], []
    for a in range(model.n_agents):
        k_succ = [_pair_succ(index, model.k_rel[a], action.k_rel[a], w, e) for w, e in pairs]
        b_succ = [_believed(model, action, index, a, p, ks, valuation)
                  for p, ks in zip(pairs, k_succ, strict=True)]
        k_rels.append(_from_lists(k_succ))
        b_rels.append(_from_lists(b_succ))
    names = [(model.names[w], action.events[e].name or e) for w, e in pairs]
    return EpistemicModel(valuation, k_rels, designated, b_rels, names=names,
                          rank=model.rank).reachable()


def _apply(valuation: frozenset[str], post: Mapping[str, bool]) -> frozenset[str]:
    return frozenset((valuation - post.keys()) | {a for a, v in post.items() if v})


def _identity(n: int) -> Relation:
    return Relation.from_arrays(n, np.arange(n), np.arange(n))


def _towards(n: int, target: int) -> Relation:
    """Every event points at ``target``: as a single relation, 'cannot tell, believes target'."""
    return Relation.from_arrays(n, np.arange(n), np.full(n, target))


def _split(group: Iterable[int], agents: int, n: int, outsiders: Relation) -> list[Relation]:
    """Per agent: group members tell the n events apart, the others get ``outsiders``."""
    members = frozenset(group)
    if any(not 0 <= i < agents for i in members):
        raise ValueError(f"group {sorted(members)} is not within 0..{agents - 1}")
    return [_identity(n) if i in members else outsiders for i in range(agents)]


def public_announcement(f: Formula, agents: int) -> ActionModel:
    """Everyone learns f, and that everyone learned it (``agents`` = number of agents)."""
    return ActionModel([Event(f, name="announce")], [_identity(1)] * agents, [0])


def semi_private_announcement(f: Formula, group: Iterable[int], agents: int) -> ActionModel:
    """``group`` learns f; outsiders cannot tell it from "nothing happened" and believe the latter.

    This is the seed's local announce (4.10)–(4.12): disconnected robots' beliefs are untouched.
    """
    events = [Event(f, name="announce"), Event(Top(), name="skip")]
    return ActionModel(events, _split(group, agents, 2, _towards(2, 1)), [0])


def private_change(post: Mapping[str, bool], observers: Iterable[int], agents: int, *,
                   happened: bool = True) -> ActionModel:
    """Observers see the assignments ``post`` happen; the others believe nothing changed.

    ``happened=False`` designates the "nothing changed" event instead: the same uncertainty
    for everybody, but the change did not actually occur.
    """
    events = [Event(Top(), post, "change"), Event(Top(), name="skip")]
    return ActionModel(events, _split(observers, agents, 2, _towards(2, 1)), [0 if happened else 1])


def private_assignment(atom: Atom | str, value: bool, observers: Iterable[int], agents: int, *,
                       happened: bool = True) -> ActionModel:
    """Sally-Anne's private move: observers see ``atom := value``, the others believe no change."""
    name = atom.name if isinstance(atom, Atom) else atom
    return private_change({name: value}, observers, agents, happened=happened)


def perceive(agent: int, f: Formula, agents: int, *, private: bool = False) -> ActionModel:
    """``agent`` learns whether f (events pre f / pre ¬f, which only it tells apart).

    By default the others know that it looked (they consider both outcomes); ``private=True``
    adds a "skip" event the others believe in, as in (5.11) where disconnected robots are
    unaffected by robot i's perception.
    """
    events = [Event(f, name="yes"), Event(Not(f), name="no")]
    if private:
        events.append(Event(Top(), name="skip"))
    outsiders = _towards(3, 2) if private else Relation.from_classes([0, 0])
    return ActionModel(events, _split([agent], agents, len(events), outsiders), [0, 1])


def complete(task_atom: Atom | str, agents: int, observers: Iterable[int], *,
             expected: bool = True) -> ActionModel:
    """A robot completes a task: the task's atom becomes true and ``observers`` see it.

    Following (5.12), non-observers still *believe* the task was completed when it is part of
    the plan they track (``expected=True``); with ``expected=False`` they believe it was not.
    """
    name = task_atom.name if isinstance(task_atom, Atom) else task_atom
    events = [Event(Top(), {name: True}, "done"), Event(Top(), name="skip")]
    outsiders = _towards(2, 0 if expected else 1)
    return ActionModel(events, _split(observers, agents, 2, outsiders), [0])
