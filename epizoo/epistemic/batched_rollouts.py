"""The plan rollouts of :meth:`Particles._predict` for the E worlds of a vector env at once.

:meth:`Particles.update_all` moves every env's belief and empathy particles here, in one
set of array operations over the stacked rows (the same operations element by element
as one env's :func:`~epizoo.epistemic.particles.rollout_pair`, so the same floats), and
then finishes each env's prediction (observer and contact rollouts) on its rows.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from epizoo.core.batch import RowStacks, stacked
from epizoo.epistemic.plans import NO_PLAN, displacement_across

if TYPE_CHECKING:
    from epizoo.epistemic.particles import Particles


def unread(plan: np.ndarray, apart: np.ndarray) -> np.ndarray:
    """``plan`` with ``NO_PLAN`` for the disconnected pairs ``apart``: under the convention
    rollout (``rollout_of``) their belief and empathy particles are replaced by its own
    (:meth:`Particles._predict`, :meth:`Particles._empathy`), so moving them along plans
    first would be lost (connected pairs keep their plans: the same floats, fewer
    lookups)."""
    return np.where(apart, NO_PLAN, plan) if apart.any() else plan


def roll_all(parts: list[Particles], worlds: list, rows: RowStacks) -> np.ndarray:
    """:meth:`Particles._predict`'s rollouts for E worlds: every belief and empathy
    particle moved along its plan with one lookup over every env's plans
    (:func:`displacement_across`; the same operations element by element as
    :func:`rollout_pair`, so the same floats), a robot's own row where it is. Each
    ``parts[e]``'s belief, empathy and empathy age become row e of stacked arrays (last
    step's, refilled, where it still holds their rows: :meth:`RowStacks.refill`);
    returns the stacked beliefs ``(E, N, N, H, 2)``."""
    n = len(worlds[0].positions)
    kbs = [p.kb for p in parts]
    now = np.array([float(w.time) for w in worlds])[:, None, None]
    if kbs[0].second_order:
        sources = [kb.empathy_source() for kb in kbs]
        src_time, src_pos, src_plan, src_arc = (np.stack([s[c] for s in sources])
                                                for c in range(4))
    else:  # empathy_source's views of the snapshots, read from their stacks
        src_time, src_pos, src_plan, src_arc = (
            rows.stack(name, [getattr(kb, name) for kb in kbs])[:, :, :, 0]
            for name in ("snap_time", "snap_pos", "snap_plan", "snap_arc"))
    age = now - stacked(worlds, "kb_time")
    empathy_age = now - src_time
    speed = [rows.stack(key, [getattr(p, key) for p in parts])
             for key in ("_belief_speed", "_empathy_speed")]
    for key, base in zip(("_belief_speed", "_empathy_speed"), speed, strict=True):
        rows.adopt(key, base, parts, key)  # fixed for the episode: stacked once
    # Beliefs then empathy along the robot axis, as rollout_pair concatenates them.
    pos = np.concatenate([stacked(worlds, "kb_pos"), src_pos], axis=1)
    plan = np.concatenate([np.stack([kb.kb_plan for kb in kbs]), src_plan], axis=1)
    if parts[0].rollout_of is not None:
        labels = stacked(worlds, "labels")
        plan = unread(plan, np.tile(labels[:, :, None] != labels[:, None, :], (1, 2, 1)))
    arc = np.concatenate([np.stack([kb.kb_arc for kb in kbs]), src_arc], axis=1)
    ds = np.concatenate([speed[0] * np.maximum(age, 0.0)[..., None],
                         speed[1] * np.maximum(empathy_age, 0.0)[..., None]], axis=1)
    moved = pos[..., None, :] + displacement_across([kb.plans for kb in kbs], plan, arc, ds)
    # Copied into last step's stacks where the particles still hold their rows.
    belief, empathy, ages = _particle_stacks(rows, parts, moved[:, :n].shape,
                                             empathy_age.shape)
    belief[...], empathy[...], ages[...] = moved[:, :n], moved[:, n:], empathy_age
    eye = np.arange(n)
    belief[:, eye, eye] = stacked(worlds, "positions")[:, :, None, :]
    return belief


def rest_all(parts: list[Particles], worlds: list, rows: RowStacks) -> np.ndarray:
    """:meth:`Particles._predict`'s rollouts for E worlds in which no plan was announced:
    every particle stays where it was last known (what moving by 0 gives), a robot's own
    row is where it is. Each ``parts[e]``'s belief, empathy and empathy age become row e
    of stacked arrays (refilled like :func:`roll_all`'s); returns the stacked beliefs
    ``(E, N, N, H, 2)``."""
    e, n, h = len(parts), len(worlds[0].positions), len(parts[0].hyp)
    kbs = [p.kb for p in parts]
    if kbs[0].second_order:
        sources = [kb.empathy_source() for kb in kbs]
        src_time, src_pos = np.stack([s[0] for s in sources]), np.stack([s[1] for s in sources])
    else:  # empathy_source's views of the snapshots, read from their stacks
        src_time = rows.stack("snap_time", [kb.snap_time for kb in kbs])[:, :, :, 0]
        src_pos = rows.stack("snap_pos", [kb.snap_pos for kb in kbs])[:, :, :, 0]
    # Written into last step's stacks where the particles still hold their rows (x + 0.0,
    # the broadcast of the former sum with zeros: the same floats).
    belief, empathy, age = _particle_stacks(rows, parts, (e, n, n, h, 2), (e, n, n))
    np.add(stacked(worlds, "kb_pos")[..., None, :], 0.0, out=belief)
    np.add(src_pos[..., None, :], 0.0, out=empathy)
    eye = np.arange(n)
    belief[:, eye, eye] = stacked(worlds, "positions")[:, :, None, :]
    np.subtract(np.array([float(w.time) for w in worlds])[:, None, None], src_time, out=age)
    return belief


def _particle_stacks(rows: RowStacks, parts: list[Particles], particles: tuple[int, ...],
                     ages: tuple[int, ...]) -> list[np.ndarray]:
    """The stacks (:meth:`RowStacks.refill`) whose rows ``parts[e]``'s belief, empathy
    (``particles`` shape) and empathy age (``ages`` shape) are, for the caller to fill."""
    return [rows.refill(key, parts, shape) for key, shape in
            (("belief", particles), ("empathy", particles), ("empathy_age", ages))]
