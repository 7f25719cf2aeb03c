"""One object per env holding every robot's epistemic state, advanced after each world step."""

from __future__ import annotations

import numpy as np

from epizoo.core.world import World
from epizoo.epistemic.knowledge import Knowledge
from epizoo.epistemic.particles import CommonBelief, Particles
from epizoo.epistemic.plans import PlanBook
from epizoo.epistemic.queries import AnchorConsensus

_PRUNE_EVERY = 64  # steps between forgetting plans no knowledge base references


class EpistemicState:
    """Plans, knowledge bases, particles and common beliefs of every robot of a world.

    All rows are per holder; ``AgentView`` hands robot i only its rows.
    """

    def __init__(self, world: World, belief_order: int = 1) -> None:
        if belief_order not in (0, 1, 2):
            raise ValueError(f"belief_order={belief_order!r}; allowed: 0 (off), 1, 2")
        self.belief_order = belief_order
        self.enabled = belief_order > 0
        self._refuted_none = np.zeros(world.n_robots, dtype=bool)
        self._common: dict[float, CommonBelief] = {}
        self._anchors: dict[float, AnchorConsensus] = {}
        if not self.enabled:  # the bare simulator: no plans, particles or views
            return
        self.plans = PlanBook()
        self.knowledge = Knowledge(world, self.plans, second_order=belief_order == 2)
        self.particles = Particles(world, self.knowledge)

    def after_step(self, world: World) -> np.ndarray:
        """Update after ``world.step``; return (N,) bool: robot refuted a hypothesis now."""
        if not self.enabled:
            return self._refuted_none
        self.knowledge.after_merge(world)
        new = self.particles.update(world)
        if world.steps % _PRUNE_EVERY == 0:
            self.plans.prune(self.knowledge.referenced_plans())
            held = set(self.knowledge.syncs)
            self._common = {t: c for t, c in self._common.items() if t in held}
            self._anchors = {t: a for t, a in self._anchors.items() if t in held}
        return new

    def common_belief(self, world: World, i: int) -> CommonBelief:
        """Robot i's common belief: the rollout of the last global sync it knows of.

        Robots holding the same sync share one object, computed once.
        """
        t = float(world.sync_time[i])
        if t not in self._common:
            self._common[t] = CommonBelief(self.knowledge.syncs[t], self.plans, world)
        return self._common[t]

    def anchor(self, world: World, i: int) -> AnchorConsensus:
        """Robot i's (3.9) anchor consensus on its common belief, shared like the belief.

        Advanced lazily (``.at(t)``) on the sync record's own time grid, so every robot
        holding the record gets the same anchor whenever it asks.
        """
        t = float(world.sync_time[i])
        if t not in self._anchors:
            self._anchors[t] = AnchorConsensus(self.common_belief(world, i), self.particles.hyp,
                                               world.comm_radius, world.scenario.world.dt)
        return self._anchors[t]
