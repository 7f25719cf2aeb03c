"""Batched gossip envs: :class:`GossipVectorEnv` (numpy) and, with the ``train`` extra,
:class:`~epizoo.vector.torchrl_env.GossipTorchEnv` (a native torchrl ``EnvBase``)."""

from epizoo.vector.gossip import GossipVectorEnv

__all__ = ["GossipVectorEnv"]
