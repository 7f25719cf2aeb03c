"""A policy trained by ``train/mappo.py``, acting greedily from the observation alone.

    policy = LearnedPolicy.load("runs/laptop/final.pt", "robot_0", env.spec)
    team = make_team("learned", env, checkpoint="runs/laptop/final.pt")
    metrics = run_episode(env, team, seed=10_000)

The actor reads the flattened observation (every key but ``action_mask``, in
sorted key order, each flattened) and is shared by every robot (parameter
sharing): an MLP, or the map CNN of :mod:`epizoo.policies.actor_nets` (the
checkpoint's ``arch``). :func:`build_actor` and :func:`flatten_obs` are the very
functions the trainer uses, so a checkpoint needs no torchrl to be played.
The action is the argmax of the logits over the macros the mask allows.
torch is imported lazily (it is the optional ``train`` extra).

``sb3`` plays a ``train/sb3_ppo.py`` model the same way (parameter ``path``):
the observation is flattened as ``epizoo.wrappers.FlattenObservation`` does,
and a macro the mask forbids is replaced by ``epizoo.wrappers.fallback_action``
(SB3's PPO does not enforce masks). stable-baselines3 is imported lazily.

Safety: a ``train/mappo.py`` checkpoint is loaded with ``torch.load(...,
weights_only=True)``, so a crafted file cannot run code; a truncated or
corrupted one is refused with a ``ValueError`` naming the file. An SB3
``model.zip`` is different: SB3 stores its spaces and schedules as
cloudpickle, and loading one runs whatever it holds. **Load only ``model.zip``
files you trust** (the shipped ``docs/results/laptop_sb3/model.zip`` is one).

Both kinds record what they were trained on (the resolved scenario, the
observation shapes and the number of macros); loading one into a team whose
scenario differs, or acting on an observation of another shape, raises a
``ValueError`` naming both. Checkpoints from before this record existed
fall back to what they do hold (``train/mappo.py``: the preset and overrides
in ``args``; SB3: its observation and action spaces, with a warning that
the scenario cannot be checked).
"""

from __future__ import annotations

import os
import tempfile
import warnings
from collections.abc import Callable
from pathlib import Path
from typing import Any, ClassVar

import numpy as np

from epizoo.envs.macros import CONTINUE
from epizoo.policies.actor_nets import build_actor, build_mlp  # noqa: F401  (its old home)
from epizoo.policies.base import Policy, register
from epizoo.wrappers import fallback_action, flatten_observation

_MODELS: dict[str, Any] = {}
SB3_META_ATTR = "epizoo_meta"
"""Attribute of a saved SB3 model holding :func:`training_record` (JSON in ``model.zip``)."""


def save_atomic(path: str | os.PathLike, write: Callable[[Any], None]) -> None:
    """Call ``write(file)`` on a temporary file beside ``path``, fsync it, then rename it.

    A process killed mid-save leaves the previous ``path`` (or none), never a
    truncated one: ``os.replace`` is atomic on one filesystem.
    """
    path = Path(path)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as f:
            write(f)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def load_checkpoint(path: str | os.PathLike) -> dict[str, Any]:
    """A ``train/mappo.py`` checkpoint, read with ``weights_only=True`` (no code runs).

    Raises ``ValueError`` naming the file when it is missing, truncated,
    corrupted, holds objects other than tensors and plain containers, or
    lacks the ``policy``/``actor`` entries.
    """
    import pickle
    import zipfile

    import torch

    p = Path(path)
    if not p.is_file():
        raise ValueError(f"checkpoint {str(path)!r} does not exist or is not a file")
    try:
        ckpt = torch.load(p, map_location="cpu", weights_only=True)
    except (pickle.UnpicklingError, RuntimeError, EOFError, OSError, zipfile.BadZipFile,
            ValueError, AttributeError, ImportError, TypeError) as e:
        first = str(e).strip().splitlines()[0] if str(e).strip() else type(e).__name__
        raise ValueError(f"checkpoint {str(path)!r} cannot be loaded safely (truncated, "
                         f"corrupted or not a train/mappo.py checkpoint): {first}") from e
    missing = [k for k in ("policy", "actor") if not isinstance(ckpt, dict) or k not in ckpt]
    if missing:
        raise ValueError(f"checkpoint {str(path)!r} is not a train/mappo.py checkpoint: "
                         f"no {missing} entries")
    return ckpt


