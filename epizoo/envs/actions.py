"""Action spaces, strict validation, and the controllers that turn actions into velocities.

Controllers only read each robot's *own* known map and own position, so a
waypoint robot plans with what it knows, never with the true map.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from gymnasium import spaces

from epizoo.core import paths, planning, sight
from epizoo.core.sensing import FREE, OCCUPIED
from epizoo.core.world import UAV, World

# 0 = stay, then counter-clockwise from east in 45° steps (+y is "north").
_ANGLES = np.deg2rad(np.arange(8) * 45.0)
DIRECTIONS = np.vstack([[0.0, 0.0], np.column_stack([np.cos(_ANGLES), np.sin(_ANGLES)])])


def action_space(mode: str, world: World) -> spaces.Space:
    if mode == "primitive":
        return spaces.Discrete(len(DIRECTIONS))
    H, W = world.occupancy.shape
    hi = np.array([W, H], dtype=np.float32) * np.float32(world.cell_size)
    return spaces.Box(low=np.zeros(2, dtype=np.float32), high=hi, dtype=np.float32)


def validate(mode: str, space: spaces.Space, agent: str, action: Any) -> Any:
    """Return the action as an int or a (2,) float array, or raise ``ValueError``."""
    if mode == "primitive":
        if type(action) is int and 0 <= action < space.n:
            return action  # the common case, without building an array (bool is refused below)
        if isinstance(action, np.integer) and 0 <= action < space.n:  # (np.bool_ is not one)
            return int(action)
        a = np.asarray(action)
        ok = a.shape == () and np.issubdtype(a.dtype, np.integer) and 0 <= a < space.n
        if not ok:
            raise ValueError(f"action {action!r} for {agent} is not in Discrete({space.n}); "
                             f"allowed: an integer 0..{space.n - 1}")
        return int(a)
    if type(action) is np.ndarray and action.shape == (2,) and action.dtype.kind == "f":
        # The common case, checked in Python floats (the same comparisons, no array calls).
        a = np.asarray(action, dtype=float)
        x, y = a.tolist()
        (lx, ly), (hx, hy) = space.low.tolist(), space.high.tolist()
        if math.isfinite(x) and math.isfinite(y) and lx <= x <= hx and ly <= y <= hy:
            return a
    a = np.asarray(action, dtype=float) if _is_numeric(action) else None
    if a is not None and a.shape != (2,):
        raise ValueError(f"action {action!r} for {agent} has shape {a.shape}; expected shape "
                         f"(2,): allowed: (x, y) with 0 <= x <= {space.high[0]:g}, "
                         f"0 <= y <= {space.high[1]:g} metres")
    ok = (a is not None and np.isfinite(a).all()
          and (a >= space.low).all() and (a <= space.high).all())
    if not ok:
        raise ValueError(f"action {action!r} for {agent} is not a waypoint in the map; "
                         f"allowed: (x, y) with 0 <= x <= {space.high[0]:g}, "
                         f"0 <= y <= {space.high[1]:g} metres")
    return a


def validate_macro(mask: np.ndarray, names: list[str], agent: str, action: Any) -> int:
    """A macro id allowed by this agent's current ``action_mask``, or ``ValueError``."""
    a = np.asarray(action)
    ok = a.shape == () and np.issubdtype(a.dtype, np.integer) and 0 <= a < len(mask)
    if not ok or not mask[int(a)]:
        allowed = [f"{k}={names[k]}" for k in np.flatnonzero(mask)]
        what = f" ({names[int(a)]})" if ok and "absent" in names[int(a)] else ""
        raise ValueError(f"macro {action!r} for {agent} is not valid now{what}; "
                         f"allowed: {allowed}")
    return int(a)


def _is_numeric(x: Any) -> bool:
    try:
        return np.asarray(x).dtype.kind in "iuf"
    except (TypeError, ValueError):
        return False


class PrimitiveController:
    """``Discrete(9)``: stay or full speed in one of 8 directions."""

    paths = None  # follows no path, so it announces no plan

    def velocities(self, world: World, actions: list[int]) -> np.ndarray:
        return DIRECTIONS[np.asarray(actions)] * world.speed_limit()[:, None]


