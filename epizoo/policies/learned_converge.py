"""``learned_converge``: a ``train/mappo.py --env converge-v0`` checkpoint playing converge-v0.

The same actor as ``learned`` (:class:`epizoo.policies.learned.LearnedPolicy`:
a shared MLP over the flattened observation, greedy over the allowed actions)
acting in converge-v0's ``goal`` mode, whose ``action_mask`` allows every goal.

    env = make_env("learned_converge", "rendezvous", n_robots=3, n_goals=3)
    team = make_team("learned_converge", env, checkpoint="runs/converge/final.pt")
"""

from __future__ import annotations

from typing import ClassVar

from epizoo.policies.base import register
from epizoo.policies.learned import LearnedPolicy


@register
class LearnedConverge(LearnedPolicy):
    """Greedy ``goal`` policy from a converge-v0 checkpoint (parameter ``checkpoint``)."""

    name: ClassVar[str] = "learned_converge"
    env_id: ClassVar[str] = "epizoo/converge-v0"
    action_mode: ClassVar[str] = "goal"