def training_record(spec: Any, obs_shapes: dict[str, tuple[int, ...]], n_actions: int
                    ) -> dict[str, Any]:
    """What a checkpoint stores about its env: resolved scenario, obs shapes, macro count."""
    return {"scenario": spec.to_dict(), "obs_shapes": {k: list(v) for k, v in obs_shapes.items()},
            "n_actions": int(n_actions)}


def trained_padded(scenario: dict[str, Any]) -> bool:
    """Whether a checkpoint's scenario record has ``max_robots`` set (its actor then fits
    every team size up to it)."""
    return scenario.get("robots", {}).get("max_robots") is not None


def scenario_differences(trained: dict[str, Any], spec: Any) -> list[str]:
    """``field: trained -> here`` for every scenario field that differs (the name aside);
    ``spec`` is a scenario or its ``to_dict()`` record.

    A policy trained with ``max_robots`` set plays any team size up to it (its layout
    does not depend on ``n_robots``): ``n_robots`` is then not compared, ``max_robots``
    is (and a scenario's own check keeps ``n_robots <= max_robots``)."""
    here = spec if isinstance(spec, dict) else spec.to_dict()
    out = []
    padded = trained_padded(trained)
    for section, fields_ in trained.items():
        if section == "name" or not isinstance(fields_, dict):
            continue
        for k, v in fields_.items():
            if padded and k == "n_robots":
                continue  # any size fits the padded layout
            now = here.get(section, {}).get(k, "<absent>")
            if now != v:
                out.append(f"{k}: {v!r} -> {now!r}")
    return out


def recorded_train_seeds(ckpt: dict[str, Any]) -> range | None:
    """The explicit map seeds a checkpoint's actor was trained on (``train/imitate.py``
    records them; a MAPPO run fine-tuned from one keeps that record), else None (MAPPO's
    own resets draw 63-bit seeds from the iteration seeds)."""
    record = ckpt.get("imitation") or ckpt["policy"].get("warm_start", {}).get("imitation")
    if not record:
        return None
    lo, hi = record["train_seeds"]
    return range(int(lo), int(hi))


def check_scenario(what: str, trained: dict[str, Any], spec: Any) -> None:
    """Refuse a team whose scenario differs from the one ``what`` was trained on."""
    diff = scenario_differences(trained, spec)
    if diff:
        raise ValueError(f"{what} was trained on scenario {trained.get('name')!r}; this team's "
                         f"scenario {spec.name!r} differs (trained -> here): "
                         + "; ".join(diff))


def check_shapes(what: str, trained: dict[str, tuple[int, ...]], n_actions: int,
                 obs: dict[str, Any]) -> None:
    """Refuse an observation whose keys or shapes differ from the trained ones."""
    here = {k: tuple(np.shape(v)) for k, v in obs.items() if k != "action_mask"}
    trained = {k: tuple(v) for k, v in trained.items()}
    n_here = int(np.shape(obs["action_mask"])[0])
    if here != trained or n_here != n_actions:
        raise ValueError(f"{what} was trained on observations {trained} with {n_actions} "
                         f"macros; this env gives {here} with {n_here} macros")


def flatten_obs(obs: dict[str, Any], keys: list[str], shapes: dict[str, tuple[int, ...]]):
    """Concatenate ``obs[k]`` for ``k`` in ``keys``, each flattened over its own ``shapes[k]``.

    Works on torch tensors with any leading batch dims (``[..., *shape]``) and on
    a single agent's numpy dict (no batch dims).
    """
    import torch

    parts = []
    for k in keys:
        x = torch.as_tensor(obs[k], dtype=torch.float32)
        parts.append(x.flatten(start_dim=x.ndim - len(shapes[k])) if shapes[k] else
                     x.unsqueeze(-1))
    return torch.cat(parts, dim=-1)


