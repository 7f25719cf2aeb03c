"""
# Gossip (`epizoo/gossip-v0`)

A team of ground (UGV) and aerial (UAV) robots explores a cluttered map,
finds stationary tasks that need several robots at once, and returns home,
while communicating only within a disc range `r_c` (multi-hop). Each robot
keeps its *own* occupancy map and knowledge of teammates and tasks, merged
with whoever it is connected to.

```python
import epizoo, pettingzoo
env = pettingzoo.make("parallel", "epizoo/gossip-v0", scenario="hetero", n_robots=4)
obs, infos = env.reset(seed=0)
```

| | |
|---|---|
| API | Parallel (AEC through `env()`) |
| Agents | `robot_0 … robot_{N-1}`; all act every step and end together |
| Actions | `primitive`: `Discrete(9)`; `waypoint`: `Box(2)`; `macro`: `Discrete(4 + N + max_tasks)` (`4 + max_robots + max_tasks` when set) |
| Observations | `Dict` (below), identical layout for every agent |
| State | `Box(0, 1, (S,))` true global state, centralized critics only |

## Observation (per agent; float32; relative coordinates are divided by the map's size)
- `self` (8,): x, y (normalized), is_ugv, is_uav, own speed factor (1 =
  nominal; a robot knows its own fault), time / max_time, time since the last
  global sync it knows of / max_time, at_home.
- `map`: own known map, -1 unknown, 0 free, 1 occupied; `(H, W)` for
  `map_view="full"`, `(crop_cells, crop_cells)` egocentric (outside = 1) for `"crop"`.
- `team` (N, 5): per teammate, from the robot's knowledge base: dx, dy of
  the last known position, its age / max_time, the last known speed factor,
  linked (1 if in my comm component now). Own row: dx = dy = 0, age 0.
- `tasks` (max_tasks, 7 + N): per known task, in the robot's own discovery order:
  dx, dy, robots needed per kind / N (ugv, uav), last seen progress, known,
  done, then N bits "I believe robot j knows this task" (it did at our last
  contact). Unknown slots are zero. (Without beliefs, `belief_order=0`: 7 columns.)
- `links` (N,): 1 for teammates in my comm component (multi-hop), 0 otherwise and for me.
- `beliefs` (N, |B|, 4): belief particles `p_ij,b` per teammate j and speed
  hypothesis b (`faults.hypotheses`, most likely first): dx, dy, alive (not
  refuted by my own sensing), age of my information / max_time. Own row: me.
- `empathy` (N, 3): where I believe teammate j believes I am (the rollout of
  what j last learned of me, at my own fault hypothesis): dx, dy, age.
- `beliefs2` (N, N, 3), only with `belief_order=2`: where I believe j believes
  k is (second order, (4.1)): dx, dy, age.
- `intent` (N, 8), only with the scenario field `observe_intent=True`: per teammate j,
  what I know of what j is doing (from my knowledge base, merged at contacts like its
  plan): dx, dy of the end of j's known plan (0 if none), has_plan, and the family of
  the macro j ran, one-hot: explore, home, meet, gossip, task (all 0: none known;
  macro mode only). Own row: my own plan and macro.
- `action_mask` (n_macros,) int8, only in `macro` mode.
- `present` (M,), only with `max_robots=M` set: 1 for the robots of this team, 0 for
  the padding rows.

**Variable team size** (`max_robots=M`, a scenario field, `M >= n_robots`): every
per-teammate axis above (`team`, `links`, `beliefs`, `empathy`, `beliefs2`, `intent`, the
told-bits of `tasks`) has M rows, the rows past N zero; task requirements are divided
by M instead of N; `GOSSIP(j)` ids run over j < M (those of absent robots never
valid) and `TASK(k)` is `4 + M + k`; `state()` has M robot rows. The spaces are
then the same for every N <= M, so one policy trains and plays on all of them; with
the same actions (TASK ids shifted) the episode is the unpadded one, bit for bit.
A padding row is all zeros (in `team`: at my position, age 0, speed factor 0, not
linked), which a policy can only tell from a real one by `present`; in `state()` a
padding robot row is zero, its kind one-hot included. `present` is there whenever
`max_robots` is set, also when it equals N.

`observation_level="belief"` (default) fills `beliefs`/`empathy`/`beliefs2`
from the robot's own particles; `"oracle"` — an ablation, NOT decentralized —
with true positions; `"minimal"` with zeros. Spaces are identical.
`env.agent_view(agent)` returns a read-only `AgentView` (knowledge base,
particles, common belief, partition) for scripted policies.

## Actions
- `action_mode="primitive"`: `0` stay, `1…8` move at full speed toward
  east, north-east, north (+y), north-west, west, south-west, south, south-east.
- `action_mode="waypoint"`: target `(x, y)` in metres inside the map. The env
  follows a shortest path on the robot's *own* known map (unknown cells are
  traversable iff `prior="free"`; UAVs fly straight), replanning when its map
  reveals an obstacle on the path. A target on a known obstacle goes to the
  nearest cell the robot believes traversable.

- `action_mode="macro"`: `0 CONTINUE, 1 EXPLORE, 2 HOME, 3 MEET, GOSSIP(j)…,
  TASK(k)…` with `action_mask`; see `epizoo.envs.macros` for every macro's
  goal and end condition. `CONTINUE` is the only valid action while a macro
  runs. One `step()` advances `dt` at a time until some robot's macro ends
  (goal, event: new task, a task learned done, new contact, own fault, a
  refuted belief, an `EXPLORE` whose robot comes to believe the mission needs no more
  exploring; or `macro_max_time`); rewards are summed over the elapsed time.

In `primitive` mode robots announce no plan (teammates' particles stay at the
last known position); in `waypoint` and `macro` modes a robot announces the
path it follows, and particles advance along it.

Actions outside the space (or the mask), unknown agent names and missing
actions for active agents raise `ValueError`; nothing is clipped.

## Reward (team, the same for every agent) and termination
Both belong to the scenario's mission (`WorldSpec.mission`, `env.mission`,
see `epizoo.core.mission`). `"explore"` (Ch. 2–4): reward `-time_penalty·dt +
coverage_weight·Δcoverage + task_weight·Σ task_reward` (completed this step)
`+ mission_bonus` (on success); `terminated` when every task is done,
coverage ≥ `coverage_target` (if `coverage_required`) and every robot is
within `home_radius` of home. `"open_mtsp"` (Ch. 5): no coverage term, a
reward for finding a stopped robot; `terminated` when every task is done,
every robot that can move is at its own end depot and every stopped robot
has been found (a teammate came within `r_c`).
`truncated` at `max_time` simulated seconds or after `max_cycles` steps.

## Info (per agent, numeric, fixed keys)
`coverage` (team fraction of free cells sensed), `tasks_done`, `tasks_total`,
`mission_time` (s), `distance` (m this robot travelled), `contacts` (new
links this robot made), `refuted` (refutation events), `success` (1.0 on
termination), `decision` (1.0 if this robot must choose its next action),
`duration` (simulated seconds this `step()` covered).

## Arguments
`scenario` (preset name, `Scenario` or dict; default `"multi_task"`), any
scenario field by keyword (see `epizoo.config`), `action_mode`, `max_cycles`,
`render_mode` (`None`, `"rgb_array"`, `"human"`), `belief_order` (0 off, 1, 2),
`observation_level` (`"belief"`, `"oracle"`, `"minimal"`), `macro_max_time` (s),
`belief_model` (`"rollout"` or `"plan"`; default `None`: `"rollout"` in `macro`
mode, `"plan"` in `primitive` and `waypoint` modes), `rendezvous_time` (s, the
rollout's meeting threshold τ of (3.7); default 120), `empathy_tracking`
(`"meet"`, default, or `"always"`; see below).

`belief_model="rollout"`: a disconnected teammate's particles (and my empathy
and second-order particles) are read from the common-belief rollout of the
team convention from the last global sync (`epizoo.epistemic.rollout`: Voronoi
frontier assignment on the believed map, simulated sensing, meeting after τ,
task bundles running at the sync), one particle per speed hypothesis. A
teammate I learned of after that sync (we met, or someone who had met it
told me) is rolled out from that knowledge instead: the same convention, with
its particle restarted where it was then, moved along its announced plan, with
the macro it ran (and my empathy particle of a teammate likewise, from what it
learned of me) — except with `empathy_tracking="always"`, where every robot
follows its sync particle, so the sync's rollout is what it does. In
`macro` mode, while the team is not all connected, `EXPLORE` then follows the
convention the rollout simulates: with `empathy_tracking="always"` it heads
for its own particle's goals (the predictions come true up to noise and task
detours, at some cost in mission time); with `"meet"` it applies the same
frontier rule on its own, better-informed map while its particle explores,
and tracks the particle once it meets or goes home (so the team syncs where
everyone expects).
`"plan"`: particles follow the plan each robot last announced, then stay
(for agents that follow no convention). Refutations travel through merges:
robots in one comm component hold the same alive sets.

`copy.deepcopy(env)` and `pickle` carry the whole running state (world, RNG
streams, beliefs, running macros): the copy continues the episode bit for bit.

## Version history
- v0: first release.
- v0 (issue 10, no version bump: the API and spaces are unchanged): `belief_model`
  and `rendezvous_time` arguments; macro mode defaults to the rollout model, and its
  `EXPLORE` macro tracks the robot's rollout particle while disconnected; refutations
  are shared within a comm component; `env.belief_errors()` for evaluation.
- v0 (no version bump): a running macro also ends when its robot learns that a task
  is done (it sees it done, or is told), so a robot exploring when the last task
  finishes can decide again at once.
- v0 (no version bump): a running `EXPLORE` also ends when its robot comes to believe
  the mission needs no more exploring (every task of the mission known done, and the
  coverage target reached by its own map plus the rollout's sweeps of its teammates),
  so a planner can send it home then rather than at `macro_max_time`.
- v0 (issue 14, no version bump: without `max_robots` nothing changes): the
  `max_robots` scenario field pads observations, masks, macro ids and the state.
- v0 (no version bump): under the rollout model, teammates learned of after the last
  global sync are rolled out from that knowledge (contact rollouts), not from the
  sync, unless `empathy_tracking="always"`.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium import spaces
from gymnasium.utils import EzPickle
from pettingzoo import ParallelEnv
from pettingzoo.utils.conversions import parallel_to_aec, parallel_to_aec_wrapper

from epizoo.config import MAX_MACRO_STEPS, Scenario, make_scenario
from epizoo.core.fastnp import total
from epizoo.core.mission import make_mission
from epizoo.core.world import build_world
from epizoo.envs import actions as act
from epizoo.envs.belief_obs import OBSERVATION_LEVELS
from epizoo.envs.macros import EXPLORE, TRACKING, MacroController, macro_names
from epizoo.envs.observations import ObservationEncoder, task_slots
from epizoo.epistemic.state import BELIEF_MODELS, EpistemicState
from epizoo.epistemic.view import AgentView, believed_coverage_of

ACTION_MODES = ("primitive", "waypoint", "macro")
RENDER_MODES = ("human", "rgb_array")
_NOBODY = np.zeros(0, dtype=bool)  # no macro ended: outside macro mode (never read)
_NOBODY.flags.writeable = False


class StepRun:
    """A ``step()`` in progress: its checked commands, the reward so far, the simulated
    time it began at, and what the current ``dt``'s second half needs (``before``)."""

    __slots__ = ("commands", "reward", "t0", "before")

    def __init__(self, commands: list[Any], t0: float) -> None:
        self.commands, self.reward, self.t0, self.before = commands, 0.0, t0, ()


