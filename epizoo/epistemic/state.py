"""One object per env holding every robot's epistemic state, advanced after each world step."""

from __future__ import annotations

import numpy as np

from epizoo.core.batch import RowStacks
from epizoo.core.world import World
from epizoo.epistemic.knowledge import Knowledge
from epizoo.epistemic.particles import CommonBelief, Particles, newer_than_sync
from epizoo.epistemic.plans import PlanBook
from epizoo.epistemic.queries import AnchorConsensus
from epizoo.epistemic.rollout import EXPLORING, HOME, TASK, ConventionRollout

_PRUNE_EVERY = 64  # steps between forgetting plans no knowledge base references
BELIEF_MODELS = ("rollout", "plan")


class EpistemicState:
    """Plans, knowledge bases, particles and common beliefs of every robot of a world.

    All rows are per holder; ``AgentView`` hands robot i only its rows.
    """

    def __init__(self, world: World, belief_order: int = 1, belief_model: str = "plan",
                 rendezvous_time: float = 120.0, reanchor: bool = True) -> None:
        """``belief_model``: ``"rollout"`` (disconnected teammates follow the team
        convention rolled out from the last sync, :mod:`epizoo.epistemic.rollout`) or
        ``"plan"`` (they keep following the plan last announced, then stay);
        ``rendezvous_time``: the rollout's meeting threshold τ of (3.7), seconds;
        ``reanchor`` (rollout model): a teammate I learned of after the sync is rolled
        out from that knowledge (:meth:`contact_rollout`), not from the sync; off when
        robots follow their sync particles all the time (``empathy_tracking="always"``),
        where the sync's rollout is what they do."""
        if belief_order not in (0, 1, 2):
            raise ValueError(f"belief_order={belief_order!r}; allowed: 0 (off), 1, 2")
        if belief_model not in BELIEF_MODELS:
            raise ValueError(f"belief_model={belief_model!r}; allowed: {BELIEF_MODELS}")
        if not rendezvous_time > 0:
            raise ValueError(f"rendezvous_time={rendezvous_time!r}; allowed: seconds > 0")
        self.belief_order = belief_order
        self.belief_model = belief_model
        self.rendezvous_time = float(rendezvous_time)
        self.enabled = belief_order > 0
        self._refuted_none = np.zeros(world.n_robots, dtype=bool)
        self._common: dict[float, CommonBelief] = {}
        self._rollouts: dict[float, ConventionRollout] = {}
        self._contacts: dict[tuple[float, int, float], ConventionRollout] = {}
        self._anchors: dict[float, AnchorConsensus] = {}
        self.view_static: dict | None = None
        """Read-only arrays no step changes, shared by every ``AgentView`` of the episode
        (filled by the first view)."""
        if not self.enabled:  # the bare simulator: no plans, particles or views
            return
        self.plans = PlanBook()
        self.knowledge = Knowledge(world, self.plans, second_order=belief_order == 2)
        # A bound method, not a lambda, so an env holding it still copies and pickles.
        source = self.rollout if belief_model == "rollout" else None
        contact = self.contact_rollout if source is not None and reanchor else None
        self.particles = Particles(world, self.knowledge, source, contact)

    def after_step(self, world: World) -> np.ndarray:
        """Update after ``world.step``; return (N,) bool: robot i refuted a hypothesis now."""
        if not self.enabled:
            return self._refuted_none
        self.knowledge.after_merge(world)
        new = self.particles.update(world)
        self._forget(world)
        return new

    @staticmethod
    def after_step_all(states: list[EpistemicState], worlds: list[World],
                       rows: RowStacks | None = None) -> list[np.ndarray]:
        """:meth:`after_step` of every ``states[k]`` after ``worlds[k]``'s step (the envs
        of a vector env: one scenario and the same settings), the same results, with the
        snapshots and the particles' refutation test of all of them done at once
        (:meth:`Knowledge.after_merge_all`, :meth:`Particles.update_all`; ``rows`` keeps
        their stacked arrays from step to step)."""
        if not states[0].enabled:
            return [s._refuted_none for s in states]
        rows = rows if rows is not None else RowStacks()
        Knowledge.after_merge_all([s.knowledge for s in states], worlds, rows)
        news = Particles.update_all([s.particles for s in states], worlds, rows)
        for s, w in zip(states, worlds, strict=True):
            s._forget(w)
        return news

    def _forget(self, world: World) -> None:
        """Drop the plans, beliefs and rollouts of records no robot holds any more."""
        if world.steps % _PRUNE_EVERY == 0:
            self.plans.prune(self.knowledge.referenced_plans())
            held = set(self.knowledge.syncs)
            self._common = {t: c for t, c in self._common.items() if t in held}
            self._anchors = {t: a for t, a in self._anchors.items() if t in held}
        if self._rollouts:
            syncs = self.knowledge.syncs
            self._rollouts = {t: r for t, r in self._rollouts.items() if t in syncs}
        if self._contacts:
            held = _contact_keys(world, self.knowledge.empathy_source()[0])
            self._contacts = {k: r for k, r in self._contacts.items() if k in held}

    def contact_rollout(self, world: World, i: int, j: int, known_at: float,
                        state: tuple) -> ConventionRollout:
        """Robot i's convention rollout re-anchored at what it knows of robot j as of
        ``known_at`` (after its sync): ``state`` = (position then, plan id, arc along it,
        speed factor, macro id), the KB entries (or the snapshot of what j knew of i when
        j is i). j restarts from that position moved along its plan to now, with the
        macro it ran (:meth:`ConventionRollout.reanchored`).

        One object per (sync record, j, ``known_at``), shared by every robot whose
        knowledge of j has that key: they hold the same entries (one merge gave them), and
        the first of them asks for it the step after the knowledge was current (when its
        holders left j), so every holder would build the same copy."""
        key = contact_key(world, i, j, known_at)
        roll = self._contacts.get(key)
        if roll is None:
            roll = self._contacts[key] = self._reanchor(world, i, j, known_at, state)
        return roll

    def _reanchor(self, world: World, i: int, j: int, known_at: float,
                  state: tuple) -> ConventionRollout:
        from epizoo.envs.macros import MacroIds  # macro ids; envs imports this module
        from epizoo.epistemic.particles import rollout as along

        pos0, pid, arc0, factor, macro = state
        t = float(world.time)
        age = np.array([t - known_at])
        speed = np.array([[world.max_speed[j] * float(factor)]])
        pos = along(self.plans, np.asarray(pos0, dtype=float)[None],
                    np.array([pid], dtype=np.int64), np.array([arc0], dtype=float), age,
                    speed)[0, 0]
        path = None
        if int(pid) >= 0:
            path = self.plans.rest(int(pid), float(arc0 + speed[0, 0] * age[0]), pos)
        family = MacroIds.for_scenario(world.scenario).decode(int(macro))[0]
        status = {"TASK": TASK, "HOME": HOME}.get(family, EXPLORING)
        return self.rollout(world, i).reanchored(j, t, pos, path, status, float(factor))

    def rollout(self, world: World, i: int) -> ConventionRollout:
        """The convention rollout of robot i's sync record; one object per record, shared
        by every robot holding it and advanced incrementally (never per observer)."""
        t = float(world.sync_time[i])
        if t not in self._rollouts:
            self._rollouts[t] = ConventionRollout(self.knowledge.syncs[t], world.scenario,
                                                  world.kinds, world.home, self.rendezvous_time)
        return self._rollouts[t]

    def common_belief(self, world: World, i: int) -> CommonBelief:
        """Robot i's common belief: the rollout of the last global sync it knows of.

        Robots holding the same sync share one object, computed once.
        """
        t = float(world.sync_time[i])
        if t not in self._common:
            roll = self.rollout(world, i) if self.belief_model == "rollout" else None
            self._common[t] = CommonBelief(self.knowledge.syncs[t], self.plans, world, roll)
        return self._common[t]

    def anchor(self, world: World, i: int) -> AnchorConsensus:
        """Robot i's (3.9) anchor consensus on its common belief, shared like the belief.

        Advanced lazily (``.at(t)``) on the sync record's own time grid, so every robot
        holding the record gets the same anchor whenever it asks.
        """
        t = float(world.sync_time[i])
        if t not in self._anchors:
            # Merge of rollout + delq: the consensus's τ is this state's rendezvous_time; under
            # the rollout model "should have met" is the convention rollout's own meeting
            # (RolloutMeeting, picklable), under the plan model the geometric default.
            met = (RolloutMeeting(self.rollout(world, i), self.particles.hyp)
                   if self.belief_model == "rollout" else None)
            self._anchors[t] = AnchorConsensus(self.common_belief(world, i), self.particles.hyp,
                                               world.comm_radius, world.scenario.world.dt,
                                               rendezvous_time=self.rendezvous_time, met=met)
        return self._anchors[t]


