"""Study files: what to sweep, validated completely before any episode runs.

A study is a YAML mapping::

    name: multi_task                 # results go to <out>/<name>.jsonl
    env_id: epizoo/gossip-v0         # optional; the env the study runs (default gossip-v0)
    description: Ch. 4.6.2 ...       # free text
    scenario: multi_task             # preset name (epizoo.config.PRESETS)
    overrides: {max_time: 600}       # scenario fields applied to every cell
    grid:                            # cartesian product over any scenario fields
      n_robots: [2, 3, 5, 8]
      n_faults: [0, 1, 2]
    cells:                           # or/and explicit cells (each a dict of fields),
      - {n_robots: 2, required_robots: [2, 2]}   # crossed with the grid
    seeds: 15                        # episode seeds 0..14, or a list [3, 7, ...]
    repetitions: 1                   # extra independent episodes per seed
    policies:                        # registry names (epizoo.policies.names())
      - del
      - {name: del, params: {patience: 30}, label: del-p30}
    env: {belief_order: 1}           # env arguments (belief_order, macro_max_time, ...)
    max_time: null                   # optional hard cap on simulated seconds

A seed fixes the whole episode (map, tasks, faults, noise), so ``seeds: 15``
is "15 maps". Repetition ``r > 0`` of seed ``s`` runs episode seed
``s + 1_000_003 * r`` (another draw of everything). Each (cell, policy, seed,
repetition) is one *job* with a stable ``job_id``.
"""

from __future__ import annotations

import hashlib
import itertools
import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from epizoo.config import PRESETS, Scenario

STUDY_KEYS = ("name", "description", "env_id", "scenario", "overrides", "grid", "cells", "seeds",
              "repetitions", "policies", "env", "max_time")
DEFAULT_ENV_ID = "epizoo/gossip-v0"
POLICY_KEYS = ("name", "params", "label")
ENV_KEYS = ("belief_order", "observation_level", "macro_max_time", "max_cycles")
CONVERGE_ENV_KEYS = ("observation_level", "max_cycles")
REPETITION_STRIDE = 1_000_003
STUDIES_DIR = Path(__file__).resolve().parent / "studies"


class StudyError(ValueError):
    """A study file that cannot run; the message names the bad key and what is allowed."""


@dataclass(frozen=True)
class PolicyEntry:
    name: str
    params: dict[str, Any] = field(default_factory=dict)
    label: str = ""

    @property
    def display(self) -> str:
        return self.label or self.name


@dataclass(frozen=True)
class Job:
    """One episode of a study: a grid cell, a policy and an episode seed."""

    study: str
    policy: str
    label: str
    params: dict[str, Any]
    cell: dict[str, Any]
    seed: int
    repetition: int
    scenario: dict[str, Any]  # fully resolved (Scenario.to_dict), policy overrides applied
    env: dict[str, Any]
    max_time: float | None
    env_id: str = DEFAULT_ENV_ID  # not part of job_id: existing results keep their ids

    @property
    def episode_seed(self) -> int:
        return self.seed + REPETITION_STRIDE * self.repetition

    @property
    def job_id(self) -> str:
        key = {"study": self.study, "policy": self.policy, "label": self.label,
               "params": self.params, "cell": self.cell, "seed": self.seed,
               "repetition": self.repetition}
        blob = json.dumps(key, sort_keys=True, default=str).encode()
        return hashlib.sha1(blob).hexdigest()[:16]


@dataclass(frozen=True)
class Study:
    name: str
    description: str
    scenario: str
    overrides: dict[str, Any]
    cells: list[dict[str, Any]]
    seeds: list[int]
    repetitions: int
    policies: list[PolicyEntry]
    env: dict[str, Any]
    max_time: float | None
    env_id: str = DEFAULT_ENV_ID

    def jobs(self) -> list[Job]:
        """Every job, in a fixed order (cell, policy, seed, repetition)."""
        from epizoo.policies import policy_class
        from epizoo.registration import env_api

        make = env_api(self.env_id).make_scenario
        out = []
        for cell in self.cells:
            base = make(self.scenario, **{**self.overrides, **cell})
            for p in self.policies:
                spec = base.replace(**policy_class(p.name).scenario_overrides)
                resolved = spec.to_dict()
                for seed in self.seeds:
                    for rep in range(self.repetitions):
                        out.append(Job(self.name, p.name, p.display, dict(p.params), dict(cell),
                                       int(seed), rep, resolved, dict(self.env), self.max_time,
                                       self.env_id))
        return out


