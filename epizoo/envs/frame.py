"""What the observation encoder reads, for one env or E envs at once.

A :class:`Frame` holds the arrays every observation block is built from: the
world's knowledge rows (``kb_*``, known maps, labels, task records) and the
robots' own state, plus the epistemic layer's particles. For one env they are
that env's own ``(N, ...)`` arrays (no copy); for a vector env they are
``(E, N, ...)``: the world fields are the :class:`~epizoo.core.batch.WorldBatch`'s
stacked arrays themselves, the particles are stacked. The encoder's block
functions index from the end, so the same code builds one env's ``(N, ...)``
blocks and E envs' ``(E, N, ...)`` blocks, value for value.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from epizoo.epistemic.particles import at_own_hypothesis, own_hypotheses


class Frame:
    """The inputs of one observation (``lead`` = ``()``) or of E (``lead`` = ``(E,)``).

    Built by :meth:`of_world` or :meth:`of_envs` (attributes set one by one: a frame is
    built every step, and a dataclass's keyword call costs more than the blocks it
    feeds)."""

    __slots__ = (
        "lead",
        "positions",  # (…, N, 2)
        "kinds",  # (…, N)
        "factor",  # (…, N)
        "time",  # (…) seconds
        "sync_time",  # (…, N)
        "at_home",  # (…, N) bool
        "known",  # (…, N, H, W) int8
        "kb_pos",  # (…, N, N, 2)
        "kb_time",  # (…, N, N)
        "kb_factor",  # (…, N, N)
        "labels",  # (…, N)
        "task_progress_seen",  # (…, N, T)
        "task_pos",  # (…, T, 2)
        "task_requirement",  # (…, T, K)
        "slots",  # (…, N, T) each robot's task slots
        "epistemic",  # the epistemic layer is on (the fields below are set)
        "belief_order",
        "belief",  # (…, N, N, H, 2)
        "refuted",  # (…, N, N, H)
        "empathy",  # (…, N, N, 2) tracked empathy particles
        "empathy_age",  # (…, N, N)
        "second",  # (…, N, N, N, 2), second-order beliefs only
        "second_age",  # (…, N, N, N)
        "told",  # (…, N, N, T)
        "knowledge",  # the Knowledge of each env (a tuple: one, or E), for ``intent``
    )

    @classmethod
    def of_world(cls, world: Any, slots: np.ndarray, epi: Any) -> Frame:
        """One env's frame: its world's and epistemic state's own arrays."""
        f = cls()
        f.lead = ()
        f.positions, f.kinds, f.factor = world.positions, world.kinds, world.factor
        f.time, f.sync_time, f.at_home = np.asarray(world.time), world.sync_time, world.at_home()
        f.known, f.labels = world.known, world.labels
        f.kb_pos, f.kb_time, f.kb_factor = world.kb_pos, world.kb_time, world.kb_factor
        f.task_progress_seen, f.slots = world.task_progress_seen, slots
        f.task_pos, f.task_requirement = world.tasks.pos, world.tasks.requirement
        f.epistemic = epi.enabled
        if epi.enabled:
            p = epi.particles
            f.belief_order, f.belief, f.refuted = epi.belief_order, p.belief, p.refuted
            f.empathy, f.empathy_age = p.tracked_empathy(world), p.empathy_age
            f.told = epi.knowledge.told
            f.knowledge = (epi.knowledge,)
            if epi.belief_order == 2:
                f.second, f.second_age = p.second, p.second_age
        return f

    @classmethod
    def of_envs(cls, batch: Any, envs: list[Any], rows: Any = None) -> Frame:
        """E envs' frame: the batch's stacked world arrays, the rest stacked here
        (``envs[e].world`` is row e of ``batch``), or read from ``rows``
        (a :class:`~epizoo.core.batch.RowStacks` holding them as its stacks' rows)."""
        def stack(arrays: list[np.ndarray], key: str) -> np.ndarray:
            return np.stack(arrays) if rows is None else rows.stack(key, arrays)

        worlds = [env.world for env in envs]
        f = cls()
        f.lead = (len(envs),)
        f.positions, f.kinds, f.factor = batch.positions, batch.kinds, batch.factor
        f.time, f.sync_time = np.array([w.time for w in worlds]), batch.sync_time
        f.at_home = batch.at_home()
        f.known, f.labels = batch.sensor.known, batch.labels
        f.kb_pos, f.kb_time, f.kb_factor = batch.kb_pos, batch.kb_time, batch.kb_factor
        f.task_progress_seen = batch.task_progress_seen
        f.slots = np.stack([env._slots for env in envs])
        f.task_pos, f.task_requirement = batch.task_pos, batch.task_requirement
        epis = [env._epi for env in envs]
        f.epistemic = epis[0].enabled
        if f.epistemic:
            ps = [epi.particles for epi in epis]
            f.belief_order = epis[0].belief_order
            f.belief = stack([p.belief for p in ps], "belief")
            f.refuted = stack([p.refuted for p in ps], "refuted")
            f.empathy = at_own_hypothesis(stack([p.empathy for p in ps], "empathy"),
                                          own_hypotheses(ps[0].hyp, batch.factor))
            f.empathy_age = stack([p.empathy_age for p in ps], "empathy_age")
            f.told = stack([epi.knowledge.told for epi in epis], "told")
            f.knowledge = tuple(epi.knowledge for epi in epis)
            if f.belief_order == 2:
                f.second = np.stack([p.second for p in ps])
                f.second_age = np.stack([p.second_age for p in ps])
        return f
