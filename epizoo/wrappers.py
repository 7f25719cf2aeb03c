"""PettingZoo ParallelEnv wrappers for learners that want flat vectors and no masks (SB3).

    from epizoo.envs.gossip import GossipEnv
    from epizoo.wrappers import EpisodeStatistics, FlattenObservation, MaskFallback
    env = EpisodeStatistics(MaskFallback(FlattenObservation(GossipEnv("laptop",
                                                                      action_mode="macro"))))

- :class:`FlattenObservation` turns each agent's ``Dict`` observation into one
  float32 vector (layout below), ``action_mask`` last.
- :class:`MaskFallback` replaces an action the mask forbids by a valid one
  (:func:`fallback_action`) and counts it, for learners that cannot enforce
  masks (SB3's ``PPO``; ``sb3-contrib``'s ``MaskablePPO`` is not a dependency).
- :class:`ActionMaskDict` gives each agent ``{"observations": flat vector,
  "action_mask": 0/1 float32}``, the layout RLlib's action-masking RLModule
  reads (``examples/rllib_ppo.py``); it needs no ray.
- :class:`EpisodeStatistics` adds an ``episode`` summary to the infos of the
  last step, which survives SuperSuit's vector env (it merges the reset infos
  over the last step's, so ``success``/``mission_time`` of the last step are lost).

No ``black_death`` wrapper is needed for SuperSuit's
``pettingzoo_env_to_vec_env_v1``: every agent of ``gossip-v0`` ends at once.

## Flat layout (:data:`KEY_ORDER`)
The blocks follow the env's own key order, each flattened in C order::

    self (8) | map (H*W or crop²) | team (N*5) | tasks (max_tasks*(7+N)) | links (N)
    | beliefs (N*|B|*4) | empathy (N*3) | beliefs2 (N*N*3, only with belief_order=2)
    | any other key, sorted (``present (N)`` with ``max_robots``)
    | action_mask (n_macros, 0/1 as float32)

N is the scenario's ``max_robots`` when it sets one (the padded layout), else ``n_robots``.

``laptop`` in macro mode (3 robots, 20x20 cells, 2 task slots, 3 speed
hypotheses): 8 + 400 + 15 + 20 + 3 + 36 + 9 + 9 = 500 values, the last 9 the mask.
:class:`ObsLayout` gives every block's slice; ``action_mask`` is always the
last ``n_macros`` entries, so a policy (or :class:`MaskFallback`) can read it.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from gymnasium import spaces
from pettingzoo.utils.wrappers import BaseParallelWrapper

from epizoo.envs.macros import CONTINUE, EXPLORE, HOME

MASK_KEY = "action_mask"
KEY_ORDER = ("self", "map", "team", "tasks", "links", "beliefs", "empathy", "beliefs2")
"""Block order of the flat vector; keys not listed follow sorted, then ``action_mask``."""


def ordered_keys(keys: Sequence[str]) -> list[str]:
    """The flat-vector block order for observation ``keys`` (``action_mask`` last, if present)."""
    keys = list(keys)
    known = [k for k in KEY_ORDER if k in keys]
    other = sorted(k for k in keys if k not in KEY_ORDER and k != MASK_KEY)
    return known + other + ([MASK_KEY] if MASK_KEY in keys else [])


@dataclass(frozen=True)
class ObsLayout:
    """Where each ``Dict`` key lives in the flat vector: ``blocks[key] = (slice, shape)``."""

    blocks: dict[str, tuple[slice, tuple[int, ...]]]
    size: int

    @classmethod
    def from_shapes(cls, shapes: Mapping[str, tuple[int, ...]]) -> ObsLayout:
        """Layout for keys with these shapes, in :func:`ordered_keys` order."""
        blocks, start = {}, 0
        for k in ordered_keys(list(shapes)):
            shape = tuple(int(s) for s in shapes[k])
            n = int(np.prod(shape, dtype=np.int64))
            blocks[k] = (slice(start, start + n), shape)
            start += n
        return cls(blocks, start)

    @classmethod
    def from_space(cls, space: spaces.Dict) -> ObsLayout:
        """Layout of an env's ``Dict`` observation space."""
        if not isinstance(space, spaces.Dict):
            raise ValueError(f"expected a Dict observation space, got {space}")
        return cls.from_shapes({k: s.shape for k, s in space.spaces.items()})

    def flatten(self, obs: Mapping[str, np.ndarray]) -> np.ndarray:
        """One agent's ``Dict`` observation as a float32 vector of length ``size``."""
        out = np.empty(self.size, dtype=np.float32)
        for k, (sl, shape) in self.blocks.items():
            v = np.asarray(obs[k])
            if v.shape != shape:
                raise ValueError(f"observation {k!r} has shape {v.shape}; expected {shape}")
            out[sl] = v.reshape(-1)
        return out

    def unflatten(self, flat: np.ndarray) -> dict[str, np.ndarray]:
        """The blocks of a flat vector as float32 arrays of their original shapes (views)."""
        flat = np.asarray(flat)
        return {k: flat[..., sl].reshape(*flat.shape[:-1], *shape)
                for k, (sl, shape) in self.blocks.items()}

    def box(self, space: spaces.Dict) -> spaces.Box:
        """The float32 ``Box`` of flat vectors: the sub-spaces' bounds concatenated."""
        low = np.empty(self.size, dtype=np.float32)
        high = np.empty(self.size, dtype=np.float32)
        for k, (sl, _) in self.blocks.items():
            sub = space[k]
            if not isinstance(sub, spaces.Box):
                raise ValueError(f"observation {k!r} is {sub}; only Box sub-spaces flatten")
            low[sl] = np.broadcast_to(sub.low, sub.shape).reshape(-1)
            high[sl] = np.broadcast_to(sub.high, sub.shape).reshape(-1)
        return spaces.Box(low, high, dtype=np.float32)


