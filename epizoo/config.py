"""Scenario specifications: frozen dataclasses, named presets, overrides, YAML/JSON.

A scenario *is* its spec (STYLE.md): ``Scenario`` nests a ``WorldSpec``, a
``RobotSpec`` (the team), a ``TaskSpec``, a ``FaultSpec`` and a ``RewardSpec``.
Field names are unique across the nested specs, so any field can be
overridden by its bare name::

    make_scenario("hetero", n_robots=5, n_faults=1)

Unknown names raise ``TypeError`` listing the allowed ones; a value of the wrong
type raises ``TypeError`` and an impossible one ``ValueError``, each naming the
field, the value and what is allowed (``RANGES``: one interval per numeric
field; sizes that would need absurd memory or time are refused up front). A scenario
round-trips through ``to_dict``/``from_dict`` (and so YAML/JSON) unchanged.

Units: metres, seconds, metres per second.
"""

from __future__ import annotations

import dataclasses
import json
import math
from dataclasses import dataclass, field, fields, replace
from typing import Any

KINDS: tuple[str, ...] = ("ugv", "uav")
"""Robot capability kinds, in the column order used by every requirement array."""

PRIORS = ("unknown", "free")
PROGRESS_MODES = ("simultaneous", "proportional")
MAP_VIEWS = ("full", "crop")
MISSIONS = ("explore", "open_mtsp")
"""Mission rules a scenario may name (``epizoo.core.mission``)."""
DEPOT_MODES = ("home", "random")
FAULT_CLOCKS = ("max_time", "makespan_estimate")


@dataclass(frozen=True)
class WorldSpec:
    """The map, the clock and the mission's end condition."""

    width: float = 50.0
    """Map width in metres (x axis, grid columns)."""
    height: float = 50.0
    """Map height in metres (y axis, grid rows)."""
    cell_size: float = 1.0
    """Side of one grid cell in metres."""
    n_obstacles: tuple[int, int] = (5, 15)
    """Inclusive range the number of random obstacles is drawn from."""
    obstacle_size: tuple[float, float] = (3.0, 8.0)
    """Inclusive range of an obstacle's bounding-box side, metres."""
    layout: tuple[str, ...] | None = None
    """Hand-built map instead of random obstacles: rows of ``.`` free, ``#``
    obstacle, ``H`` home, ``T`` task location; row 0 is y = 0. Overrides
    width/height (from the row count and length times ``cell_size``)."""
    prior: str = "free"
    """What robots assume of unsensed cells when planning: ``"unknown"``
    (Ch. 2, unknown cells are not traversable) or ``"free"`` (Ch. 3–5)."""
    home: tuple[float, float] = (2.5, 2.5)
    """Home base centre, metres; robots start around it."""
    home_radius: float = 2.0
    """A robot is *home* within this distance of ``home``, metres."""
    dt: float = 0.5
    """Simulated seconds per step."""
    max_time: float = 600.0
    """Episode truncation time, simulated seconds."""
    coverage_required: bool = True
    """Whether the mission needs the map covered before it ends."""
    coverage_target: float = 0.95
    """Fraction of free cells someone must have sensed for coverage to count
    as done (1.0 can be unreachable for cells boxed in by obstacles' corners
    the lidar disc never reaches from free space)."""
    line_of_sight: bool = False
    """When True, obstacles block all sensing: cells, robots and tasks behind an obstacle
    stay unseen, and a belief particle behind one is not refuted by not seeing it."""
    map_view: str = "full"
    """Observation ``map``: ``"full"`` own known map, or ``"crop"`` egocentric."""
    crop_cells: int = 21
    """Side of the egocentric crop in cells (odd) when ``map_view="crop"``."""
    observe_intent: bool = False
    """Observation ``intent``: what each teammate was last known to be doing (its
    macro's family and the end of its plan), from the robot's own knowledge base.
    Needs the epistemic layer (``belief_order`` 1 or 2); zeros where nothing is known."""
    mission: str = "explore"
    """Mission rules (``epizoo.core.mission``): ``"explore"`` (Ch. 2–4: tasks done,
    coverage where required, everyone home) or ``"open_mtsp"`` (Ch. 5: tasks done,
    every robot that can move at its own end depot, every stopped robot found)."""
    depots: str = "home"
    """``"home"``: every robot starts on a ring around ``home`` and ends at ``home``;
    ``"random"``: each robot has its own start and end depot (L1355), drawn uniformly
    on the map (at least ``home_radius`` from its edges) from the map seed."""
    map_seed: int | None = None
    """When set, the map, task positions and depots (the *instance*) come from this
    seed instead of the episode seed; faults and noise still follow the episode seed."""


