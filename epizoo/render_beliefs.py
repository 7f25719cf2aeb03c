"""Belief frames (``make demo``): the world north up, what robots believe, a legend panel.

:func:`belief_frame` draws :func:`epizoo.render.render_frame` of the true
world and, on top, what robot ``focus`` believes, read from its own
``env.agent_view`` (``focus=None``: every robot's beliefs at once):

- its belief particles of each teammate j, one per speed hypothesis: a small
  disk in j's colour ringed in the believer's colour while alive, a faded
  cross once the believer's own sensing refuted it;
- its empathy particle of each teammate j (where the believer thinks j
  believes the believer is, at the believer's own fault hypothesis): a
  diamond in j's colour;
- with ``partition=True``, the common belief (hollow squares, one per robot)
  and the Voronoi partition (4.2) of the believer's frontier cells among the
  robots, cells tinted with their owner's colour.

A panel on the right holds the title, policy name, mission clock and a
legend. Text and legend glyphs use Pillow (the ``render`` extra); the frame
itself is numpy + skimage like :mod:`epizoo.render`.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from skimage import draw

from epizoo import render

PANEL_PX = 290
REFUTED_ALPHA = 0.55
PARTITION_ALPHA = 0.9
PANEL_BG = (250, 250, 250)
TEXT = (20, 20, 20)


def _px(xy: np.ndarray, scale: float, height: int) -> np.ndarray:
    """Metres (..., 2) -> (row, col) pixels of a north-up frame ``height`` px tall."""
    xy = np.asarray(xy, dtype=np.float64)
    return np.stack([height - 0.5 - xy[..., 1] * scale, xy[..., 0] * scale - 0.5], axis=-1)


def _cross(canvas: np.ndarray, rc: np.ndarray, size: float, colour: Any, alpha: float) -> None:
    for d in ((1, 1), (1, -1)):
        p0 = rc - np.array(d) * size
        p1 = rc + np.array(d) * size
        rr, cc, val = draw.line_aa(*np.round(p0).astype(int), *np.round(p1).astype(int))
        render._blend(canvas, rr, cc, colour, alpha * val)


def _diamond(canvas: np.ndarray, rc: np.ndarray, size: float, colour: Any) -> None:
    rows = rc[0] + size * np.array([-1, 0, 1, 0])
    cols = rc[1] + size * np.array([0, 1, 0, -1])
    canvas[draw.polygon(rows, cols, shape=canvas.shape[:2])] = colour


def _square(canvas: np.ndarray, rc: np.ndarray, half: float, colour: Any) -> None:
    r0, c0 = np.round(rc - half).astype(int)
    r1, c1 = np.round(rc + half).astype(int)
    for a, b in (((r0, c0), (r0 + 1, c1)), ((r1 - 1, c0), (r1, c1)),
                 ((r0, c0), (r1, c0 + 1)), ((r0, c1 - 1), (r1, c1))):
        render._rect(canvas, a, b, colour)


def _draw_partition(canvas: np.ndarray, view: Any, scale: float, ppc: int) -> None:
    """Tint the believer's frontier cells by their (4.2) owner; squares at the common belief."""
    pts = view.frontier()
    owner = view.partition(pts)
    height = canvas.shape[0]
    inset = max(1, round(0.35 * ppc))  # smaller than a cell: tells it from the sensed tint
    for (r, c), j in zip(_px(pts, scale, height), owner, strict=True):
        r0, c0 = int(round(r - inset / 2)), int(round(c - inset / 2))
        rr, cc = draw.rectangle((r0, c0), (r0 + inset, c0 + inset), shape=canvas.shape[:2])
        render._blend(canvas, rr, cc, render.robot_colour(int(j)),
                      np.full(rr.shape, PARTITION_ALPHA))
    unit = max(3.0, 0.5 * ppc)
    for j, rc in enumerate(_px(np.asarray(view.common_belief), scale, height)):
        _square(canvas, rc, unit + 2, render.OUTLINE_COLOUR)
        _square(canvas, rc, unit + 1, render.robot_colour(j))


def _draw_beliefs(canvas: np.ndarray, view: Any, scale: float, unit: float) -> None:
    """The believer's particles of every teammate, and its empathy particles."""
    i, height = view.index, canvas.shape[0]
    me = render.robot_colour(i)
    beliefs, alive = np.asarray(view.beliefs), np.asarray(view.alive, dtype=bool)
    empathy = np.asarray(view.empathy)[:, view.own_hypothesis]
    size = max(2.5, 0.6 * unit)
    for j in range(len(beliefs)):
        if j == i:
            continue
        colour = render.robot_colour(j)
        for h, rc in enumerate(_px(beliefs[j], scale, height)):
            if alive[j, h]:
                render._disk(canvas, tuple(rc), size + 1.5, me)
                render._disk(canvas, tuple(rc), size, colour)
            else:
                _cross(canvas, rc, size, colour, REFUTED_ALPHA)
        rc = _px(empathy[j], scale, height)
        _diamond(canvas, rc, size + 2.5, me)
        _diamond(canvas, rc, size + 1, colour)