class RolloutMeeting:
    """``met(t, b)`` of :class:`AnchorConsensus` under the rollout model: the convention
    rollout's particles, read under hypothesis b, have met (the rollout's simulated (3.7)
    meeting) by time ``t``.

    Under speed factor ``f_b`` robot j's particle reads the rollout at
    ``t0 + min(f_b / known_j, 1)·(t − t0)`` (:meth:`ConventionRollout.positions`); the team
    has met under b once even the latest-read particle has reached the meeting, so the
    rollout is asked at the smallest such time (exact for the nominal hypothesis b = 0).
    A class, not a lambda, so an env holding it still copies and pickles.
    """

    def __init__(self, roll: ConventionRollout, hyp: np.ndarray) -> None:
        self.roll = roll
        self.hyp = np.asarray(hyp, dtype=float)

    def __call__(self, t: float, b: int) -> bool:
        r = self.roll
        scale = float(np.minimum(self.hyp[b] / r.known_factor, 1.0).min())
        return r.met_by(r.t0 + scale * (t - r.t0))


def contact_key(world: World, i: int, j: int, known_at: float) -> tuple[float, int, float]:
    """The key of robot i's contact rollout of j: (i's sync, j, when that knowledge was
    current)."""
    return float(world.sync_time[i]), int(j), float(known_at)


def _contact_keys(world: World, learned: np.ndarray) -> set[tuple[float, int, float]]:
    """Keys of the contact rollouts some robot holds now: its knowledge of a teammate, or
    what a teammate learned of it (``learned[i, j]``: when j last learned of i), newer
    than its sync."""
    keys = {contact_key(world, i, j, world.kb_time[i, j])
            for i, j in zip(*np.nonzero(newer_than_sync(world, world.kb_time)), strict=True)}
    keys.update(contact_key(world, i, i, learned[i, j])
                for i, j in zip(*np.nonzero(newer_than_sync(world, learned)), strict=True))
    return keys