class GossipEnv(ParallelEnv, EzPickle):
    """PettingZoo ParallelEnv; see the module docstring for the full reference."""

    metadata = {
        "name": "gossip_v0",
        "render_modes": list(RENDER_MODES),
        "is_parallelizable": True,
        "render_fps": 10,
    }

    def __init__(self, scenario: str | Scenario | dict | None = None, *,
                 action_mode: str = "primitive", max_cycles: int | None = None,
                 render_mode: str | None = None, belief_order: int = 1,
                 observation_level: str = "belief", macro_max_time: float = 30.0,
                 belief_model: str | None = None, rendezvous_time: float = 120.0,
                 empathy_tracking: str = "meet", **overrides: Any) -> None:
        EzPickle.__init__(self, scenario, action_mode=action_mode, max_cycles=max_cycles,
                          render_mode=render_mode, belief_order=belief_order,
                          observation_level=observation_level, macro_max_time=macro_max_time,
                          belief_model=belief_model, rendezvous_time=rendezvous_time,
                          empathy_tracking=empathy_tracking, **overrides)
        _check_args(action_mode, render_mode, max_cycles, belief_order, observation_level,
                    macro_max_time)
        if belief_model is None:
            belief_model = "rollout" if action_mode == "macro" else "plan"
        if belief_model not in BELIEF_MODELS:
            raise ValueError(f"belief_model={belief_model!r}; allowed: {BELIEF_MODELS} "
                             "(or None: 'rollout' in macro mode, 'plan' otherwise)")
        if not (isinstance(rendezvous_time, int | float) and rendezvous_time > 0):
            raise ValueError(f"rendezvous_time={rendezvous_time!r}; allowed: seconds > 0")
        if empathy_tracking not in TRACKING:
            raise ValueError(f"empathy_tracking={empathy_tracking!r}; allowed: {TRACKING}")
        self.belief_model = belief_model
        self.rendezvous_time = float(rendezvous_time)
        self.empathy_tracking = empathy_tracking
        self.spec: Scenario = make_scenario(scenario, **overrides)
        if self.spec.world.observe_intent and belief_order == 0:
            raise ValueError("observe_intent=True reads the epistemic layer's knowledge rows; "
                             "allowed with belief_order 1 or 2, not 0")
        steps = macro_max_time / self.spec.world.dt
        if action_mode == "macro" and steps > MAX_MACRO_STEPS:
            raise ValueError(f"macro_max_time / dt = {macro_max_time!r} / {self.spec.world.dt!r}"
                             f" = {steps:.6g} steps in one step(); allowed: at most "
                             f"{MAX_MACRO_STEPS} (raise dt or lower macro_max_time)")
        self.action_mode = action_mode
        self.max_cycles = max_cycles
        self.render_mode = render_mode
        self.belief_order = belief_order
        self.observation_level = observation_level
        self.macro_max_time = float(macro_max_time)
        self.possible_agents = [f"robot_{i}" for i in range(self.spec.robots.n_robots)]
        self.agents: list[str] = []
        self._index = {a: i for i, a in enumerate(self.possible_agents)}
        self._window = None
        self._episode_rng: np.random.Generator | None = None
        self._started = False  # state() and agent_view() need reset() first, as step() does
        self._batch_row: tuple[Any, int] | None = None
        """``(WorldBatch, e)`` when a vector env steps this env's world in row e of its
        batch: each new episode's world is put there (:meth:`_new_episode`)."""
        self.mission = make_mission(self.spec)
        """The scenario's mission rules (termination, success, reward): ``epizoo.core.mission``."""
        # A sample world fixes every shape; spaces are built from its observation.
        self._new_episode(0)
        self._encoder = ObservationEncoder(self.world, observation_level)
        sample = self._encoder.split(self._observe_blocks())[0]
        obs_space = self._encoder.observation_space(sample)
        self.observation_spaces = {a: obs_space for a in self.possible_agents}
        if action_mode == "macro":
            act_space = spaces.Discrete(self._controller.n_macros)
        else:
            act_space = act.action_space(action_mode, self.world)
        self.action_spaces = {a: act_space for a in self.possible_agents}
        self.state_space = self._encoder.state_space(self._encoder.state(self.world))

    # -- copying --------------------------------------------------------------------
    def __getstate__(self) -> dict[str, Any]:
        """The whole running state, so ``copy.deepcopy`` and ``pickle`` continue the episode.

        EzPickle alone would rebuild a fresh, never-reset env from the
        constructor arguments; planners and search snapshot envs mid-episode.
        A ``"human"`` window is not copied (the copy opens its own on render).
        """
        state = self.__dict__.copy()
        state["_window"] = None
        state["_batch_row"] = None  # a copy steps its world alone (World.__getstate__)
        return state

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__dict__.update(state)

    # -- PettingZoo API -----------------------------------------------------------
    def observation_space(self, agent: str) -> spaces.Space:
        return self.observation_spaces[self._known_agent(agent)]

    def action_space(self, agent: str) -> spaces.Space:
        return self.action_spaces[self._known_agent(agent)]

    def _known_agent(self, agent: str) -> str:
        if agent not in self._index:
            raise ValueError(f"unknown agent {agent!r}; allowed: {self.possible_agents}")
        return agent

    def _require_reset(self, what: str) -> None:
        if not self._started:
            raise RuntimeError(f"{what} called before reset(); call reset() first")

    def reset(self, seed: int | None = None, options: dict | None = None):
        # Gymnasium's rule: reset(seed=s) replays exactly; a later reset() without a
        # seed continues that seeded stream (torchrl resets this way between episodes).
        if seed is not None:
            self._episode_rng = np.random.default_rng(seed)
        else:
            if self._episode_rng is None:
                self._episode_rng = np.random.default_rng()
            seed = int(self._episode_rng.integers(2**63))
        self._new_episode(seed)
        self._started = True
        self.agents = list(self.possible_agents)
        infos = self._infos(self.agents, success=False, duration=0.0)
        return self._observations(), infos

    def step(self, actions: dict[str, Any]):
        self._require_reset("step()")
        if not self.agents:
            raise RuntimeError("step() called on a finished episode; call reset() first")
        reward, success, truncate, duration = self._run(self._validated(actions))
        obs = self._observations()
        agents = self.agents
        rewards = {a: reward for a in agents}
        terminations = {a: success for a in agents}
        truncations = {a: truncate for a in agents}
        infos = self._infos(agents, success, duration)
        if success or truncate:
            self.agents = []
        if self.render_mode == "human":
            self.render()
        return obs, rewards, terminations, truncations, infos

    # -- array form (what epizoo.vector batches) ----------------------------------
    def reset_arrays(self, seed: int | None = None
                     ) -> tuple[dict[str, np.ndarray], dict[str, np.ndarray]]:
        """:meth:`reset` with the whole team's observation and info as arrays.

        Returns ``(blocks, info)``: ``blocks[key]`` is the ``(N, *shape)`` stack
        of every robot's ``obs[key]`` (row ``i`` is robot ``i``'s own
        observation, the very arrays :meth:`reset` would split per agent, built
        anew each step; ``action_mask`` is the mask the next actions are checked
        against, so copy it before editing); ``info[key]`` is ``(N,)`` float64,
        the numeric infos by robot.
        """
        self.reset(seed=seed)
        return self._blocks, self._info_arrays(False, 0.0)

    def step_arrays(self, actions: np.ndarray
                    ) -> tuple[dict[str, np.ndarray], float, bool, bool, dict[str, np.ndarray]]:
        """:meth:`step` with actions and results as arrays (one row per robot).

        ``actions``: ``(N,)`` integers (primitive, macro) or ``(N, 2)`` waypoints,
        row ``i`` for ``robot_i``, checked as strictly as :meth:`step` does.
        Returns ``(blocks, reward, terminated, truncated, info)`` as in
        :meth:`reset_arrays`; ``reward`` is the team reward (every robot's).
        The same episode as :meth:`step` with the same actions, bit for bit.
        """
        return self._end_arrays(self._run(self._begin_arrays(actions)))

    def _begin_arrays(self, actions: np.ndarray) -> list[Any]:
        """:meth:`step_arrays` up to the simulation: the checked commands."""
        self._require_reset("step_arrays()")
        if not self.agents:
            raise RuntimeError("step_arrays() called on a finished episode; call reset() first")
        return self._validated_rows(actions)

    def _end_arrays(self, result: tuple[float, bool, bool, float], observed: bool = False,
                    infos: bool = True
                    ) -> tuple[dict[str, np.ndarray], float, bool, bool, dict | None]:
        """:meth:`step_arrays` after the simulation (:meth:`_run`'s ``result``);
        ``observed``: the caller already set the observation (:meth:`_adopt_blocks`);
        ``infos=False``: the caller builds the infos (``None`` in their place)."""
        reward, success, truncate, duration = result
        if not observed:
            self._observe_blocks()
        if success or truncate:
            self.agents = []
        if self.render_mode == "human":
            self.render()
        info = self._info_arrays(success, duration) if infos else None
        return self._blocks, reward, success, truncate, info

    def _run(self, commands: list[Any]) -> tuple[float, bool, bool, float]:
        """Advance one ``step()``: ``(reward, success, truncated, simulated seconds)``."""
        run = self._begin_run(commands)
        while True:
            result = self._after_dt(run, self.world.step(self._dt_velocity(run)))
            if result is not None:
                return result

    # One step() in pieces (what _run loops over, what a vector env steps for all its
    # envs, and what a lockstep one holds across its frames): start it, then per dt the
    # velocities, the world's step (the caller's) and the rest of the dt, until the step's
    # result comes back.
    def _begin_run(self, commands: list[Any]) -> StepRun:
        """Start a ``step()`` with checked ``commands``: the deciding robots' macros begin."""
        if self.action_mode == "macro":
            for i in np.flatnonzero(self._controller.deciding):
                self._controller.start(self.world, int(i), commands[i], self._slots)
        return StepRun(commands, self.world.time)

    def _dt_velocity(self, run: StepRun, velocity: np.ndarray | None = None) -> np.ndarray:
        """The velocities of the run's next ``dt`` (the part before the world's step);
        ``velocity``: the controller's, computed already (a vector env's, for all envs)."""
        velocity, run.before = self._before_world(run.commands, velocity)
        return velocity

    def _after_dt(self, run: StepRun, events: dict[str, np.ndarray]
                  ) -> tuple[float, bool, bool, float] | None:
        """The rest of the ``dt`` after the world's step with ``events``; the step's
        ``(reward, success, truncated, simulated seconds)`` if it ended with this ``dt``
        (in macro mode: some robot's macro ended, or the episode did), else ``None``."""
        reward_step, ended = self._after_world(events, run.before)
        run.reward += reward_step
        success = self.mission.success(self.world)
        truncate = not success and self._out_of_time()
        if not (self.action_mode != "macro" or ended.any() or success or truncate):
            return None
        if success:
            run.reward += self.mission.bonus()
        return run.reward, success, truncate, self.world.time - run.t0

    def state(self) -> np.ndarray:
        """True global state: for centralized critics only, never for a decentralized policy."""
        self._require_reset("state()")
        return self._encoder.state(self.world)

    def agent_view(self, agent: str) -> AgentView:
        """Read-only snapshot of what ``agent`` knows and believes (for scripted policies)."""
        self._require_reset("agent_view()")
        self._known_agent(agent)
        if not self._epi.enabled:
            raise ValueError("agent_view() needs the epistemic layer; allowed: belief_order 1, 2")
        return AgentView(self.world, self._epi, self._index[agent], self._slots)

    def belief_errors(self) -> tuple[np.ndarray, np.ndarray]:
        """Evaluation only — reads the TRUE state, never give it to a policy.

        Returns ``(belief, empathy)`` distances (m) over the ordered pairs (i, j) of
        robots in different comm components now: ``belief`` from robot i's most likely
        live particle of j to j's true position; ``empathy`` from robot i to where it
        believes j believes it is (its tracked empathy particle, at its own fault
        hypothesis). Empty arrays when everyone is connected or beliefs are off.
        """
        w = self.world
        if not self._epi.enabled:
            return np.zeros(0), np.zeros(0)
        p = self._epi.particles
        hi, hj = np.nonzero(w.labels[:, None] != w.labels[None, :])
        alive = p.alive()[hi, hj]  # (P, H)
        b = np.where(alive.any(axis=1), alive.argmax(axis=1), 0)
        belief = np.hypot(*(p.belief[hi, hj, b] - w.positions[hj]).T)
        empathy = np.hypot(*(p.tracked_empathy(w)[hi, hj] - w.positions[hi]).T)
        return belief, empathy

    def render(self):
        if self.render_mode is None:
            import gymnasium

            gymnasium.logger.warn("render() called without a render_mode; returning None")
            return None
        from epizoo.render import HumanWindow, render_frame

        frame = render_frame(self.world)
        if self.render_mode == "rgb_array":
            return frame
        if self._window is None:
            self._window = HumanWindow(title=self.metadata["name"])
        self._window.show(frame)
        return None

    def close(self) -> None:
        if self._window is not None:
            self._window.close()
            self._window = None

    # -- helpers --------------------------------------------------------------------
    def _new_episode(self, seed: int | None) -> None:
        self.world = build_world(self.spec, seed)
        if self._batch_row is not None:
            batch, row = self._batch_row
            batch.replace(row, self.world)
        self.mission.reset(self.world)
        self._epi = EpistemicState(self.world, self.belief_order, self.belief_model,
                                   self.rendezvous_time,
                                   reanchor=self.empathy_tracking != "always")
        self._slots = np.full((self.world.n_robots, self.world.tasks.n), -1)
        task_slots(self.world, self._slots)
        if self.action_mode == "macro":
            self._controller = MacroController(self.world, self._epi, self.spec.tasks.max_tasks,
                                               self.macro_max_time, self.empathy_tracking)
            self._epi.knowledge.status_source = self._controller.statuses
        else:
            self._controller = act.make_controller(self.action_mode, self.world)
        self._announced: list[np.ndarray | None] = [None] * self.world.n_robots
        self._seen_done: tuple = (None, -1, None)  # (world, its steps, counts): _before_world
        self._believed_done = np.zeros(self.world.n_robots, dtype=bool)
        self._task_count = self.spec.task_count()

    def _before_world(self, commands: list[Any], velocity: np.ndarray | None = None
                      ) -> tuple[np.ndarray, tuple]:
        """A ``dt`` step up to the world's: the velocities (the controller's, unless
        given), and what the rest needs."""
        w = self.world
        if velocity is None:
            velocity = (self._controller.velocities(w) if self.action_mode == "macro"
                        else self._controller.velocities(w, commands))
        self._announce_plans()
        # Tasks each robot knows done: the count the last dt's _after_world made, unless
        # the world changed since (a new episode) or it is the first dt.
        w_then, steps_then, prev_done = self._seen_done
        if w_then is not w or steps_then != w.steps:
            prev_done = total(w.task_progress_seen >= 1.0, 1)
        if self.action_mode != "macro":  # only a macro's end compares slots and faults
            return velocity, (None, None, prev_done)
        return velocity, (self._slots.copy(), w.factor.copy(), prev_done)

    def _after_world(self, events: dict[str, np.ndarray], before: tuple
                     ) -> tuple[float, np.ndarray]:
        """The rest of the ``dt`` step after the world's: its reward and who must decide."""
        w = self.world
        prev_slots, prev_factor, prev_done = before
        if "no_new_task" not in events:  # (a vector env has found that none is new)
            task_slots(w, self._slots)
        if "new_refutations" not in events:  # (a vector env updates its envs' layers at once)
            events["new_refutations"] = self._epi.after_step(w)
        seen_done = events.get("seen_done")  # (a vector env counts for all its envs)
        if seen_done is None:
            seen_done = total(w.task_progress_seen >= 1.0, 1)
        self._seen_done = (w, w.steps, seen_done)  # the next dt's prev_done
        events["tasks_seen_done"] = seen_done > prev_done
        if self.action_mode != "macro":
            return self.mission.update(w, events), _NOBODY  # steps end after one dt
        events["mission_believed_done"] = self._mission_believed_done(w, seen_done)
        ended = self._controller.finish(w, events, self._slots, prev_slots, prev_factor)
        return self.mission.update(w, events), ended

    def _mission_believed_done(self, w, seen_done: np.ndarray) -> np.ndarray:
        """(N,) the robots running ``EXPLORE`` that came to believe, this step, that the
        mission needs no more exploring: they know every task of the mission done and
        believe the coverage target reached (:func:`believed_coverage_of`: their own map,
        plus the cells the common-belief rollout says teammates swept). Edge-triggered,
        so a robot that chooses ``EXPLORE`` again is not stopped again. Only the robot's
        own knowledge (``seen_done``: how many tasks each knows done); checked only for
        robots that know every task done."""
        n = w.n_robots
        now = np.zeros(n, dtype=bool)
        spec = self.spec.world
        if spec.mission == "explore" and spec.coverage_required and self._epi.enabled:
            explore = self._controller.macro == EXPLORE
            knows = seen_done >= self._task_count
            rollout = self._epi.belief_model == "rollout"
            for i in np.flatnonzero(explore & knows):
                swept = self._epi.rollout(w, int(i)).swept_at(w.time) if rollout else None
                now[i] = (believed_coverage_of(w.known[i], swept, int(i))
                          >= spec.coverage_target - 1e-12)
        event = now & ~self._believed_done
        self._believed_done = now
        return event

    def _announce_plans(self) -> None:
        """A robot announces the path its controller follows whenever that path changes."""
        paths = self._controller.paths
        if paths is None or not self._epi.enabled:
            return  # primitive mode announces no plan
        for i, path in enumerate(paths):
            # Identity, not id(): a freed path's id can be reused by the next one, and
            # a copied env's paths are new objects (deepcopy/pickle keep `is` intact).
            if path is not self._announced[i]:
                self._epi.knowledge.announce(i, path)
                self._announced[i] = path

    def _validated(self, actions: dict[str, Any]) -> list[Any]:
        if not isinstance(actions, dict):
            raise ValueError(f"actions must be a dict keyed by agent name, got {type(actions)}")
        unknown = [k for k in actions if k not in self._index]
        if unknown:
            unknown = sorted(str(k) for k in unknown)
            raise ValueError(f"unknown agent(s) {unknown}; allowed: {self.possible_agents}")
        missing = [a for a in self.agents if a not in actions]
        if missing:
            raise ValueError(f"no action for active agent(s) {missing}")
        if self.action_mode == "macro":
            mask = self._mask  # the very mask the agents were shown
            names = macro_names(self.world.n_robots, self.spec.tasks.max_tasks,
                                self.spec.team_slots())
            return [act.validate_macro(mask[i], names, a, actions[a])
                    for i, a in enumerate(self.possible_agents)]
        space = self.action_spaces[self.possible_agents[0]]
        return [act.validate(self.action_mode, space, a, actions[a]) for a in self.possible_agents]

    def _validated_rows(self, actions: np.ndarray) -> list[Any]:
        """:meth:`_validated` for an array with one row per robot."""
        rows = np.asarray(actions)
        n = self.world.n_robots
        if rows.ndim == 0 or rows.shape[0] != n:
            raise ValueError(f"actions have shape {rows.shape}; expected one row per robot "
                             f"({n}, ...) for {self.possible_agents}")
        # 0-d rows as Python scalars, so an error names the value as the dict API would
        return self._validated({a: rows[i].item() if rows.ndim == 1 else rows[i]
                                for i, a in enumerate(self.possible_agents)})

    def _observe_blocks(self) -> dict[str, np.ndarray]:
        """Every robot's observation as ``(N, ...)`` blocks; the mask shown is kept, as the
        next actions are checked against it."""
        mask = self._action_mask()
        self._mask = mask
        self._blocks = self._encoder.observe_blocks(self.world, self._slots, self._epi, mask)
        return self._blocks

    def _action_mask(self) -> np.ndarray | None:
        """The macro mask of the next decision (``None`` outside macro mode)."""
        if self.action_mode != "macro":
            return None
        return self._controller.masks(self.world, self._slots)

    def _adopt_blocks(self, blocks: dict[str, np.ndarray] | None,
                      mask: np.ndarray | None) -> None:
        """Take ``blocks`` (built by a vector env from this env's state, with ``mask``
        from :meth:`_action_mask`) as this step's observation (``None``: the vector env
        keeps it)."""
        self._mask, self._blocks = mask, blocks

    def _observations(self) -> dict[str, dict[str, np.ndarray]]:
        obs = self._encoder.split(self._observe_blocks())
        return {a: obs[self._index[a]] for a in self.agents}

    def _out_of_time(self) -> bool:
        w = self.world
        over_cycles = self.max_cycles is not None and w.steps >= self.max_cycles
        return over_cycles or w.time >= self.spec.world.max_time - 1e-9

    def _infos(self, agents: list[str], success: bool,
               duration: float) -> dict[str, dict[str, float]]:
        keys, table = self._info_table(success, duration)
        rows = table.T.tolist()  # Python floats, one list per robot
        return {a: dict(zip(keys, rows[self._index[a]], strict=True)) for a in agents}

    def _info_arrays(self, success: bool, duration: float) -> dict[str, np.ndarray]:
        """The numeric infos of every robot, ``(N,)`` float64 each (module docstring)."""
        keys, table = self._info_table(success, duration)
        return dict(zip(keys, table, strict=True))

    def _info_table(self, success: bool, duration: float) -> tuple[tuple[str, ...], np.ndarray]:
        """``(keys, (len(keys), N) float64)``: the infos, one row per key, in a new array
        (a caller's edit must never reach the world's own counters)."""
        w = self.world
        return INFO_KEYS, info_table(
            w.coverage(), np.count_nonzero(w.tasks.done), w.tasks.n, w.time, success,
            duration, w.distance, w.contacts,
            self._epi.particles.n_refuted if self._epi.enabled else 0.0,
            self._controller.deciding if self.action_mode == "macro" else 1.0)