def resolve_path(study: str | Path) -> Path:
    """A study file path, or the bare name of a shipped study (``smoke``)."""
    p = Path(study)
    if p.exists():
        return p
    shipped = STUDIES_DIR / f"{p.stem}.yaml"
    if p.suffix in ("", ".yaml") and shipped.exists() and p.parent == Path("."):
        return shipped
    raise StudyError(f"no study file {str(study)!r}; shipped studies: {shipped_names()}")


def shipped_names() -> list[str]:
    return sorted(f.stem for f in STUDIES_DIR.glob("*.yaml"))


def load_study(path: str | Path) -> Study:
    """Read and fully validate a study file (see the module docstring)."""
    p = resolve_path(path)
    try:
        data = yaml.safe_load(p.read_text())
    except yaml.YAMLError as e:
        raise StudyError(f"{p}: not valid YAML: {e}") from e
    return parse_study(data, source=str(p))


def parse_study(data: Any, source: str = "<study>") -> Study:
    if not isinstance(data, dict):
        raise StudyError(f"{source}: a study is a mapping with keys {list(STUDY_KEYS)}")
    _no_unknown(data, STUDY_KEYS, f"{source}: study")
    for key in ("name", "scenario", "policies"):
        if key not in data:
            raise StudyError(f"{source}: missing required key {key!r}")
    name = data["name"]
    if not isinstance(name, str) or not name or "/" in name:
        raise StudyError(f"{source}: name={name!r}; allowed: a non-empty string without '/'")
    from epizoo.registration import ENV_IDS, env_api

    env_id = data.get("env_id", DEFAULT_ENV_ID)
    if env_id not in ENV_IDS:
        raise StudyError(f"{source}: env_id={env_id!r}; allowed: {sorted(ENV_IDS)}")
    presets = PRESETS if env_id == DEFAULT_ENV_ID else env_api(env_id).presets
    if data["scenario"] not in presets:
        raise StudyError(f"{source}: scenario={data['scenario']!r}; allowed: {sorted(presets)}")
    overrides = _mapping(data.get("overrides"), f"{source}: overrides")
    env = _mapping(data.get("env"), f"{source}: env")
    _no_unknown(env, ENV_KEYS if env_id == DEFAULT_ENV_ID else CONVERGE_ENV_KEYS,
                f"{source}: env")
    cells = _cells(data.get("grid"), data.get("cells"), source)
    seeds = _seeds(data.get("seeds", 1), source)
    reps = data.get("repetitions", 1)
    if not isinstance(reps, int) or isinstance(reps, bool) or reps < 1:
        raise StudyError(f"{source}: repetitions={reps!r}; allowed: an int >= 1")
    max_time = data.get("max_time")
    if max_time is not None and not (isinstance(max_time, int | float) and max_time > 0):
        raise StudyError(f"{source}: max_time={max_time!r}; allowed: null or seconds > 0")
    policies = _policies(data["policies"], source, env_id)
    study = Study(name, str(data.get("description", "")), data["scenario"], overrides, cells,
                  seeds, reps, policies, env, None if max_time is None else float(max_time),
                  env_id)
    _check_cells(study, source)
    return study


def _no_unknown(d: dict, allowed: tuple[str, ...], where: str) -> None:
    bad = sorted(str(k) for k in d if k not in allowed)
    if bad:
        raise StudyError(f"{where}: unknown key(s) {bad}; allowed: {list(allowed)}")


def _mapping(value: Any, where: str) -> dict[str, Any]:
    if value is None:
        return {}
    if not isinstance(value, dict):
        raise StudyError(f"{where} must be a mapping, got {value!r}")
    return {str(k): _tuples(v) for k, v in value.items()}


def _tuples(v: Any) -> Any:
    """YAML lists become tuples: scenario fields such as ``required_robots`` are tuples."""
    return tuple(_tuples(x) for x in v) if isinstance(v, list) else v