def flatten_observation(obs: Mapping[str, np.ndarray]) -> np.ndarray:
    """One agent's ``Dict`` observation in :class:`FlattenObservation`'s layout (no env needed)."""
    return ObsLayout.from_shapes({k: np.shape(v) for k, v in obs.items()}).flatten(obs)


class FlattenObservation(BaseParallelWrapper):
    """Each agent's ``Dict`` observation as one float32 ``Box`` vector (module docstring layout).

    ``observation_space(agent)`` is that ``Box`` (the sub-spaces' bounds
    concatenated; the mask block is 0/1). With ``info_mask=True`` (default) the
    int8 ``action_mask`` is also put in ``infos[agent]["action_mask"]``, the
    PettingZoo convention for non-``Dict`` observations (``parallel_api_test``
    samples from it). Actions, rewards and everything else pass through.
    """

    def __init__(self, env, info_mask: bool = True) -> None:
        super().__init__(env)
        agent = env.possible_agents[0]
        dict_space = env.observation_space(agent)
        self.layout = ObsLayout.from_space(dict_space)
        """The flat layout (block slices and shapes)."""
        self.info_mask = info_mask and MASK_KEY in self.layout.blocks
        box = self.layout.box(dict_space)
        for a in env.possible_agents:
            if env.observation_space(a) != dict_space:
                raise ValueError("FlattenObservation needs one observation space for all agents")
        self._spaces = {a: box for a in env.possible_agents}

    def observation_space(self, agent: str) -> spaces.Box:
        """The flat float32 ``Box`` (the same object on every call)."""
        return self._spaces[agent]

    def reset(self, seed: int | None = None, options: dict | None = None):
        """``reset`` of the wrapped env, observations flattened."""
        obs, infos = self.env.reset(seed=seed, options=options)
        return self._flat(obs, infos), infos

    def step(self, actions: dict[str, Any]):
        """``step`` of the wrapped env, observations flattened."""
        obs, rewards, terms, truncs, infos = self.env.step(actions)
        return self._flat(obs, infos), rewards, terms, truncs, infos

    def _flat(self, obs: dict, infos: dict) -> dict[str, np.ndarray]:
        if self.info_mask:
            for a, o in obs.items():
                infos.setdefault(a, {})[MASK_KEY] = o[MASK_KEY]
        return {a: self.layout.flatten(o) for a, o in obs.items()}


