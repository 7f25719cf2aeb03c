"""Raster rendering of an epizoo world: RGB frames, GIF export, a pygame window.

Coordinates: a position ``(x, y)`` in metres lies in grid cell
``(row, col) = (y // cell_size, x // cell_size)``. By default frames are drawn
north up, as the env's docs name the directions (+y = north): pixel
``(Hp - 1 - y * s, x * s)`` with ``s = pixels_per_cell / cell_size`` px/m and
``Hp`` the image height. ``north_up=False`` gives the raw grid layout (image
row 0 = grid row 0, +y down), pixel ``(y * s, x * s)``.

Only numpy and ``skimage.draw`` are imported here; PIL is imported inside
:func:`save_gif` and pygame inside :class:`HumanWindow`, so importing this
module never touches a display.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any, Protocol

import numpy as np
from skimage import draw

# tab10 with its grey (index 7) swapped for gold: grey robots vanished against
# the unknown-grey background.
PALETTE: np.ndarray = np.array([
    (31, 119, 180), (255, 127, 14), (44, 160, 44), (214, 39, 40), (148, 103, 189),
    (140, 86, 75), (227, 119, 194), (230, 190, 0), (188, 189, 34), (23, 190, 207),
], dtype=np.float32)
UNKNOWN_COLOUR = (128, 128, 128)
OBSTACLE_COLOUR = (40, 40, 40)
OUTLINE_COLOUR = (15, 15, 15)
FAULT_COLOUR = (255, 0, 0)
HOME_COLOUR = (0, 0, 0)
LINK_COLOUR = (30, 30, 30)
TASK_COLOUR = (20, 20, 20)
TASK_DONE_COLOUR = (30, 150, 30)
PROGRESS_COLOUR = (255, 150, 0)
BAR_BACK_COLOUR = (255, 255, 255)
DONE_GLYPH_COLOUR = (205, 205, 205)
SENSED_TINT = 0.35  # weight of robot colour vs white on sensed cells
GRID_SHADE = 0.93  # multiplier on cell borders so single cells can be counted
TARGET_SIDE_PX = 500  # default longer image side, px
UAV = 1


class RenderableWorld(Protocol):
    """Attributes :func:`render_frame` reads (N robots, T tasks, H x W grid)."""

    occupancy: np.ndarray  # bool (H, W), true = obstacle
    cell_size: float  # metres per cell
    sensed_by: np.ndarray  # bool (N, H, W)
    positions: np.ndarray  # float (N, 2) metres (x, y)
    kinds: np.ndarray  # int (N,), 0 = UGV, 1 = UAV
    links: np.ndarray  # bool (N, N)
    sensing_radius: float  # metres
    comm_radius: float  # metres (unused for drawing; links carry it)
    task_pos: np.ndarray  # float (T, 2) metres
    task_requirement: np.ndarray  # int (T, 2) robots needed [ugv, uav]
    task_progress: np.ndarray  # float (T,) in [0, 1]
    task_done: np.ndarray  # bool (T,)
    task_radius: float  # metres
    home: np.ndarray  # float (2,) metres
    home_radius: float  # metres
    faulted: np.ndarray  # bool (N,)


def robot_colour(i: int) -> tuple[int, int, int]:
    """RGB colour of robot ``i``; the palette cycles every 10 robots."""
    return tuple(int(v) for v in PALETTE[i % len(PALETTE)])  # type: ignore[return-value]


def default_pixels_per_cell(grid_shape: tuple[int, int]) -> int:
    """Pixels per cell making the longer side about 500 px, never below 2."""
    return max(2, round(TARGET_SIDE_PX / max(grid_shape)))


# ---- low-level painting on a float32 (Hp, Wp, 3) canvas, 0..255 ----


def _blend(canvas: np.ndarray, rr: np.ndarray, cc: np.ndarray, colour: Any,
           alpha: np.ndarray) -> None:
    """Alpha-blend ``colour`` onto pixels; ``alpha`` per pixel in [0, 1]."""
    keep = (rr >= 0) & (rr < canvas.shape[0]) & (cc >= 0) & (cc < canvas.shape[1])
    rr, cc, a = rr[keep], cc[keep], np.asarray(alpha, np.float32)[keep][:, None]
    canvas[rr, cc] = canvas[rr, cc] * (1 - a) + np.asarray(colour, np.float32) * a


def _disk(canvas: np.ndarray, center: tuple[float, float], radius: float, colour: Any) -> None:
    canvas[draw.disk(center, radius, shape=canvas.shape[:2])] = colour


def _triangle(canvas: np.ndarray, center: tuple[float, float], radius: float,
              colour: Any) -> None:
    """Upward equilateral triangle with circumradius ``radius`` px."""
    angles = np.deg2rad([-90.0, 30.0, 150.0])
    rows = center[0] + radius * np.sin(angles)
    cols = center[1] + radius * np.cos(angles)
    canvas[draw.polygon(rows, cols, shape=canvas.shape[:2])] = colour


def _rect(canvas: np.ndarray, top_left: tuple[int, int], bottom_right: tuple[int, int],
          colour: Any) -> None:
    """Filled rectangle, corners inclusive, integer pixels; empty if inverted."""
    if bottom_right[0] < top_left[0] or bottom_right[1] < top_left[1]:
        return
    canvas[draw.rectangle(top_left, bottom_right, shape=canvas.shape[:2])] = colour


def _circle_visible(center: tuple[float, float], radius: float, shape: tuple[int, ...]) -> bool:
    """False if ``radius`` is inf/sub-pixel or the circle misses the image.

    Guards circle_perimeter_aa against inf and against huge off-image radii."""
    if not np.isfinite(radius) or radius < 1:
        return False
    corners = np.array([(0, 0), (0, shape[1]), (shape[0], 0), (shape[0], shape[1])])
    far = np.hypot(*(corners - np.asarray(center)).T).max()
    near_r = np.clip(center[0], 0, shape[0]) - center[0]
    near_c = np.clip(center[1], 0, shape[1]) - center[1]
    return np.hypot(near_r, near_c) <= radius + 1 and radius <= far + 1


def _ring(canvas: np.ndarray, center: tuple[float, float], radius: float, colour: Any,
          width: int = 1) -> None:
    """Anti-aliased circle outline, ``width`` px thick (concentric AA circles)."""
    if not _circle_visible(center, radius, canvas.shape):
        return
    r, c = round(center[0]), round(center[1])
    for k in range(width):
        rr, cc, val = draw.circle_perimeter_aa(r, c, round(radius) + k, shape=canvas.shape[:2])
        _blend(canvas, rr, cc, colour, val)


def _line(canvas: np.ndarray, p0: np.ndarray, p1: np.ndarray, colour: Any, width: int) -> None:
    """Line ``width`` px thick: anti-aliased if 1 px, else a quad (offset AA lines striped)."""
    if width <= 1:
        rr, cc, val = draw.line_aa(*np.round(p0).astype(int), *np.round(p1).astype(int))
        _blend(canvas, rr, cc, colour, 0.85 * val)
        return
    d, norm = p1 - p0, np.hypot(*(p1 - p0))
    half = np.array([-d[1], d[0]]) / norm * width / 2 if norm > 0 else np.zeros(2)
    quad = np.array([p0 + half, p1 + half, p1 - half, p0 - half])
    rr, cc = draw.polygon(quad[:, 0], quad[:, 1], shape=canvas.shape[:2])
    _blend(canvas, rr, cc, colour, np.full(rr.shape, 0.85))


# ---- layers ----


def _background(occupancy: np.ndarray, sensed_by: np.ndarray, ppc: int) -> np.ndarray:
    """Per-cell colours upsampled to (H*ppc, W*ppc, 3) float32.

    Sensed cells take the mean colour of the robots that sensed them, mixed
    with white so overlays stay readable; obstacles go on top, always visible.
    """
    counts = sensed_by.sum(axis=0)
    colours = PALETTE[np.arange(len(sensed_by)) % len(PALETTE)]  # (N, 3)
    sums = np.tensordot(sensed_by.astype(np.float32), colours, axes=(0, 0))  # (H, W, 3)
    mean = sums / np.maximum(counts, 1)[..., None]
    tinted = 255.0 * (1 - SENSED_TINT) + SENSED_TINT * mean
    cells = np.where(counts[..., None] > 0, tinted, np.float32(UNKNOWN_COLOUR))
    canvas = np.repeat(np.repeat(cells.astype(np.float32), ppc, 0), ppc, 1)
    if ppc >= 8:  # grid lines only when cells are big enough to tell apart
        edge = np.zeros(canvas.shape[:2], bool)
        edge[ppc - 1 :: ppc, :] = True
        edge[:, ppc - 1 :: ppc] = True
        canvas[edge] *= GRID_SHADE
    canvas[np.repeat(np.repeat(occupancy, ppc, 0), ppc, 1)] = OBSTACLE_COLOUR
    return canvas


def _draw_home(canvas: np.ndarray, center: tuple[float, float], half: float, width: int) -> None:
    """Square outline, side ``2 * half`` px, ``width`` px thick inward.

    Four bands, as draw.rectangle_perimeter would need matplotlib."""
    r0, c0 = round(center[0] - half), round(center[1] - half)
    r1, c1 = round(center[0] + half), round(center[1] + half)
    w = width - 1
    _rect(canvas, (r0, c0), (r0 + w, c1), HOME_COLOUR)
    _rect(canvas, (r1 - w, c0), (r1, c1), HOME_COLOUR)
    _rect(canvas, (r0, c0), (r1, c0 + w), HOME_COLOUR)
    _rect(canvas, (r0, c1 - w), (r1, c1), HOME_COLOUR)


def _draw_task(canvas: np.ndarray, center: tuple[float, float], radius: float,
               need: np.ndarray, progress: float, done: bool, unit: float) -> None:
    """Task circle, progress bar to its right, requirement glyphs below.

    ``unit`` (robot glyph radius, px) sizes bar and glyphs to match the image."""
    if done:  # a translucent fill makes finished tasks readable at a glance
        rr, cc = draw.disk(center, radius, shape=canvas.shape[:2])
        _blend(canvas, rr, cc, TASK_DONE_COLOUR, np.full(rr.shape, 0.3))
    _ring(canvas, center, radius, TASK_DONE_COLOUR if done else TASK_COLOUR, width=2)
    _draw_progress_bar(canvas, center, radius, progress, done, unit)
    _draw_requirement(canvas, center, radius, need, done, unit)


def _draw_progress_bar(canvas: np.ndarray, center: tuple[float, float], radius: float,
                       progress: float, done: bool, unit: float) -> None:
    """Vertical bar right of the circle, filled bottom-up by ``progress``."""
    top, bottom = round(center[0] - radius), round(center[0] + radius)
    left = round(center[1] + radius + max(2.0, unit * 0.5))
    right = left + max(3, round(unit * 0.8))
    _rect(canvas, (top - 1, left - 1), (bottom + 1, right + 1), OUTLINE_COLOUR)
    _rect(canvas, (top, left), (bottom, right), BAR_BACK_COLOUR)
    frac = 1.0 if done else float(np.clip(progress, 0.0, 1.0))
    filled_top = bottom - round(frac * (bottom - top + 1)) + 1
    _rect(canvas, (filled_top, left), (bottom, right),
          TASK_DONE_COLOUR if done else PROGRESS_COLOUR)


def _draw_requirement(canvas: np.ndarray, center: tuple[float, float], radius: float,
                      need: np.ndarray, done: bool, unit: float) -> None:
    """One dot per UGV needed, then one triangle per UAV, centred below the circle."""
    glyph = max(2.0, unit * 0.55)
    glyphs = [(_disk, glyph)] * int(need[0]) + [(_triangle, 1.3 * glyph)] * int(need[1])
    step, row = 2.6 * glyph, center[0] + radius + 2.5 * glyph
    first = center[1] - step * (len(glyphs) - 1) / 2  # centre the row under the task
    colour = DONE_GLYPH_COLOUR if done else TASK_COLOUR
    for k, (glyph_fn, size) in enumerate(glyphs):
        glyph_fn(canvas, (row, first + k * step), size, colour)


def _draw_robot(canvas: np.ndarray, center: tuple[float, float], radius: float,
                colour: Any, uav: bool, faulted: bool) -> None:
    """Filled disk (UGV) or triangle (UAV), dark rim, red rim if faulted.

    Rims are larger shapes drawn underneath, so the fill colour stays exact."""
    shape_fn = _triangle if uav else _disk
    scale = 1.35 if uav else 1.0  # triangles look small at equal circumradius
    if faulted:
        shape_fn(canvas, center, radius * scale + 4 * scale, FAULT_COLOUR)
    shape_fn(canvas, center, radius * scale + 1.2 * scale, OUTLINE_COLOUR)
    shape_fn(canvas, center, radius * scale, colour)


# ---- public API ----


def _to_px(xy: np.ndarray, scale: float) -> np.ndarray:
    """Metres (..., 2) as (x, y) -> skimage (row, col) pixel coordinates (..., 2).

    skimage puts pixel centres on integers, hence the half-pixel shift."""
    xy = np.asarray(xy, dtype=np.float64)
    return np.stack([xy[..., 1] * scale - 0.5, xy[..., 0] * scale - 0.5], axis=-1)


def _check_world(occupancy: np.ndarray, sensed_by: np.ndarray, positions: np.ndarray) -> None:
    if occupancy.ndim != 2:
        raise ValueError(f"occupancy must be 2-D (H, W), got shape {occupancy.shape}")
    n = len(positions)
    if positions.shape != (n, 2):
        raise ValueError(f"positions must be (N, 2), got shape {positions.shape}")
    if sensed_by.shape != (n, *occupancy.shape):
        want = (n, *occupancy.shape)
        raise ValueError(f"sensed_by must be (N, H, W) = {want}, got {sensed_by.shape}")


def render_frame(world: RenderableWorld, pixels_per_cell: int | None = None,
                 north_up: bool = True) -> np.ndarray:
    """Draw ``world`` as an RGB image.

    Args:
        world: any object with the :class:`RenderableWorld` attributes.
        pixels_per_cell: side of one grid cell in px; default from
            :func:`default_pixels_per_cell` (longer side about 500 px, >= 2).
        north_up: +y (north) up on screen (default); False keeps image row 0 =
            grid row 0.

    Returns:
        uint8 array (H * ppc, W * ppc, 3); see the module docstring for where
        position ``(x, y)`` lands.
    """
    occupancy = np.asarray(world.occupancy, dtype=bool)
    sensed_by = np.asarray(world.sensed_by, dtype=bool)
    positions = np.asarray(world.positions, dtype=np.float64).reshape(-1, 2)
    _check_world(occupancy, sensed_by, positions)
    ppc = (default_pixels_per_cell(occupancy.shape) if pixels_per_cell is None
           else int(pixels_per_cell))
    if ppc < 1:
        raise ValueError(f"pixels_per_cell must be >= 1, got {pixels_per_cell}")
    scale = ppc / float(world.cell_size)
    canvas = _background(occupancy, sensed_by, ppc)
    # robot glyph radius: ~0.6 cell, but bounded by image size so tiny cells
    # on big maps still give visible robots and huge cells don't give blobs
    unit = max(4.0, min(0.6 * ppc, 0.02 * max(canvas.shape[:2])))
    line_w = max(1, round(unit / 4))
    home = tuple(_to_px(np.reshape(world.home, 2), scale))
    _draw_home(canvas, home, float(world.home_radius) * scale, line_w + 1)
    _draw_tasks(canvas, world, scale, unit)
    robots = _to_px(positions, scale)
    for i, (r, c) in enumerate(robots):  # thin sensing-radius circle per robot
        _ring(canvas, (r, c), float(world.sensing_radius) * scale, robot_colour(i))
    _draw_links(canvas, robots, np.asarray(world.links, dtype=bool), line_w)
    _draw_robots(canvas, world, robots, unit)
    if north_up:  # drawn in grid layout, then flipped so +y points up
        canvas = canvas[::-1]
    return np.ascontiguousarray(np.clip(np.rint(canvas), 0, 255).astype(np.uint8))


def _draw_tasks(canvas: np.ndarray, world: RenderableWorld, scale: float, unit: float) -> None:
    """Every task; T = 0 draws nothing."""
    pos = np.asarray(world.task_pos, dtype=np.float64).reshape(-1, 2)
    need = np.asarray(world.task_requirement, dtype=int).reshape(-1, 2)
    progress = np.asarray(world.task_progress, dtype=np.float64).reshape(-1)
    done = np.asarray(world.task_done, dtype=bool).reshape(-1)
    radius = max(float(world.task_radius) * scale, unit)  # radius 0 must still show
    for t, (r, c) in enumerate(_to_px(pos, scale)):
        _draw_task(canvas, (r, c), radius, need[t], progress[t], bool(done[t]), unit)


def _draw_links(canvas: np.ndarray, robots: np.ndarray, links: np.ndarray, width: int) -> None:
    for i, j in zip(*np.nonzero(np.triu(links, k=1)), strict=False):  # each undirected edge once
        _line(canvas, robots[i], robots[j], LINK_COLOUR, width)


def _draw_robots(canvas: np.ndarray, world: RenderableWorld, robots: np.ndarray,
                 unit: float) -> None:
    kinds = np.asarray(world.kinds, dtype=int).reshape(-1)
    faulted = np.asarray(world.faulted, dtype=bool).reshape(-1)
    for i, (r, c) in enumerate(robots):
        _draw_robot(canvas, (r, c), unit, robot_colour(i), kinds[i] == UAV, bool(faulted[i]))


def _check_frames(frames: Sequence[np.ndarray]) -> list[np.ndarray]:
    """Frames as a list; ValueError naming the first bad dtype or shape."""
    frames = list(frames)
    if not frames:
        raise ValueError("save_gif needs at least one frame, got none")
    first = np.asarray(frames[0])
    for k, frame in enumerate(frames):
        frame = np.asarray(frame)
        if frame.dtype != np.uint8:
            raise ValueError(f"frame {k} has dtype {frame.dtype}, expected uint8")
        if frame.ndim != 3 or frame.shape[2] != 3:
            raise ValueError(f"frame {k} has shape {frame.shape}, expected (H, W, 3)")
        if frame.shape != first.shape:
            raise ValueError(f"frame {k} has shape {frame.shape}, frame 0 has {first.shape}")
    return [np.ascontiguousarray(f) for f in frames]


def save_gif(frames: Sequence[np.ndarray], path: str | os.PathLike[str], fps: float = 10) -> Path:
    """Write uint8 (H, W, 3) frames to an endlessly looping GIF at ``fps`` frames/s.

    Pillow merges consecutive identical frames into one longer frame, so the
    file may hold fewer frames than given when the scene did not change.
    Returns the path written.
    """
    if not fps > 0:
        raise ValueError(f"fps must be > 0, got {fps}")
    checked = _check_frames(frames)
    from PIL import Image  # deferred: rendering to arrays must not need PIL

    images = [Image.fromarray(f) for f in checked]
    out, duration_ms = Path(path), max(1, round(1000.0 / fps))
    images[0].save(out, save_all=True, append_images=images[1:], duration=duration_ms, loop=0)
    return out


class HumanWindow:
    """pygame window showing frames, sized from the frame; works with
    ``SDL_VIDEODRIVER=dummy``. pygame is imported here so headless use never needs it."""

    def __init__(self, title: str = "epizoo") -> None:
        os.environ.setdefault("PYGAME_HIDE_SUPPORT_PROMPT", "1")  # silence banner
        try:
            import pygame
        except ImportError as exc:
            msg = 'HumanWindow needs pygame; install it with: pip install "epizoo[render]"'
            raise ImportError(msg) from exc
        self._pg = pygame
        self._title = title
        self._screen: Any = None
        self.open = True
        pygame.display.init()

    def show(self, frame: np.ndarray) -> bool:
        """Blit a uint8 (H, W, 3) frame and pump events; False once the user closed it."""
        if not self.open:
            return False
        frame = _check_frames([frame])[0]
        pg = self._pg
        size = (frame.shape[1], frame.shape[0])  # pygame sizes are (width, height)
        if self._screen is None or self._screen.get_size() != size:
            self._screen = pg.display.set_mode(size)
            pg.display.set_caption(self._title)
        # surfarray is indexed [x, y], hence the transpose
        pg.surfarray.blit_array(self._screen, frame.transpose(1, 0, 2))
        pg.display.flip()
        if any(event.type == pg.QUIT for event in pg.event.get()):
            self.close()
        return self.open

    def close(self) -> None:
        """Close the window; safe to call twice."""
        if self._screen is not None or self.open:
            self._pg.display.quit()
        self._screen = None
        self.open = False

    def __enter__(self) -> HumanWindow:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