@dataclass(frozen=True)
class RobotSpec:
    """The team: how many robots, their kinds, speeds and sensors."""

    n_robots: int = 3
    """Team size."""
    max_robots: int | None = None
    """Largest team the observation layout serves (``>= n_robots``). When set, every
    per-teammate axis of the observations (``team``, ``links``, ``beliefs``, ``empathy``,
    ``beliefs2``, the told-bits of ``tasks``), the macro ids (``GOSSIP(j)`` for j <
    max_robots, then ``TASK(k)``) and the state are laid out for ``max_robots`` robots,
    the rows past ``n_robots`` zero and marked absent by the ``present`` key, and task
    requirements are divided by ``max_robots``: one policy plays every team size up to it.
    ``None``: laid out for ``n_robots`` (no ``present`` key)."""
    kinds: tuple[str, ...] = ("ugv",)
    """Kinds assigned to robots in order, cycling (``("uav", "ugv")`` alternates)."""
    ugv_speed: float = 2.0
    """Max UGV speed, m/s."""
    uav_speed: float = 6.0
    """Max UAV speed, m/s."""
    noise_std: float = 0.2
    """Std of the zero-mean Gaussian process noise per step on each axis, metres (3.1)."""
    sensing_radius: float = 5.0
    """Lidar range r_s, metres."""
    comm_radius: float = 10.0
    """Disc communication range r_c, metres; ``inf`` = always connected ("ideal")."""


@dataclass(frozen=True)
class TaskSpec:
    """Stationary tasks (position, requirement, reward, work), L688/L895."""

    n_tasks: int = 1
    """Number of tasks placed on free cells (ignored when ``layout`` has ``T`` cells)."""
    max_tasks: int = 8
    """Fixed number of task slots in the observation."""
    required_robots: tuple[int, int] = (1, 1)
    """Inclusive range of robots a task needs; kinds drawn from the team's kinds."""
    total_required_max: int | None = None
    """Cap on the sum of requirements over all tasks (``Σ req ≤ N``, Case II)."""
    task_radius: float = 2.0
    """r_t: robots within this distance of a task count as present, metres."""
    work: float = 5.0
    """Seconds the requirement must be met (simultaneous) or robot-seconds of
    work (proportional) to complete a task."""
    progress: str = "simultaneous"
    """``"simultaneous"``: progress accrues only while the requirement is met
    (Ch. 3–4); ``"proportional"``: progress rate = robots present (Ch. 2)."""
    task_reward: float = 1.0
    """λ_τ, reward for completing one task."""
    known_a_priori: bool = False
    """Tasks known to every robot from the start (Ch. 5) instead of perceived."""


@dataclass(frozen=True)
class FaultSpec:
    """Scheduled faults: speed drops on random robots at random times."""

    n_faults: int = 0
    """Number of faults; each hits a distinct random robot."""
    fault_factors: tuple[float, ...] = (0.5, 0.25)
    """Speed factors a fault may drop a robot to (0 = stopped)."""
    fault_window: tuple[float, float] = (0.1, 0.6)
    """Faults occur uniformly in this fraction of the fault clock (``fault_clock``)."""
    fault_clock: str = "max_time"
    """What ``fault_window`` is a fraction of: ``"max_time"``, or
    ``"makespan_estimate"``, the expected min-max tour time of the instance
    (``epizoo.core.world.makespan_estimate``), so faults strike while tours are
    under way whatever the team size (Ch. 5)."""
    hypotheses: tuple[float, ...] = (1.0, 0.5, 0.25)
    """Belief hypothesis speed factors B, most likely first (nominal = 1)."""