def fallback_action(mask: np.ndarray, action: Any) -> tuple[int, bool]:
    """A valid macro for ``action`` under ``mask``; returns ``(action, replaced)``.

    A valid action passes through unchanged. One the mask forbids becomes
    ``CONTINUE`` if that is valid (the robot is mid-macro, the only valid
    action then); otherwise ``EXPLORE`` if valid, else ``HOME`` (a deciding
    robot always has ``HOME``), else the first valid action. Deterministic.
    An action that is not an integer in ``[0, len(mask))`` is outside the
    action space, not merely masked: it raises ``ValueError`` (nothing is clipped).
    """
    mask = np.asarray(mask).reshape(-1)
    arr = np.asarray(action)
    if arr.size != 1 or not (np.issubdtype(arr.dtype, np.integer)
                             or (np.issubdtype(arr.dtype, np.floating)
                                 and float(arr.reshape(-1)[0]).is_integer())):
        raise ValueError(f"action {action!r} is not a macro id")
    a = int(arr.reshape(-1)[0])
    if not 0 <= a < mask.size:
        raise ValueError(f"action {a} outside Discrete({mask.size})")
    if mask[a]:
        return a, False
    for choice in (CONTINUE, EXPLORE, HOME):
        if choice < mask.size and mask[choice]:
            return choice, True
    valid = np.flatnonzero(mask)
    if valid.size == 0:
        raise ValueError("action mask has no valid action")
    return int(valid[0]), True


def observation_mask(obs: Any, n_actions: int) -> np.ndarray:
    """The action mask in an observation: ``obs["action_mask"]``, or a flat vector's tail."""
    if isinstance(obs, Mapping):
        return np.asarray(obs[MASK_KEY])
    return np.asarray(obs)[..., -n_actions:] > 0.5


class MaskFallback(BaseParallelWrapper):
    """Replace masked (invalid) macros by valid ones, for learners that do not enforce masks.

    The mask is the one in the observation the agent was last shown
    (``Dict`` key ``action_mask``, or the last ``n_macros`` entries of a flat
    vector from :class:`FlattenObservation`). Each action goes through
    :func:`fallback_action`, so no masked action reaches the env (which would
    raise ``ValueError``); a valid action passes unchanged. Infos gain
    ``invalid_action`` (1.0 if this step's action was replaced) and
    ``invalid_actions`` (replacements of this agent so far this episode).
    Reward is unchanged: a replaced action is not penalized.
    """

    def __init__(self, env) -> None:
        super().__init__(env)
        agent = env.possible_agents[0]
        space = env.action_space(agent)
        if not isinstance(space, spaces.Discrete):
            raise ValueError(f"MaskFallback needs Discrete macro actions, got {space}")
        self.n_actions = int(space.n)
        obs_space = env.observation_space(agent)
        if isinstance(obs_space, spaces.Dict):
            if MASK_KEY not in obs_space.spaces:
                raise ValueError("MaskFallback needs an 'action_mask' observation (macro mode)")
        elif not (isinstance(obs_space, spaces.Box) and obs_space.shape[-1] >= self.n_actions):
            raise ValueError(f"MaskFallback cannot read a mask from {obs_space}")
        self._masks: dict[str, np.ndarray] = {}
        self._counts: dict[str, int] = {}

    def reset(self, seed: int | None = None, options: dict | None = None):
        """``reset`` of the wrapped env; zeroes the counters."""
        obs, infos = self.env.reset(seed=seed, options=options)
        self._counts = dict.fromkeys(self.env.possible_agents, 0)
        self._remember(obs)
        for a in obs:
            infos.setdefault(a, {}).update(invalid_action=0.0, invalid_actions=0.0)
        return obs, infos

    def step(self, actions: dict[str, Any]):
        """``step`` of the wrapped env with every masked action replaced (and counted)."""
        fixed, replaced = {}, {}
        for a, action in actions.items():
            if a in self._masks:
                fixed[a], replaced[a] = fallback_action(self._masks[a], action)
                self._counts[a] += int(replaced[a])
            else:
                fixed[a] = action  # unknown agent: the env raises its own error
        obs, rewards, terms, truncs, infos = self.env.step(fixed)
        self._remember(obs)
        for a in infos:
            infos[a].update(invalid_action=float(replaced.get(a, False)),
                            invalid_actions=float(self._counts.get(a, 0)))
        return obs, rewards, terms, truncs, infos

    def _remember(self, obs: dict) -> None:
        self._masks = {a: observation_mask(o, self.n_actions) for a, o in obs.items()}


