"""Per-kind output heads (``arch`` ``mlp_kinds`` / ``conv_kinds`` of
:mod:`epizoo.policies.actor_nets`).

Why: on ``hetero`` a UAV (6 m/s, flies over obstacles) and a UGV (2 m/s) should choose
differently from the same map; in one shared network the kind is two inputs among
thousands. Here the trunk (the ``mlp`` or ``conv`` actor) computes one logit vector per
robot kind, and the robot's own kind, read from its ``self`` observation (the one-hot
after ``x, y``; a robot knows itself), picks which one it plays: the kinds share every
layer but the last.
"""

from __future__ import annotations

import torch
from torch import nn


class KindHeads(nn.Module):
    """``trunk`` maps ``[B, D]`` flat observations to ``[B, K * n_actions]``; the output
    is the ``n_actions`` block of the robot's kind, the one-hot at columns
    ``kind_start .. kind_start + K`` of the observation."""

    def __init__(self, trunk: nn.Module, n_actions: int, kind_start: int, n_kinds: int
                 ) -> None:
        super().__init__()
        self.trunk = trunk
        self.n_actions, self.kind_start, self.n_kinds = n_actions, kind_start, n_kinds

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        lead = x.shape[:-1]
        x = x.reshape(-1, x.shape[-1])
        logits = self.trunk(x).reshape(len(x), self.n_kinds, self.n_actions)
        kind = x[:, self.kind_start:self.kind_start + self.n_kinds]
        # A one-hot weighting, not an index: the same numbers, and no gather to backprop.
        out = (kind[:, :, None] * logits).sum(dim=1)
        return out.reshape(*lead, self.n_actions)