def traversable(world: World, i: int) -> np.ndarray:
    """Cells robot ``i`` believes it can drive through, from its own map and the prior."""
    return traversable_on(world.known[i], world.scenario.world.prior)


def traversable_on(known: np.ndarray, prior: str) -> np.ndarray:
    """Cells a robot with known map ``known`` believes it can drive through under ``prior``."""
    if prior == "free":
        return known != 1
    return known == FREE


def reachable(world: World, i: int) -> np.ndarray | None:
    """Cells robot ``i`` can reach on its own map from where it stands (``None``: a UAV,
    which flies over everything)."""
    return reachable_on(world.known[i], world.positions[i], int(world.kinds[i]),
                        world.scenario.world.prior, world.cell_size)


def reachable_on(known: np.ndarray, position: np.ndarray, kind: int, prior: str,
                 cell_size: float) -> np.ndarray | None:
    """:func:`reachable` for a robot of ``kind`` at ``position`` with known map ``known``."""
    if kind == UAV:
        return None
    trav = traversable_on(known, prior)
    start = planning.cell_tuple(position, cell_size, trav.shape)
    return planning.reachable_mask(trav, start)


class WaypointController:
    """``Box(2)`` target in metres, followed along a shortest path on the robot's own map.

    Replans only when the target changes or a cell of the remaining path is
    now believed blocked, so the per-step cost is a lookup, not a search.
    """

    def __init__(self, world: World) -> None:
        n = world.n_robots
        self.target = np.full((n, 2), np.nan)
        self.paths: list[np.ndarray | None] = [None] * n
        self.cursor: list[int] = [0] * n  # each path's next waypoint
        self.checks: list[np.ndarray] = [np.zeros((0, 2), dtype=np.int64)] * n
        # Each path as Python floats too: the follower reads a waypoint or two a step.
        self._points: list[list[list[float]] | None] = [None] * n
        # Every ground robot's path cells as flat indices into the (N, H, W) known maps,
        # end to end (robot i's from _check_starts[i]), rebuilt after a replan: the
        # blocked test of all robots is then one gather a step (see _all_blocked).
        self._check_flat: np.ndarray | None = None
        self._check_starts = np.zeros(n, dtype=np.intp)

    def velocities(self, world: World, targets: list[np.ndarray]) -> np.ndarray:
        dt, cs = world.scenario.world.dt, world.cell_size
        # Per-robot reads as Python floats, once a step (the same values as the arrays').
        limit, pos, kinds = (world.speed_limit().tolist(), world.positions.tolist(),
                             world.kinds.tolist())
        before = self.target.tolist()
        # Every robot's traversable cells in one array operation (its own map: row i).
        travs = traversable_on(world.known, world.scenario.world.prior)
        # Each robot's blocked test, for all robots at once (a read: robot i's own
        # replan below changes only its own path, after its own test).
        blocked = self._all_blocked(world)
        v = []
        for i, goal in enumerate(targets):
            # Element-wise ==, as np.array_equal (a NaN target never equals anything).
            same = goal.tolist() == before[i]
            if kinds[i] == UAV:
                if not same or self.paths[i] is None:
                    # UAVs fly over obstacles
                    self._set_path(i, np.vstack([world.positions[i], goal]))
            elif not same or blocked[i] or self._off_course(pos[i], i, travs[i], cs):
                self._plan(world, i, goal, travs[i])
            v.append(self._follow(pos[i], i, limit[i], dt, cs))
        self.target[:] = targets
        return np.array(v, dtype=float).reshape(-1, 2)

    def _set_path(self, i: int, path: np.ndarray | None) -> None:
        self.paths[i], self.cursor[i] = path, 1
        self._points[i] = None if path is None else path.tolist()

    def _plan(self, world: World, i: int, goal: np.ndarray, trav: np.ndarray) -> None:
        """A path to ``goal`` on robot i's traversable cells ``trav`` (its own map)."""
        cs, shape = world.cell_size, trav.shape
        start = world.positions[i]
        gcell = planning.cell_tuple(goal, cs, shape)
        if not trav[gcell]:
            gcell = planning.nearest_traversable_cell(trav, gcell)
            goal = planning.center_of(np.asarray(gcell), cs)
        scell = planning.cell_tuple(start, cs, shape)
        grid = trav.copy()
        grid[scell] = True  # the robot stands here whatever its map says
        path = paths.shortest_path(grid, start, goal, cs)
        self._set_path(i, path)
        self.checks[i] = _path_cells(path, cs, shape)
        self._check_flat = None

    def _all_blocked(self, world: World) -> list[bool]:
        """Whether a cell each robot's path crosses is now believed occupied (its map
        changed; ``True`` where it has no path), for every robot in one gather of the
        path cells from the robots' own maps."""
        h, w = world.known.shape[1:]
        counts = [len(c) for c in self.checks]
        if self._check_flat is None:
            self._check_starts[1:] = np.cumsum(counts[:-1])
            self._check_flat = np.concatenate(
                [i * (h * w) + c[:, 0] * w + c[:, 1] for i, c in enumerate(self.checks)])
        occupied = world.known.ravel().take(self._check_flat) == OCCUPIED
        if len(occupied) == 0:
            return [p is None for p in self.paths]
        # reduceat gives an empty group the next group's first element (and wants every
        # start inside the array): only a robot with path cells reads its own group.
        starts = np.minimum(self._check_starts, len(occupied) - 1)
        hit = np.logical_or.reduceat(occupied, starts).tolist()
        return [p is None or (k > 0 and h_)
                for p, k, h_ in zip(self.paths, counts, hit, strict=True)]

    def _off_course(self, xy: list[float], i: int, trav: np.ndarray, cs: float) -> bool:
        """Noise pushed robot i (at ``xy``) where its next waypoint is no longer in
        straight sight (on its traversable cells ``trav``)."""
        path, k = self._points[i], self.cursor[i]
        if path is None or k >= len(path):
            return False
        (x, y), (gx, gy) = xy, path[k]
        # line_is_free's test on the same floats (x / cs is its division, element by
        # element), without its per-call checks and array conversions.
        return not sight.line_free_cells(trav, x / cs, y / cs, gx / cs, gy / cs)

    def _follow(self, xy: list[float], i: int, speed: float, dt: float,
                cs: float) -> tuple[float, float]:
        """Robot i's velocity from ``xy`` toward its next waypoint (skipping those
        already reached).

        In Python floats: the same operations as on ``(2,)`` arrays, element by element
        (``np.hypot`` itself for the distances), without an array per waypoint."""
        path = self._points[i]
        if path is None or speed <= 0:
            return 0.0, 0.0
        (px, py), k = xy, self.cursor[i]
        reach = max(0.25 * cs, speed * dt * 0.5)
        last = len(path) - 1
        delta = None
        while k < last:  # skip the waypoints already reached
            gx, gy = path[k]
            d = np.hypot(gx - px, gy - py)
            if not d <= reach:
                delta, dist = (gx - px, gy - py), float(d)  # the next waypoint's gap
                break
            k += 1
        self.cursor[i] = k
        if delta is None:
            gx, gy = path[min(k, last)]
            delta = (gx - px, gy - py)
            dist = float(np.hypot(*delta))
        if dist <= 1e-9:
            return 0.0, 0.0
        # Slow down to land on the waypoint rather than overshoot it.
        step = min(speed, dist / dt)
        return delta[0] / dist * step, delta[1] / dist * step


def _path_cells(path: np.ndarray | None, cell_size: float,
                shape: tuple[int, int]) -> np.ndarray:
    """(M, 2) cells a polyline crosses, sampled every quarter cell, in path order. A cell
    may come more than once: :meth:`WaypointController._all_blocked` only asks whether any is
    occupied, and sorting them out cost more than reading a few cells twice."""
    if path is None:
        return np.zeros((0, 2), dtype=np.int64)
    return planning.cell_of(sight.path_samples(path, cell_size), cell_size, shape)


def make_controller(mode: str, world: World) -> PrimitiveController | WaypointController:
    return PrimitiveController() if mode == "primitive" else WaypointController(world)