class EpisodeStatistics(BaseParallelWrapper):
    """Add ``infos[agent]["episode"]`` on an episode's last step (every agent ends together).

    ``episode`` is a dict: ``r`` (the team return), ``l`` (env steps), and the
    last step's numeric infos (``success``, ``mission_time``, ``coverage``,
    ``tasks_done``, ``invalid_actions``, ...) for that agent. SB3 reads ``r``
    and ``l`` into its ``rollout/ep_rew_mean`` log; SuperSuit's vector env
    keeps the key (it overwrites only keys the reset infos also have).
    """

    def reset(self, seed: int | None = None, options: dict | None = None):
        """``reset`` of the wrapped env; zeroes the running return."""
        obs, infos = self.env.reset(seed=seed, options=options)
        self._return = dict.fromkeys(self.env.possible_agents, 0.0)
        self._steps = 0
        return obs, infos

    def step(self, actions: dict[str, Any]):
        """``step`` of the wrapped env; the last step's infos carry ``episode``."""
        obs, rewards, terms, truncs, infos = self.env.step(actions)
        self._steps += 1
        for a, r in rewards.items():
            self._return[a] = self._return.get(a, 0.0) + float(r)
        for a in infos:
            if terms.get(a, False) or truncs.get(a, False):
                stats = {k: float(v) for k, v in infos[a].items()
                         if isinstance(v, (int, float, np.integer, np.floating))
                         and not isinstance(v, bool)}
                infos[a]["episode"] = {"r": self._return.get(a, 0.0), "l": self._steps, **stats}
        return obs, rewards, terms, truncs, infos


class ActionMaskDict(BaseParallelWrapper):
    """Each agent's observation as ``{"observations": Box, "action_mask": Box}`` (macro mode).

    ``observations`` is the :class:`FlattenObservation` vector (``action_mask``
    still its last block, so a network sees it too); ``action_mask`` is the
    same mask as float32 0/1, ``Box(0, 1, (n_macros,))``. This is the
    observation RLlib's example ``ActionMaskingTorchRLModule`` expects (it
    adds ``log(mask)`` to the logits, so only valid macros are sampled);
    ``examples/rllib_ppo.py`` wraps it in RLlib's ``ParallelPettingZooEnv``.
    Rewards, actions and infos pass through, ``infos[agent]["duration"]``
    (simulated seconds of the step) included.
    """

    def __init__(self, env) -> None:
        flat = env if isinstance(env, FlattenObservation) else FlattenObservation(env)
        super().__init__(flat)
        if MASK_KEY not in flat.layout.blocks:
            raise ValueError("ActionMaskDict needs an env with an action_mask "
                             "(GossipEnv(..., action_mode='macro'))")
        n = flat.layout.blocks[MASK_KEY][1][0]
        self._n = int(n)
        mask_box = spaces.Box(0.0, 1.0, (self._n,), np.float32)
        self._spaces = {a: spaces.Dict({"observations": flat.observation_space(a),
                                        "action_mask": mask_box})
                        for a in flat.possible_agents}

    def observation_space(self, agent: str) -> spaces.Dict:
        """``Dict(observations=<flat Box>, action_mask=Box(0, 1, (n_macros,)))``."""
        return self._spaces[agent]

    def reset(self, seed: int | None = None, options: dict | None = None):
        """``reset`` of the wrapped env, observations split as above."""
        obs, infos = self.env.reset(seed=seed, options=options)
        return self._split(obs), infos

    def step(self, actions: dict[str, Any]):
        """``step`` of the wrapped env, observations split as above."""
        obs, rewards, terms, truncs, infos = self.env.step(actions)
        return self._split(obs), rewards, terms, truncs, infos

    def _split(self, obs: dict) -> dict[str, dict[str, np.ndarray]]:
        return {a: {"observations": v, "action_mask": v[-self._n:].astype(np.float32)}
                for a, v in obs.items()}
