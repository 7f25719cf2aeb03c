"""The planners' epistemic questions as DEL formulas, model-checked on a robot's own model.

Robot i's model is ``AgentView.del_model()`` (a :class:`~epizoo.epistemic.factored.
FactoredBeliefs`, factored per robot, never |B|^N worlds). Its atoms:

* :func:`track` ``(j, b)`` = ``s{j}={b}``: j follows its empathy particle of hypothesis b
  (the seed's ``track(A_j, p_jj,b)``, L780); every robot also has the status :func:`lost`
  index ``H`` = "follows none of the hypotheses" (off every plan i can predict), which is
  what i is left with once its sensing has refuted all of them (``perceive(¬track)``, (5.11));
* :func:`present` ``(slot)``: the task in i's slot is there (the seed's ``present(τ)``, L904);
  ``K_j present`` = j knows the task (it was linked with i, or i's last contact told it);
* :func:`found` ``(j, slot)``: j found that task by covering its own cell (L983).

Questions (each one formula, checked by the model):

* :func:`must_tell` — B_i ¬K_j present(τ): i believes j does not know the task;
* :func:`excluded` — ⋀_b K_i ¬track(j, b): every hypothesis for j refuted (L981);
* :func:`assumed_taken_by` — B_i found(j, τ) ∧ ¬⋀_b K_i ¬track(j, b): the task is assumed
  taken by the robot believed to have found it first (L983);
* :func:`common_anchor` — the b with CB_A anchor(b) in the common-belief anchor model.

Anchor consensus (3.9): the common belief C_i is the anchor hypothesis' particles of the
last global sync. When those particles *should have met* — in the meeting phase of (3.7)
(at least τ after the sync) they form one comm component, for ``grace`` seconds — and no
global sync followed, every robot holding that sync record knows it (had the team met, the
record would be newer), so ``¬anchor(b)`` is a public announcement among them:
:class:`AnchorConsensus` applies it by product update, and the revised common belief is the
next hypothesis, b + 1. The geometric test is :func:`should_have_met` on
:func:`common_particles` (or any ``met(t, b)`` predicate given to :class:`AnchorConsensus`),
the only places that read the common belief's geometry, so a different common-belief model
re-points them.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable

import numpy as np

from epizoo.epistemic.factored import FactoredBeliefs
from epizoo.epistemic.logic import (
    CB,
    And,
    Atom,
    B,
    EpistemicModel,
    K,
    Not,
    status,
)
from epizoo.epistemic.particles import CommonBelief, rollout
from epizoo.epistemic.updates import product_update, public_announcement


# -- atoms ------------------------------------------------------------------------------------
def track(j: int, b: int) -> Atom:
    """track(j, b): robot j follows its hypothesis-b empathy particle (status ``s{j}={b}``)."""
    return status(j, b)


def lost(j: int, n_hyp: int) -> Atom:
    """Robot j follows none of the ``n_hyp`` hypotheses (the status after them all)."""
    return status(j, n_hyp)


def present(slot: int) -> Atom:
    """present(τ): the task in (my) slot ``slot`` is there."""
    return Atom(f"present(task{slot})")


def found(j: int, slot: int) -> Atom:
    """Robot j found the task in (my) slot ``slot`` while covering its cell."""
    return Atom(f"found(r{j},task{slot})")


# -- questions ----------------------------------------------------------------------------------
def must_tell(model: FactoredBeliefs, me: int, j: int, slot: int) -> bool:
    """B_me ¬K_j present(slot): I believe j does not know the task, so it must be told."""
    return model.holds(B(me, Not(K(j, present(slot)))))


def _refuted_all(me: int, j: int, n_hyp: int) -> And:
    return And(*(K(me, Not(track(j, b))) for b in range(n_hyp)))


def excluded(model: FactoredBeliefs, me: int, j: int, n_hyp: int) -> bool:
    """⋀_b K_me ¬track(j, b): I know j tracks none of the hypotheses (L981: leave it out)."""
    return j != me and model.holds(_refuted_all(me, j, n_hyp))


def assumed_taken_by(model: FactoredBeliefs, me: int, slot: int, n_hyp: int) -> int | None:
    """The robot j with B_me found(j, slot) ∧ ¬(j excluded), the lowest such; None if none.

    L983: a task I know of is assumed taken by a robot believed to have found it first (its
    own coverage cell, its predicted position near the task); contact verifies it.
    """
    for j in range(model.n):
        if j != me and model.holds(B(me, found(j, slot)) & Not(_refuted_all(me, j, n_hyp))):
            return j
    return None


# -- anchor consensus (3.9) ---------------------------------------------------------------------
def anchor_atom(b: int) -> Atom:
    """anchor(b): the team's common belief is its hypothesis-b particles."""
    return Atom(f"anchor={b}")


def _anchor_rank(valuation: frozenset[str]) -> int:
    return min(int(a.split("=")[1]) for a in valuation if a.startswith("anchor="))


@functools.lru_cache(maxsize=64)
def anchor_model(n_agents: int, n_hyp: int) -> EpistemicModel:
    """Worlds anchor(0..H-1); nobody can tell them apart and all believe the most likely.

    Every world is designated (the holders cannot tell which is actual); plausibility is
    the hypothesis order, so a refuted anchor is revised to the next one.

    One model per ``(n_agents, n_hyp)``, shared: every sync starts a consensus from it, and
    updates build new models (:func:`~epizoo.epistemic.logic.product_update`), never
    change this one.
    """
    if n_hyp < 1 or n_agents < 1:
        raise ValueError(f"anchor_model needs n_agents >= 1 and n_hyp >= 1, got {n_agents}, "
                         f"{n_hyp}")
    worlds = [{anchor_atom(b).name} for b in range(n_hyp)]
    everyone = [[(v, w) for v in range(n_hyp) for w in range(n_hyp)]] * n_agents
    believe_first = [[(v, 0) for v in range(n_hyp)]] * n_agents
    return EpistemicModel(worlds, everyone, range(n_hyp), believe_first, rank=_anchor_rank)


