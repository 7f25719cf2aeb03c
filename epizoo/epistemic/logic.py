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

Updates (Def. 2's product update, announcements, perception): :mod:`epizoo.epistemic.updates`;
their names are also importable from here.
"""

from __future__ import annotations

import re
from collections.abc import Callable, Hashable, Iterable, Sequence
from dataclasses import dataclass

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


# Action models and the product update live in ``updates`` (this file stays the language and
# its models); the names are forwarded here so ``from epizoo.epistemic.logic import
# product_update`` keeps working. Forwarded lazily (PEP 562): ``updates`` imports this module.
_MOVED = ("Event", "ActionModel", "product_update", "public_announcement",
          "semi_private_announcement", "private_change", "private_assignment", "perceive",
          "complete")


def __getattr__(name: str):
    if name in _MOVED:
        from epizoo.epistemic import updates

        return getattr(updates, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
