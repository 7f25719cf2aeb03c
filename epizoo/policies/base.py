"""The policy interface, the registry of scripted policies, and the team runner.

A policy is *one robot's* controller, built from the public scenario spec::

    policy = epizoo.policies.make("del", "robot_0", env.spec)
    policy.reset(seed=0)
    action = policy.act(obs["robot_0"], env.agent_view("robot_0"))

It acts from that robot's observation and read-only ``AgentView`` only — it
never sees the env. :func:`run_episode` is the only place that holds a whole
team; it hands each policy its own ``(obs, view)`` and nothing else.

Every policy class declares the ``action_mode`` it needs and any
``scenario_overrides`` that define it (``ideal`` is the DEL planner with
``comm_radius=inf``: a different world, not a privileged policy).
:func:`make_env` builds the env a policy needs from a preset and overrides.
"""

from __future__ import annotations

import math
import time
from abc import ABC, abstractmethod
from typing import Any, ClassVar

import numpy as np

from epizoo.config import Scenario

REGISTRY: dict[str, type[Policy]] = {}


class Policy(ABC):
    """One robot's decentralized controller; subclasses set the class attributes below."""

    name: ClassVar[str] = ""
    """Registry name (``epizoo.policies.make(name, ...)``)."""
    env_id: ClassVar[str] = "epizoo/gossip-v0"
    """The registered env id this policy plays (``epizoo.registration.ENV_IDS``)."""
    action_mode: ClassVar[str] = "macro"
    """The env ``action_mode`` this policy's actions belong to."""
    needs_view: ClassVar[bool] = True
    """Whether ``act`` reads the ``AgentView`` (needs ``belief_order >= 1``)."""
    scenario_overrides: ClassVar[dict[str, Any]] = {}
    """Scenario fields this method is defined by (e.g. ``ideal``: ``comm_radius=inf``)."""
    path_params: ClassVar[tuple[str, ...]] = ()
    """Parameters that are file paths; a study file's relative ones are resolved against
    the study file's folder (``eval.study``)."""

    def __init__(self, agent: str, spec: Scenario, **params: Any) -> None:
        defaults = self.parameters()
        unknown = sorted(set(params) - set(defaults))
        if unknown:
            raise TypeError(f"{type(self).__name__} got unknown parameter(s) {unknown}; "
                            f"allowed: {sorted(defaults)}")
        self.params: dict[str, Any] = {**defaults, **params}
        """Resolved parameters (defaults from ``parameters()`` plus overrides)."""
        self.agent = agent
        self.index = int(agent.rsplit("_", 1)[-1])
        if not 0 <= self.index < spec.robots.n_robots:
            raise ValueError(f"agent {agent!r} is not in a team of {spec.robots.n_robots}")
        unmet = unmet_overrides(type(self), spec)
        if unmet:
            raise ValueError(f"policy {self.name!r} is defined by the scenario fields "
                             f"{self.scenario_overrides}, but this scenario has {unmet}; "
                             f"build its env with make_env({self.name!r}, ...)")
        self.spec = spec
        self.rng = np.random.default_rng(0)

    @classmethod
    def parameters(cls) -> dict[str, Any]:
        """The tunable parameters (name -> default) this policy accepts."""
        return {}

    @classmethod
    def training_seeds(cls, params: dict[str, Any]) -> range | None:
        """The map seeds this policy (with ``params``) was trained on, if it records them,
        so a benchmark can refuse to evaluate it on them; ``None`` for scripted policies."""
        return None

    def reset(self, seed: int | None = None) -> None:
        """Forget the last episode; ``seed`` seeds any randomness the policy uses."""
        self.rng = np.random.default_rng(seed)

    @abstractmethod
    def act(self, obs: dict[str, np.ndarray], view: Any) -> Any:
        """The robot's action for this step, from its own observation and view only."""


def unmet_overrides(cls: type[Policy], spec: Scenario) -> dict[str, Any]:
    """The scenario fields of ``cls.scenario_overrides`` that ``spec`` does not have: field ->
    ``spec``'s value (``{}`` when every one is met)."""
    from epizoo.config import field_names

    sections = field_names()
    out = {}
    for k, want in cls.scenario_overrides.items():
        have = getattr(getattr(spec, sections[k]), k)
        if have != want:
            out[k] = have
    return out


def register(cls: type[Policy]) -> type[Policy]:
    """Class decorator: add ``cls`` to the registry under ``cls.name``."""
    if not cls.name:
        raise ValueError(f"{cls.__name__} has no registry name")
    if cls.name in REGISTRY and REGISTRY[cls.name] is not cls:
        raise ValueError(f"policy name {cls.name!r} is already registered")
    REGISTRY[cls.name] = cls
    return cls


