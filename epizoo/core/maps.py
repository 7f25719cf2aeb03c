"""True occupancy maps: random convex and non-convex obstacles, or a hand-built layout.

Grids are indexed ``[row, col]``; a position ``(x, y)`` in metres lies in
cell ``(floor(y / cell_size), floor(x / cell_size))``.
"""

from __future__ import annotations

import numpy as np
from scipy import ndimage

from epizoo.config import Scenario

SHAPES = ("rect", "L", "U")
_MAX_TRIES = 200


def _stamp(shape: str, h: int, w: int, rng: np.random.Generator) -> np.ndarray:
    """A boolean (h, w) footprint of one obstacle: convex rectangle or non-convex L/U."""
    fp = np.zeros((h, w), dtype=bool)
    t = max(1, min(h, w) // 3)  # bar thickness of the non-convex shapes
    if shape == "rect" or min(h, w) < 3:
        fp[:, :] = True
    elif shape == "L":
        fp[:, :t] = True
        fp[-t:, :] = True
    else:  # "U"
        fp[:, :t] = True
        fp[:, -t:] = True
        fp[-t:, :] = True
    # A random quarter turn (transposing only when it still fits keeps h x w).
    k = int(rng.integers(4))
    fp = np.rot90(fp, 2 * (k % 2)) if h != w else np.rot90(fp, k)
    return fp


def _home_mask(shape: tuple[int, int], home: tuple[float, float], radius: float,
               cell_size: float) -> np.ndarray:
    rows, cols = np.indices(shape)
    cx, cy = (cols + 0.5) * cell_size, (rows + 0.5) * cell_size
    return (cx - home[0]) ** 2 + (cy - home[1]) ** 2 <= (radius + cell_size) ** 2


def _free_connected(occ: np.ndarray) -> bool:
    """Free space is one 4-connected component (so every free cell is reachable)."""
    _, n = ndimage.label(~occ)
    return n == 1


def random_occupancy(scenario: Scenario, rng: np.random.Generator) -> np.ndarray:
    """Place ``n_obstacles`` random rectangles, L and U shapes.

    An obstacle is rejected (and redrawn, up to a bound) if it would cover the
    home area or split free space into more than one component, so the result
    always has connected free space and a free home.
    """
    w = scenario.world
    shape = scenario.grid_shape()
    occ = np.zeros(shape, dtype=bool)
    home = _home_mask(shape, w.home, w.home_radius, w.cell_size)
    n = int(rng.integers(w.n_obstacles[0], w.n_obstacles[1] + 1))
    lo, hi = (max(1, round(s / w.cell_size)) for s in w.obstacle_size)
    placed = tries = 0
    while placed < n and tries < _MAX_TRIES * max(n, 1):
        tries += 1
        h, wd = (int(v) for v in rng.integers(lo, hi + 1, size=2))
        h, wd = min(h, shape[0] - 1), min(wd, shape[1] - 1)
        fp = _stamp(SHAPES[int(rng.integers(len(SHAPES)))], h, wd, rng)
        r0 = int(rng.integers(0, shape[0] - fp.shape[0] + 1))
        c0 = int(rng.integers(0, shape[1] - fp.shape[1] + 1))
        cand = occ.copy()
        cand[r0:r0 + fp.shape[0], c0:c0 + fp.shape[1]] |= fp
        if (cand & home).any() or not _free_connected(cand):
            continue
        occ = cand
        placed += 1
    return occ


def parse_layout(scenario: Scenario) -> tuple[np.ndarray, list[tuple[float, float]]]:
    """Occupancy and task positions (cell centres, metres) of a hand-built layout."""
    w = scenario.world
    assert w.layout is not None
    grid = np.array([list(row) for row in w.layout])
    occ = grid == "#"
    tasks = [((c + 0.5) * w.cell_size, (r + 0.5) * w.cell_size)
             for r, c in zip(*np.nonzero(grid == "T"), strict=False)]
    return occ, tasks


def layout_home(scenario: Scenario, default: np.ndarray) -> np.ndarray:
    """Home is the centre of the layout's ``H`` cell when it has one."""
    w = scenario.world
    assert w.layout is not None
    cells = [(r, c) for r, row in enumerate(w.layout) for c, ch in enumerate(row) if ch == "H"]
    if len(cells) > 1:
        raise ValueError(f"layout has {len(cells)} 'H' cells; allowed: at most one")
    if not cells:
        return default
    r, c = cells[0]
    return np.array([(c + 0.5) * w.cell_size, (r + 0.5) * w.cell_size])


def check_layout(scenario: Scenario, occ: np.ndarray, home: np.ndarray) -> None:
    """Raise ``ValueError`` if a hand-built map covers home or splits free space."""
    cs = scenario.world.cell_size
    hr, hc = int(home[1] // cs), int(home[0] // cs)
    if occ[hr, hc]:
        raise ValueError(f"home={tuple(home)!r} lies on an obstacle cell (row {hr}, col {hc}); "
                         "allowed: a free cell")
    if not _free_connected(occ):
        raise ValueError("layout's free space is not connected; every free cell must be "
                         "reachable from home")