def belief_frame(env: Any, policy: str, focus: int | None = 0, partition: bool = True,
                 pixels_per_cell: int | None = None) -> np.ndarray:
    """One RGB frame of ``env`` (a reset ``GossipEnv`` with ``belief_order >= 1``): the true
    world north up, the beliefs of robot ``focus`` (None: every robot's; see the module
    docstring), and the panel naming ``policy`` with the mission clock and a legend."""
    world = env.world
    n = world.n_robots
    if focus is not None and not 0 <= int(focus) < n:
        raise ValueError(f"focus={focus!r}; allowed: a robot index 0..{n - 1} or None (all)")
    ppc = (render.default_pixels_per_cell(world.occupancy.shape) if pixels_per_cell is None
           else int(pixels_per_cell))
    canvas = render.render_frame(world, pixels_per_cell=ppc).astype(np.float32)
    scale = ppc / float(world.cell_size)
    unit = max(4.0, min(0.6 * ppc, 0.02 * max(canvas.shape[:2])))
    believers = range(n) if focus is None else [int(focus)]
    views = [env.agent_view(f"robot_{i}") for i in believers]
    if any(v is None for v in views):
        raise ValueError("belief_frame needs an env with belief_order >= 1 (agent views)")
    if partition and focus is not None:
        _draw_partition(canvas, views[0], scale, ppc)
    for view in views:
        _draw_beliefs(canvas, view, scale, unit)
    frame = np.clip(np.rint(canvas), 0, 255).astype(np.uint8)
    return _with_panel(frame, env, policy, focus, partition)


def _legend(focus: int | None, partition: bool) -> list[tuple[str, str]]:
    who = "every robot" if focus is None else f"robot_{focus}"
    rows = [("robot", "robot (UGV disk, UAV triangle)"), ("fault", "faulted robot"),
            ("link", "communication link"), ("ring", "sensing radius"),
            ("task", "task, progress bar"), ("home", "home"),
            ("obstacle", "obstacle"), ("unknown", "unseen by anyone"),
            ("sensed", "seen (tint: by whom)"),
            ("alive", f"{who}'s belief of a teammate"), ("refuted", "belief refuted by sensing"),
            ("empathy", f"teammate's belief of {who}")]
    if partition and focus is not None:
        rows += [("common", f"{who}'s common belief"),
                 ("partition", "frontier cell, by owner (4.2)")]
    return rows


def _glyph(d: Any, kind: str, x: int, y: int) -> None:
    c0, c1 = render.robot_colour(0), render.robot_colour(1)
    box = (x, y, x + 14, y + 14)
    if kind == "robot":
        d.ellipse((x, y + 1, x + 12, y + 13), fill=c0, outline=render.OUTLINE_COLOUR)
        d.polygon([(x + 22, y + 1), (x + 15, y + 13), (x + 29, y + 13)], fill=c1,
                  outline=render.OUTLINE_COLOUR)
    elif kind == "fault":
        d.ellipse(box, fill=c0, outline=render.FAULT_COLOUR, width=3)
    elif kind == "link":
        d.line((x, y + 7, x + 28, y + 7), fill=render.LINK_COLOUR, width=2)
    elif kind == "ring":
        d.ellipse(box, outline=c0)
    elif kind == "task":
        d.ellipse(box, outline=render.TASK_COLOUR, width=2)
        d.rectangle((x + 18, y, x + 22, y + 14), fill=render.BAR_BACK_COLOUR,
                    outline=render.OUTLINE_COLOUR)
        d.rectangle((x + 19, y + 8, x + 21, y + 13), fill=render.PROGRESS_COLOUR)
    elif kind == "home":
        d.rectangle(box, outline=render.HOME_COLOUR, width=2)
    elif kind in ("obstacle", "unknown", "sensed"):
        fill = {"obstacle": render.OBSTACLE_COLOUR, "unknown": render.UNKNOWN_COLOUR,
                "sensed": tuple(int(255 * (1 - render.SENSED_TINT) + render.SENSED_TINT * v)
                                for v in c0)}[kind]
        d.rectangle(box, fill=fill)
    elif kind == "alive":
        d.ellipse((x + 2, y + 2, x + 12, y + 12), fill=c1, outline=c0, width=2)
    elif kind == "refuted":
        d.line((x + 2, y + 2, x + 12, y + 12), fill=c1, width=2)
        d.line((x + 2, y + 12, x + 12, y + 2), fill=c1, width=2)
    elif kind == "empathy":
        d.polygon([(x + 7, y), (x + 14, y + 7), (x + 7, y + 14), (x, y + 7)], fill=c1,
                  outline=c0)
    elif kind == "common":
        d.rectangle(box, outline=c1, width=2)
    elif kind == "partition":
        d.rectangle((x + 4, y + 4, x + 10, y + 10), fill=c1)


def _with_panel(frame: np.ndarray, env: Any, policy: str, focus: int | None,
                partition: bool) -> np.ndarray:
    from PIL import Image, ImageDraw, ImageFont  # the render extra

    h, w = frame.shape[:2]
    img = Image.new("RGB", (w + PANEL_PX, max(h, 470)), PANEL_BG)
    img.paste(Image.fromarray(frame), (0, 0))
    d = ImageDraw.Draw(img)
    try:
        font, big = ImageFont.load_default(size=13), ImageFont.load_default(size=17)
    except TypeError:  # Pillow < 10.1: one bitmap size
        font = big = ImageFont.load_default()
    x = w + 10
    spec, world = env.spec, env.world
    d.text((x, 8), f"epizoo  {spec.name}", fill=TEXT, font=big)
    d.text((x, 32), f"policy: {policy}", fill=TEXT, font=font)
    d.text((x, 50), f"t = {float(world.time):6.1f} s", fill=TEXT, font=big)
    d.text((x, 74), f"N = {world.n_robots} robots", fill=TEXT, font=font)
    # north arrow: +y (north) is up
    ax = w + PANEL_PX - 28
    d.line((ax, 60, ax, 30), fill=TEXT, width=2)
    d.polygon([(ax, 24), (ax - 6, 34), (ax + 6, 34)], fill=TEXT)
    d.text((ax - 4, 64), "N", fill=TEXT, font=font)
    y = 100
    for kind, label in _legend(focus, partition):
        _glyph(d, kind, x, y)
        d.text((x + 36, y), label, fill=TEXT, font=font)
        y += 22
    return np.asarray(img, dtype=np.uint8).copy()
