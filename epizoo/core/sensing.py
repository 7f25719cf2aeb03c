"""Lidar-disc sensing into each robot's *own* known map (L505–L520).

A known map is int8 ``(H, W)``: -1 unknown, 0 free, 1 occupied. The ternary
update is the limit of the recursive Bayesian update with a perfect sensor:
a sensed cell takes its true value, an unsensed one keeps what it had.
"""

from __future__ import annotations

import numpy as np

from epizoo.core.fastnp import all_true, cells_of, clip, unit_steps

UNKNOWN, FREE, OCCUPIED = -1, 0, 1


def _visible(mask: np.ndarray, rs: slice, cs: slice, x: float, y: float,
             sub: np.ndarray, cell_size: float, origin: tuple[int, int]) -> np.ndarray:
    """Drop cells whose line of sight from (x, y) crosses an obstacle before them.

    ``sub`` is the true occupancy of the window whose top-left grid cell is
    ``origin`` (out-of-map cells occupied). Samples each ray at a quarter
    cell; an obstacle cell itself is visible (the lidar return), cells
    behind it are not.
    """
    rows, cols = np.nonzero(mask)
    tx = (cols + cs.start + 0.5) * cell_size
    ty = (rows + rs.start + 0.5) * cell_size
    dist = np.hypot(tx - x, ty - y)
    n = max(2, int(np.ceil(dist.max(initial=0) / (0.25 * cell_size))) + 1)
    s = unit_steps(n)[None, :-1]  # exclude the target cell itself
    px = x + (tx[:, None] - x) * s
    py = y + (ty[:, None] - y) * s
    pr = clip((py // cell_size).astype(int) - origin[0], 0, sub.shape[0] - 1)
    pc = clip((px // cell_size).astype(int) - origin[1], 0, sub.shape[1] - 1)
    own = (pr == rows[:, None]) & (pc == cols[:, None])
    blocked = (sub[pr, pc] & ~own).any(axis=1)
    out = mask.copy()
    out[rows[blocked], cols[blocked]] = False
    return out


class Sensor:
    """Every robot's known map and own-sensing record, for E worlds of one map size at once.

    The maps live inside arrays padded by one lidar window on every side, so
    each robot's window is a fixed ``K x K`` block that never leaves the
    array and the update is a single gather/scatter over all ``E x N`` robots
    instead of a Python loop with edge cases. ``truth`` is ``(E, H, W)`` (each
    world's true occupancy); ``known`` ``(E, N, H, W)``, ``sensed_by`` (the
    same) and ``covered`` ``(E, H, W)`` are views of the unpadded interiors.
    """

    def __init__(self, truth: np.ndarray, n: int, radius: float, cell_size: float,
                 line_of_sight: bool = False) -> None:
        E, H, W = truth.shape
        self.K = 2 * int(np.ceil(radius / cell_size)) + 3
        P = self.P = self.K
        self.radius, self.cell_size, self.los = radius, cell_size, line_of_sight
        pad = ((0, 0), (P, P), (P, P))
        self.truth_p = np.pad(truth, pad, constant_values=True).astype(np.int8)
        self.inside_p = np.pad(np.ones((H, W), dtype=bool), P, constant_values=False)
        # inside_p[r, c] == _rows_in[r] & _cols_in[c]: two small gathers, not one per cell.
        self._rows_in, self._cols_in = self.inside_p.any(axis=1), self.inside_p.any(axis=0)
        Hp, Wp = self.inside_p.shape
        self.known_p = np.full((E, n, Hp, Wp), UNKNOWN, dtype=np.int8)
        self.sensed_p = np.zeros((E, n, Hp, Wp), dtype=bool)
        self.covered_p = np.zeros((E, Hp, Wp), dtype=bool)
        self.offsets = np.arange(self.K) - self.K // 2
        self._offsets_p = self.offsets + P  # a window's padded indices from its centre's cell
        self._plane = Hp * Wp  # cells of one padded map
        # Flat offsets of a window's cells from its top-left cell, of each robot's map in
        # the stacked maps, and of each world's plane (truth, covered).
        self._window = (np.arange(self.K)[:, None] * Wp + np.arange(self.K)[None, :])
        self._map_base = np.arange(E * n) * self._plane  # each robot's map, robots in order
        self._world_base = np.repeat(np.arange(E) * self._plane, n)  # per robot: its world
        self._single = E == 1  # then every world offset is 0, and no sum is needed
        # Top-left (row, col) of the windows that lie wholly inside the map.
        self._inside_lo, self._inside_hi = np.array([P, P]), np.array([P + H - self.K,
                                                                       P + W - self.K])
        self._link_views()

    def _link_views(self) -> None:
        P, (H, W) = self.P, self.inside_p.shape
        H, W = H - 2 * P, W - 2 * P
        self.known = self.known_p[..., P:P + H, P:P + W]
        self.sensed_by = self.sensed_p[..., P:P + H, P:P + W]
        self.covered = self.covered_p[..., P:P + H, P:P + W]
        self._flat = (self.known_p.reshape(-1), self.sensed_p.reshape(-1),
                      self.covered_p.reshape(-1), self.truth_p.reshape(-1))

    def __getstate__(self) -> dict:
        # deepcopy/pickle copy a view as a separate array: rebuild the views instead.
        return {k: v for k, v in self.__dict__.items()
                if k not in ("known", "sensed_by", "covered", "_flat")}

    def __setstate__(self, state: dict) -> None:
        self.__dict__.update(state)
        self._link_views()

    def sense(self, positions: np.ndarray, worlds: np.ndarray | None = None) -> np.ndarray:
        """Write the true value of every cell within r_s into each robot's map.

        ``positions``: ``(E', N, 2)``, the robots of the worlds numbered ``worlds``
        (ascending; default: all E), or ``(N, 2)`` for a sensor of one world.
        Returns ``positions.shape[:-1]`` counts of cells each robot newly learned.
        """
        cs, P = self.cell_size, self.P
        n = self.known_p.shape[1]
        E = positions.size // (2 * n)
        map_base, world_base = self._map_base, self._world_base
        if worlds is not None:
            map_base = map_base.reshape(-1, n)[worlds].reshape(-1)
            world_base = world_base.reshape(-1, n)[worlds].reshape(-1)
        pos = positions if positions.ndim == 2 else positions.reshape(E * n, 2)
        # (E*N, 2, K): each window's padded row indices, then its column indices.
        rc = np.floor(pos[:, ::-1] / cs).astype(np.int64)[:, :, None] + self._offsets_p
        gap = (rc - P + 0.5) * cs - pos[:, ::-1, None]  # cell centres' dy, then dx
        gap2 = gap ** 2
        mask = gap2[:, 0, :, None] + gap2[:, 1, None, :] <= self.radius ** 2
        rows, cols = rc[:, 0], rc[:, 1]
        top_left = rc[:, :, 0]
        if not all_true((top_left >= self._inside_lo) & (top_left <= self._inside_hi)):
            # a window reaches past the map's edge (the test is a no-op for the others)
            mask &= self._rows_in[rows][:, :, None] & self._cols_in[cols][:, None, :]
        if self.los:
            for k in range(E * n):
                mask[k] = _visible_window(mask[k], rows[k], cols[k], P, pos[k],
                                          self.truth_p[world_base[k] // self._plane], cs)
        # Only the sensed cells, as flat index lists: gathering and scattering them costs
        # less than rewriting each whole window (and unlike a masked ``|=`` over the
        # windows, overlapping robots' cells cannot overwrite one another). A sensed
        # cell's flat index is its window's corner (per robot) plus its offset in the
        # window: two gathers of the sensed cells, not sums over every window cell.
        known, sensed, covered, truth = self._flat
        corner = rows[:, 0] * self.inside_p.shape[1] + cols[:, 0]
        at = np.flatnonzero(mask)
        robot = at // (self.K * self.K)  # the window (robot) of each sensed cell
        offset = self._window.reshape(-1)[at - robot * (self.K * self.K)]
        mine = (corner + map_base)[robot] + offset  # in the stacked maps
        cell = (corner[robot] if self._single else (corner + world_base)[robot]) + offset
        unknown = known[mine] == UNKNOWN
        learned = mine[unknown] // self._plane  # the robot (its map's number) of each
        gained = (np.bincount(learned, minlength=E * n) if worlds is None
                  else _counts(learned, map_base // self._plane))
        known[mine] = truth[cell]
        sensed[mine] = True
        covered[cell] = True
        return gained if positions.ndim == 2 else gained.reshape(positions.shape[:-1])


def _counts(maps: np.ndarray, which: np.ndarray) -> np.ndarray:
    """How often each of the map numbers ``which`` (ascending, a superset of ``maps``'s
    values) occurs in ``maps``."""
    return np.bincount(np.searchsorted(which, maps), minlength=len(which))


def _visible_window(mask: np.ndarray, rows_p: np.ndarray, cols_p: np.ndarray, P: int,
                    pos: np.ndarray, truth_p: np.ndarray, cell_size: float) -> np.ndarray:
    """Line-of-sight filter for one robot's ``K x K`` window (padded indices).

    Rays from the robot to cells of its window stay inside the window (a box
    around the robot), so the padded truth slice is all they can touch.
    """
    sub = truth_p[rows_p[0]:rows_p[-1] + 1, cols_p[0]:cols_p[-1] + 1].astype(bool)
    r0, c0 = int(rows_p[0]) - P, int(cols_p[0]) - P
    rs, cs_ = slice(r0, r0 + len(rows_p)), slice(c0, c0 + len(cols_p))
    return _visible(mask, rs, cs_, float(pos[0]), float(pos[1]), sub, cell_size, (r0, c0))


def clear_lines(occupancy: np.ndarray, starts: np.ndarray, ends: np.ndarray,
                cell_size: float) -> np.ndarray:
    """(K,) bool: no obstacle cell lies on the segment ``starts[k]`` -> ``ends[k]``.

    The lidar's own rule (:func:`_visible`): each ray is sampled every quarter
    cell, the end's own cell does not block (a robot over an obstacle, or an
    obstacle cell itself, is seen), anything behind an obstacle is not.
    """
    starts = np.asarray(starts, dtype=float).reshape(-1, 2)
    ends = np.asarray(ends, dtype=float).reshape(-1, 2)
    if len(ends) == 0:
        return np.zeros(0, dtype=bool)
    H, W = occupancy.shape
    dist = np.hypot(*(ends - starts).T)
    n = max(2, int(np.ceil(dist.max(initial=0) / (0.25 * cell_size))) + 1)
    s = unit_steps(n)[None, :-1, None]
    pts = starts[:, None, :] + (ends - starts)[:, None, :] * s  # (K, S, 2)
    pr = cells_of(pts[..., 1], cell_size, H - 1)
    pc = cells_of(pts[..., 0], cell_size, W - 1)
    er = cells_of(ends[:, 1], cell_size, H - 1)
    ec = cells_of(ends[:, 0], cell_size, W - 1)
    own = (pr == er[:, None]) & (pc == ec[:, None])
    return ~(occupancy[pr, pc] & ~own).any(axis=1)


def within(positions: np.ndarray, targets: np.ndarray, radius: float) -> np.ndarray:
    """(N, M) bool: target m lies within ``radius`` of robot n."""
    if len(targets) == 0:
        return np.zeros((len(positions), 0), dtype=bool)
    d2 = ((positions[:, None, :] - targets[None, :, :]) ** 2).sum(-1)
    return d2 <= radius * radius