@dataclass(frozen=True)
class RewardSpec:
    """Team reward weights; every agent receives the same team reward."""

    time_penalty: float = 0.01
    """Reward per simulated second (subtracted)."""
    coverage_weight: float = 1.0
    """Reward for covering the whole free area (scaled by the fraction gained)."""
    task_weight: float = 1.0
    """Multiplier on each completed task's ``task_reward``."""
    mission_bonus: float = 1.0
    """Reward when the mission terminates successfully."""


_SECTIONS: dict[str, type] = {
    "world": WorldSpec,
    "robots": RobotSpec,
    "tasks": TaskSpec,
    "faults": FaultSpec,
    "rewards": RewardSpec,
}


@dataclass(frozen=True)
class Scenario:
    """A complete, serializable scenario. Build one with :func:`make_scenario`."""

    name: str = "custom"
    """Preset name this scenario started from (informational)."""
    world: WorldSpec = field(default_factory=WorldSpec)
    robots: RobotSpec = field(default_factory=RobotSpec)
    tasks: TaskSpec = field(default_factory=TaskSpec)
    faults: FaultSpec = field(default_factory=FaultSpec)
    rewards: RewardSpec = field(default_factory=RewardSpec)

    def __post_init__(self) -> None:
        validate(self)

    # -- convenience -------------------------------------------------------
    def robot_kinds(self) -> tuple[str, ...]:
        """The kind of each robot, ``robot_0`` first."""
        k = self.robots.kinds
        return tuple(k[i % len(k)] for i in range(self.robots.n_robots))

    def team_slots(self) -> int:
        """Robots the observation and action layout is built for: ``max_robots`` if set,
        else ``n_robots``."""
        r = self.robots
        return r.n_robots if r.max_robots is None else r.max_robots

    def grid_shape(self) -> tuple[int, int]:
        """(H, W) cells of the map."""
        w = self.world
        if w.layout is not None:
            return len(w.layout), len(w.layout[0])
        return round(w.height / w.cell_size), round(w.width / w.cell_size)

    def task_count(self) -> int:
        """Tasks in the mission: the layout's ``T`` cells, else ``n_tasks``."""
        w = self.world
        if w.layout:
            return sum(row.count("T") for row in w.layout)
        return self.tasks.n_tasks

    def replace(self, **overrides: Any) -> Scenario:
        """A copy with fields overridden by bare name (see :func:`make_scenario`)."""
        return _apply_overrides(self, overrides)

    def to_dict(self) -> dict[str, Any]:
        """Plain nested dict (lists for tuples) that :func:`from_dict` inverts."""
        return _to_plain(dataclasses.asdict(self))

    def to_json(self) -> str:
        return json.dumps(self.to_dict(), sort_keys=True)

    def to_yaml(self) -> str:
        import yaml

        return yaml.safe_dump(self.to_dict(), sort_keys=True)


