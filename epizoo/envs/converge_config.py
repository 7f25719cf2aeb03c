"""Scenario specifications for ``epizoo/converge-v0`` (Ch. 6): frozen dataclasses and presets.

Same conventions as :mod:`epizoo.config` (gossip-v0): a ``ConvergeScenario``
nests an ``ArenaSpec``, a ``TeamSpec``, a ``GoalSpec`` and a
``ConvergeRewardSpec``; field names are unique across them, so any field is
overridden by its bare name::

    make_converge_scenario("rendezvous", n_robots=5, n_goals=4)

Unknown names raise ``TypeError`` listing the allowed ones; impossible values
raise ``ValueError`` naming the value and what is allowed; a scenario
round-trips through ``to_dict``/``from_dict`` (and so JSON/YAML) unchanged.

Units: metres, seconds, metres per second, radians.
"""

from __future__ import annotations

import dataclasses
import itertools
import json
from dataclasses import dataclass, field, fields, replace
from typing import Any

SENSORS: tuple[str, ...] = ("bearing", "range")
"""Sensor types in their order ω_2 ≺ ω_1 (L1788: a range sensor abstracts angles too)."""
MISSIONS = ("rendezvous", "distinct")


@dataclass(frozen=True)
class ArenaSpec:
    """The open area, the clock and the success test (L1783–L1800)."""

    width: float = 30.0
    """Arena width, metres (x)."""
    height: float = 30.0
    """Arena height, metres (y)."""
    dt: float = 1.0
    """Simulated seconds per iteration."""
    max_iterations: int = 100
    """Truncation after this many iterations (L1784)."""
    success_radius: float = 1.5
    """A robot occupies its goal within this distance, metres (L1785)."""
    min_goal_separation: float = 4.0
    """Random goals are at least this far apart, metres (so configurations are distinct)."""


@dataclass(frozen=True)
class TeamSpec:
    """The robots: count, speed, and sensors (L1788)."""

    n_robots: int = 3
    """Team size N."""
    max_speed: float = 1.0
    """Maximum speed, m/s (L1785)."""
    range_fraction: float = 0.5
    """Probability that a robot draws the range sensor (else bearing), per robot and episode."""
    sensors: tuple[str, ...] | None = None
    """Fixed sensor of each robot (``"range"``/``"bearing"``) instead of drawing them."""
    range_noise_var: float = 0.5
    """Variance of the range measurement noise, m² (N(0, 0.5), L1786)."""
    bearing_noise_var: float = 0.1
    """Variance of the bearing measurement noise, rad² (N(0, 0.1), L1787)."""
    motion_noise_std: float = 0.0
    """Std of the zero-mean Gaussian process noise per axis and iteration, metres (6.1)."""


@dataclass(frozen=True)
class GoalSpec:
    """Goals G and the valid goal configurations 𝒢 ⊆ G^N (6.21)–(6.23)."""

    n_goals: int = 3
    """|G|, number of goals."""
    mission: str = "rendezvous"
    """``"rendezvous"``: everyone at one goal (𝒢 = {(g, …, g)}); ``"distinct"``: every
    robot at its own goal (𝒢 = injective assignments)."""
    configurations: tuple[tuple[int, ...], ...] | None = None
    """Explicit 𝒢: tuples of one goal index per robot (e.g. ``((0, 1, 1), (1, 0, 1),
    (1, 1, 0))``, L1690); overrides ``mission``."""
    goal_positions: tuple[tuple[float, float], ...] | None = None
    """Fixed goal positions (metres) instead of random ones."""
    start_positions: tuple[tuple[float, float], ...] | None = None
    """Fixed robot start positions (metres) instead of random ones."""


@dataclass(frozen=True)
class ConvergeRewardSpec:
    """Team reward weights; every agent receives the same team reward."""

    time_penalty: float = 0.01
    """Reward per iteration (subtracted)."""
    progress_weight: float = 1.0
    """Reward per unit decrease of the closest configuration's mean distance / arena diagonal."""
    success_bonus: float = 1.0
    """Reward when a valid configuration is occupied."""


_SECTIONS: dict[str, type] = {"arena": ArenaSpec, "team": TeamSpec, "goals": GoalSpec,
                              "rewards": ConvergeRewardSpec}


