"""Centralized open-mTSP planner of Ch. 5.3.1 (L1364–L1380) as pure functions.

Problem (5.2): every robot r leaves its own start depot, visits its tasks and
stops at its own end depot; a robot may get no task (L1355); minimise the
longest tour time Q ("minMax"). Tour *time* = length / the robot's speed, so
a slowed robot (replanning) counts as such; with equal speeds it is (5.2)'s
length up to a constant.

Encoding (Fig. 5.3). A chromosome is a successor array ``succ`` of ``m + n``
integers (m tasks, n robots): ``succ[m + r]`` is robot r's first task,
``succ[t]`` the task after task t; ``END = m + n`` closes a route (at that
robot's own end depot). :func:`encode`/:func:`decode` convert to and from
route lists, which the operators use.

Operators (seed) and the choices it leaves open (ours, documented here):

- **Initial population**: random, "seeded in the feasible region" — each
  task goes to a uniformly random robot in random order (every such array
  is a feasible open mTSP), then refined (below). ``population=20``.
- **Selection** for the mating pool: binary tournament on fitness; a pair
  is crossed with probability ``p_crossover=0.9``, else the first parent is
  copied. **Elitism**: the best ``elite=2`` survive unchanged.
- **Crossover**: modified edge recombination (ERX, [86]) on the giant tour
  (each robot's start marker followed by its tasks, robots concatenated,
  cyclic): a node's neighbour list holds its successors in both parents
  (directed, so a start marker keeps leading its own robot's tasks and a
  child of identical parents is that parent); start at a random node,
  continue with a random unused neighbour of the current node (the seed's
  "randomly selecting a task from a neighbouring list"), a random unused
  node when none is left; the child's cycle is cut at the start markers
  into routes.
- **Mutation**: jump (move one task to another position) and swap (exchange
  two tasks), each applied twice — once within a robot's route and once
  across two robots — each with probability ``p_mutation=0.3``.
- **Local refinement**: every route is re-ordered by greedy nearest
  neighbour from its start depot, then improved by 2-opt with both depots
  fixed, keeping whichever is shorter than the route it got. On top of the
  seed's operators (our choice, needed to reach OR-Tools' quality in
  Python time): a *balance* step repeatedly moves the task, out of the
  longest route, whose cheapest re-insertion elsewhere lowers Q the most.
- **Fitness**: the ``objective(routes, times)`` given, lower is better; by
  default Q plus 1e-6 × the sum of tour times (the tie-break keeps non-critical
  routes short). ``generations=25``
  (population and generations sized so a 5 x 50 plan takes under 5 s of
  CPU on the development box; ``bench/mtsp_ga.py`` measures it). The
  interaction-reward objectives of (5.7)/(5.8) are built by
  :mod:`epizoo.policies.interaction`.

Every random draw comes from the ``rng`` passed in: same seed, same plan.
"""

from __future__ import annotations

import functools
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np

Routes = list[list[int]]
Objective = Callable[[Routes, np.ndarray], float]


