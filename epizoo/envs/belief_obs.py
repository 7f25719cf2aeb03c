"""Observation blocks of the epistemic layer: beliefs, empathy, second order, told-bits.

``observation_level`` picks what fills them, with identical spaces so one
policy can be compared across levels:

- ``"belief"`` (default): each robot's own particles (decentralized, honest);
- ``"oracle"``: ABLATION ONLY — teammates' *true* positions in place of the
  particles (age 0, all alive). Not decentralized; never report it as such;
- ``"minimal"``: the blocks are all zero (no beliefs).
"""

from __future__ import annotations

import numpy as np

from epizoo.core.fastnp import clip
from epizoo.envs.frame import Frame

OBSERVATION_LEVELS = ("belief", "oracle", "minimal")
BELIEF_FIELDS = ("dx", "dy", "alive", "age")
EMPATHY_FIELDS = ("dx", "dy", "age")


def belief_blocks(f: Frame, level: str, extent: np.ndarray, max_time: float
                  ) -> dict[str, np.ndarray]:
    """(…, N, …) arrays keyed ``beliefs`` (N, N, H, 4), ``empathy`` (N, N, 3) and, with
    second-order beliefs, ``beliefs2`` (N, N, N, 3); row i uses robot i's rows only."""
    n, h = f.positions.shape[-2], f.belief.shape[-2]
    lead = f.lead
    here = f.positions[..., :, None, :]
    if level == "oracle":
        true = np.broadcast_to(f.positions[..., None, :, None, :], (*lead, n, n, h, 2))
        belief, alive = true, np.ones((*lead, n, n, h))
        age = np.zeros((*lead, n, n))
        emp, emp_age = np.broadcast_to(here, (*lead, n, n, 2)), np.zeros((*lead, n, n))
    else:
        belief, alive = f.belief, ~f.refuted
        age = f.time[..., None, None] - f.kb_time
        emp, emp_age = f.empathy, f.empathy_age
    # Fields written into one buffer per block (concatenating broadcast views costs more).
    beliefs = np.empty((*lead, n, n, h, 4))
    np.divide(belief - here[..., None, :], extent, out=beliefs[..., :2])
    beliefs[..., 2] = alive
    beliefs[..., 3] = (age / max_time)[..., None]
    empathy = np.empty((*lead, n, n, 3))
    np.divide(emp - here, extent, out=empathy[..., :2])
    np.divide(emp_age, max_time, out=empathy[..., 2])
    out = {"beliefs": beliefs, "empathy": empathy}
    if f.belief_order == 2:
        if level == "oracle":
            sec = np.broadcast_to(f.positions[..., None, None, :, :], (*lead, n, n, n, 2))
            sec_age = np.zeros((*lead, n, n, n))
        else:
            sec, sec_age = f.second, f.second_age
        out["beliefs2"] = np.concatenate([(sec - here[..., None, :]) / extent,
                                          (sec_age / max_time)[..., None]], axis=-1)
    if level == "minimal":
        out = {k: np.zeros_like(v) for k, v in out.items()}
    return {k: clip(v, -1.0, 1.0, out=np.empty(v.shape, dtype=np.float32))
            for k, v in out.items()}