def common_anchor(model: EpistemicModel, n_hyp: int) -> int:
    """The hypothesis b with CB_A anchor(b) at the designated worlds (the current anchor)."""
    group = frozenset(range(model.n_agents))
    for b in range(n_hyp):
        if model.holds_designated(CB(group, anchor_atom(b))):
            return b
    raise ValueError("the anchor model holds no common belief about the anchor")


def common_particles(common: CommonBelief, hyp: np.ndarray, t: float) -> np.ndarray:
    """(H, N, 2): the common belief's particles of every hypothesis at time ``t``.

    Row 0 (nominal) is ``common.positions(t)``, whatever model the common belief uses; the
    slower hypotheses b roll the sync record's plans out at ``f_b · v``. Under the rollout
    model (``common.rollout`` set) every row is the convention rollout read under ``f_b``
    (:meth:`ConventionRollout.hypotheses`), the same particles the robots' own particle
    sets use, so row 0 is again ``common.positions(t)``.
    """
    if common.rollout is not None:  # m10 merge: the rollout's own per-hypothesis particles
        return common.rollout.hypotheses(t, hyp).transpose(1, 0, 2)
    r = common.record
    age = np.full(len(r.pos), t - r.time)
    speed = common.speed[:, None] * np.asarray(hyp, dtype=float)[None, :]
    out = rollout(common.plans, r.pos, r.plan, r.arc, age, speed).transpose(1, 0, 2)
    out[0] = common.positions(t)
    return out


def should_have_met(points: np.ndarray, radius: float) -> bool:
    """Robots at ``points`` (N, 2) would form one comm component (disc graph, multi-hop)."""
    n = len(points)
    if n <= 1 or math.isinf(radius):
        return True
    d2 = ((points[:, None] - points[None]) ** 2).sum(-1)
    near = d2 <= radius * radius
    seen = np.zeros(n, dtype=bool)
    seen[0] = True
    frontier = seen.copy()
    while frontier.any():
        nxt = near[frontier].any(axis=0) & ~seen
        seen |= nxt
        frontier = nxt
    return bool(seen.all())


class AnchorConsensus:
    """The (3.9) anchor of one sync record, advanced on the grid ``record.time + k·dt``.

    Shared by every robot holding the record and a deterministic function of it and of the
    time, so they agree without talking (3.8). The anchor's particles *should have met* at
    a grid time t when ``met(t, b)`` holds (default: :func:`should_have_met` on
    :func:`common_particles` with the comm radius) at least ``rendezvous_time`` (τ of (3.7))
    after the sync — before τ the convention keeps the particles apart, so a meeting then
    is no evidence — and keeps holding for ``grace`` seconds. The record being still the
    latest then means the team did not meet: ¬anchor(b) is announced (:meth:`announce`).
    ``model`` is the current anchor model, ``anchor`` its answer.
    """

    def __init__(self, common: CommonBelief, hyp: np.ndarray, radius: float, dt: float,
                 rendezvous_time: float = 120.0, grace: float = 5.0,
                 met: Callable[[float, int], bool] | None = None) -> None:
        if not dt > 0 or not grace >= 0 or not rendezvous_time >= 0:
            raise ValueError(f"dt={dt!r} must be > 0, grace={grace!r} and "
                             f"rendezvous_time={rendezvous_time!r} >= 0")
        self.common, self.hyp = common, np.asarray(hyp, dtype=float)
        self.radius, self.dt, self.grace = float(radius), float(dt), float(grace)
        self.tau = float(rendezvous_time)
        self.met = met if met is not None else self._geometric_met
        self.n_agents = len(common.record.pos)
        self.model = anchor_model(self.n_agents, len(self.hyp))
        self.anchor = 0
        self.switches: list[float] = []  # times of the announcements
        self._k = 0  # grid steps checked
        self._met_since: float | None = None

    def _geometric_met(self, t: float, b: int) -> bool:
        return should_have_met(common_particles(self.common, self.hyp, t)[b], self.radius)

    def at(self, t: float) -> int:
        """The anchor at time ``t`` (advancing the grid up to it; earlier t: the current one)."""
        t0 = self.common.record.time
        k_end = int(math.floor((t - t0) / self.dt + 1e-9))
        k_tau = int(math.ceil(self.tau / self.dt - 1e-9))  # nothing counts before τ
        self._k = max(self._k, min(k_tau - 1, k_end))
        while self.anchor < len(self.hyp) - 1 and self._k < k_end:
            self._k += 1
            now = t0 + self._k * self.dt
            if not self.met(now, self.anchor):
                self._met_since = None
                continue
            self._met_since = now if self._met_since is None else self._met_since
            if now - self._met_since >= self.grace - 1e-9:
                self.announce(now)
        return self.anchor

    def announce(self, now: float) -> None:
        """a_s of (3.9): the anchor's particles met, the team did not: ¬anchor(b), publicly."""
        action = public_announcement(Not(anchor_atom(self.anchor)), self.n_agents)
        self.model = product_update(self.model, action)
        self.anchor = common_anchor(self.model, len(self.hyp))
        self.switches.append(now)
        self._met_since = None