@dataclass(frozen=True)
class Instance:
    """An open mTSP: node ``t < m`` is task t, ``m + r`` robot r's start, ``m + n + r`` its end."""

    dist: np.ndarray  # (m + 2n, m + 2n) metres
    n_robots: int
    n_tasks: int
    speed: np.ndarray  # (n,) m/s, > 0
    pos: np.ndarray | None = None  # (m + 2n, 2) metres, when the instance is Euclidean

    @classmethod
    def euclidean(cls, starts: np.ndarray, ends: np.ndarray, tasks: np.ndarray,
                  speed: float | np.ndarray = 1.0) -> Instance:
        """Straight-line distances between (n, 2) starts, (n, 2) ends and (m, 2) tasks."""
        starts, ends = np.asarray(starts, float).reshape(-1, 2), np.asarray(ends, float)
        tasks = np.asarray(tasks, float).reshape(-1, 2)
        if ends.shape != starts.shape:
            raise ValueError(f"starts {starts.shape} and ends {ends.shape} must both be (n, 2)")
        pts = np.vstack([tasks, starts, ends])
        d = np.hypot(*(pts[:, None, :] - pts[None, :, :]).transpose(2, 0, 1))
        n = len(starts)
        v = np.broadcast_to(np.asarray(speed, float), (n,)).copy()
        if not (v > 0).all():
            raise ValueError(f"speed={speed!r}; allowed: every robot's speed > 0")
        return cls(d, n, len(tasks), v, pts)

    def start(self, r: int) -> int:
        return self.n_tasks + r

    def end(self, r: int) -> int:
        return self.n_tasks + self.n_robots + r

    def path(self, r: int, route: Sequence[int]) -> np.ndarray:
        """Node ids of robot r's whole tour: start depot, tasks, end depot."""
        return np.array([self.start(r), *route, self.end(r)], dtype=np.int64)


def route_length(inst: Instance, r: int, route: Sequence[int]) -> float:
    p = inst.path(r, route)
    return float(inst.dist[p[:-1], p[1:]].sum())


def route_times(inst: Instance, routes: Routes) -> np.ndarray:
    """(n,) seconds each robot needs for its tour."""
    return np.array([route_length(inst, r, b) for r, b in enumerate(routes)]) / inst.speed


def makespan(inst: Instance, routes: Routes) -> float:
    """Q of (5.2): the longest tour time."""
    return float(route_times(inst, routes).max())


def check_routes(inst: Instance, routes: Routes) -> None:
    """Raise ``ValueError`` unless ``routes`` visits every task exactly once over n robots."""
    if len(routes) != inst.n_robots:
        raise ValueError(f"{len(routes)} routes for {inst.n_robots} robots")
    seen = sorted(t for b in routes for t in b)
    if seen != list(range(inst.n_tasks)):
        raise ValueError(f"routes must visit tasks 0..{inst.n_tasks - 1} once each, got {seen}")


# -- encoding (Fig. 5.3) ------------------------------------------------------------------


def encode(inst: Instance, routes: Routes) -> np.ndarray:
    """Successor array of ``m + n`` ints; ``END = m + n`` closes a route."""
    m, n = inst.n_tasks, inst.n_robots
    succ = np.full(m + n, m + n, dtype=np.int64)
    for r, b in enumerate(routes):
        chain = [m + r, *b]
        for a, nxt in zip(chain[:-1], chain[1:], strict=True):
            succ[a] = nxt
    return succ


def decode(inst: Instance, succ: np.ndarray) -> Routes:
    """Follow each robot's chain from ``succ[m + r]`` to ``END``."""
    m, n = inst.n_tasks, inst.n_robots
    routes = []
    for r in range(n):
        b, t = [], int(succ[m + r])
        while t != m + n:
            if len(b) > m:
                raise ValueError("successor array has a cycle")
            b.append(t)
            t = int(succ[t])
        routes.append(b)
    return routes


# -- local refinement ---------------------------------------------------------------------


def nearest_neighbour(inst: Instance, r: int, tasks: Sequence[int]) -> list[int]:
    """Greedy order: from robot r's start, always the nearest unvisited task."""
    left, out, here = list(tasks), [], inst.start(r)
    while left:
        k = int(np.argmin(inst.dist[here, left]))
        here = left.pop(k)
        out.append(here)
    return out