@register
class LearnedPolicy(Policy):
    """Greedy macro policy from a ``train/mappo.py`` checkpoint (parameter ``checkpoint``)."""

    name: ClassVar[str] = "learned"
    action_mode: ClassVar[str] = "macro"
    needs_view: ClassVar[bool] = False
    path_params: ClassVar[tuple[str, ...]] = ("checkpoint",)

    def __init__(self, agent: str, spec: Any, **params: Any) -> None:
        super().__init__(agent, spec, **params)
        path = self.params["checkpoint"]
        if not path:
            raise ValueError("policy 'learned' needs parameter checkpoint=<path to a "
                             "train/mappo.py checkpoint>")
        ckpt = load_checkpoint(path)
        meta = ckpt["policy"]
        what = f"checkpoint {str(path)!r}"
        padded = trained_padded(_trained_scenario(ckpt))
        if meta["n_agents"] != spec.robots.n_robots and not padded:
            raise ValueError(f"{what} was trained with {meta['n_agents']} robots; "
                             f"this team has {spec.robots.n_robots}")
        check_scenario(what, _trained_scenario(ckpt), spec)
        self.keys: list[str] = list(meta["obs_keys"])
        self.shapes = {k: tuple(v) for k, v in meta["obs_shapes"].items()}
        self.n_actions = int(meta["n_actions"])
        self._what, self._checked = what, False
        self.net = build_actor(meta)
        self.net.load_state_dict(ckpt["actor"])
        self.net.eval()

    @classmethod
    def parameters(cls) -> dict[str, Any]:
        return {"checkpoint": None}

    @classmethod
    def training_seeds(cls, params: dict[str, Any]) -> range | None:
        """The map seeds the checkpoint records (``train/imitate.py``), else ``None``."""
        path = params.get("checkpoint")
        if not path or not Path(path).is_file():
            return None  # the policy's own constructor names the missing file
        return recorded_train_seeds(load_checkpoint(path))

    @classmethod
    def load(cls, checkpoint: str, agent: str, spec: Any) -> LearnedPolicy:
        """The policy of ``agent`` (``"robot_i"``) in a team described by ``spec``."""
        return cls(agent, spec, checkpoint=str(checkpoint))

    def act(self, obs: dict[str, np.ndarray], view: Any) -> int:
        import torch

        if not self._checked:  # the env's spaces against the trained ones, once
            check_shapes(self._what, self.shapes, self.n_actions, obs)
            self._checked = True
        mask = np.asarray(obs["action_mask"]).astype(bool)
        if mask.sum() == 1:  # mid-macro: CONTINUE is the only valid action
            return int(np.flatnonzero(mask)[0])
        with torch.no_grad():
            logits = self.net(flatten_obs(obs, self.keys, self.shapes)).numpy()
        return int(np.argmax(np.where(mask, logits, -np.inf)))


def _trained_scenario(ckpt: dict[str, Any]) -> dict[str, Any]:
    """The resolved scenario a checkpoint was trained on (older ones: from their ``args``)."""
    if "scenario" in ckpt["policy"]:
        return ckpt["policy"]["scenario"]
    from epizoo.registration import env_api

    s = ckpt["args"]["scenario"]
    api = env_api(s.get("env_id", "epizoo/gossip-v0"))  # converge-v0 checkpoints name theirs
    return api.make_scenario(s["preset"], **s["overrides"]).to_dict()


