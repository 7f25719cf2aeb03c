"""
# Converge (`epizoo/converge-v0`)

Coordination without communication (Ch. 6, L1541–L1816): N robots in an open
30×30 m area can never talk; each has a sensor, drawn per episode, through
which it observes every teammate — a **range** sensor (distance with noise
N(0, 0.5) m² and bearing with N(0, 0.1) rad²; a depth sensor returns a point)
or a **bearing** sensor (bearing only, N(0, 0.1) rad²); range ≻ bearing
(L1788). The team succeeds when it occupies a valid goal configuration
𝒢 ⊆ G^N — one goal index per robot, each robot within `success_radius`
(1.5 m) of its goal — inferring from what it observes which one the others
are heading for and making its own intent legible.

```python
import epizoo, pettingzoo
env = pettingzoo.make("parallel", "epizoo/converge-v0", scenario="rendezvous", n_robots=4,
                      n_goals=5, action_mode="goal")
obs, infos = env.reset(seed=0)
```

| | |
|---|---|
| API | Parallel (AEC through `env()`) |
| Agents | `robot_0 … robot_{N-1}`; all act every iteration and end together |
| Actions | `primitive`: `Discrete(9)`; `goal`: `Discrete(|G|)`; `heading`: `Box(-1, 1, (2,))` |
| Observations | `Dict` (below), identical layout for every agent |
| State | `Box(0, 1, (S,))` true global state, centralized critics only |

## Observation (per agent; float32; relative coordinates divided by the arena's size)
- `self` (4,): x / width, y / height, own sensor (1 range, 0 bearing),
  iteration / max_iterations.
- `goals` (|G|, 2): dx, dy from me to each goal.
- `sensors` (N,): every robot's sensor type (1 range, 0 bearing); the seed
  assumes Ω is known to all (L1612).
- `measurements` (N, 4): my own noisy measurement of each teammate this
  iteration: range / arena diagonal (0 for a bearing sensor), cos and sin of
  the bearing, 1 if the range is measured. My own row is zero.
- `action_mask` (|G|,) int8, only in `goal` mode: all ones (every goal is
  always a valid macro; it lets mask-aware trainers such as `train/mappo.py`
  treat both envs alike).
- `posterior` (|𝒢|,), only with `observation_level="posterior"`: my own
  posterior over 𝒢 from the higher-order inference of
  `epizoo.epistemic.intent` (order 3), fed with my own observations only.

A robot's observation depends on a teammate's true state only through its
own sensor (`tests/envs/test_converge.py` proves it). The configurations 𝒢
are `env.configurations` (from the scenario, the same every episode).

## Actions
- `action_mode="primitive"`: `0` stay, `1…8` full speed toward east,
  north-east, north (+y), …, south-east.
- `action_mode="goal"` (a macro): head at full speed straight for goal `k`,
  stopping on it.
- `action_mode="heading"`: a velocity `(vx, vy)` as a fraction of the
  maximum speed; vectors longer than 1 are scaled to length 1.

Actions outside the space, unknown agents and missing actions raise `ValueError`.

## Reward (team, the same for every agent)
`-time_penalty + progress_weight·(D_before − D_after)/diagonal + success_bonus`
(on success), with `D` the mean robot-to-goal distance of the closest valid
configuration.

## Termination and truncation
`terminated` when a valid configuration is occupied; `truncated` after
`max_iterations` (100) iterations or `max_cycles` steps.

## Info (per agent, numeric, fixed keys)
`success` (1.0 on termination), `iteration`, `mission_time` (s),
`config_distance` (`D`, m), `occupied` (index in 𝒢 of the occupied
configuration, −1 if none), `distance` (m this robot travelled), `decision`
(always 1.0), `duration` (s this step covered).

## Arguments
`scenario` (`"rendezvous"`, `"distinct"`, `"split"`, a `ConvergeScenario` or a
dict; default `"rendezvous"`), any scenario field by keyword (see
`epizoo.envs.converge_config`: `n_robots`, `n_goals`, `mission`,
`configurations`, `sensors`, `range_fraction`, noise variances,
`max_iterations`, …), `action_mode`, `max_cycles`, `render_mode` (`None`,
`"rgb_array"`, `"human"`), `observation_level` (`"measurements"`, `"posterior"`).

## Version history
- v0: first release.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium import spaces
from gymnasium.utils import EzPickle
from pettingzoo import ParallelEnv
from pettingzoo.utils.conversions import parallel_to_aec, parallel_to_aec_wrapper

from epizoo.envs.converge_config import SENSORS, ConvergeScenario, make_converge_scenario

ACTION_MODES = ("primitive", "goal", "heading")
OBSERVATION_LEVELS = ("measurements", "posterior")
RENDER_MODES = ("human", "rgb_array")
_ANGLES = np.deg2rad(np.arange(8) * 45.0)
DIRECTIONS = np.vstack([[0.0, 0.0], np.column_stack([np.cos(_ANGLES), np.sin(_ANGLES)])])
RANGE = SENSORS.index("range")


class ConvergeEnv(ParallelEnv, EzPickle):
    """PettingZoo ParallelEnv; see the module docstring for the full reference."""

    metadata = {"name": "converge_v0", "render_modes": list(RENDER_MODES),
                "is_parallelizable": True, "render_fps": 5}

    def __init__(self, scenario: str | ConvergeScenario | dict | None = None, *,
                 action_mode: str = "goal", max_cycles: int | None = None,
                 render_mode: str | None = None, observation_level: str = "measurements",
                 **overrides: Any) -> None:
        EzPickle.__init__(self, scenario, action_mode=action_mode, max_cycles=max_cycles,
                          render_mode=render_mode, observation_level=observation_level,
                          **overrides)
        _check_args(action_mode, render_mode, max_cycles, observation_level)
        self.spec: ConvergeScenario = make_converge_scenario(scenario, **overrides)
        self.action_mode, self.max_cycles = action_mode, max_cycles
        self.render_mode, self.observation_level = render_mode, observation_level
        n = self.spec.team.n_robots
        self.possible_agents = [f"robot_{i}" for i in range(n)]
        self.agents: list[str] = []
        self._index = {a: i for i, a in enumerate(self.possible_agents)}
        self.configurations = np.asarray(self.spec.configurations(), dtype=np.int64)
        self._size = np.array([self.spec.arena.width, self.spec.arena.height])
        self._diag = float(np.hypot(*self._size))
        self._window = None
        self._episode_rng: np.random.Generator | None = None
        self._new_episode(0)
        sample = self._observe_all()[0]
        obs_space = spaces.Dict({k: _box(k, v) for k, v in sample.items()})
        self.observation_spaces = {a: obs_space for a in self.possible_agents}
        if action_mode == "primitive":
            act_space: spaces.Space = spaces.Discrete(len(DIRECTIONS))
        elif action_mode == "goal":
            act_space = spaces.Discrete(self.spec.goals.n_goals)
        else:
            act_space = spaces.Box(-1.0, 1.0, (2,), np.float32)
        self.action_spaces = {a: act_space for a in self.possible_agents}
        self.state_space = spaces.Box(0.0, 1.0, self.state().shape, np.float32)

    # -- PettingZoo API ---------------------------------------------------------------------
    def observation_space(self, agent: str) -> spaces.Space:
        return self.observation_spaces[agent]

    def action_space(self, agent: str) -> spaces.Space:
        return self.action_spaces[agent]

    def reset(self, seed: int | None = None, options: dict | None = None):
        if seed is not None:
            self._episode_rng = np.random.default_rng(seed)
        else:  # an unseeded reset continues the last seeded stream (Gymnasium's rule)
            if self._episode_rng is None:
                self._episode_rng = np.random.default_rng()
            seed = int(self._episode_rng.integers(2**63))
        self._new_episode(seed)
        self.agents = list(self.possible_agents)
        return self._observations(), self._infos(False, 0.0)

    def step(self, actions: dict[str, Any]):
        if not self.agents:
            raise RuntimeError("step() called on a finished episode; call reset() first")
        velocity = self._velocities(self._validated(actions))
        before = self._config_distance()[0]
        move = velocity * self.spec.arena.dt
        noise = self.spec.team.motion_noise_std
        if noise > 0:
            move = move + self._motion_rng.normal(0.0, noise, move.shape)
        new = np.clip(self.positions + move, 0.0, self._size)
        self.distance += np.linalg.norm(new - self.positions, axis=1)
        self.positions = new
        self.iteration += 1
        after, occupied = self._config_distance()
        success = occupied >= 0
        self._occupied = occupied
        r = self.spec.rewards
        reward = -r.time_penalty + r.progress_weight * (before - after) / self._diag
        if success:
            reward += r.success_bonus
        out_of_time = self.iteration >= self.spec.arena.max_iterations or (
            self.max_cycles is not None and self.iteration >= self.max_cycles)
        truncate = not success and out_of_time
        self._measure()
        obs = self._observations()
        agents = self.agents
        infos = self._infos(success, self.spec.arena.dt)
        rewards = {a: float(reward) for a in agents}
        terms = {a: bool(success) for a in agents}
        truncs = {a: bool(truncate) for a in agents}
        if success or truncate:
            self.agents = []
        if self.render_mode == "human":
            self.render()
        return obs, rewards, terms, truncs, infos

    def state(self) -> np.ndarray:
        """True global state (positions, goals, sensors, time): centralized critics only."""
        return np.concatenate([(self.positions / self._size).ravel(),
                               (self.goal_pos / self._size).ravel(),
                               (self.sensors == RANGE).astype(float),
                               [self.iteration / self.spec.arena.max_iterations]]
                              ).astype(np.float32)

    def render(self):
        if self.render_mode is None:
            import gymnasium

            gymnasium.logger.warn("render() called without a render_mode; returning None")
            return None
        frame = self._frame()
        if self.render_mode == "rgb_array":
            return frame
        from epizoo.render import HumanWindow

        if self._window is None:
            self._window = HumanWindow(title=self.metadata["name"])
        self._window.show(frame)
        return None

    def close(self) -> None:
        if self._window is not None:
            self._window.close()
            self._window = None

    # -- simulation ---------------------------------------------------------------------------
    def _new_episode(self, seed: int | None) -> None:
        s, n, k = self.spec, self.spec.team.n_robots, self.spec.goals.n_goals
        world_ss, noise_ss, motion_ss, belief_ss = np.random.SeedSequence(seed).spawn(4)
        rng = np.random.default_rng(world_ss)
        self.goal_pos = (np.asarray(s.goals.goal_positions, dtype=float)
                         if s.goals.goal_positions is not None else self._random_goals(rng, k))
        self.positions = (np.asarray(s.goals.start_positions, dtype=float)
                          if s.goals.start_positions is not None
                          else rng.uniform(0.0, 1.0, (n, 2)) * self._size)
        if s.team.sensors is not None:
            self.sensors = np.array([SENSORS.index(x) for x in s.team.sensors])
        else:
            self.sensors = np.where(rng.uniform(size=n) < s.team.range_fraction, RANGE, 1 - RANGE)
        # One independent noise stream per observer, so robot i's noise never depends on
        # how many draws another robot's sensor made.
        self._noise_rngs = [np.random.default_rng(x) for x in noise_ss.spawn(n)]
        self._motion_rng = np.random.default_rng(motion_ss)
        self._belief_seeds = [int(x.generate_state(1)[0]) for x in belief_ss.spawn(n)]
        self.iteration = 0
        self.distance = np.zeros(n)
        self._occupied = -1
        self._filters = None
        self._measure()

    def _random_goals(self, rng: np.random.Generator, k: int) -> np.ndarray:
        sep, margin = self.spec.arena.min_goal_separation, self.spec.arena.success_radius
        lo, hi = np.full(2, margin), self._size - margin
        for _ in range(1000):  # rejection sampling; the separation is validated to be sane
            g = rng.uniform(lo, hi, (k, 2))
            d = np.linalg.norm(g[:, None] - g[None], axis=-1) + np.eye(k) * 1e9
            if d.min() >= sep:
                return g
        raise ValueError(f"cannot place n_goals={k} goals {sep} m apart in the arena; "
                         "allowed: a smaller min_goal_separation or fewer goals")

    def _measure(self) -> None:
        """Every robot's own sensor reading of every teammate (the only channel, L1612)."""
        n = self.spec.team.n_robots
        self._meas = np.zeros((n, n, 4))
        for i in range(n):
            for j in range(n):
                if i != j:
                    self._meas[i, j] = self.sense(i, j)

    def sense(self, i: int, j: int) -> np.ndarray:
        """Robot ``i``'s measurement row of teammate ``j`` (see the module docstring)."""
        t, rng = self.spec.team, self._noise_rngs[i]
        d = self.positions[j] - self.positions[i]
        bearing = np.arctan2(d[1], d[0]) + rng.normal(0.0, np.sqrt(t.bearing_noise_var))
        if self.sensors[i] == RANGE:
            dist = np.clip(np.hypot(*d) + rng.normal(0.0, np.sqrt(t.range_noise_var)),
                           0.0, self._diag)
            return np.array([dist / self._diag, np.cos(bearing), np.sin(bearing), 1.0])
        return np.array([0.0, np.cos(bearing), np.sin(bearing), 0.0])

    def _velocities(self, commands: list[Any]) -> np.ndarray:
        vmax = self.spec.team.max_speed
        if self.action_mode == "primitive":
            return DIRECTIONS[np.asarray(commands)] * vmax
        if self.action_mode == "goal":
            d = self.goal_pos[np.asarray(commands)] - self.positions
            dist = np.linalg.norm(d, axis=1, keepdims=True)
            step = np.minimum(dist, vmax * self.spec.arena.dt)
            return np.where(dist > 1e-12, d / np.maximum(dist, 1e-12) * step, 0.0) \
                / self.spec.arena.dt
        u = np.asarray(commands, dtype=float)
        norm = np.linalg.norm(u, axis=1, keepdims=True)
        return np.where(norm > 1.0, u / np.maximum(norm, 1e-12), u) * vmax

    def _config_distance(self) -> tuple[float, int]:
        """Mean robot-to-goal distance of the closest configuration, and the occupied one."""
        d = np.linalg.norm(self.goal_pos[self.configurations]
                           - self.positions[None], axis=-1)  # (C, N)
        inside = np.flatnonzero((d <= self.spec.arena.success_radius).all(axis=1))
        return float(d.mean(axis=1).min()), int(inside[0]) if len(inside) else -1

    # -- observations ---------------------------------------------------------------------------
    def _observe_all(self) -> list[dict[str, np.ndarray]]:
        n, s = self.spec.team.n_robots, self.spec
        sensors = (self.sensors == RANGE).astype(np.float32)
        out = []
        for i in range(n):
            o = {
                "self": np.array([self.positions[i, 0] / self._size[0],
                                  self.positions[i, 1] / self._size[1], sensors[i],
                                  self.iteration / s.arena.max_iterations], dtype=np.float32),
                "goals": ((self.goal_pos - self.positions[i]) / self._size).astype(np.float32),
                "sensors": sensors.copy(),
                "measurements": self._meas[i].astype(np.float32),
            }
            out.append(o)
        if self.action_mode == "goal":
            for o in out:
                o["action_mask"] = np.ones(s.goals.n_goals, dtype=np.int8)
        if self.observation_level == "posterior":
            self._update_filters(out)
            for i in range(n):
                out[i]["posterior"] = self._filters[i].model.q.astype(np.float32)
        return out

    def _update_filters(self, obs: list[dict[str, np.ndarray]]) -> None:
        from epizoo.epistemic.belief_filter import ConvergeBelief

        if self._filters is None or self._filters_iteration > self.iteration:
            self._filters = [ConvergeBelief(i, self.spec, order=3, seed=self._belief_seeds[i])
                             for i in range(self.spec.team.n_robots)]
            self._filters_iteration = -1
        if self._filters_iteration == self.iteration:
            return  # already folded in (the space-building sample)
        for i, f in enumerate(self._filters):
            f.observe(obs[i])  # robot i's filter sees robot i's observation only
        self._filters_iteration = self.iteration

    def _observations(self) -> dict[str, dict[str, np.ndarray]]:
        obs = self._observe_all()
        return {a: obs[self._index[a]] for a in self.agents}

    def _infos(self, success: bool, duration: float) -> dict[str, dict[str, float]]:
        dist, occupied = self._config_distance()
        team = {"success": float(success), "iteration": float(self.iteration),
                "mission_time": float(self.iteration * self.spec.arena.dt),
                "config_distance": dist, "occupied": float(occupied), "decision": 1.0,
                "duration": float(duration)}
        return {a: {**team, "distance": float(self.distance[self._index[a]])}
                for a in self.agents}

    def _validated(self, actions: dict[str, Any]) -> list[Any]:
        if not isinstance(actions, dict):
            raise ValueError(f"actions must be a dict keyed by agent name, got {type(actions)}")
        unknown = sorted(str(k) for k in actions if k not in self._index)
        if unknown:
            raise ValueError(f"unknown agent(s) {unknown}; allowed: {self.possible_agents}")
        missing = [a for a in self.agents if a not in actions]
        if missing:
            raise ValueError(f"no action for active agent(s) {missing}")
        space = self.action_spaces[self.possible_agents[0]]
        return [_validate(space, a, actions[a]) for a in self.possible_agents]

    def _frame(self) -> np.ndarray:
        from skimage import draw

        from epizoo.render import robot_colour

        scale = 500.0 / float(self._size.max())
        h, w = (np.ceil(self._size[::-1] * scale)).astype(int)
        img = np.full((h, w, 3), 255, dtype=np.uint8)
        for g in self.goal_pos:  # goals: grey discs of the success radius
            rr, cc = draw.disk((g[1] * scale, g[0] * scale),
                               self.spec.arena.success_radius * scale, shape=(h, w))
            img[rr, cc] = (200, 200, 200)
        for i, p in enumerate(self.positions):  # range robots: discs; bearing robots: squares
            c, r0 = robot_colour(i), 0.6 * scale
            if self.sensors[i] == RANGE:
                rr, cc = draw.disk((p[1] * scale, p[0] * scale), r0, shape=(h, w))
            else:
                rr, cc = draw.rectangle((p[1] * scale - r0, p[0] * scale - r0),
                                        (p[1] * scale + r0, p[0] * scale + r0), shape=(h, w))
                rr, cc = rr.astype(int), cc.astype(int)
            img[rr, cc] = c
        return img


