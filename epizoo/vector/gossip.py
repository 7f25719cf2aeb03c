"""E gossip envs stepped together, every result an array with the env as the leading axis.

    from epizoo.vector import GossipVectorEnv
    venv = GossipVectorEnv("laptop", num_envs=8, action_mode="macro", autoreset=True)
    obs, info = venv.reset(seed=0)            # obs["map"]: (8, 3, 20, 20)
    actions = venv.sample_actions(rng)        # (8, 3) macro ids the masks allow
    obs, reward, terminated, truncated, info = venv.step(actions)

Each of the E environments is a :class:`~epizoo.envs.gossip.GossipEnv`, driven
through its array form (:meth:`~epizoo.envs.gossip.GossipEnv.step_arrays`), so
there is one implementation of the dynamics: env ``e`` of a vector env plays
exactly the episode a ``GossipEnv`` with the same arguments and seed plays
(tested). Their worlds are the rows of one
:class:`~epizoo.core.batch.WorldBatch`: each ``dt``, motion, sensing, the robots'
distances, sightings and links of all E worlds are computed together (in
macro mode an env whose robots must decide waits for the others, unless
``lockstep=True``: then every step is one ``dt`` of every env); the rest
of a step (controllers, the epistemic layer, observations) runs env by env.
On top the vector env gives the batched interface (struct of arrays, one
policy call for all E×N robots, partial and automatic resets) that
:class:`~epizoo.vector.torchrl_env.GossipTorchEnv` and trainers build on.

**Shapes.** ``obs[key]``: ``(E, N, *shape)`` (the per-agent ``Dict``
observation's entries, ``action_mask`` int8 in macro mode); ``reward``,
``terminated``, ``truncated``: ``(E,)`` (the team reward; every robot of an env
ends together); ``info[key]``: ``(E, N)`` float64 (the env's numeric infos);
:meth:`state`: ``(E, S)``. Every call returns new arrays, so storing them is safe.

**Seeds.** ``reset(seed=s)`` seeds env ``e`` with ``s + e`` (Gymnasium's vector
rule); ``reset(seed=[s_0, …])`` gives each env its own. A later reset without a
seed continues each env's own seeded stream, so a run is a function of its
first seed.

**Lockstep** (``lockstep=True``, macro mode only). A macro step runs until some
robot of *that* env must decide, so envs of one batch need different numbers of
``dt``: by default a step waits for the slowest, and the batch thins out towards
the end. With lockstep every :meth:`step` is one frame: one ``dt`` of every env.
An env whose step ends in the frame shows its usual results (the step's reward,
``duration`` and done flags; the robots that must decide); an env whose step goes
on shows a *CONTINUE frame*: its current observation with every mask allowing
only ``CONTINUE`` (which its robots must send), reward 0, ``duration`` 0,
``decision`` 0 for every robot, not ended. Leaving out the CONTINUE frames gives
each env exactly the episode it plays without lockstep (tested), so a semi-Markov
trainer (γ^duration, λ = 1 between decisions) computes the same advantages with or
without them (``train/mappo.py --lockstep`` regroups each batch into the default
frames before GAE).

**Resets.** ``reset(mask=m)`` resets only the envs where ``m`` is true; the
others keep running and their current observation is returned. With
``autoreset=True`` an env that ends in :meth:`step` is reset at once (the
"same-step" rule): the returned rows are its next episode's first
observation and infos, and ``info["final_obs"]`` / ``info["final_info"]`` hold
every env's last observation and infos before any reset (rows of envs that did
not end equal the returned ones). Without it, stepping an env that ended
raises ``RuntimeError`` until it is reset.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from gymnasium import spaces

from epizoo.core.batch import RowStacks, WorldBatch
from epizoo.envs.actions import DIRECTIONS
from epizoo.envs.frame import Frame
from epizoo.envs.gossip import INFO_KEYS, GossipEnv, StepRun, info_table
from epizoo.epistemic.state import EpistemicState

MASK_KEY = "action_mask"
# A lockstep frame's result for an env whose step goes on: no reward, not ended, 0 s.
_GOES_ON = (0.0, False, False, 0.0)


class GossipVectorEnv:
    """``num_envs`` :class:`GossipEnv` s with batched arrays in and out (module docstring).

    ``scenario`` and ``**env_kwargs`` are ``GossipEnv``'s (preset name or
    ``Scenario``, ``action_mode``, ``belief_order``, any scenario field ...);
    every env gets the same ones. ``lockstep``: one ``dt`` per step (macro mode;
    module docstring). ``render_mode`` is not supported here (render
    one env through ``venv.envs[e]``).
    """

    def __init__(self, scenario: Any = None, num_envs: int = 1, *, autoreset: bool = False,
                 lockstep: bool = False, **env_kwargs: Any) -> None:
        if isinstance(num_envs, bool) or not isinstance(num_envs, int | np.integer) \
                or num_envs < 1:
            raise ValueError(f"num_envs={num_envs!r}; allowed: an integer >= 1")
        if env_kwargs.get("render_mode") is not None:
            raise ValueError(f"render_mode={env_kwargs['render_mode']!r}; allowed: None "
                             "(render one env through venv.envs[e])")
        self.envs = [GossipEnv(scenario, **env_kwargs) for _ in range(int(num_envs))]
        """The E environments (read-only use: ``agent_view``, ``belief_errors``, ``world``)."""
        self._batch = WorldBatch([env.world for env in self.envs])
        self._rows = RowStacks()  # the envs' epistemic arrays, stacked across steps
        for e, env in enumerate(self.envs):
            env._batch_row = (self._batch, e)  # each new episode's world joins row e
        self.autoreset = bool(autoreset)
        first = self.envs[0]
        if lockstep and first.action_mode != "macro":
            raise ValueError(f"lockstep=True with action_mode={first.action_mode!r}; allowed: "
                             "lockstep in 'macro' mode only (a step of the others is one dt)")
        self.lockstep = bool(lockstep)
        self._runs: list[StepRun | None] = [None] * len(self.envs)  # lockstep: steps going on
        self.num_envs = len(self.envs)
        self.possible_agents = list(first.possible_agents)
        self.n_agents = len(self.possible_agents)
        self.action_mode = first.action_mode
        self.spec = first.spec
        """The resolved ``Scenario`` every env plays."""
        self.single_observation_space: spaces.Dict = first.observation_space(
            self.possible_agents[0])
        """One robot's ``Dict`` observation space."""
        self.single_action_space: spaces.Space = first.action_space(self.possible_agents[0])
        """One robot's action space."""
        self.state_space: spaces.Box = first.state_space
        self._ended = np.ones(self.num_envs, dtype=bool)  # True: needs a reset first
        # Each env's current observation and infos: its own (N, ...) rows after a reset,
        # else (None) its row of the last step's stacks, sliced only when asked for.
        self._own_rows: list[tuple[dict, dict] | None] = [None] * self.num_envs
        self._last_step: tuple[dict, dict] = ({}, {})

    # -- copying --------------------------------------------------------------------
    def __getstate__(self) -> dict[str, Any]:
        """``copy.deepcopy`` and ``pickle`` continue every env's episode: the envs are
        copied (each world into a batch of its own) and the copy stacks their worlds
        into a batch again (:meth:`__setstate__`)."""
        state = self.__dict__.copy()
        del state["_batch"], state["_rows"]  # views of the rows would come back as copies
        return state

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__dict__.update(state)
        self._batch = WorldBatch([env.world for env in self.envs])
        for e, env in enumerate(self.envs):
            env._batch_row = (self._batch, e)
        self._rows = RowStacks()

    # -- API ----------------------------------------------------------------------
    def reset(self, seed: int | Sequence[int] | None = None, mask: Any = None
              ) -> tuple[dict[str, np.ndarray], dict[str, np.ndarray]]:
        """Reset every env (or those where ``mask`` is true); returns ``(obs, info)``.

        ``seed``: an int (env ``e`` gets ``seed + e``), one int per env, or
        ``None`` (each env continues its own stream). ``mask``: ``(E,)`` bools.
        The first reset must reset every env.
        """
        which = self._reset_mask(mask)
        seeds = self._seeds(seed)
        rows = [None] * self.num_envs
        for e in np.flatnonzero(which):
            rows[e] = self.envs[e].reset_arrays(seed=seeds[e])
            self._runs[e] = None  # a step going on (lockstep) ends with its episode
            self._own_rows[e] = rows[e]
            self._ended[e] = False
        for e in np.flatnonzero(~which):
            rows[e] = self._current(e)
        return self._stack([r[0] for r in rows]), self._stack([r[1] for r in rows])

    def step(self, actions: Any) -> tuple[dict[str, np.ndarray], np.ndarray, np.ndarray,
                                          np.ndarray, dict[str, Any]]:
        """Step every env with ``actions[e]`` (``(E, N)`` ids or ``(E, N, 2)`` waypoints).

        Returns ``(obs, reward, terminated, truncated, info)`` (module docstring).
        """
        actions = np.asarray(actions)
        if actions.ndim == 0 or actions.shape[0] != self.num_envs:
            raise ValueError(f"actions have shape {actions.shape}; expected "
                             f"({self.num_envs}, {self.n_agents}, ...): one row per env")
        if self._ended.any():
            raise RuntimeError(f"env(s) {np.flatnonzero(self._ended).tolist()} ended or were "
                               "never reset; call reset() (or reset(mask=...)) first")
        reward = np.zeros(self.num_envs)
        terminated = np.zeros(self.num_envs, dtype=bool)
        truncated = np.zeros(self.num_envs, dtype=bool)
        commands = self._commands(actions)
        if self.lockstep:
            results = [_GOES_ON if r is None else r for r in self._frame(commands)]
        else:
            results = self._simulate(commands)
        obs = self._observe()
        for e, (env, result) in enumerate(zip(self.envs, results, strict=True)):
            if result is not _GOES_ON:
                _, reward[e], terminated[e], truncated[e], _ = env._end_arrays(result, True,
                                                                                False)
        info = self._infos(results)
        self._last_step, self._own_rows = (obs, info), [None] * self.num_envs
        ended = terminated | truncated
        self._ended |= ended
        if self.autoreset:
            final = {"final_obs": obs, "final_info": info}
            if ended.any():
                obs, info = self.reset(mask=ended)
            info = {**info, **final}
        return obs, reward, terminated, truncated, info

    def _commands(self, actions: np.ndarray) -> list[list[Any]]:
        """Every env's checked commands: the whole ``(E, N, ...)`` array tested at once
        (valid ids, or finite waypoints in the map) and split into the rows each env's
        own check returns; anything else goes through each env's check, which names
        the bad value."""
        if actions.shape[:2] == (self.num_envs, self.n_agents):
            space = self.single_action_space
            if self.action_mode == "waypoint":
                if actions.shape[2:] == (2,) and actions.dtype.kind == "f":
                    a = np.array(actions, dtype=float)  # a copy: later edits cannot reach it
                    if (np.isfinite(a).all() and (a >= space.low).all()
                            and (a <= space.high).all()):
                        return [list(rows) for rows in a]
            elif actions.ndim == 2 and actions.dtype.kind in "iu":
                ok = (actions >= 0).all() and (actions < space.n).all()
                if ok and self.action_mode == "macro":
                    masks = np.stack([env._mask for env in self.envs])
                    ok = bool(np.take_along_axis(masks, actions[..., None], -1).all())
                if ok:
                    return actions.tolist()
        return [env._begin_arrays(actions[e]) for e, env in enumerate(self.envs)]

    def _simulate(self, commands: list[list[Any]]) -> list[tuple[float, bool, bool, float]]:
        """Every env's step (``GossipEnv._run``) with all their worlds stepped together
        each ``dt``; in macro mode an env whose robots must decide waits for the others."""
        runs = [env._begin_run(c) for env, c in zip(self.envs, commands, strict=True)]
        results: list[Any] = [None] * self.num_envs
        running = list(range(self.num_envs))
        while running:
            ended = self._advance(runs, running)
            for e, result in zip(running, ended, strict=True):
                results[e] = result
            running = [e for e, result in zip(running, ended, strict=True) if result is None]
        return results

    def _frame(self, commands: list[list[Any]]) -> list[tuple[float, bool, bool, float] | None]:
        """Lockstep: one ``dt`` of every env, each continuing its step (or starting one
        with ``commands``); the results of the steps that ended (``None``: goes on)."""
        for e, env in enumerate(self.envs):
            if self._runs[e] is None:
                self._runs[e] = env._begin_run(commands[e])
        results = self._advance(self._runs, range(self.num_envs))
        for e, result in enumerate(results):
            if result is not None:
                self._runs[e] = None
        return results

    def _advance(self, runs: list, running: Sequence[int]
                 ) -> list[tuple[float, bool, bool, float] | None]:
        """One ``dt`` of the steps ``runs[e]`` of the envs ``running`` (ascending), their
        worlds stepped together: each step's result if it ended with this ``dt``."""
        some = None if len(running) == self.num_envs else np.array(running)
        envs = [self.envs[e] for e in running]
        b, at = self._batch, slice(None) if some is None else some
        # Known tasks only ever grow, and every dt gives all of them slots: where the count
        # is unchanged after the step, no task is new to anyone (task_slots has nothing to do).
        known_before = b.task_known[at].sum(axis=(-2, -1))
        if self.action_mode == "primitive":  # PrimitiveController's rule for all at once
            limit = b.max_speed[at] * b.factor[at]
            velocity = DIRECTIONS[np.array([runs[e].commands for e in running])] \
                * limit[..., None]
            for e, env, v in zip(running, envs, velocity, strict=True):
                env._dt_velocity(runs[e], v)
        else:
            velocity = np.stack([env._dt_velocity(runs[e]) for e, env in zip(running, envs,
                                                                             strict=True)])
        events = self._batch.step(velocity, some)
        refutations = EpistemicState.after_step_all([env._epi for env in envs],
                                                    [env.world for env in envs], self._rows)
        seen_done = (b.task_progress_seen[at] >= 1.0).sum(-1)
        no_new_task = (b.task_known[at].sum(axis=(-2, -1)) == known_before).tolist()
        out = []
        for e, env, ev, new, done, same in zip(running, envs, events, refutations, seen_done,
                                               no_new_task, strict=True):
            ev["new_refutations"], ev["seen_done"] = new, done
            if same:
                ev["no_new_task"] = True
            out.append(env._after_dt(runs[e], ev))
        return out

    def _observe(self) -> dict[str, np.ndarray]:
        """Every env's observation, built for all E at once from the batch's stacked
        arrays (:class:`~epizoo.envs.frame.Frame`); each env keeps its rows."""
        envs = self.envs
        if len(envs) == 1:  # the env's own (N, ...) blocks cost less than a stack of one
            return {k: v[None] for k, v in envs[0]._observe_blocks().items()}
        masks = [env._action_mask() for env in envs]
        stacked = None if masks[0] is None else np.stack(masks)
        obs = envs[0]._encoder.observe_frame(Frame.of_envs(self._batch, envs, self._rows),
                                             stacked)
        for env, mask in zip(envs, masks, strict=True):
            env._adopt_blocks(None, mask)  # its rows of obs are its observation
        return obs

    def _infos(self, results: list[tuple[float, bool, bool, float]]) -> dict[str, np.ndarray]:
        """Every env's infos (``GossipEnv._info_arrays``), ``(E, N)`` each, built at once
        from the batch's stacked counters."""
        envs, b = self.envs, self._batch
        first = envs[0]
        if len(envs) == 1:
            _, success, _, duration = results[0]
            return {k: v[None] for k, v in first._info_arrays(success, duration).items()}
        worlds = [env.world for env in envs]
        refuted = 0.0
        if first._epi.enabled:  # counters added to in place: kept as rows of one stack
            parts = [env._epi.particles for env in envs]
            refuted = self._rows.stack("n_refuted", [p.n_refuted for p in parts])
            self._rows.adopt("n_refuted", refuted, parts, "n_refuted")
        decision = (np.stack([env._controller.deciding for env in envs])
                    if self.action_mode == "macro" else 1.0)
        table = info_table([w.coverage() for w in worlds],
                           np.count_nonzero(b.task_done, axis=-1), b.task_done.shape[-1],
                           [w.time for w in worlds], [r[1] for r in results],
                           [r[3] for r in results], b.distance, b.contacts, refuted, decision)
        return dict(zip(INFO_KEYS, table, strict=True))

    def state(self) -> np.ndarray:
        """``(E, S)`` true global states: for centralized critics only."""
        for env in self.envs:
            env._require_reset("state()")
        return self.envs[0]._encoder.state_of_batch(self._batch)  # the worlds in env order

    def action_masks(self) -> np.ndarray:
        """``(E, N, n_macros)`` int8: the masks the robots were last shown (macro mode)."""
        if self.action_mode != "macro":
            raise ValueError(f"action masks exist in macro mode only; this vector env is "
                             f"in {self.action_mode!r} mode")
        return np.stack([env._mask for env in self.envs]).astype(np.int8)

    def sample_actions(self, rng: np.random.Generator) -> np.ndarray:
        """Uniformly random valid actions for every robot of every env (masks respected)."""
        if self.action_mode == "macro":
            masks = self.action_masks().astype(bool)
            u = rng.random(masks.shape)
            return np.where(masks, u, -1.0).argmax(axis=-1)
        if self.action_mode == "primitive":
            return rng.integers(self.single_action_space.n, size=(self.num_envs, self.n_agents))
        box = self.single_action_space
        return rng.uniform(box.low, box.high, size=(self.num_envs, self.n_agents, 2))

    def close(self) -> None:
        for env in self.envs:
            env.close()

    # -- helpers --------------------------------------------------------------------
    def _reset_mask(self, mask: Any) -> np.ndarray:
        if mask is None:
            return np.ones(self.num_envs, dtype=bool)
        which = np.asarray(mask)
        if which.shape != (self.num_envs,) or which.dtype != bool:
            raise ValueError(f"mask has shape {which.shape} and dtype {which.dtype}; expected "
                             f"({self.num_envs},) bool")
        never = np.flatnonzero(~which & ~np.array([env._started for env in self.envs]))
        if never.size:
            raise ValueError(f"env(s) {never.tolist()} were never reset; the first reset "
                             "must include them (mask true)")
        return which

    def _seeds(self, seed: int | Sequence[int] | None) -> list[int | None]:
        if seed is None:
            return [None] * self.num_envs
        if isinstance(seed, int | np.integer) and not isinstance(seed, bool):
            return [int(seed) + e for e in range(self.num_envs)]
        seeds = list(seed)
        if len(seeds) != self.num_envs or not all(
                isinstance(s, int | np.integer) and not isinstance(s, bool) for s in seeds):
            raise ValueError(f"seed={seed!r}; allowed: None, an int, or {self.num_envs} ints")
        return [int(s) for s in seeds]

    def _current(self, e: int) -> tuple[dict[str, np.ndarray], dict[str, np.ndarray]]:
        """Env ``e``'s last observation and infos (an env that keeps running)."""
        own = self._own_rows[e]
        if own is not None:
            return own
        obs, info = self._last_step
        return {k: v[e] for k, v in obs.items()}, {k: v[e] for k, v in info.items()}

    @staticmethod
    def _stack(rows: list[dict[str, np.ndarray]]) -> dict[str, np.ndarray]:
        return {k: np.stack([r[k] for r in rows]) for k in rows[0]}
