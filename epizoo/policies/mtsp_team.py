"""Team reasoning for the Ch. 5 replanners, as pure functions of one robot's knowledge.

- :func:`mission_plan`: the centralized plan every robot computes alike at the
  start (the GA of ``mtsp_ga``, the interaction variant of ``interaction``),
  seeded from the instance itself so every robot gets the same routes without
  talking (the tasks, depots and start positions are known a priori, L1340).
  Memoised per process: it is a pure function of its arguments, so computing
  it once for a whole team is the same as once per robot.
- :func:`path_points` / :func:`along`: a robot's believed path (position,
  remaining tasks, end depot) and the point a given distance along it: belief
  particles ``p_ij,b`` are ``along(path, v·h_b·(t − t_anchor))`` (L1420).
- :func:`intercept_time`: the smallest ``t_r`` with ``‖x_i − p_ij,b(t_r)‖ −
  R(t_r) <= r_c`` ((5.13); the seed's ">" is a typo for "<="), with the
  reachable set growing at v_max.
- :func:`balanced_partition`: Alg. 5, each task to the bidder whose tour it
  lengthens least (cheapest insertion, cost = tour time to the end depot).
"""

from __future__ import annotations

import zlib
from collections.abc import Sequence

import numpy as np

from epizoo.policies import interaction as ia
from epizoo.policies import mtsp_ga as ga

_PLANS: dict[tuple, tuple[tuple[int, ...], ...]] = {}


def mission_plan(starts: np.ndarray, ends: np.ndarray, tasks: np.ndarray, speed: np.ndarray,
                 comm_radius: float, variant: str, delta: float, population: int,
                 generations: int) -> list[list[int]]:
    """Centralized routes (task indices into ``tasks``) for every robot; same inputs, same plan."""
    key = (np.asarray(starts, float).tobytes(), np.asarray(ends, float).tobytes(),
           np.asarray(tasks, float).tobytes(), np.asarray(speed, float).tobytes(),
           float(comm_radius), variant, float(delta), int(population), int(generations))
    if key not in _PLANS:
        inst = ga.Instance.euclidean(starts, ends, tasks, speed)
        rng = np.random.default_rng(zlib.crc32(b"".join(key[:4])))
        params = ia.InteractionParams(comm_radius=min(float(comm_radius), 1e9))
        res = ia.plan(inst, rng, variant, params, delta=delta, population=population,
                      generations=generations)
        _PLANS[key] = tuple(tuple(r) for r in res.routes)
    return [list(r) for r in _PLANS[key]]


def path_points(start: np.ndarray, tasks: np.ndarray, route: Sequence[int],
                end: np.ndarray) -> np.ndarray:
    """(K, 2) polyline: ``start``, the route's task positions, ``end``."""
    return np.vstack([np.reshape(start, (1, 2)), np.reshape(tasks[list(route)], (-1, 2)),
                      np.reshape(end, (1, 2))])


def path_length(points: np.ndarray) -> float:
    return float(np.hypot(*np.diff(points, axis=0).T).sum()) if len(points) > 1 else 0.0


def along(points: np.ndarray, dist: np.ndarray | float) -> np.ndarray:
    """Point(s) ``dist`` metres along the polyline (clamped to its end)."""
    d = np.atleast_1d(np.asarray(dist, dtype=float))
    seg = np.hypot(*np.diff(points, axis=0).T) if len(points) > 1 else np.zeros(0)
    cum = np.concatenate([[0.0], np.cumsum(seg)])
    if len(seg) == 0 or cum[-1] <= 0:
        return np.repeat(points[:1], len(d), axis=0)
    s = np.clip(d, 0.0, cum[-1])
    leg = np.clip(np.searchsorted(cum, s, side="right") - 1, 0, len(seg) - 1)
    frac = np.where(seg[leg] > 0, (s - cum[leg]) / np.where(seg[leg] > 0, seg[leg], 1.0), 0.0)
    out = points[leg] + frac[:, None] * (points[leg + 1] - points[leg])
    return out if np.ndim(dist) else out[0]


def intercept_time(me: np.ndarray, my_speed: float, points: np.ndarray, offset: float,
                   speed: float, comm_radius: float, step: float = 0.5,
                   horizon: float = 2000.0) -> tuple[float, np.ndarray]:
    """(5.13): seconds until my reachable disc, grown at ``my_speed``, comes within
    ``comm_radius`` of a particle that is ``offset`` metres along ``points`` now and moves
    on at ``speed``; and where the particle is then (``inf`` if not within ``horizon``)."""
    t = np.arange(0.0, horizon + step, step)
    p = along(points, offset + speed * t)
    gap = np.hypot(*(p - me).T) - my_speed * t
    hit = np.flatnonzero(gap <= comm_radius)
    if len(hit) == 0:
        return float("inf"), p[-1]
    return float(t[hit[0]]), p[hit[0]]


def tour_time(pos: np.ndarray, tasks: np.ndarray, route: Sequence[int], end: np.ndarray,
              speed: float) -> float:
    """Seconds to drive from ``pos`` through ``route`` to ``end`` at ``speed`` (inf if 0)."""
    if speed <= 0:
        return float("inf")
    return path_length(path_points(pos, tasks, route, end)) / speed


def cheapest_insertion(pos: np.ndarray, tasks: np.ndarray, route: list[int], end: np.ndarray,
                       k: int) -> tuple[float, int]:
    """Extra metres of inserting task k into the route, and at which index."""
    pts = path_points(pos, tasks, route, end)
    p = tasks[k]
    extra = (np.hypot(*(pts[:-1] - p).T) + np.hypot(*(pts[1:] - p).T)
             - np.hypot(*np.diff(pts, axis=0).T))
    q = int(np.argmin(extra))
    return float(extra[q]), q


def balanced_partition(bidders: Sequence[int], pos: np.ndarray, speed: np.ndarray,
                       ends: np.ndarray, tasks: np.ndarray, base: dict[int, list[int]],
                       pool: Sequence[int]) -> dict[int, list[int]]:
    """Alg. 5: each task of ``pool`` (in order) to the bidder with the lowest resulting tour
    time (``cost(tour_s ∪ ν)``), inserted where it is cheapest; ties to the lower robot id."""
    tours = {s: list(base.get(s, [])) for s in bidders}
    for k in pool:
        best = None
        for s in sorted(bidders):
            extra, q = cheapest_insertion(pos[s], tasks, tours[s], ends[s], k)
            bid = (path_length(path_points(pos[s], tasks, tours[s], ends[s])) + extra) / speed[s]
            if best is None or bid < best[0] - 1e-12:
                best = (bid, s, q)
        _, s, q = best
        tours[s].insert(q, k)
    return tours


def order_route(pos: np.ndarray, end: np.ndarray, tasks: np.ndarray,
                route: Sequence[int]) -> list[int]:
    """Nearest neighbour + 2-opt of one robot's remaining tasks from where it is now."""
    route = list(route)
    if len(route) < 2:
        return route
    inst = ga.Instance.euclidean([pos], [end], tasks[route])
    local = ga.refine_route(inst, 0, list(range(len(route))))
    return [route[i] for i in local]
