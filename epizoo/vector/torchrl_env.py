"""A native torchrl ``EnvBase`` over E gossip envs (``batch_size=[E]``), no PettingZoo round trip.

    from epizoo.vector.torchrl_env import GossipTorchEnv
    env = GossipTorchEnv("laptop", num_envs=8, action_mode="macro", seed=0)
    td = env.rollout(100, policy)          # td["robot", "observation", "map"]: [8, 100, 3, 20, 20]

**Layout.** Exactly the layout torchrl's ``PettingZooWrapper(GossipEnv(...),
use_mask=True, return_state=True, categorical_actions=True)`` gives, with the
env axis in front (tested key by key against that wrapper): one agent group
``"robot"`` of N robots holding ``observation`` (every ``Dict`` entry but the
mask), ``action_mask`` (bool, macro mode), ``mask`` (false on an episode's last
frame, as the wrapper marks agents the env removed), ``info`` (every numeric
info, float32), ``action``, ``reward`` ``[E, N, 1]`` and the done flags; at the
root ``state`` (true global state, for centralized critics only) and
``done``/``terminated``/``truncated`` ``[E, 1]``. So a policy, trainer or
checkpoint made for the wrapper works unchanged, and one policy call serves
all E×N robots.

**Resets.** ``"_reset"`` (root ``[E, 1]`` or ``("robot", "_reset")``) resets only
the envs it marks, as torchrl's collectors ask after an env is done; the
others keep running. ``set_seed(s)`` resets every env, env ``e`` with seed
``s + e`` (:class:`~epizoo.vector.gossip.GossipVectorEnv`).

**Macro mode.** By default each env's ``step`` runs until one of *its* robots must
decide, so every frame of every env has a decision, and a robot mid-macro is
flagged by ``info["decision"] == 0`` (its mask allows only ``CONTINUE``), which
``train/mappo.py`` leaves out of the loss. The envs of one frame then wait for the
slowest. ``lockstep=True`` (passed to ``GossipVectorEnv``) makes a frame one ``dt``
of every env instead: an env whose step goes on emits a CONTINUE frame (every
robot's ``decision`` 0, reward 0, ``duration`` 0, masks allowing only
``CONTINUE``), and its decision frames are exactly the default env's.

The E envs' worlds are stepped together each ``dt`` and their observations built
at once (``GossipVectorEnv``: one process); run several collector workers for
parallelism across cores.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch
from tensordict import TensorDict, TensorDictBase
from torchrl.data import Bounded, Categorical, Composite, Unbounded
from torchrl.envs import EnvBase

from epizoo.vector.gossip import MASK_KEY, GossipVectorEnv

GROUP = "robot"
_DONE_KEYS = ("done", "terminated", "truncated")


class GossipTorchEnv(EnvBase):
    """``num_envs`` gossip envs as one torchrl env (module docstring).

    ``scenario`` and ``**env_kwargs`` are :class:`~epizoo.envs.gossip.GossipEnv`'s
    (``action_mode`` defaults to ``"macro"`` here, the mode training uses);
    ``seed`` (optional) seeds and resets every env at once; ``device`` is where
    the tensors are put (the simulation runs on the CPU).
    """

    batch_locked = True

    def __init__(self, scenario: Any = None, num_envs: int = 1, *, seed: int | None = None,
                 device: Any = "cpu", **env_kwargs: Any) -> None:
        env_kwargs.setdefault("action_mode", "macro")
        self.vec = GossipVectorEnv(scenario, num_envs, **env_kwargs)
        """The numpy vector env underneath (its ``envs`` are the E ``GossipEnv`` s)."""
        super().__init__(batch_size=torch.Size([self.vec.num_envs]), device=device)
        self.group_map = {GROUP: list(self.vec.possible_agents)}
        self._obs_keys = [k for k in self.vec.single_observation_space.spaces if k != MASK_KEY]
        self._make_specs()
        if seed is not None:
            self.set_seed(seed)

    @property
    def scenario_spec(self):
        """The resolved ``Scenario`` every env plays."""
        return self.vec.spec

    # -- specs --------------------------------------------------------------------
    def _make_specs(self) -> None:
        E, N = self.vec.num_envs, self.vec.n_agents
        group = (E, N)
        space = self.vec.single_observation_space
        obs = {}
        for k in self._obs_keys:
            box = space[k]
            low = torch.as_tensor(np.broadcast_to(box.low, box.shape).copy(), dtype=torch.float32)
            high = torch.as_tensor(np.broadcast_to(box.high, box.shape).copy(),
                                   dtype=torch.float32)
            shape = (*group, *box.shape)
            obs[k] = Bounded(low.expand(shape).clone(), high.expand(shape).clone(), shape=shape,
                             dtype=torch.float32, device=self.device)
        info_keys = list(self.vec.envs[0]._info_arrays(False, 0.0))
        robot = {
            "observation": Composite(obs, shape=group, device=self.device),
            "mask": Categorical(2, shape=group, dtype=torch.bool, device=self.device),
            "info": Composite({k: Unbounded(shape=group, dtype=torch.float32, device=self.device)
                               for k in info_keys}, shape=group, device=self.device),
        }
        self._has_mask = MASK_KEY in space.spaces
        if self._has_mask:
            n = space[MASK_KEY].shape[0]
            robot[MASK_KEY] = Categorical(2, shape=(*group, n), dtype=torch.bool,
                                          device=self.device)
        s = self.vec.state_space
        state = Bounded(float(s.low.min()), float(s.high.max()), shape=(E, *s.shape),
                        dtype=torch.float32, device=self.device)
        self.full_observation_spec = Composite(
            {GROUP: Composite(robot, shape=group, device=self.device), "state": state},
            shape=(E,), device=self.device)
        act_space = self.vec.single_action_space
        if hasattr(act_space, "n"):
            action = Categorical(int(act_space.n), shape=group, dtype=torch.int64,
                                 device=self.device)
        else:
            shape = (*group, 2)
            action = Bounded(torch.as_tensor(act_space.low).expand(shape).clone(),
                             torch.as_tensor(act_space.high).expand(shape).clone(),
                             shape=shape, dtype=torch.float32, device=self.device)
        self.full_action_spec = Composite(
            {GROUP: Composite(action=action, shape=group, device=self.device)},
            shape=(E,), device=self.device)
        self.full_reward_spec = Composite(
            {GROUP: Composite(reward=Unbounded(shape=(*group, 1), device=self.device),
                              shape=group, device=self.device)},
            shape=(E,), device=self.device)
        flags = {k: Categorical(2, shape=(E, 1), dtype=torch.bool, device=self.device)
                 for k in _DONE_KEYS}
        group_flags = {k: Categorical(2, shape=(*group, 1), dtype=torch.bool,
                                      device=self.device) for k in _DONE_KEYS}
        self.full_done_spec = Composite(
            {**flags, GROUP: Composite(group_flags, shape=group, device=self.device)},
            shape=(E,), device=self.device)

    # -- EnvBase ------------------------------------------------------------------
    def _set_seed(self, seed: int | None) -> None:
        self.reset(seed=seed)

    def _reset(self, tensordict: TensorDictBase | None = None, seed: int | None = None,
               **kwargs: Any) -> TensorDictBase:
        mask = None
        if tensordict is not None:
            which = None
            if "_reset" in tensordict.keys():
                which = tensordict.get("_reset").reshape(self.vec.num_envs, -1).any(-1)
            if (GROUP, "_reset") in tensordict.keys(True):
                group = tensordict.get((GROUP, "_reset")).reshape(self.vec.num_envs, -1).any(-1)
                which = group if which is None else which | group
            if which is not None and not bool(which.all()):
                mask = which.cpu().numpy()
        obs, info = self.vec.reset(seed=seed, mask=mask)
        ended = np.zeros(self.vec.num_envs, dtype=bool)
        return self._output(obs, info, ended, ended, None)

    def _step(self, tensordict: TensorDictBase) -> TensorDictBase:
        action = tensordict.get((GROUP, "action")).detach().cpu().numpy()
        obs, reward, terminated, truncated, info = self.vec.step(action)
        return self._output(obs, info, terminated, truncated, reward)

    def _output(self, obs: dict[str, np.ndarray], info: dict[str, np.ndarray],
                terminated: np.ndarray, truncated: np.ndarray,
                reward: np.ndarray | None) -> TensorDictBase:
        E, N = self.vec.num_envs, self.vec.n_agents
        dev = self.device
        ended = torch.as_tensor(terminated | truncated, device=dev)
        alive = (~ended)[:, None].expand(E, N).clone()
        robot: dict[str, Any] = {
            "observation": {k: torch.from_numpy(obs[k]).to(dev) for k in self._obs_keys},
            "mask": alive,
            "info": {k: torch.from_numpy(v.astype(np.float32)).to(dev) for k, v in info.items()},
        }
        if self._has_mask:
            # An env's last frame: the wrapper's convention (every robot removed, so every
            # action "allowed") -- no robot acts on it anyway.
            amask = torch.from_numpy(obs[MASK_KEY].astype(bool)).to(dev)
            amask[ended] = True
            robot[MASK_KEY] = amask
            self.input_spec["full_action_spec", GROUP, "action"].update_mask(amask.clone())
        flags = {"terminated": torch.as_tensor(terminated, device=dev)[:, None],
                 "truncated": torch.as_tensor(truncated, device=dev)[:, None],
                 "done": ended[:, None]}
        robot.update({k: v[:, None].expand(E, N, 1).clone() for k, v in flags.items()})
        if reward is not None:
            team = torch.as_tensor(reward, dtype=torch.float32, device=dev)
            robot["reward"] = team[:, None, None].expand(E, N, 1).clone()
        state = torch.from_numpy(self.vec.state()).to(dev)
        return TensorDict({GROUP: TensorDict(robot, batch_size=(E, N), device=dev),
                           "state": state, **flags}, batch_size=(E,), device=dev)

    def close(self, *, raise_if_closed: bool = True) -> None:
        self.vec.close()
        super().close(raise_if_closed=raise_if_closed)
