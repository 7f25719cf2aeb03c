"""A policy trained by ``train/mappo.py``, acting greedily from the observation alone.

    policy = LearnedPolicy.load("runs/laptop/final.pt", "robot_0", env.spec)
    team = make_team("learned", env, checkpoint="runs/laptop/final.pt")
    metrics = run_episode(env, team, seed=10_000)

The actor is a plain MLP over the flattened observation (every key but
``action_mask``, in sorted key order, each flattened), shared by every robot
(parameter sharing): :func:`build_mlp` and :func:`flatten_obs` are the very
functions the trainer uses, so a checkpoint needs no torchrl to be played.
The action is the argmax of the logits over the macros the mask allows.
torch is imported lazily (it is the optional ``train`` extra).

``sb3`` plays a ``train/sb3_ppo.py`` model the same way (parameter ``path``):
the observation is flattened as ``epizoo.wrappers.FlattenObservation`` does,
and a macro the mask forbids is replaced by ``epizoo.wrappers.fallback_action``
(SB3's PPO does not enforce masks). stable-baselines3 is imported lazily.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any, ClassVar

import numpy as np

from epizoo.envs.macros import CONTINUE
from epizoo.policies.base import Policy, register
from epizoo.wrappers import fallback_action, flatten_observation

_MODELS: dict[str, Any] = {}


def build_mlp(n_in: int, n_out: int, hidden: int, layers: int):
    """``layers`` hidden layers of ``hidden`` units (Tanh), then a linear head."""
    from torch import nn

    mods: list[nn.Module] = []
    width = n_in
    for _ in range(layers):
        mods += [nn.Linear(width, hidden), nn.Tanh()]
        width = hidden
    mods.append(nn.Linear(width, n_out))
    return nn.Sequential(*mods)


def flatten_obs(obs: dict[str, Any], keys: list[str], shapes: dict[str, tuple[int, ...]]):
    """Concatenate ``obs[k]`` for ``k`` in ``keys``, each flattened over its own ``shapes[k]``.

    Works on torch tensors with any leading batch dims (``[..., *shape]``) and on
    a single agent's numpy dict (no batch dims).
    """
    import torch

    parts = []
    for k in keys:
        x = torch.as_tensor(obs[k], dtype=torch.float32)
        parts.append(x.flatten(start_dim=x.ndim - len(shapes[k])) if shapes[k] else
                     x.unsqueeze(-1))
    return torch.cat(parts, dim=-1)


@register
class LearnedPolicy(Policy):
    """Greedy macro policy from a ``train/mappo.py`` checkpoint (parameter ``checkpoint``)."""

    name: ClassVar[str] = "learned"
    action_mode: ClassVar[str] = "macro"
    needs_view: ClassVar[bool] = False
    path_params: ClassVar[tuple[str, ...]] = ("checkpoint",)

    def __init__(self, agent: str, spec: Any, **params: Any) -> None:
        super().__init__(agent, spec, **params)
        path = self.params["checkpoint"]
        if not path:
            raise ValueError("policy 'learned' needs parameter checkpoint=<path to a "
                             "train/mappo.py checkpoint>")
        import torch

        ckpt = torch.load(path, map_location="cpu", weights_only=False)
        meta = ckpt["policy"]
        if meta["n_agents"] != spec.robots.n_robots:
            raise ValueError(f"checkpoint {path!r} was trained with {meta['n_agents']} robots; "
                             f"this team has {spec.robots.n_robots}")
        self.keys: list[str] = list(meta["obs_keys"])
        self.shapes = {k: tuple(v) for k, v in meta["obs_shapes"].items()}
        self.net = build_mlp(meta["obs_dim"], meta["n_actions"], meta["hidden"], meta["layers"])
        self.net.load_state_dict(ckpt["actor"])
        self.net.eval()

    @classmethod
    def parameters(cls) -> dict[str, Any]:
        return {"checkpoint": None}

    @classmethod
    def load(cls, checkpoint: str, agent: str, spec: Any) -> LearnedPolicy:
        """The policy of ``agent`` (``"robot_i"``) in a team described by ``spec``."""
        return cls(agent, spec, checkpoint=str(checkpoint))

    def act(self, obs: dict[str, np.ndarray], view: Any) -> int:
        import torch

        mask = np.asarray(obs["action_mask"]).astype(bool)
        if mask.sum() == 1:  # mid-macro: CONTINUE is the only valid action
            return int(np.flatnonzero(mask)[0])
        with torch.no_grad():
            logits = self.net(flatten_obs(obs, self.keys, self.shapes)).numpy()
        return int(np.argmax(np.where(mask, logits, -np.inf)))


def _load_model(path: str | os.PathLike):
    """A saved SB3 ``model.zip``, loaded once per process (a team shares it)."""
    from stable_baselines3 import PPO

    key = str(Path(path).resolve())
    if key not in _MODELS:
        _MODELS[key] = PPO.load(key, device="cpu")
    return _MODELS[key]


@register
class SB3Policy(Policy):
    """One robot acting with a trained SB3 model (shared by the team; deterministic).

    ``act`` flattens the ``Dict`` observation exactly as ``FlattenObservation``,
    calls ``model.predict(deterministic=True)`` and applies the same
    ``fallback_action`` as ``MaskFallback`` (``invalid_actions`` counts the
    replacements since ``reset``). Mid-macro (only ``CONTINUE`` valid) it returns
    ``CONTINUE`` without running the network, which is what the fallback would give.
    """

    name = "sb3"
    action_mode = "macro"
    needs_view = False
    path_params = ("path",)

    @classmethod
    def parameters(cls) -> dict[str, Any]:
        """``path``: the saved ``model.zip``; ``model``: an already loaded SB3 model."""
        return {"path": None, "model": None}

    def __init__(self, agent: str, spec, **params: Any) -> None:
        super().__init__(agent, spec, **params)
        model = self.params["model"]
        if model is None:
            if self.params["path"] is None:
                raise ValueError("SB3Policy needs path= (a saved model.zip) or model=")
            model = self._load(self.params["path"])
        self.model = model
        self.invalid_actions = 0

    @staticmethod
    def _load(path: str | os.PathLike):
        """The model behind ``path=`` (SB3 ``PPO``; :mod:`epizoo.policies.maskable` overrides)."""
        return _load_model(path)

    def reset(self, seed: int | None = None) -> None:
        """Forget the last episode (the policy itself is deterministic)."""
        super().reset(seed)
        self.invalid_actions = 0

    def act(self, obs: dict[str, np.ndarray], view: Any) -> int:
        """The macro id for this robot's observation (``view`` is ignored)."""
        mask = np.asarray(obs["action_mask"])
        if mask[CONTINUE] and mask.sum() == 1:
            return CONTINUE
        flat = flatten_observation(obs)
        action, _ = self.model.predict(flat, deterministic=True)
        action, replaced = fallback_action(mask, action)
        self.invalid_actions += int(replaced)
        return action
