"""The ``conv`` actor of :mod:`epizoo.policies.actor_nets`: a CNN over the robot's own map.

Why: the flat MLP sees a 50 x 50 ``multi_task`` map as 2,500 unrelated inputs; cloning
``del``, its training loss keeps falling while its validation accuracy stops at 83-84 %
(``docs/results/multi_size.md``). A convolution shares its weights across the map, so a
frontier or a corridor reads the same wherever it lies.
"""

from __future__ import annotations

import torch
from torch import nn

from epizoo.policies.actor_nets import build_mlp, flat_spans


class MapConvActor(nn.Module):
    """CNN over the ``map`` key, MLP over its features and every other key.

    The map (values -1 unknown, 0 free, 1 occupied) becomes three indicator
    channels, plus (``own_cell``, for a full map) a fourth marking the robot's own
    cell, read from ``self``'s ``x, y`` (fractions of the map's width and height;
    an egocentric crop is centred on the robot already). Three 3 x 3 convolutions of
    stride 2 (16, 32, 32 channels, ReLU) keep where things are (no pooling); their
    output, flattened, joins the other keys' values in the MLP of :func:`build_mlp`.
    """

    CHANNELS = (16, 32, 32)

    def __init__(self, keys: list[str], shapes: dict[str, tuple[int, ...]],
                 n_actions: int, hidden: int, layers: int, own_cell: bool = True) -> None:
        super().__init__()
        if "map" not in keys or len(shapes["map"]) != 2:
            raise ValueError(f"arch 'conv' needs a 2-D 'map' observation; this layout has "
                             f"{ {k: shapes[k] for k in keys} }")
        if own_cell and ("self" not in keys or shapes["self"][:1] < (2,)):
            raise ValueError("arch 'conv' with a full map needs the 'self' key (x, y "
                             "first) to mark the robot's own cell")
        spans = flat_spans(keys, shapes)
        self.map_start, self.map_shape = spans["map"][0], tuple(shapes["map"])
        self.self_start = spans.get("self", (0, 0))[0]
        self.own_cell = own_cell
        rest = [span for k, span in spans.items() if k != "map"]
        self.register_buffer("rest_index", torch.cat(
            [torch.arange(a, b) for a, b in rest]) if rest else torch.zeros(0, dtype=int),
            persistent=False)
        mods: list[nn.Module] = []
        width = 4 if own_cell else 3
        h, w = self.map_shape
        for c in self.CHANNELS:
            mods += [nn.Conv2d(width, c, 3, stride=2, padding=1), nn.ReLU()]
            width, h, w = c, (h + 1) // 2, (w + 1) // 2
        self.conv = nn.Sequential(*mods, nn.Flatten())
        self.head = build_mlp(width * h * w + len(self.rest_index), n_actions, hidden,
                              layers)

    def planes(self, x: torch.Tensor) -> torch.Tensor:
        """``[B, D]`` flat observations -> ``[B, C, H, W]`` map channels: unknown, free,
        occupied and (``own_cell``) the robot's own cell."""
        h, w = self.map_shape
        grid = x[:, self.map_start:self.map_start + h * w].reshape(-1, 1, h, w)
        planes = [grid == -1, grid == 0, grid == 1]
        if self.own_cell:
            xy = x[:, self.self_start:self.self_start + 2]
            col = (xy[:, 0] * w).long().clamp(0, w - 1)
            row = (xy[:, 1] * h).long().clamp(0, h - 1)
            me = torch.zeros_like(grid, dtype=torch.bool)
            me[torch.arange(len(x)), 0, row, col] = True
            planes.append(me)
        return torch.cat(planes, dim=1).to(x.dtype)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        lead = x.shape[:-1]
        x = x.reshape(-1, x.shape[-1])
        features = self.conv(self.planes(x))
        out = self.head(torch.cat([features, x[:, self.rest_index]], dim=-1))
        return out.reshape(*lead, out.shape[-1])