def _box(key: str, sample: np.ndarray) -> spaces.Box:
    if key == "action_mask":
        return spaces.Box(0, 1, sample.shape, np.int8)
    lo, hi = {"goals": (-1.0, 1.0), "measurements": (-1.0, 1.0)}.get(key, (0.0, 1.0))
    return spaces.Box(lo, hi, sample.shape, np.float32)


def _validate(space: spaces.Space, agent: str, action: Any) -> Any:
    if isinstance(space, spaces.Discrete):
        a = np.asarray(action)
        if not (a.shape == () and np.issubdtype(a.dtype, np.integer) and 0 <= a < space.n):
            raise ValueError(f"action {action!r} for {agent} is not in Discrete({space.n}); "
                             f"allowed: an integer 0..{space.n - 1}")
        return int(a)
    try:
        a = np.asarray(action, dtype=float)
    except (TypeError, ValueError):
        a = None
    if a is None or a.shape != (2,) or not np.isfinite(a).all() or np.abs(a).max() > 1.0:
        raise ValueError(f"action {action!r} for {agent} is not a heading; allowed: "
                         "(vx, vy) with -1 <= vx, vy <= 1 (fractions of the maximum speed)")
    return a


def _check_args(action_mode: str, render_mode: str | None, max_cycles: int | None,
                observation_level: str) -> None:
    if action_mode not in ACTION_MODES:
        raise ValueError(f"action_mode={action_mode!r}; allowed: {ACTION_MODES}")
    if render_mode is not None and render_mode not in RENDER_MODES:
        raise ValueError(f"render_mode={render_mode!r}; allowed: {(None, *RENDER_MODES)}")
    if max_cycles is not None and (not isinstance(max_cycles, int) or max_cycles < 1):
        raise ValueError(f"max_cycles={max_cycles!r}; allowed: None or an int >= 1")
    if observation_level not in OBSERVATION_LEVELS:
        raise ValueError(f"observation_level={observation_level!r}; "
                         f"allowed: {OBSERVATION_LEVELS}")


def parallel_env(scenario: str | ConvergeScenario | dict | None = None,
                 **kwargs: Any) -> ConvergeEnv:
    """The Parallel API env (see the module docstring)."""
    return ConvergeEnv(scenario, **kwargs)


def raw_env(scenario: str | ConvergeScenario | dict | None = None, **kwargs: Any):
    """The AEC form, without PettingZoo's order-enforcing wrapper."""
    return parallel_to_aec_wrapper(ConvergeEnv(scenario, **kwargs))


def env(scenario: str | ConvergeScenario | dict | None = None, **kwargs: Any):
    """The AEC API env (``parallel_to_aec`` of :func:`parallel_env`, order enforced)."""
    return parallel_to_aec(ConvergeEnv(scenario, **kwargs))
