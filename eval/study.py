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

A relative file path among a policy's parameters (``learned``'s ``checkpoint``,
``sb3``'s ``path``: the class's ``path_params``) is relative to the study file's
folder, so a study runs from any current directory; the job id keeps the path
as written.

A seed fixes the whole episode (map, tasks, faults, noise), so ``seeds: 15``
is "15 maps". Repetition ``r > 0`` of seed ``s`` runs episode seed
``s + 1_000_003 * r`` (another draw of everything). Every problem of a study
(keys, values, every cell's scenario, env and policies) is reported at once, in
one :class:`StudyError`. Each (cell, policy, seed,
repetition) is one *job* with a stable ``job_id``, a hash of everything that
defines its episode (resolved scenario, env arguments and ``max_time`` included).
"""

from __future__ import annotations

import hashlib
import itertools
import json
import math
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
    base_dir: str = ""  # the study file's folder: where relative path parameters start

    def policy_params(self) -> dict[str, Any]:
        """``params`` with relative path parameters joined to ``base_dir``."""
        return resolve_path_params(self.name, self.params, self.base_dir)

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
    base_dir: str = ""  # not part of job_id: the same study resumes from any checkout
    env_id: str = DEFAULT_ENV_ID  # not part of job_id: existing results keep their ids

    def policy_params(self) -> dict[str, Any]:
        """The parameters to build the policy with (relative paths joined to ``base_dir``)."""
        return resolve_path_params(self.policy, self.params, self.base_dir)

    @property
    def episode_seed(self) -> int:
        return self.seed + REPETITION_STRIDE * self.repetition

    @property
    def job_id(self) -> str:
        """Hash of everything that defines the episode: editing any of it reruns the job.

        The resolved scenario (preset, overrides, cell and policy overrides
        applied), the env arguments and ``max_time`` are in it, so a study whose
        scenario was edited does not resume from rows of the old one.
        """
        key = {"study": self.study, "policy": self.policy, "label": self.label,
               "params": self.params, "cell": self.cell, "seed": self.seed,
               "repetition": self.repetition, "scenario": self.scenario, "env": self.env,
               "max_time": self.max_time}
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
                                       base_dir=p.base_dir, env_id=self.env_id))
        return out


def resolve_path_params(policy: str, params: dict[str, Any], base_dir: str) -> dict[str, Any]:
    """``params`` with ``policy``'s relative path parameters joined to ``base_dir``."""
    from epizoo.policies import policy_class

    out = dict(params)
    if not base_dir:
        return out
    for key in policy_class(policy).path_params:
        value = out.get(key)
        if isinstance(value, str) and value and not Path(value).is_absolute():
            out[key] = str(Path(base_dir) / value)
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


MAX_SEEDS = 100_000
MAX_REPETITIONS = 1_000
MAX_JOBS = 1_000_000


def load_study(path: str | Path, build_policies: bool = True) -> Study:
    """Read and fully validate a study file (see the module docstring).

    ``build_policies=False`` skips constructing each policy (which loads learned
    models, so needs torch and the files): for listing studies, not for running them.
    """
    p = resolve_path(path)
    if not p.is_file():
        raise StudyError(f"{p}: not a file; allowed: a YAML study file")
    try:
        data = yaml.safe_load(p.read_text(encoding="utf-8"))
    except UnicodeDecodeError as e:
        raise StudyError(f"{p}: not a text (UTF-8) file: {e}") from e
    except OSError as e:
        raise StudyError(f"{p}: cannot be read: {e}") from e
    except yaml.YAMLError as e:
        raise StudyError(f"{p}: not valid YAML: {e}") from e
    return parse_study(data, source=str(p), base_dir=str(p.resolve().parent),
                       build_policies=build_policies)


class _Problems:
    """Collects every problem of a study, so they are all reported at once."""

    def __init__(self, source: str) -> None:
        self.source, self.items = source, []

    def check(self, f, *args, default=None):
        """``f(*args)``, or ``default`` with its StudyError recorded."""
        try:
            return f(*args)
        except StudyError as e:
            self.items.append(str(e).removeprefix(f"{self.source}: "))
            return default

    def add(self, msg: str) -> None:
        self.items.append(msg)

    def raise_any(self) -> None:
        if len(self.items) == 1:
            raise StudyError(f"{self.source}: {self.items[0]}")
        if self.items:
            raise StudyError(f"{self.source}: {len(self.items)} problems:\n"
                             + "\n".join(f"  - {m}" for m in self.items))


def parse_study(data: Any, source: str = "<study>", base_dir: str = "",
                build_policies: bool = True) -> Study:
    """Validate a study mapping completely; every problem is in the one ``StudyError``.

    ``base_dir`` is where relative path parameters start (empty: the current directory);
    ``build_policies`` as in :func:`load_study`.
    """
    if not isinstance(data, dict):
        raise StudyError(f"{source}: a study is a mapping with keys {list(STUDY_KEYS)}")
    bad = _Problems(source)
    bad.check(_no_unknown, data, STUDY_KEYS, f"{source}: study")
    for key in ("name", "scenario", "policies"):
        if key not in data:
            bad.add(f"missing required key {key!r}")
    name = data.get("name", "")
    if "name" in data and (not isinstance(name, str) or not name or "/" in name):
        bad.add(f"name={name!r}; allowed: a non-empty string without '/'")
    from epizoo.registration import ENV_IDS, env_api

    env_id = data.get("env_id", DEFAULT_ENV_ID)
    env_id_ok = isinstance(env_id, str) and env_id in ENV_IDS
    if not env_id_ok:
        bad.add(f"env_id={env_id!r}; allowed: {sorted(ENV_IDS)}")
        env_id = DEFAULT_ENV_ID
    presets = PRESETS if env_id == DEFAULT_ENV_ID else env_api(env_id).presets
    scenario = data.get("scenario")
    scenario_ok = env_id_ok and isinstance(scenario, str) and scenario in presets
    if "scenario" in data and env_id_ok and not scenario_ok:
        bad.add(f"scenario={scenario!r}; allowed: {sorted(presets)}")
    overrides = bad.check(_mapping, data.get("overrides"), f"{source}: overrides", default={})
    env = bad.check(_mapping, data.get("env"), f"{source}: env", default={})
    env_keys = ENV_KEYS if env_id == DEFAULT_ENV_ID else CONVERGE_ENV_KEYS
    env_ok = bad.check(_no_unknown, env, env_keys, f"{source}: env", default=False) is None
    cells = bad.check(_cells, data.get("grid"), data.get("cells"), source, default=None)
    seeds = bad.check(_seeds, data.get("seeds", 1), source, default=[0])
    reps = data.get("repetitions", 1)
    if (not isinstance(reps, int) or isinstance(reps, bool)
            or not 1 <= reps <= MAX_REPETITIONS):
        bad.add(f"repetitions={reps!r}; allowed: an int in [1, {MAX_REPETITIONS}]")
        reps = 1
    max_time = data.get("max_time")
    if max_time is not None and not (isinstance(max_time, int | float)
                                     and not isinstance(max_time, bool)
                                     and math.isfinite(max_time) and max_time > 0):
        bad.add(f"max_time={max_time!r}; allowed: null or a finite number of seconds > 0")
        max_time = None
    policies = bad.check(_policies, data.get("policies"), source, base_dir, env_id,
                         default=None) \
        if "policies" in data else None
    n_jobs = len(cells or [{}]) * len(policies or [None]) * len(seeds) * reps
    if n_jobs > MAX_JOBS:
        bad.add(f"{n_jobs} episodes (cells x policies x seeds x repetitions); allowed: at most "
                f"{MAX_JOBS}")
    if policies and seeds and build_policies:  # reads checkpoints (torch), like building
        for msg in _seen_seeds(policies, seeds, reps):
            bad.add(msg)
    if scenario_ok and cells is not None and policies and env_ok:
        study = Study(name, str(data.get("description", "")), scenario, overrides, cells,
                      seeds, reps, policies, env, None if max_time is None else float(max_time),
                      env_id)
        for msg in _cell_problems(study, source, build_policies):
            bad.add(msg)
    bad.raise_any()
    return study


def _seen_seeds(policies: list[PolicyEntry], seeds: list[int], reps: int) -> list[str]:
    """A learned policy evaluated on map seeds it was trained on (as its checkpoint records)."""
    from epizoo.policies import policy_class

    episodes = {s + REPETITION_STRIDE * r for s in seeds for r in range(reps)}
    out = []
    for p in policies:
        try:
            used = policy_class(p.name).training_seeds(p.policy_params())
        except (TypeError, ValueError):
            continue  # an unreadable checkpoint: building the policy names the problem
        clash = sorted(s for s in episodes if used is not None and s in used)
        if clash:
            out.append(f"policy {p.display!r} was trained on map seeds {used.start}.."
                       f"{used.stop - 1}, and the study's episode seeds (seed + "
                       f"{REPETITION_STRIDE} x repetition) {clash[:5]}"
                       f"{' ...' if len(clash) > 5 else ''} are among them; allowed: held-out "
                       "seeds outside that range")
    return out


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
    if isinstance(value, int) and not isinstance(value, bool) and 1 <= value <= MAX_SEEDS:
        return list(range(value))
    if (isinstance(value, list) and 0 < len(value) <= MAX_SEEDS
            and all(isinstance(s, int) and not isinstance(s, bool) and 0 <= s < 2**63
                    for s in value)
            and len(set(value)) == len(value)):
        return [int(s) for s in value]
    shown = value if not isinstance(value, list) or len(value) <= 10 else f"<{len(value)} items>"
    raise StudyError(f"{source}: seeds={shown!r}; allowed: a count in [1, {MAX_SEEDS}] or a "
                     f"list of at most {MAX_SEEDS} distinct ints >= 0")


def _policies(value: Any, source: str, base_dir: str = "",
              env_id: str = DEFAULT_ENV_ID) -> list[PolicyEntry]:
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
        out.append(PolicyEntry(name, params, str(entry.get("label", "")), base_dir))
    labels = [p.display for p in out]
    if len(set(labels)) != len(labels):
        raise StudyError(f"{source}: policies {labels} repeat a label; give each a 'label'")
    return out


def _cell_problems(study: Study, source: str, build_policies: bool = True) -> list[str]:
    """Build every cell's scenario, env and policies now, so none fails after episodes ran.

    Returns one message per failing (cell, policy); an env is built per cell and
    policy (its action mode and scenario overrides), so every cell is checked;
    ``build_policies=False`` skips constructing the policies (see :func:`load_study`).
    """
    from epizoo.policies import policy_class
    from epizoo.registration import env_api

    api = env_api(study.env_id)
    out: list[str] = []
    for cell in study.cells:
        where = f"cell {cell} (with overrides {study.overrides})"
        try:
            spec: Scenario = api.make_scenario(study.scenario, **{**study.overrides, **cell})
        except (TypeError, ValueError) as e:
            out.append(f"{where}: {e}")
            continue
        env_ok: dict[tuple, bool] = {}  # one env per action mode and scenario overrides
        for p in study.policies:
            cls = policy_class(p.name)
            key = (cls.action_mode, tuple(sorted(cls.scenario_overrides.items())))
            here = spec.replace(**cls.scenario_overrides)
            if key not in env_ok:
                try:
                    api.env_class(here, action_mode=cls.action_mode, **study.env)
                    env_ok[key] = True
                except (TypeError, ValueError) as e:
                    env_ok[key] = False
                    out.append(f"{where}: env {study.env} for policy {p.name!r}: {e}")
            if env_ok[key] and build_policies:
                try:
                    cls("robot_0", here, **p.policy_params())
                except (TypeError, ValueError) as e:
                    out.append(f"{where}: policy {p.display!r}: {e}")
    return out