@dataclass(frozen=True)
class ConvergeScenario:
    """A complete, serializable converge-v0 scenario (see :func:`make_converge_scenario`)."""

    name: str = "custom"
    arena: ArenaSpec = field(default_factory=ArenaSpec)
    team: TeamSpec = field(default_factory=TeamSpec)
    goals: GoalSpec = field(default_factory=GoalSpec)
    rewards: ConvergeRewardSpec = field(default_factory=ConvergeRewardSpec)

    def __post_init__(self) -> None:
        validate(self)

    @property
    def robots(self) -> TeamSpec:
        """Alias of ``team`` so code written for gossip specs (``spec.robots.n_robots``) works."""
        return self.team

    def configurations(self) -> tuple[tuple[int, ...], ...]:
        """𝒢: the valid goal configurations, one goal index per robot, in a fixed order."""
        return configurations(self)

    def replace(self, **overrides: Any) -> ConvergeScenario:
        """A copy with fields overridden by bare name."""
        return _apply_overrides(self, overrides)

    def to_dict(self) -> dict[str, Any]:
        """Plain nested dict (lists for tuples) that :func:`from_dict` inverts."""
        return _plain(dataclasses.asdict(self))

    def to_json(self) -> str:
        return json.dumps(self.to_dict(), sort_keys=True)


def configurations(s: ConvergeScenario) -> tuple[tuple[int, ...], ...]:
    """𝒢 for ``s`` (see ``GoalSpec``)."""
    n, k = s.team.n_robots, s.goals.n_goals
    if s.goals.configurations is not None:
        return tuple(tuple(int(g) for g in c) for c in s.goals.configurations)
    if s.goals.mission == "rendezvous":
        return tuple((g,) * n for g in range(k))
    return tuple(itertools.permutations(range(k), n))