def _cells(grid: Any, cells: Any, source: str) -> list[dict[str, Any]]:
    grid = _mapping(grid, f"{source}: grid")
    for k, values in grid.items():
        if not isinstance(values, tuple) or not values:
            raise StudyError(f"{source}: grid.{k}={values!r}; allowed: a non-empty list")
    product = [dict(zip(grid, combo, strict=True)) for combo in itertools.product(*grid.values())]
    if cells is None:
        return product
    if not isinstance(cells, list) or not cells:
        raise StudyError(f"{source}: cells={cells!r}; allowed: a non-empty list of mappings")
    explicit = [_mapping(c, f"{source}: cells[{i}]") for i, c in enumerate(cells)]
    return [{**g, **c} for c in explicit for g in product]


def _seeds(value: Any, source: str) -> list[int]:
    if isinstance(value, int) and not isinstance(value, bool) and value >= 1:
        return list(range(value))
    if (isinstance(value, list) and value
            and all(isinstance(s, int) and not isinstance(s, bool) and s >= 0 for s in value)
            and len(set(value)) == len(value)):
        return [int(s) for s in value]
    raise StudyError(f"{source}: seeds={value!r}; allowed: a count >= 1 or a list of distinct "
                     "ints >= 0")


def _policies(value: Any, source: str, env_id: str = DEFAULT_ENV_ID) -> list[PolicyEntry]:
    from epizoo.policies import names, policy_class

    if not isinstance(value, list) or not value:
        raise StudyError(f"{source}: policies={value!r}; allowed: a non-empty list")
    out = []
    for i, entry in enumerate(value):
        entry = {"name": entry} if isinstance(entry, str) else entry
        if not isinstance(entry, dict):
            raise StudyError(f"{source}: policies[{i}]={entry!r}; allowed: a name or a mapping")
        _no_unknown(entry, POLICY_KEYS, f"{source}: policies[{i}]")
        name = entry.get("name")
        if name not in names():
            raise StudyError(f"{source}: policies[{i}]: unknown policy {name!r}; "
                             f"allowed: {names()}")
        if policy_class(name).env_id != env_id:
            raise StudyError(f"{source}: policies[{i}]: {name!r} plays "
                             f"{policy_class(name).env_id!r}, the study runs {env_id!r}")
        params = _mapping(entry.get("params"), f"{source}: policies[{i}].params")
        allowed = policy_class(name).parameters()
        _no_unknown(params, tuple(allowed), f"{source}: policies[{i}] ({name}) params")
        out.append(PolicyEntry(name, params, str(entry.get("label", ""))))
    labels = [p.display for p in out]
    if len(set(labels)) != len(labels):
        raise StudyError(f"{source}: policies {labels} repeat a label; give each a 'label'")
    return out


def _check_cells(study: Study, source: str) -> None:
    """Resolve every cell's scenario now, so an impossible one fails before any episode."""
    from epizoo.policies import policy_class
    from epizoo.registration import env_api

    api = env_api(study.env_id)
    try:
        first = api.make_scenario(study.scenario, **{**study.overrides, **study.cells[0]})
    except (TypeError, ValueError) as e:
        raise StudyError(f"{source}: cell {study.cells[0]} (with overrides "
                         f"{study.overrides}): {e}") from e
    for p in study.policies:  # env arguments against each policy's action mode
        cls = policy_class(p.name)
        try:
            api.env_class(first.replace(**cls.scenario_overrides),
                          action_mode=cls.action_mode, **study.env)
        except (TypeError, ValueError) as e:
            raise StudyError(f"{source}: env {study.env} for policy {p.name!r}: {e}") from e
    for cell in study.cells:
        try:
            spec: Scenario = api.make_scenario(study.scenario, **{**study.overrides, **cell})
            for p in study.policies:
                cls = policy_class(p.name)
                cls("robot_0", spec.replace(**cls.scenario_overrides), **p.params)
        except (TypeError, ValueError) as e:
            raise StudyError(f"{source}: cell {cell} (with overrides {study.overrides}): {e}") \
                from e
