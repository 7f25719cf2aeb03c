"""Dynamic updates of the Kripke models of :mod:`epizoo.epistemic.logic` (the seed's Def. 2).

Updates: :func:`product_update` is Def. 2's s ⊗ a. On the doxastic relations the plain
product can lose seriality: when every world an agent believed fails the precondition of the
event it believes happened, (w, e) has no B-successor and the agent would believe ⊥. We
revise instead: its new B-successors are the pairs (v, f) with w K_i v and e B_i^L f (the
events it believes, over every world it considers possible), or if there are none its
K-successors; if the model has a ``rank`` (valuation -> plausibility, lower = more plausible,
e.g. :func:`~epizoo.epistemic.logic.status_rank`) only the most plausible of those are
kept. With status_rank this matches the particle layer, where a refuted belief moves to the
next most likely hypothesis.
The result then keeps only worlds reachable from its designated ones (Def. 1).

Constructors for the updates the planners use: public and semi-private announcements
((4.10)–(4.12)), private changes and assignments, perception ((5.11)) and task completion
((5.12)).
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from types import MappingProxyType

import numpy as np

from epizoo.epistemic.logic import (
    Atom,
    EpistemicModel,
    Formula,
    Not,
    Relation,
    RelationLike,
    Top,
    _designated,
    _relations,
)

__all__ = ["Event", "ActionModel", "product_update", "public_announcement",
           "semi_private_announcement", "private_change", "private_assignment", "perceive",
           "complete"]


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
