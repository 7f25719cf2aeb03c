"""The actor networks a ``train/mappo.py`` / ``train/imitate.py`` checkpoint can hold.

Every actor reads the *flat* observation (:func:`epizoo.policies.learned.flatten_obs`:
every key but ``action_mask``, in sorted key order, each flattened) and returns one logit
per macro, so the trainers, the recorded imitation data and ``LearnedPolicy`` are the
same whatever the architecture. The checkpoint's ``policy`` record names it (``arch``;
records without one are MLPs) and :func:`build_actor` rebuilds it from that record.

- ``"mlp"``: :func:`build_mlp` over the whole flat observation;
- ``"conv"``: :class:`epizoo.policies.map_conv.MapConvActor`, a small CNN over the
  robot's own ``map`` (free, occupied and unknown cells, and the robot's own cell, as
  four channels), its features beside the other keys, then the MLP;
- ``"mlp_kinds"``, ``"conv_kinds"``: the same trunks with one output head per robot kind
  (:class:`epizoo.policies.kind_heads.KindHeads`), the robot's own kind (its ``self``
  one-hot) choosing the head.

Importing this module needs no torch (the optional ``train`` extra); building an actor does.
"""

from __future__ import annotations

import math
from typing import Any

from epizoo.config import KINDS

ARCHS = ("mlp", "conv", "mlp_kinds", "conv_kinds")
"""Actor architectures (``--arch`` of ``train/mappo.py`` and ``train/imitate.py``)."""


def build_mlp(n_in: int, n_out: int, hidden: int, layers: int):
    """``layers`` hidden layers of ``hidden`` units (Tanh), then a linear head."""
    from torch import nn

    mods: list[nn.Module] = []
    width = n_in
    for _ in range(layers):
        mods += [nn.Linear(width, hidden), nn.Tanh()]
        width = hidden
    mods.append(nn.Linear(width, n_out))
    return nn.Sequential(*mods)


def flat_spans(keys: list[str], shapes: dict[str, tuple[int, ...]]
               ) -> dict[str, tuple[int, int]]:
    """``{key: (start, stop)}``: the columns of each key in the flat observation
    (``keys`` in the order :func:`epizoo.policies.learned.flatten_obs` lays them out)."""
    spans, at = {}, 0
    for k in keys:
        n = math.prod(shapes[k])
        spans[k], at = (at, at + n), at + n
    return spans


def arch_of(meta: dict[str, Any]) -> str:
    """The architecture a ``policy`` record names (``"mlp"`` for records from before
    ``arch`` existed), or ``ValueError`` naming it and the allowed ones."""
    arch = meta.get("arch", "mlp")
    if arch not in ARCHS:
        raise ValueError(f"actor architecture {arch!r}; allowed: {list(ARCHS)}")
    return arch


def build_actor(meta: dict[str, Any]):
    """The actor a ``policy`` record describes (``obs_keys``, ``obs_shapes``,
    ``obs_dim``, ``n_actions``, ``hidden``, ``layers``, ``arch``), freshly initialised."""
    arch = arch_of(meta)
    trunk_arch, kinds = arch.removesuffix("_kinds"), arch.endswith("_kinds")
    n_kinds = len(KINDS) if kinds else 1
    n_out = meta["n_actions"] * n_kinds
    if trunk_arch == "mlp":
        trunk = build_mlp(meta["obs_dim"], n_out, meta["hidden"], meta["layers"])
    else:
        from epizoo.policies.map_conv import MapConvActor  # torch: the optional train extra

        full_map = meta.get("scenario", {}).get("world", {}).get("map_view", "full") == "full"
        trunk = MapConvActor(list(meta["obs_keys"]),
                             {k: tuple(v) for k, v in meta["obs_shapes"].items()},
                             n_out, meta["hidden"], meta["layers"], own_cell=full_map)
    if not kinds:
        return trunk
    from epizoo.policies.kind_heads import KindHeads

    return KindHeads(trunk, meta["n_actions"], _kind_start(meta, arch), n_kinds)


def _kind_start(meta: dict[str, Any], arch: str) -> int:
    """Column of the flat observation where the robot's kind one-hot starts (``self``'s
    third value, after ``x, y``: ``epizoo.envs.observations``)."""
    keys, shapes = list(meta["obs_keys"]), meta["obs_shapes"]
    start, stop = flat_spans(keys, shapes).get("self", (0, 0))
    if stop - start < 2 + len(KINDS):
        raise ValueError(f"arch {arch!r} needs the 'self' key (x, y, then the kind one-hot);"
                         f" this layout has { {k: tuple(shapes[k]) for k in keys} }")
    return start + 2