def _to_plain(obj: Any) -> Any:
    if isinstance(obj, dict):
        return {k: _to_plain(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_to_plain(v) for v in obj]
    if isinstance(obj, float) and math.isinf(obj):
        return "inf" if obj > 0 else "-inf"  # JSON has no infinity
    return obj


def _coerce(spec_cls: type, name: str, value: Any) -> Any:
    """Turn a plain (JSON/YAML) value back into the field's declared type."""
    default = getattr(spec_cls(), name)
    if value is None:
        return None
    if isinstance(value, str) and value in ("inf", "-inf") and not isinstance(default, str):
        return float(value)
    if isinstance(value, list):
        return tuple(tuple(v) if isinstance(v, list) else v for v in value)
    if isinstance(default, float) and isinstance(value, int) and not isinstance(value, bool):
        return float(value)
    return value


def _build_section(spec_cls: type, data: dict[str, Any]) -> Any:
    allowed = {f.name for f in fields(spec_cls)}
    unknown = sorted(set(data) - allowed)
    if unknown:
        raise TypeError(
            f"unknown {spec_cls.__name__} field(s) {unknown}; allowed: {sorted(allowed)}"
        )
    return spec_cls(**{k: _coerce(spec_cls, k, v) for k, v in data.items()})


def from_dict(data: dict[str, Any]) -> Scenario:
    """Inverse of :meth:`Scenario.to_dict`; unknown keys raise ``TypeError``."""
    allowed = {"name", *_SECTIONS}
    unknown = sorted(set(data) - allowed)
    if unknown:
        raise TypeError(f"unknown Scenario key(s) {unknown}; allowed: {sorted(allowed)}")
    kwargs: dict[str, Any] = {"name": data.get("name", "custom")}
    for section, cls in _SECTIONS.items():
        if section in data:
            kwargs[section] = _build_section(cls, data[section])
    return Scenario(**kwargs)


def from_json(text: str) -> Scenario:
    return from_dict(json.loads(text))


def from_yaml(text: str) -> Scenario:
    import yaml

    return from_dict(yaml.safe_load(text))


def field_names() -> dict[str, str]:
    """Map every overridable bare field name to its section."""
    out: dict[str, str] = {}
    for section, cls in _SECTIONS.items():
        for f in fields(cls):
            assert f.name not in out, f"field name {f.name} is not unique"
            out[f.name] = section
    return out


_FIELD_SECTION = field_names()


def _apply_overrides(base: Scenario, overrides: dict[str, Any]) -> Scenario:
    unknown = sorted(k for k in overrides if k not in _FIELD_SECTION and k not in _SECTIONS)
    if unknown:
        raise TypeError(
            f"unknown scenario field(s) {unknown}; allowed: "
            f"{sorted([*_SECTIONS, *_FIELD_SECTION])}"
        )
    per_section: dict[str, dict[str, Any]] = {}
    whole: dict[str, Any] = {}
    for key, value in overrides.items():
        if key in _SECTIONS:
            whole[key] = value
        else:
            per_section.setdefault(_FIELD_SECTION[key], {})[key] = value
    new = {}
    for section, value in whole.items():
        cls = _SECTIONS[section]
        if isinstance(value, dict):  # a partial section: its fields on top of the current ones
            current = dataclasses.asdict(getattr(base, section))
            value = _build_section(cls, {**current, **value})
        elif not isinstance(value, cls):
            raise TypeError(f"{section}={value!r}; allowed: a {cls.__name__} or a dict of its "
                            f"fields {sorted(f.name for f in fields(cls))}")
        new[section] = value
    for section, vals in per_section.items():
        cls = _SECTIONS[section]
        current = new.get(section, getattr(base, section))
        new[section] = replace(current, **{k: _coerce(cls, k, v) for k, v in vals.items()})
    return replace(base, **new)


# ---------------------------------------------------------------------------
# validation


# Every numeric field's allowed interval (each element, for tuples). Numbers must be
# real and not NaN; an infinite bound is allowed only where the interval closes on it
# ("inf]"). Upper bounds keep memory and time sane; the cost checks in `validate` add
# what depends on several fields (cells, sensor window, steps, per-step travel).
RANGES: dict[str, str] = {
    "width": "(0, 1e4]", "height": "(0, 1e4]", "cell_size": "(0, 1e3]",
    "n_obstacles": "[0, 1e4]", "obstacle_size": "(0, 1e4]", "home": "[0, 1e4]",
    "home_radius": "(0, 1e4]", "dt": "(0, 1e3]", "max_time": "(0, 1e7]",
    "coverage_target": "(0, 1]", "crop_cells": "[3, 1001]",
    "n_robots": "[1, 64]", "max_robots": "[1, 64]",
    "ugv_speed": "(0, 1e3]", "uav_speed": "(0, 1e3]",
    "noise_std": "[0, 1e3]", "sensing_radius": "(0, 1e4]", "comm_radius": "[0, inf]",
    "n_tasks": "[0, 256]", "max_tasks": "[1, 256]", "required_robots": "[1, 64]",
    "total_required_max": "[1, 1e4]", "task_radius": "(0, 1e4]", "work": "[0, 1e7]",
    "task_reward": "[-1e9, 1e9]",
    "n_faults": "[0, 64]", "fault_factors": "[0, 1)", "fault_window": "[0, 1]",
    "hypotheses": "[0, 1]", "map_seed": "[0, 9.2e18]",
    "time_penalty": "[-1e9, 1e9]", "coverage_weight": "[-1e9, 1e9]",
    "task_weight": "[-1e9, 1e9]", "mission_bonus": "[-1e9, 1e9]",
}
PAIRS = ("n_obstacles", "obstacle_size", "home", "required_robots", "fault_window")
"""Tuple fields that are exactly (low, high) or (x, y); the other tuples are non-empty lists."""
OPTIONAL = {"layout": str, "total_required_max": int, "map_seed": int, "max_robots": int}
"""Fields whose default is None, and the type of their value (each row, for ``layout``)."""
MAX_CELLS = 1_000_000
"""Largest map, in cells (every robot holds its own copy)."""
MAX_MACRO_STEPS = 100_000
"""Largest ``macro_max_time / dt`` in macro mode (the steps one ``env.step()`` may run)."""
MAX_TEAM_CELLS = 20_000_000
"""Largest ``n_robots`` x cells (each robot's own map, sensed record and beliefs)."""
MAX_SENSING_CELLS = 100
"""Largest ``sensing_radius / cell_size``: the lidar window is (2 x that + 3)^2 cells a step."""
MAX_STEP_CELLS = 1_000
"""Largest travel in one step, in cells (motion is collision-checked every quarter cell)."""


def _check(cond: bool, msg: str) -> None:
    if not cond:
        raise ValueError(msg)


def _in_interval(v: float, interval: str) -> bool:
    lo_s, hi_s = (x.strip() for x in interval[1:-1].split(","))
    lo, hi = float(lo_s), float(hi_s)
    if math.isnan(v) or (math.isinf(v) and not (interval.endswith("inf]") and v > 0)):
        return False
    above = v >= lo if interval[0] == "[" else v > lo
    below = v <= hi if interval[-1] == "]" else v < hi
    return above and below


def _kind_of(default: Any, name: str) -> type:
    return OPTIONAL[name] if default is None else type(default)


def _check_value(name: str, value: Any, kind: type) -> None:
    """One scalar against its type and interval; ``TypeError``/``ValueError`` naming both."""
    if kind is bool:
        ok = isinstance(value, bool)
    elif kind is int:
        ok = isinstance(value, int) and not isinstance(value, bool)
    elif kind is float:
        ok = isinstance(value, int | float) and not isinstance(value, bool)
    else:
        ok = isinstance(value, kind)
    rng = RANGES.get(name)
    what = {bool: "a bool", int: "an int", float: "a number", str: "a string"}[kind]
    allowed = f"{what} in {rng}" if rng and kind in (int, float) else what
    if not ok:
        raise TypeError(f"{name}={value!r} ({type(value).__name__}); allowed: {allowed}")
    if rng and kind in (int, float) and not _in_interval(float(value), rng):
        raise ValueError(f"{name}={value!r}; allowed: {allowed}")


def _check_fields(s: Scenario) -> None:
    """Every field's type and range (``RANGES``), before anything is computed from them."""
    for section, cls in _SECTIONS.items():
        spec = getattr(s, section)
        if not isinstance(spec, cls):
            raise TypeError(f"{section}={spec!r}; allowed: a {cls.__name__}")
        defaults = cls()
        for f in fields(cls):
            value, default = getattr(spec, f.name), getattr(defaults, f.name)
            if value is None and default is None:
                continue
            if isinstance(default, tuple) or f.name == "layout":
                kind = _kind_of(default[0] if default else None, f.name)
                is_tuple = isinstance(value, tuple)
                n_ok = is_tuple and (len(value) == 2 if f.name in PAIRS else len(value) >= 1)
                if not n_ok:
                    shape = "a (low, high) pair" if f.name in PAIRS else "a non-empty list"
                    raise TypeError(f"{f.name}={value!r}; allowed: {shape} of "
                                    f"{kind.__name__} values"
                                    + (f" in {RANGES[f.name]}" if f.name in RANGES else ""))
                for v in value:
                    _check_value(f.name, v, kind)
            else:
                _check_value(f.name, value, _kind_of(default, f.name))


def _check_range(name: str, rng: tuple, lo: float, lo_name: str = "") -> None:
    bound = f"{lo_name}={lo!r}" if lo_name else repr(lo)
    _check(len(rng) == 2 and lo <= rng[0] <= rng[1],
           f"{name}={rng!r}; allowed: (low, high) with {bound} <= low <= high")


def _check_costs(s: Scenario, H: int, W: int) -> None:
    """Refuse up front what would need absurd memory or time."""
    w, r = s.world, s.robots
    _check(H * W <= MAX_CELLS, f"a map of {H}x{W} cells (width, height, cell_size = "
           f"{w.width}, {w.height}, {w.cell_size}); allowed: at most {MAX_CELLS} cells")
    _check(r.n_robots * H * W <= MAX_TEAM_CELLS, f"n_robots={r.n_robots!r} maps of {H}x{W} "
           f"cells; allowed: n_robots x cells at most {MAX_TEAM_CELLS}")
    limit = MAX_SENSING_CELLS * w.cell_size
    _check(r.sensing_radius <= limit, f"sensing_radius={r.sensing_radius!r} m; allowed: (0, "
           f"{limit:.6g}] m ({MAX_SENSING_CELLS} cells of cell_size={w.cell_size!r})")
    reach = max(r.ugv_speed, r.uav_speed) * w.dt + 6 * r.noise_std
    _check(reach <= MAX_STEP_CELLS * w.cell_size,
           f"one step moves up to {reach:.6g} m: max(ugv_speed={r.ugv_speed!r}, "
           f"uav_speed={r.uav_speed!r}) x dt={w.dt!r} + 6 x noise_std={r.noise_std!r}; "
           f"allowed: at most {MAX_STEP_CELLS} cells of cell_size={w.cell_size!r}")


def validate(s: Scenario) -> None:
    """Raise ``TypeError`` (wrong type) or ``ValueError`` (out of range) naming the field,
    the value and what is allowed: per field from ``RANGES``, then across fields."""
    _check_fields(s)
    w, r, t, f = s.world, s.robots, s.tasks, s.faults
    _check(w.prior in PRIORS, f"prior={w.prior!r}; allowed: {PRIORS}")
    _check(w.map_view in MAP_VIEWS, f"map_view={w.map_view!r}; allowed: {MAP_VIEWS}")
    _check(w.mission in MISSIONS, f"mission={w.mission!r}; allowed: {MISSIONS}")
    _check(w.depots in DEPOT_MODES, f"depots={w.depots!r}; allowed: {DEPOT_MODES}")
    _check(f.fault_clock in FAULT_CLOCKS, f"fault_clock={f.fault_clock!r}; allowed: {FAULT_CLOCKS}")
    _check(w.map_seed is None or (isinstance(w.map_seed, int) and w.map_seed >= 0),
           f"map_seed={w.map_seed!r}; allowed: None or an int >= 0")
    _check(t.progress in PROGRESS_MODES, f"progress={t.progress!r}; allowed: {PROGRESS_MODES}")
    _check(w.crop_cells % 2 == 1, f"crop_cells={w.crop_cells!r}; allowed: an odd int in "
           f"{RANGES['crop_cells']}")
    _check_range("n_obstacles", w.n_obstacles, 0)
    _check_range("obstacle_size", w.obstacle_size, w.cell_size, "cell_size")
    if w.layout is not None:
        _check(len(w.layout) >= 3 and all(len(row) == len(w.layout[0]) for row in w.layout),
               f"layout of {len(w.layout)} rows of lengths {sorted({len(r) for r in w.layout})}; "
               "allowed: at least 3 rows, all of the same length")
    if w.layout is None:  # a tiny cell_size makes the cell count overflow before rounding
        cells = (w.height / w.cell_size) * (w.width / w.cell_size)
        _check(math.isfinite(cells), f"a map of {cells:.6g} cells (width, height, cell_size = "
               f"{w.width}, {w.height}, {w.cell_size}); allowed: at most {MAX_CELLS} cells")
    H, W = s.grid_shape()
    _check(H >= 3 and W >= 3, f"a map of {H}x{W} cells (width, height, cell_size = "
           f"{w.width}, {w.height}, {w.cell_size}); allowed: at least 3x3 cells")
    _check_costs(s, H, W)
    if w.layout is not None:
        bad = sorted({c for row in w.layout for c in row} - set(".#HT"))
        _check(not bad, f"layout characters {bad}; allowed: ['.', '#', 'H', 'T']")
    hx, hy = w.home
    width, height = W * w.cell_size, H * w.cell_size
    _check(0 <= hx < width and 0 <= hy < height,
           f"home={w.home!r} is outside the map of width x height = {width} x {height} m; "
           "allowed: a point inside it")
    _check(len(r.kinds) >= 1 and all(k in KINDS for k in r.kinds),
           f"kinds={r.kinds!r}; allowed: each one of {KINDS}")
    n_layout_tasks = s.task_count()
    _check(n_layout_tasks <= t.max_tasks,
           f"{n_layout_tasks} tasks ({'T cells in layout' if w.layout else 'n_tasks'}) exceed "
           f"max_tasks={t.max_tasks}; allowed: n_tasks <= max_tasks")
    _check_range("required_robots", t.required_robots, 1)
    team = s.robot_kinds()
    need = t.required_robots[1] if t.progress == "simultaneous" else 1
    _check(need <= len(team),
           f"required_robots={t.required_robots!r} needs up to {need} robots but the team "
           f"has n_robots={len(team)}; allowed: required_robots high <= n_robots")
    if t.total_required_max is not None:
        _check(t.total_required_max >= t.required_robots[0] * n_layout_tasks,
               f"total_required_max={t.total_required_max!r} is below {n_layout_tasks} tasks "
               f"(n_tasks) x {t.required_robots[0]} robots (required_robots low); allowed: "
               "at least their product")
    _check(r.max_robots is None or r.max_robots >= r.n_robots,
           f"max_robots={r.max_robots!r} is below n_robots={r.n_robots!r}; allowed: None "
           "or an int >= n_robots")
    _check(0 <= f.n_faults <= r.n_robots,
           f"n_faults={f.n_faults!r}; allowed: [0, n_robots={r.n_robots}]")
    _check(0 <= f.fault_window[0] <= f.fault_window[1] <= 1,
           f"fault_window={f.fault_window!r}; allowed: (a, b) with 0 <= a <= b <= 1")
    _check(len(f.hypotheses) >= 1 and f.hypotheses[0] == 1.0
           and all(0 <= x <= 1 for x in f.hypotheses),
           f"hypotheses={f.hypotheses!r}; allowed: the first 1.0 (nominal), all in [0, 1]")


# ---------------------------------------------------------------------------
# presets: the seed's studies (DESIGN §8)

PRESETS: dict[str, Scenario] = {}


def _preset(name: str, **overrides: Any) -> None:
    PRESETS[name] = _apply_overrides(Scenario(name=name), overrides)


# Ch. 2.5 (L597): unknown maps, 3/5/8 robots, one task of actual length 1000
# steps done linearly by the robots present; α=β, γ=1 live in the planner.
_preset("explore", prior="unknown", n_robots=3, n_tasks=1, required_robots=(1, 1),
        progress="proportional", work=1000 * 0.5, dt=0.5, ugv_speed=2.0,
        max_time=1500.0, hypotheses=(1.0,), fault_factors=(0.5,))
# Ch. 3.8 (L837): 2 robots, 50x50 m, 5-15 unknown obstacles, <=7 tasks,
# particles 2/1/0.5 m/s, r_c 10 m, lidar 5 m, 0/1/2 faults. Faults strike "at random
# times" during the mission: early in max_time, since missions end well before it.
_preset("coverage", n_robots=2, n_obstacles=(5, 15), n_tasks=7, max_tasks=7,
        required_robots=(1, 2), ugv_speed=2.0, hypotheses=(1.0, 0.5, 0.25),
        fault_factors=(0.5, 0.25), max_time=900.0, fault_window=(0.02, 0.15))
# Ch. 4.6.1 (L1185): one task needing k robots, 10-20 obstacles, 3 m/s.
_preset("single_task", n_robots=3, n_obstacles=(10, 20), n_tasks=1,
        required_robots=(2, 3), ugv_speed=3.0, hypotheses=(1.0, 0.5, 0.25),
        max_time=600.0)
# Ch. 4.6.2 (L1218): unknown number of tasks, Σ req <= N.
_preset("multi_task", n_robots=5, n_obstacles=(10, 20), n_tasks=3,
        required_robots=(1, 2), total_required_max=5, ugv_speed=3.0,
        hypotheses=(1.0, 0.5, 0.25), max_time=600.0)
# Ch. 4.6.3 (L1240): UAV 6 m/s + UGV 2 m/s, 3 particles (nominal, -40 %, -80 %);
# faults early enough (12-90 s) to strike during a mission.
_preset("hetero", n_robots=4, kinds=("uav", "ugv"), uav_speed=6.0, ugv_speed=2.0,
        n_obstacles=(5, 15), n_tasks=3, required_robots=(1, 2), total_required_max=4,
        hypotheses=(1.0, 0.6, 0.2), fault_factors=(0.6, 0.2), max_time=600.0,
        fault_window=(0.02, 0.15))
# Ch. 5.4 (L1508): the open mTSP. Tasks known a priori, visiting completes them, 5 m/s,
# |B| = 3 particles at 100/80/60 % (L1515), r_c 5 m, faults slow a robot to 80 % or 60 %
# or stop it, striking while tours are under way (a fraction of the estimated makespan);
# each robot has its own start and end depot. ``mtsp`` draws a fresh instance per episode
# seed; the four settings of L1509 fix their instance by ``map_seed`` (two 30x30 maps with
# 10 tasks, 90x90 with 30, 150x150 with 50) while faults and noise follow the episode seed.
_MTSP = dict(n_robots=3, width=30.0, height=30.0, n_obstacles=(0, 0), n_tasks=10,
             max_tasks=10, required_robots=(1, 1), work=0.0, task_radius=1.0,
             known_a_priori=True, coverage_required=False, ugv_speed=5.0, comm_radius=5.0,
             hypotheses=(1.0, 0.8, 0.6), fault_factors=(0.8, 0.6, 0.0), n_faults=1,
             mission="open_mtsp", depots="random", fault_clock="makespan_estimate",
             fault_window=(0.1, 0.7), max_time=300.0)
_preset("mtsp", **_MTSP)
_preset("mtsp_30a", **{**_MTSP, "map_seed": 1001})
_preset("mtsp_30b", **{**_MTSP, "map_seed": 1002})
_preset("mtsp_90", **{**_MTSP, "width": 90.0, "height": 90.0, "cell_size": 2.0, "n_tasks": 30,
                      "max_tasks": 30, "max_time": 600.0, "map_seed": 1003})
_preset("mtsp_150", **{**_MTSP, "width": 150.0, "height": 150.0, "cell_size": 3.0,
                       "n_tasks": 50, "max_tasks": 50, "max_time": 900.0, "map_seed": 1004})
MTSP_SETTINGS = ("mtsp_30a", "mtsp_30b", "mtsp_90", "mtsp_150")
"""The seed's four mTSP map/task settings (L1509–L1512)."""

# A training recipe that learns on a laptop (issue 6): multi_task shrunk to 3 robots on 20x20 m.
_preset("laptop", n_robots=3, width=20.0, height=20.0, n_obstacles=(2, 5),
        obstacle_size=(2.0, 5.0), n_tasks=2, max_tasks=2, required_robots=(1, 2),
        total_required_max=3, ugv_speed=3.0, hypotheses=(1.0, 0.5, 0.25), max_time=200.0)

DEFAULT_PRESET = "multi_task"


def parse_overrides(items: list[str]) -> dict[str, Any]:
    """Command-line ``FIELD=VALUE`` strings as :func:`make_scenario` overrides: each VALUE
    a Python literal (``n_robots=5``, ``hypotheses=(1.0, 0.5)``), else the string itself
    (``progress=proportional``)."""
    import ast

    out: dict[str, Any] = {}
    for item in items:
        key, _, val = item.partition("=")
        try:
            out[key] = ast.literal_eval(val)
        except (ValueError, SyntaxError):
            out[key] = val
    return out


def make_scenario(scenario: str | Scenario | dict | None = None, **overrides: Any) -> Scenario:
    """Resolve a preset name, a ``Scenario`` or a dict, then apply overrides.

    >>> make_scenario("hetero", n_robots=6).robots.n_robots
    6
    """
    if scenario is None:
        scenario = DEFAULT_PRESET
    if isinstance(scenario, str):
        if scenario not in PRESETS:
            raise ValueError(f"unknown scenario preset {scenario!r}; allowed: {sorted(PRESETS)}")
        base = PRESETS[scenario]
    elif isinstance(scenario, Scenario):
        base = scenario
    elif isinstance(scenario, dict):
        base = from_dict(scenario)
    else:
        raise TypeError(f"scenario must be a preset name, Scenario or dict, got {type(scenario)}")
    return _apply_overrides(base, overrides) if overrides else base