def two_opt(inst: Instance, r: int, route: Sequence[int]) -> list[int]:
    """Best-improvement 2-opt with the start and end depots fixed, to a local optimum."""
    p = inst.path(r, route)
    d = inst.dist
    k = len(route)
    if k < 2:
        return list(route)
    iu = _upper(k)  # i < j over task positions 1..k
    while True:
        i = np.arange(1, k + 1)
        edge = d[p[:-1], p[1:]]  # edge[q] = d(p[q], p[q+1])
        # Reversing p[i..j]: drop edges (i-1, i), (j, j+1); add (i-1, j), (i, j+1).
        delta = (d[p[i - 1][:, None], p[i][None, :]] + d[p[i][:, None], p[i + 1][None, :]]
                 - edge[i - 1][:, None] - edge[i][None, :])
        delta = np.where(iu, delta, np.inf)
        flat = int(np.argmin(delta))
        if delta.flat[flat] > -1e-9:
            return p[1:-1].tolist()
        a, b = divmod(flat, k)
        p[a + 1:b + 2] = p[a + 1:b + 2][::-1].copy()


@functools.lru_cache(maxsize=512)
def _upper(k: int) -> np.ndarray:
    return np.triu(np.ones((k, k), dtype=bool), 1)


def refine_route(inst: Instance, r: int, route: Sequence[int]) -> list[int]:
    """Nearest neighbour then 2-opt, and 2-opt of the route as given: the shorter."""
    if len(route) < 2:
        return list(route)
    a = two_opt(inst, r, nearest_neighbour(inst, r, route))
    b = two_opt(inst, r, route)
    return a if route_length(inst, r, a) <= route_length(inst, r, b) else b


def _insertion(inst: Instance, r: int, route: Sequence[int], t: int) -> tuple[float, int]:
    """Cheapest extra length of inserting task t into robot r's route, and where."""
    p = inst.path(r, route)
    d = inst.dist
    cost = d[p[:-1], t] + d[t, p[1:]] - d[p[:-1], p[1:]]
    q = int(np.argmin(cost))
    return float(cost[q]), q


def balance(inst: Instance, routes: Routes, eligible: np.ndarray | None = None,
            max_moves: int = 200) -> Routes:
    """Move tasks out of the longest route while that lowers Q (our memetic step).

    Each move takes the task of the critical route whose cheapest insertion
    into another (eligible) robot's route gives the lowest new Q. When no
    move helps, the routes changed are refined (:func:`refine_route`) and the
    search goes on from there, until a round changes nothing.
    """
    routes = [list(b) for b in routes]
    for _ in range(max_moves):
        routes, changed = _balance_moves(inst, routes, eligible, max_moves)
        if not changed:
            return routes
        for s in changed:
            routes[s] = refine_route(inst, s, routes[s])
    return routes


def _balance_moves(inst: Instance, routes: Routes, eligible: np.ndarray | None,
                   max_moves: int) -> tuple[Routes, set[int]]:
    changed: set[int] = set()
    n, d = inst.n_robots, inst.dist
    ok = np.ones(n, dtype=bool) if eligible is None else np.asarray(eligible, bool)
    length = np.array([route_length(inst, r, b) for r, b in enumerate(routes)])
    for _ in range(max_moves):
        times = length / inst.speed
        L = int(np.argmax(times))
        if not routes[L]:
            break
        q_now = times[L]
        p = inst.path(L, routes[L])
        gain = d[p[:-2], p[1:-1]] + d[p[1:-1], p[2:]] - d[p[:-2], p[2:]]  # per task of L
        best = (q_now - 1e-9, None)
        others = [r for r in range(n) if r != L and ok[r]]
        third = {r: max((times[s] for s in range(n) if s not in (L, r)), default=0.0)
                 for r in others}
        new_l = (length[L] - gain) / inst.speed[L]
        for r in others:
            if third[r] >= best[0]:
                continue  # another route already is at least as long as the best so far
            pr = inst.path(r, routes[r])
            # (tasks of L, insertion slots of r) extra length of every move at once.
            cost = (d[np.ix_(p[1:-1], pr[:-1])] + d[np.ix_(p[1:-1], pr[1:])]
                    - d[pr[:-1], pr[1:]][None, :])
            q = cost.argmin(axis=1)
            new_r = (length[r] + cost[np.arange(len(q)), q]) / inst.speed[r]
            cand = np.maximum(np.maximum(new_l, new_r), third[r])
            pos = int(np.argmin(cand))
            if cand[pos] < best[0]:
                best = (float(cand[pos]), (pos, r, int(q[pos])))
        if best[1] is None:
            break
        pos, r, q = best[1]
        t = routes[L].pop(pos)
        routes[r].insert(q, t)
        changed.update((L, r))
        for s in (L, r):
            length[s] = route_length(inst, s, routes[s])
    return routes, changed