INFO_KEYS = ("coverage", "tasks_done", "tasks_total", "mission_time", "success", "duration",
              "distance", "contacts", "refuted", "decision")


def info_table(coverage, tasks_done, tasks_total, time, success, duration,
               distance: np.ndarray, contacts, refuted, decision) -> np.ndarray:
    """``(len(INFO_KEYS), ..., N)`` float64, in a new array: the infos in key order, from
    the team-wide values (scalars, or ``(E,)`` for a stack of envs) and the per-robot ones
    (``(..., N)``, or scalars for every robot); one layout for an env and a vector env."""
    distance = np.asarray(distance)
    table = np.empty((len(INFO_KEYS), *distance.shape))
    team = (coverage, tasks_done, tasks_total, time, success, duration)
    if distance.ndim == 1:  # one env: six scalars
        table[:6] = np.array([float(x) for x in team])[:, None]
    else:
        table[:6] = np.stack(np.broadcast_arrays(*(np.asarray(x, dtype=float)
                                                   for x in team)))[..., None]
    table[6] = distance
    table[7] = contacts
    table[8] = refuted
    table[9] = decision
    return table


def _check_args(action_mode: str, render_mode: str | None, max_cycles: int | None,
                belief_order: int, observation_level: str, macro_max_time: float) -> None:
    if action_mode not in ACTION_MODES:
        raise ValueError(f"action_mode={action_mode!r}; allowed: {ACTION_MODES}")
    if render_mode is not None and render_mode not in RENDER_MODES:
        raise ValueError(f"render_mode={render_mode!r}; allowed: {(None, *RENDER_MODES)}")
    def is_int(x: Any) -> bool:
        return isinstance(x, int | np.integer) and not isinstance(x, bool)

    if max_cycles is not None and not (is_int(max_cycles) and max_cycles >= 1):
        raise ValueError(f"max_cycles={max_cycles!r}; allowed: None or an int >= 1")
    if not is_int(belief_order) or belief_order not in (0, 1, 2):
        raise ValueError(f"belief_order={belief_order!r}; allowed: 0 (off), 1, 2")
    if action_mode == "macro" and belief_order == 0:
        raise ValueError("action_mode='macro' needs beliefs; allowed: belief_order 1 or 2")
    if observation_level not in OBSERVATION_LEVELS:
        raise ValueError(f"observation_level={observation_level!r}; "
                         f"allowed: {OBSERVATION_LEVELS}")
    if (not isinstance(macro_max_time, int | float | np.floating) or isinstance(macro_max_time, bool)
            or not macro_max_time > 0):
        raise ValueError(f"macro_max_time={macro_max_time!r}; allowed: seconds > 0 (inf: only "
                         "events end a macro)")


def parallel_env(scenario: str | Scenario | dict | None = None, **kwargs: Any) -> GossipEnv:
    """The Parallel API env (see the module docstring)."""
    return GossipEnv(scenario, **kwargs)


def raw_env(scenario: str | Scenario | dict | None = None, **kwargs: Any):
    """The AEC form, without PettingZoo's order-enforcing wrapper."""
    return parallel_to_aec_wrapper(GossipEnv(scenario, **kwargs))


def env(scenario: str | Scenario | dict | None = None, **kwargs: Any):
    """The AEC API env (``parallel_to_aec`` of :func:`parallel_env`, order enforced)."""
    return parallel_to_aec(GossipEnv(scenario, **kwargs))
