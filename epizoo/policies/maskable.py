"""``sb3_maskable``: a ``train/sb3_ppo.py --algo maskable`` model (sb3-contrib ``MaskablePPO``).

    team = make_team("sb3_maskable", env, path="docs/results/laptop_maskable/model.zip")

Where masks matter this is the SB3 route that respects them: the network's
logits of forbidden macros are masked out before the (greedy) choice, so no
fallback is needed; ``invalid_actions`` stays 0 unless the model is broken.
The observation is flattened exactly as :class:`epizoo.wrappers.FlattenObservation`
(``action_mask`` last), as in training. sb3-contrib (the ``train`` extra) is
imported only when a model is loaded; SB3 ``model.zip`` files are pickles:
load only trusted ones.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import numpy as np

from epizoo.envs.macros import CONTINUE
from epizoo.policies.base import register
from epizoo.policies.learned import SB3Policy
from epizoo.wrappers import flatten_observation

_MODELS: dict[str, Any] = {}


def load_maskable(path: str | os.PathLike):
    """A saved ``MaskablePPO`` ``model.zip``, loaded once per process (a team shares it)."""
    from sb3_contrib import MaskablePPO

    key = str(Path(path).resolve())
    if key not in _MODELS:
        _MODELS[key] = MaskablePPO.load(key, device="cpu")
    return _MODELS[key]


@register
class MaskablePPOPolicy(SB3Policy):
    """One robot acting with a trained sb3-contrib ``MaskablePPO`` model (masked, greedy)."""

    name = "sb3_maskable"

    @staticmethod
    def _load(path: str | os.PathLike):
        return load_maskable(path)

    def act(self, obs: dict[str, np.ndarray], view: Any) -> int:
        """The best valid macro id for this robot's observation (``view`` is ignored)."""
        mask = np.asarray(obs["action_mask"]).astype(bool)
        if mask[CONTINUE] and mask.sum() == 1:
            return CONTINUE  # mid-macro: the only valid action
        action, _ = self.model.predict(flatten_observation(obs), deterministic=True,
                                       action_masks=mask)
        action = int(np.asarray(action).reshape(-1)[0])
        if not mask[action]:  # cannot happen with a MaskablePPO model; counted if it does
            self.invalid_actions += 1
            action = int(np.flatnonzero(mask)[0])
        return action