def refine(inst: Instance, routes: Routes, eligible: np.ndarray | None = None) -> Routes:
    """Every route by :func:`refine_route`, then :func:`balance`."""
    routes = [refine_route(inst, r, b) for r, b in enumerate(routes)]
    return balance(inst, routes, eligible)


# -- genetic operators --------------------------------------------------------------------


def _giant(inst: Instance, routes: Routes) -> list[int]:
    m = inst.n_tasks
    return [x for r, b in enumerate(routes) for x in (m + r, *b)]


def erx_crossover(inst: Instance, a: Routes, b: Routes, rng: np.random.Generator) -> Routes:
    """Modified edge recombination on the giant tours of two parents (module docstring)."""
    m, n = inst.n_tasks, inst.n_robots
    size = m + n
    adj: list[set[int]] = [set() for _ in range(size)]
    for g in (_giant(inst, a), _giant(inst, b)):
        for x, y in zip(g, g[1:] + g[:1], strict=True):
            adj[x].add(y)
    used = np.zeros(size, dtype=bool)
    cur = int(rng.integers(size))
    order = [cur]
    used[cur] = True
    for _ in range(size - 1):
        nb = sorted(x for x in adj[cur] if not used[x])
        cur = int(nb[rng.integers(len(nb))]) if nb else int(rng.choice(np.flatnonzero(~used)))
        used[cur] = True
        order.append(cur)
    k = next(i for i, x in enumerate(order) if x >= m)
    order = order[k:] + order[:k]
    routes: Routes = [[] for _ in range(n)]
    r = -1
    for x in order:
        if x >= m:
            r = x - m
        else:
            routes[r].append(x)
    return routes


def jump_mutation(routes: Routes, rng: np.random.Generator, across: bool,
                  eligible: np.ndarray | None = None) -> Routes:
    """Move one random task to a random position (same robot, or another robot)."""
    out = [list(b) for b in routes]
    full = [r for r, b in enumerate(out) if b]
    if not full:
        return out
    r = int(rng.choice(full))
    t = out[r].pop(int(rng.integers(len(out[r]))))
    targets = [s for s in range(len(out)) if s != r and (eligible is None or eligible[s])]
    s = int(rng.choice(targets)) if across and targets else r
    out[s].insert(int(rng.integers(len(out[s]) + 1)), t)
    return out


def swap_mutation(routes: Routes, rng: np.random.Generator, across: bool) -> Routes:
    """Exchange two random tasks (within one robot's route, or between two robots)."""
    out = [list(b) for b in routes]
    if across:
        full = [r for r, b in enumerate(out) if b]
        if len(full) < 2:
            return out
        r, s = rng.choice(full, size=2, replace=False)
        i, j = int(rng.integers(len(out[r]))), int(rng.integers(len(out[s])))
        out[r][i], out[s][j] = out[s][j], out[r][i]
        return out
    full = [r for r, b in enumerate(out) if len(b) >= 2]
    if not full:
        return out
    r = int(rng.choice(full))
    i, j = rng.choice(len(out[r]), size=2, replace=False)
    out[r][i], out[r][j] = out[r][j], out[r][i]
    return out


# -- the GA ------------------------------------------------------------------------------


def makespan_objective(routes: Routes, times: np.ndarray) -> float:
    """Q, with 1e-6 × the total tour time as a tie-break."""
    return float(times.max() + 1e-6 * times.sum())