def names() -> list[str]:
    """Registered policy names."""
    return sorted(REGISTRY)


def policy_class(name: str) -> type[Policy]:
    if name not in REGISTRY:
        raise ValueError(f"unknown policy {name!r}; allowed: {names()}")
    return REGISTRY[name]


def make(name: str, agent: str, spec: Scenario, **params: Any) -> Policy:
    """Build policy ``name`` for ``agent`` (``"robot_i"``) of a team described by ``spec``."""
    return policy_class(name)(agent, spec, **params)


def make_team(name: str, env: Any, **params: Any) -> dict[str, Policy]:
    """One policy object per robot of ``env``, all of kind ``name``.

    Raises ``ValueError`` when the env's action mode is not the policy's, or its
    scenario lacks the policy's ``scenario_overrides`` (use :func:`make_env`).
    """
    cls = policy_class(name)
    env_name = getattr(env, "metadata", {}).get("name")
    if env_name in _ENV_NAMES.values() and env_name != _ENV_NAMES.get(cls.env_id):
        raise ValueError(f"policy {name!r} plays {cls.env_id!r}; the env is {env_name!r}")
    if env.action_mode != cls.action_mode:
        raise ValueError(f"policy {name!r} acts in action_mode={cls.action_mode!r}; "
                         f"the env has {env.action_mode!r}")
    return {a: cls(a, env.spec, **params) for a in env.possible_agents}


_ENV_NAMES = {"epizoo/gossip-v0": "gossip_v0", "epizoo/converge-v0": "converge_v0"}


def make_env(name: str, scenario: str | Scenario | dict | None = None,
             **overrides: Any):
    """The env policy ``name`` runs in: its action mode and scenario overrides applied.

    ``overrides`` are scenario fields or env arguments (``belief_order``, ...).
    """
    from epizoo.registration import env_api

    cls = policy_class(name)
    api = env_api(cls.env_id)
    env_args = {k: overrides.pop(k) for k in ("belief_order", "observation_level",
                                              "macro_max_time", "max_cycles", "render_mode",
                                              "belief_model", "rendezvous_time",
                                              "empathy_tracking")
                if k in overrides}
    spec = api.make_scenario(scenario, **overrides).replace(**cls.scenario_overrides)
    return api.env_class(spec, action_mode=cls.action_mode, **env_args)


def episode_seeds(seed: int, n: int) -> list[int]:
    """Per-robot policy seeds derived from the episode seed (independent streams)."""
    return [int(s.generate_state(1)[0]) for s in np.random.SeedSequence(seed).spawn(n)]


def prepare_team(env: Any, policies: dict[str, Policy], seed: int) -> list[str]:
    """Check that every agent of ``env`` has a policy in the env's action mode, reset
    each with its own stream of ``seed``; return the agents in order."""
    agents = list(env.possible_agents)
    missing = sorted(set(agents) - set(policies))
    if missing:
        raise ValueError(f"no policy for agent(s) {missing}")
    for a in agents:
        if policies[a].action_mode != env.action_mode:
            raise ValueError(f"policy for {a} acts in {policies[a].action_mode!r}; "
                             f"env action_mode is {env.action_mode!r}")
    for a, s in zip(agents, episode_seeds(seed, len(agents)), strict=True):
        policies[a].reset(s)
    return agents


