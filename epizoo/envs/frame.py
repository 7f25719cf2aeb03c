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

from dataclasses import dataclass
from typing import Any

import numpy as np


@dataclass
class Frame:
    """The inputs of one observation (``lead`` = ``()``) or of E (``lead`` = ``(E,)``)."""

    lead: tuple[int, ...]
    positions: np.ndarray  # (…, N, 2)
    kinds: np.ndarray  # (…, N)
    factor: np.ndarray  # (…, N)
    time: np.ndarray  # (…) seconds
    sync_time: np.ndarray  # (…, N)
    at_home: np.ndarray  # (…, N) bool
    known: np.ndarray  # (…, N, H, W) int8
    kb_pos: np.ndarray  # (…, N, N, 2)
    kb_time: np.ndarray  # (…, N, N)
    kb_factor: np.ndarray  # (…, N, N)
    labels: np.ndarray  # (…, N)
    task_progress_seen: np.ndarray  # (…, N, T)
    task_pos: np.ndarray  # (…, T, 2)
    task_requirement: np.ndarray  # (…, T, K)
    slots: np.ndarray  # (…, N, T) each robot's task slots
    epistemic: bool = False
    belief_order: int = 0
    belief: np.ndarray | None = None  # (…, N, N, H, 2)
    refuted: np.ndarray | None = None  # (…, N, N, H)
    empathy: np.ndarray | None = None  # (…, N, N, 2) tracked empathy particles
    empathy_age: np.ndarray | None = None  # (…, N, N)
    second: np.ndarray | None = None  # (…, N, N, N, 2)
    second_age: np.ndarray | None = None  # (…, N, N, N)
    told: np.ndarray | None = None  # (…, N, N, T)

    @classmethod
    def of_world(cls, world: Any, slots: np.ndarray, epi: Any) -> Frame:
        """One env's frame: its world's and epistemic state's own arrays."""
        t = world.tasks
        kw = dict(lead=(), positions=world.positions, kinds=world.kinds,
                  factor=world.factor, time=np.asarray(world.time),
                  sync_time=world.sync_time, at_home=world.at_home(), known=world.known,
                  kb_pos=world.kb_pos, kb_time=world.kb_time, kb_factor=world.kb_factor,
                  labels=world.labels, task_progress_seen=world.task_progress_seen,
                  task_pos=t.pos, task_requirement=t.requirement, slots=slots)
        if epi.enabled:
            p = epi.particles
            kw.update(epistemic=True, belief_order=epi.belief_order, belief=p.belief,
                      refuted=p.refuted, empathy=p.tracked_empathy(world),
                      empathy_age=p.empathy_age, told=epi.knowledge.told)
            if epi.belief_order == 2:
                kw.update(second=p.second, second_age=p.second_age)
        return cls(**kw)

    @classmethod
    def of_envs(cls, batch: Any, envs: list[Any]) -> Frame:
        """E envs' frame: the batch's stacked world arrays, the rest stacked here
        (``envs[e].world`` is row e of ``batch``)."""
        worlds = [env.world for env in envs]
        first = envs[0]._epi
        kw = dict(lead=(len(envs),), positions=batch.positions, kinds=batch.kinds,
                  factor=batch.factor, time=np.array([w.time for w in worlds]),
                  sync_time=batch.sync_time,
                  at_home=np.stack([w.at_home() for w in worlds]),
                  known=batch.sensor.known, kb_pos=batch.kb_pos, kb_time=batch.kb_time,
                  kb_factor=batch.kb_factor, labels=batch.labels,
                  task_progress_seen=batch.task_progress_seen,
                  task_pos=np.stack([w.tasks.pos for w in worlds]),
                  task_requirement=np.stack([w.tasks.requirement for w in worlds]),
                  slots=np.stack([env._slots for env in envs]))
        if first.enabled:
            ps = [env._epi.particles for env in envs]
            kw.update(epistemic=True, belief_order=first.belief_order,
                      belief=np.stack([p.belief for p in ps]),
                      refuted=np.stack([p.refuted for p in ps]),
                      empathy=np.stack([p.tracked_empathy(w) for p, w in zip(ps, worlds,
                                                                              strict=True)]),
                      empathy_age=np.stack([p.empathy_age for p in ps]),
                      told=np.stack([env._epi.knowledge.told for env in envs]))
            if first.belief_order == 2:
                kw.update(second=np.stack([p.second for p in ps]),
                          second_age=np.stack([p.second_age for p in ps]))
        return cls(**kw)