@dataclass
class GAResult:
    routes: Routes
    makespan: float
    fitness: float
    history: list[float] = field(default_factory=list)  # best fitness per generation


def random_routes(inst: Instance, rng: np.random.Generator,
                  eligible: np.ndarray | None = None) -> Routes:
    """Each task to a uniformly random (eligible) robot, in random order."""
    robots = np.arange(inst.n_robots) if eligible is None else np.flatnonzero(eligible)
    owner = rng.choice(robots, size=inst.n_tasks)
    order = rng.permutation(inst.n_tasks)
    return [[int(t) for t in order if owner[t] == r] for r in range(inst.n_robots)]


def ga_plan(inst: Instance, rng: np.random.Generator, *, population: int = 20,
            generations: int = 25, p_crossover: float = 0.9, p_mutation: float = 0.3,
            elite: int = 2, objective: Objective = makespan_objective,
            warm_start: Sequence[Routes] = (), eligible: np.ndarray | None = None) -> GAResult:
    """The Ch. 5.3.1 GA (module docstring); returns the best routes found.

    ``warm_start`` routes join the initial population (refined); ``eligible``
    (n,) bool keeps tasks off robots that may not get any (e.g. stopped ones).
    """
    if population < 2 or generations < 0 or not 0 <= elite < population:
        raise ValueError(f"population={population!r}, generations={generations!r}, "
                         f"elite={elite!r}; allowed: population >= 2, generations >= 0, "
                         "0 <= elite < population")
    for name, p in (("p_crossover", p_crossover), ("p_mutation", p_mutation)):
        if not 0.0 <= p <= 1.0:
            raise ValueError(f"{name}={p!r}; allowed: a probability in [0, 1]")
    if eligible is not None and not np.asarray(eligible).any():
        raise ValueError("eligible has no robot; allowed: at least one True")

    def score(routes: Routes) -> float:
        return objective(routes, route_times(inst, routes))

    pop = [refine(inst, [list(b) for b in w], eligible) for w in warm_start]
    while len(pop) < population:
        pop.append(refine(inst, random_routes(inst, rng, eligible), eligible))
    pop = pop[:population]
    fit = np.array([score(x) for x in pop])
    history = [float(fit.min())]
    for _ in range(generations):
        order = np.argsort(fit, kind="stable")
        nxt = [pop[i] for i in order[:elite]]
        nfit = [fit[i] for i in order[:elite]]
        while len(nxt) < population:
            i, j = (_tournament(fit, rng) for _ in range(2))
            child = (erx_crossover(inst, pop[i], pop[j], rng) if rng.random() < p_crossover
                     else [list(b) for b in pop[i]])
            for across in (False, True):
                if rng.random() < p_mutation:
                    child = jump_mutation(child, rng, across, eligible)
                if rng.random() < p_mutation:
                    child = swap_mutation(child, rng, across)
            if eligible is not None:
                child = _evict(inst, child, eligible)
            child = refine(inst, child, eligible)
            nxt.append(child)
            nfit.append(score(child))
        pop, fit = nxt, np.array(nfit)
        history.append(float(fit.min()))
    best = pop[int(np.argmin(fit))]
    return GAResult(best, makespan(inst, best), float(fit.min()), history)


def _tournament(fit: np.ndarray, rng: np.random.Generator) -> int:
    a, b = rng.integers(len(fit), size=2)
    return int(a if fit[a] <= fit[b] else b)


def _evict(inst: Instance, routes: Routes, eligible: np.ndarray) -> Routes:
    """Re-insert tasks a crossover gave to ineligible robots, each at its cheapest place."""
    out = [list(b) if eligible[r] else [] for r, b in enumerate(routes)]
    for r, b in enumerate(routes):
        if eligible[r]:
            continue
        for t in b:
            cost = [(_insertion(inst, s, out[s], t), s) for s in np.flatnonzero(eligible)]
            (c, q), s = min(cost, key=lambda x: x[0][0])
            out[s].insert(q, t)
    return out