def run_episode(env: Any, policies: dict[str, Policy], seed: int,
                max_time: float | None = None, recorder: Any = None,
                on_step: Any = None) -> dict[str, Any]:
    """Run one episode; return its metrics (converge-v0: see ``converge_runner``).

    Each policy receives only ``(obs[agent], env.agent_view(agent))`` for its
    own agent. ``max_time`` (simulated s, default the scenario's) is a hard
    cap on top of the env's own truncation. ``recorder(agent, obs, view,
    action)``, if given, sees every call (used by the honesty test);
    ``on_step(env)`` runs after every ``env.step`` (e.g. to render frames).

    Metrics: ``success``, ``mission_time``, ``coverage``, ``coverage_time``
    (first time coverage reached the target, ``nan`` if never),
    ``task_times`` (completion time of each task, in completion order),
    ``tasks_done``, ``tasks_total``, ``distance`` (team metres), ``contacts``
    (new links made, summed over robots: the messages exchanged), ``refuted``
    (refuted beliefs), ``decisions``, ``steps``, ``decision_latency``
    (seconds each deciding ``act`` call took), ``view_latency`` (seconds
    building that robot's ``AgentView`` took) and ``wall_time``.

    Belief quality, computed here from the env's TRUE state (``env.belief_errors()``),
    never by a policy, after every ``env.step``: ``belief_error`` and
    ``empathy_error`` are dicts ``{"median", "p90", "n"}`` in metres over the
    steps and the ordered pairs (i, j) of robots in different comm components —
    ``belief_error`` the distance from i's most likely live particle of j to j's
    true position, ``empathy_error`` the distance from i to where it believes j
    believes it is (its tracked empathy particle); ``nan`` when nobody was ever
    disconnected. ``belief_error_samples`` / ``empathy_error_samples`` hold every
    distance (for pooling across episodes). ``coverage_time`` is the exact
    simulated time the env recorded at the ``dt`` step coverage crossed the
    target, also inside a macro step.
    """
    if env.metadata.get("name") == "converge_v0":  # its own metrics (no map, no tasks)
        from epizoo.policies.converge_runner import run_converge_episode

        return run_converge_episode(env, policies, seed, max_time, recorder, on_step)
    spec = env.spec
    cap = spec.world.max_time if max_time is None else min(max_time, spec.world.max_time)
    if not cap > 0:
        raise ValueError(f"max_time={max_time!r}; allowed: seconds > 0")
    agents = prepare_team(env, policies, seed)
    t_wall = time.perf_counter()
    obs, infos = env.reset(seed=seed)
    # Every loop has a hard cap: a macro step advances at least dt.
    max_steps = int(math.ceil(cap / spec.world.dt)) + 10
    task_times: list[float] = []
    coverage_time, decisions, steps, latency, view_latency = math.nan, 0, 0, [], []
    info = infos[agents[0]]
    done_before = 0
    belief_err: list[np.ndarray] = []
    empathy_err: list[np.ndarray] = []
    probe = getattr(env, "belief_errors", None) if env.belief_order else None
    while env.agents and steps < max_steps and info["mission_time"] < cap - 1e-9:
        actions = {}
        for a in env.agents:
            deciding = infos[a]["decision"] > 0
            # A macro policy mid-macro can only CONTINUE: it gets no view then (cheaper).
            wants = policies[a].needs_view and (deciding or env.action_mode != "macro")
            t0 = time.perf_counter()
            view = env.agent_view(a) if wants and env.belief_order else None
            t1 = time.perf_counter()
            actions[a] = policies[a].act(obs[a], view)
            if deciding:
                latency.append(time.perf_counter() - t1)
                view_latency.append(t1 - t0)
                decisions += 1
            if recorder is not None:
                recorder(a, obs[a], view, actions[a])
        obs, _, _, _, infos = env.step(actions)
        steps += 1
        if on_step is not None:
            on_step(env)
        info = infos[agents[0]]
        done_now = int(info["tasks_done"])
        task_times += [info["mission_time"]] * (done_now - done_before)
        done_before = done_now
        if math.isnan(coverage_time) and info["coverage"] >= spec.world.coverage_target:
            coverage_time = info["mission_time"]
        if probe is not None:
            b, e = probe()
            belief_err.append(b)
            empathy_err.append(e)
    world = getattr(env, "world", None)
    if world is not None and hasattr(world, "coverage_time"):
        coverage_time = world.coverage_time  # exact: recorded at the dt it happened
    be = np.concatenate(belief_err) if belief_err else np.zeros(0)
    ee = np.concatenate(empathy_err) if empathy_err else np.zeros(0)
    return {
        "success": bool(info["success"]),
        "mission_time": float(info["mission_time"]),
        "coverage": float(info["coverage"]),
        "coverage_time": float(coverage_time),
        "task_times": task_times,
        "tasks_done": int(info["tasks_done"]),
        "tasks_total": int(info["tasks_total"]),
        "distance": float(sum(infos[a]["distance"] for a in agents)),
        "contacts": float(sum(infos[a]["contacts"] for a in agents)),
        "refuted": float(sum(infos[a]["refuted"] for a in agents)),
        "decisions": decisions,
        "steps": steps,
        "decision_latency": latency,
        "view_latency": view_latency,
        "wall_time": time.perf_counter() - t_wall,
        "belief_error": _summary(be),
        "empathy_error": _summary(ee),
        "belief_error_samples": be.tolist(),
        "empathy_error_samples": ee.tolist(),
    }


def _summary(x: np.ndarray) -> dict[str, float]:
    if len(x) == 0:
        return {"median": math.nan, "p90": math.nan, "n": 0}
    return {"median": float(np.median(x)), "p90": float(np.percentile(x, 90)), "n": len(x)}