def _plain(obj: Any) -> Any:
    if isinstance(obj, dict):
        return {k: _plain(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_plain(v) for v in obj]
    return obj


def _coerce(spec_cls: type, name: str, value: Any) -> Any:
    default = getattr(spec_cls(), name)
    if isinstance(value, list):
        return tuple(tuple(v) if isinstance(v, list) else v for v in value)
    if isinstance(default, float) and isinstance(value, int) and not isinstance(value, bool):
        return float(value)
    return value


_FIELD_SECTION: dict[str, str] = {f.name: sec for sec, cls in _SECTIONS.items()
                                  for f in fields(cls)}
assert len(_FIELD_SECTION) == sum(len(fields(c)) for c in _SECTIONS.values()), "field clash"


def field_names() -> dict[str, str]:
    """Map every overridable bare field name to its section."""
    return dict(_FIELD_SECTION)


def from_dict(data: dict[str, Any]) -> ConvergeScenario:
    """Inverse of :meth:`ConvergeScenario.to_dict`; unknown keys raise ``TypeError``."""
    allowed = {"name", *_SECTIONS}
    unknown = sorted(set(data) - allowed)
    if unknown:
        raise TypeError(f"unknown ConvergeScenario key(s) {unknown}; allowed: {sorted(allowed)}")
    kwargs: dict[str, Any] = {"name": data.get("name", "custom")}
    for section, cls in _SECTIONS.items():
        if section in data:
            names = {f.name for f in fields(cls)}
            bad = sorted(set(data[section]) - names)
            if bad:
                raise TypeError(f"unknown {cls.__name__} field(s) {bad}; allowed: {sorted(names)}")
            kwargs[section] = cls(**{k: _coerce(cls, k, v) for k, v in data[section].items()})
    return ConvergeScenario(**kwargs)


def _apply_overrides(base: ConvergeScenario, overrides: dict[str, Any]) -> ConvergeScenario:
    unknown = sorted(k for k in overrides if k not in _FIELD_SECTION)
    if unknown:
        raise TypeError(f"unknown converge scenario field(s) {unknown}; allowed: "
                        f"{sorted(_FIELD_SECTION)}")
    per: dict[str, dict[str, Any]] = {}
    for key, value in overrides.items():
        per.setdefault(_FIELD_SECTION[key], {})[key] = value
    new = {sec: replace(getattr(base, sec),
                        **{k: _coerce(_SECTIONS[sec], k, v) for k, v in vals.items()})
           for sec, vals in per.items()}
    return replace(base, **new)


def _check(cond: bool, msg: str) -> None:
    if not cond:
        raise ValueError(msg)


def validate(s: ConvergeScenario) -> None:
    """Raise ``ValueError`` naming the bad value and what is allowed."""
    a, t, g, r = s.arena, s.team, s.goals, s.rewards
    for name in ("width", "height", "dt", "success_radius"):
        _check(getattr(a, name) > 0, f"{name}={getattr(a, name)!r}; allowed: > 0")
    _check(isinstance(a.max_iterations, int) and a.max_iterations >= 1,
           f"max_iterations={a.max_iterations!r}; allowed: an int >= 1")
    _check(a.min_goal_separation >= 0,
           f"min_goal_separation={a.min_goal_separation!r}; allowed: >= 0")
    _check(isinstance(t.n_robots, int) and 1 <= t.n_robots <= 8,
           f"n_robots={t.n_robots!r}; allowed: an int in [1, 8]")
    _check(t.max_speed > 0, f"max_speed={t.max_speed!r}; allowed: > 0")
    _check(0.0 <= t.range_fraction <= 1.0,
           f"range_fraction={t.range_fraction!r}; allowed: [0, 1]")
    if t.sensors is not None:
        _check(len(t.sensors) == t.n_robots and all(x in SENSORS for x in t.sensors),
               f"sensors={t.sensors!r}; allowed: {t.n_robots} entries, each one of {SENSORS}")
    for name in ("range_noise_var", "bearing_noise_var", "motion_noise_std"):
        _check(getattr(t, name) >= 0, f"{name}={getattr(t, name)!r}; allowed: >= 0")
    _check(isinstance(g.n_goals, int) and 1 <= g.n_goals <= 8,
           f"n_goals={g.n_goals!r}; allowed: an int in [1, 8]")
    _check(g.mission in MISSIONS, f"mission={g.mission!r}; allowed: {MISSIONS}")
    if g.configurations is None and g.mission == "distinct":
        _check(g.n_goals >= t.n_robots, f"mission='distinct' with n_goals={g.n_goals} < "
               f"n_robots={t.n_robots}; allowed: n_goals >= n_robots")
    if g.configurations is not None:
        ok = (len(g.configurations) >= 1
              and all(len(c) == t.n_robots and all(0 <= x < g.n_goals for x in c)
                      for c in g.configurations)
              and len(set(map(tuple, g.configurations))) == len(g.configurations))
        _check(ok, f"configurations={g.configurations!r}; allowed: distinct tuples of "
               f"{t.n_robots} goal indices in [0, {g.n_goals})")
    for name, n in (("goal_positions", g.n_goals), ("start_positions", t.n_robots)):
        pos = getattr(g, name)
        if pos is not None:
            _check(len(pos) == n and all(len(p) == 2 and 0 <= p[0] <= a.width
                                         and 0 <= p[1] <= a.height for p in pos),
                   f"{name}={pos!r}; allowed: {n} (x, y) pairs inside the "
                   f"{a.width}x{a.height} m arena")
    for name in ("time_penalty", "progress_weight", "success_bonus"):
        _check(getattr(r, name) >= 0, f"{name}={getattr(r, name)!r}; allowed: >= 0")


PRESETS: dict[str, ConvergeScenario] = {
    # Ch. 6.4 experiment 1 (L1781): everyone meets at one of 3-5 goals.
    "rendezvous": ConvergeScenario(name="rendezvous"),
    # Ch. 6.4 experiment 2 (L1794): every robot at its own goal, as many goals as robots.
    "distinct": ConvergeScenario(name="distinct", goals=GoalSpec(n_goals=3, mission="distinct")),
    # Fig. 6.1 / L1690: one goal needs two robots, the other one robot.
    "split": ConvergeScenario(name="split", goals=GoalSpec(
        n_goals=2, configurations=((0, 1, 1), (1, 0, 1), (1, 1, 0)))),
}
DEFAULT_PRESET = "rendezvous"


def make_converge_scenario(scenario: str | ConvergeScenario | dict | None = None,
                           **overrides: Any) -> ConvergeScenario:
    """Resolve a preset name, a ``ConvergeScenario`` or a dict, then apply overrides.

    >>> make_converge_scenario("distinct", n_robots=4, n_goals=4).configurations()[0]
    (0, 1, 2, 3)
    """
    if scenario is None:
        scenario = DEFAULT_PRESET
    if isinstance(scenario, str):
        if scenario not in PRESETS:
            raise ValueError(f"unknown converge scenario preset {scenario!r}; "
                             f"allowed: {sorted(PRESETS)}")
        base = PRESETS[scenario]
    elif isinstance(scenario, ConvergeScenario):
        base = scenario
    elif isinstance(scenario, dict):
        base = from_dict(scenario)
    else:
        raise TypeError(f"scenario must be a preset name, ConvergeScenario or dict, "
                        f"got {type(scenario)}")
    return _apply_overrides(base, overrides) if overrides else base