def _load_model(path: str | os.PathLike):
    """A saved SB3 ``model.zip``, loaded once per process (a team shares it).

    SB3 unpickles parts of the file: load only trusted ones (module docstring).
    """
    from stable_baselines3 import PPO

    p = Path(path)
    if not p.is_file():
        raise ValueError(f"SB3 model {str(path)!r} does not exist or is not a file")
    key = str(p.resolve())
    if key not in _MODELS:
        try:
            _MODELS[key] = PPO.load(key, device="cpu")
        except Exception as e:  # zipfile, pickle, json, torch: all mean "not a model.zip"
            raise ValueError(f"SB3 model {str(path)!r} cannot be loaded (truncated, corrupted "
                             f"or not a train/sb3_ppo.py model.zip): {type(e).__name__}: {e}") \
                from e
    return _MODELS[key]


@register
class SB3Policy(Policy):
    """One robot acting with a trained SB3 model (shared by the team; deterministic).

    ``act`` flattens the ``Dict`` observation exactly as ``FlattenObservation``,
    calls ``model.predict(deterministic=True)`` and applies the same
    ``fallback_action`` as ``MaskFallback`` (``invalid_actions`` counts the
    replacements since ``reset``). Mid-macro (only ``CONTINUE`` valid) it returns
    ``CONTINUE`` without running the network, which is what the fallback would give.
    """

    name = "sb3"
    action_mode = "macro"
    needs_view = False
    path_params = ("path",)

    @classmethod
    def parameters(cls) -> dict[str, Any]:
        """``path``: the saved ``model.zip``; ``model``: an already loaded SB3 model."""
        return {"path": None, "model": None}

    def __init__(self, agent: str, spec, **params: Any) -> None:
        super().__init__(agent, spec, **params)
        model = self.params["model"]
        if model is None:
            if self.params["path"] is None:
                raise ValueError("SB3Policy needs path= (a saved model.zip) or model=")
            model = self._load(self.params["path"])
        self.model = model
        self.invalid_actions = 0
        self._what = f"SB3 model {self.params['path'] or 'given as model='!s}"
        record = getattr(model, SB3_META_ATTR, None)
        if record is not None:
            check_scenario(self._what, record["scenario"], spec)
        elif not getattr(model, "_epizoo_warned", False):
            warnings.warn(f"{self._what} records no training scenario (saved before epizoo "
                          "stored one): only its observation and action sizes are checked",
                          stacklevel=2)
            model._epizoo_warned = True
        self._record, self._checked = record, False

    @staticmethod
    def _load(path: str | os.PathLike):
        """The model behind ``path=`` (SB3 ``PPO``; :mod:`epizoo.policies.maskable` overrides)."""
        return _load_model(path)

    def reset(self, seed: int | None = None) -> None:
        """Forget the last episode (the policy itself is deterministic)."""
        super().reset(seed)
        self.invalid_actions = 0

    def act(self, obs: dict[str, np.ndarray], view: Any) -> int:
        """The macro id for this robot's observation (``view`` is ignored)."""
        mask = np.asarray(obs["action_mask"])
        if not self._checked:
            self._check_spaces(obs)
            self._checked = True
        if mask[CONTINUE] and mask.sum() == 1:
            return CONTINUE
        flat = flatten_observation(obs)
        action, _ = self.model.predict(flat, deterministic=True)
        action, replaced = fallback_action(mask, action)
        self.invalid_actions += int(replaced)
        return action

    def _check_spaces(self, obs: dict[str, np.ndarray]) -> None:
        """The observation against the trained shapes (or, for older models, sizes)."""
        if self._record is not None:
            check_shapes(self._what, self._record["obs_shapes"], self._record["n_actions"], obs)
            return
        n_flat = int(flatten_observation(obs).shape[0])
        want = tuple(self.model.observation_space.shape)
        n_act = int(self.model.action_space.n)
        n_here = int(np.shape(obs["action_mask"])[0])
        if want != (n_flat,) or n_act != n_here:
            raise ValueError(f"{self._what} was trained on flat observations of shape {want} "
                             f"with {n_act} macros; this env gives ({n_flat},) with "
                             f"{n_here} macros")
