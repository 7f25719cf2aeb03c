"""Task allocation and gossip planning from the dissertation, as pure functions (no env).

Ch. 4 (L985-1172): SSI bundling with bids (4.15) (Alg. 1, :func:`ssi_bundle`), makespan
minimisation (Alg. 2, :func:`minimize_makespan`) over the joint, synchronised timing of
(4.13)-(4.14) (:func:`schedule`), and the gossip auction (Alg. 3, :func:`gossip_auction`).
Ch. 2 (L501-596): the centroid auction (:func:`auction`) and the explorer/task split (2.12)
(:func:`split_robots`). Alg. 4 and the GA of (4.17)-(4.19) live in :mod:`epizoo.policies.ga`
and are re-exported here lazily (``allocation.ga_allocate`` works).

A task ``t`` needs ``requirement[t, k]`` robots of kind ``k`` present at once; it starts when
all robots that hold it have arrived, takes ``work[t]`` seconds, then they all leave. Bundles
are ``list[list[int]]``: ``bundles[r]`` is robot ``r``'s ordered task list.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from functools import cached_property

import numpy as np

Bundles = list[list[int]]


def _array(name: str, value, shape: tuple[int, ...], *, integer: bool = False,
           nonneg: bool = True, positive: bool = False) -> np.ndarray:
    """A read-only float (or int) copy of ``value`` with ``shape``; ValueError names ``name``."""
    a = np.array(value, dtype=float)
    if a.shape != shape:
        raise ValueError(f"{name} must have shape {shape}, got {a.shape}")
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{name} must be finite")
    if (positive and np.any(a <= 0)) or (nonneg and np.any(a < 0)):
        raise ValueError(f"{name} must be {'> 0' if positive else '>= 0'}")
    if integer:
        if np.any(a != np.round(a)):
            raise ValueError(f"{name} must hold integers")
        a = a.astype(np.int64)
    a.setflags(write=False)  # the Problem is frozen; so are its arrays
    return a


@dataclass(frozen=True, eq=False)  # eq=False: arrays have no scalar truth value
class Problem:
    """A static allocation instance: R robots, T tasks, K robot kinds (0=ugv, 1=uav).

    A robot whose kind is ``>= K`` has no capability any task needs (it is never chosen).
    ``ready[r]`` is when robot r can start moving, e.g. when it is told (:func:`gossip_delays`).
    """

    start_dist: np.ndarray  # (R, T) metres, robot r -> task t
    task_dist: np.ndarray  # (T, T) metres between tasks
    speed: np.ndarray  # (R,) m/s > 0
    kinds: np.ndarray  # (R,) int
    requirement: np.ndarray  # (T, K) int
    work: np.ndarray  # (T,) seconds
    reward: np.ndarray  # (T,) lambda_tau of (4.15)
    ready: np.ndarray | None = None  # (R,) seconds; default zeros

    def __post_init__(self) -> None:
        sd = np.asarray(self.start_dist, dtype=float)
        if sd.ndim != 2:
            raise ValueError(f"start_dist must be (R, T), got shape {sd.shape}")
        R, T = sd.shape
        req = np.asarray(self.requirement)
        if req.ndim != 2 or req.shape[0] != T or req.shape[1] < 1:
            raise ValueError(f"requirement must be (T={T}, K>=1), got shape {req.shape}")
        ready = np.zeros(R) if self.ready is None else self.ready
        fields = dict(start_dist=_array("start_dist", sd, (R, T)),
                      task_dist=_array("task_dist", self.task_dist, (T, T)),
                      speed=_array("speed", self.speed, (R,), positive=True),
                      kinds=_array("kinds", self.kinds, (R,), integer=True),
                      requirement=_array("requirement", req, req.shape, integer=True),
                      work=_array("work", self.work, (T,)),
                      reward=_array("reward", self.reward, (T,), nonneg=False),
                      ready=_array("ready", ready, (R,)))
        for name, value in fields.items():
            object.__setattr__(self, name, value)

    @classmethod
    def euclidean(cls, robot_pos, task_pos, speed, kinds, requirement, work=None,
                  reward=None, ready=None) -> Problem:
        """Build the distance matrices of (4.14)'s travel terms with straight-line distance."""
        rp, tp = np.asarray(robot_pos, dtype=float), np.asarray(task_pos, dtype=float)
        if rp.ndim != 2 or rp.shape[1] != 2:
            raise ValueError(f"robot_pos must be (R, 2), got shape {rp.shape}")
        if tp.ndim != 2 or tp.shape[1] != 2:
            raise ValueError(f"task_pos must be (T, 2), got shape {tp.shape}")
        R, T = len(rp), len(tp)
        return cls(start_dist=np.linalg.norm(rp[:, None] - tp[None], axis=-1),
                   task_dist=np.linalg.norm(tp[:, None] - tp[None], axis=-1),
                   speed=np.broadcast_to(np.asarray(speed, dtype=float), (R,)), kinds=kinds,
                   requirement=requirement, work=np.zeros(T) if work is None else work,
                   reward=np.ones(T) if reward is None else reward, ready=ready)

    @property
    def n_robots(self) -> int:
        return self.start_dist.shape[0]

    @property
    def n_tasks(self) -> int:
        return self.start_dist.shape[1]

    @cached_property
    def _py(self) -> tuple[list, list, list, list, list]:
        # Plain lists: the schedulers index scalars in tight loops, where numpy is slow.
        return (self.start_dist.tolist(), self.task_dist.tolist(), self.speed.tolist(),
                self.work.tolist(), self.ready.tolist())

    @cached_property
    def staffable(self) -> np.ndarray:
        """(T,) bool: the whole team has enough robots of every kind for the task."""
        K = self.requirement.shape[1]
        have = np.array([np.count_nonzero(self.kinds == k) for k in range(K)])
        return np.all(self.requirement <= have, axis=1)


@dataclass(frozen=True, eq=False)
class Schedule:
    """Joint timing of a bundle set; nan for tasks nobody holds, inf for blocked ones."""

    start: np.ndarray  # (T,)
    finish: np.ndarray  # (T,)
    robot_finish: np.ndarray  # (R,)
    makespan: float
    feasible: bool


def check_bundles(problem: Problem, bundles: Sequence[Sequence[int]]) -> Bundles:
    """Validate ``bundles`` (one list per robot, task ids in range, no repeats); return a copy."""
    if len(bundles) != problem.n_robots:
        raise ValueError(f"bundles must have {problem.n_robots} lists, got {len(bundles)}")
    out = []
    for r, b in enumerate(bundles):
        b = [int(t) for t in b]
        if any(not 0 <= t < problem.n_tasks for t in b) or len(set(b)) != len(b):
            raise ValueError(f"bundles[{r}]={b} must hold distinct task ids in [0, "
                             f"{problem.n_tasks})")
        out.append(b)
    return out


def schedule(problem: Problem, bundles: Sequence[Sequence[int]]) -> Schedule:
    """Joint, synchronised timing t_{i tau} of (4.13)-(4.14) (and (4.18)) for ``bundles``.

    Robot r leaves its start at ``ready[r]``; a task starts once every robot holding it has
    arrived and ends ``work`` later, when they all leave. Event-driven: a task is started as
    soon as it is the next task of all its holders, so each (robot, task) pair is touched once.
    A cyclic wait leaves tasks unstarted: ``feasible=False``, their times and the blocked
    robots' finish are inf, ``makespan=inf``. An empty bundle finishes at ``ready[r]``.
    """
    b = check_bundles(problem, bundles)
    return _schedule(problem, b)


def _schedule(problem: Problem, b: Bundles) -> Schedule:
    sd, td, speed, work, ready = problem._py
    R, T = problem.n_robots, problem.n_tasks
    holders: list[list[int]] = [[] for _ in range(T)]
    for r, bl in enumerate(b):
        for t in bl:
            holders[t].append(r)
    start, finish = [math.nan] * T, [math.nan] * T
    for t in range(T):
        if holders[t]:
            start[t] = finish[t] = math.inf
    robot_finish = [math.inf] * R
    arrive = [0.0] * R  # arrival time at the robot's next task
    step = [0] * R  # index of the robot's next task
    waiting = [0] * T  # holders whose next task is t
    queue = []
    for r, bl in enumerate(b):
        if not bl:
            robot_finish[r] = ready[r]
            continue
        arrive[r] = ready[r] + sd[r][bl[0]] / speed[r]
        waiting[bl[0]] += 1
        if waiting[bl[0]] == len(holders[bl[0]]):
            queue.append(bl[0])
    done = 0
    while queue:
        t = queue.pop()
        done += 1
        start[t] = max(arrive[r] for r in holders[t])
        finish[t] = start[t] + work[t]
        for r in holders[t]:
            step[r] += 1
            if step[r] == len(b[r]):
                robot_finish[r] = finish[t]
                continue
            nt = b[r][step[r]]
            arrive[r] = finish[t] + td[t][nt] / speed[r]
            waiting[nt] += 1
            if waiting[nt] == len(holders[nt]):
                queue.append(nt)
    feasible = done == sum(1 for h in holders if h)
    makespan = (max(robot_finish) if R else 0.0) if feasible else math.inf
    return Schedule(np.array(start), np.array(finish), np.array(robot_finish, dtype=float),
                    float(makespan), feasible)


def bundle_cost(problem: Problem, r: int, bundle: Sequence[int]) -> float:
    """S_j^{B_j} of (4.15): robot r alone (no waiting) doing ``bundle`` in order.

    ``ready[r]`` + travel from r's start through the bundle + the tasks' work; S(empty) = 0 as
    in the dissertation (so a robot's first bid is lambda minus its full cost of that task).
    """
    if not 0 <= r < problem.n_robots:
        raise ValueError(f"robot r={r} is not in [0, {problem.n_robots})")
    sd, td, speed, work, ready = problem._py
    bundle = [int(t) for t in bundle]
    if not bundle:
        return 0.0
    dist = sd[r][bundle[0]] + sum(td[a][c] for a, c in itertools.pairwise(bundle))
    return ready[r] + dist / speed[r] + sum(work[t] for t in bundle)


def ssi_bundle(problem: Problem, eligible=None, bundles: Sequence[Sequence[int]] | None = None,
               order: Sequence[int] | None = None) -> tuple[Bundles, list[int]]:
    """Alg. 1 (L1009-1029): sequential single-item bundling with bids (4.15), per kind.

    For each task in ``order`` and each kind k it needs, every eligible robot of kind k bids
    h = reward[t] - S_r(B_r (+)_end t); the requirement[t, k] highest bidders (ties: lower
    index) append t. Robots that already hold t in the initial ``bundles`` count towards the
    requirement and do not bid. A task that too few eligible robots of some kind can staff is
    left to nobody and listed in the second return value. Inputs are not mutated.
    """
    R, T = problem.n_robots, problem.n_tasks
    out = check_bundles(problem, bundles if bundles is not None else [[] for _ in range(R)])
    elig = np.ones(R, dtype=bool) if eligible is None else np.asarray(eligible, dtype=bool)
    if elig.shape != (R,):
        raise ValueError(f"eligible must have shape ({R},), got {elig.shape}")
    order = list(range(T)) if order is None else [int(t) for t in order]
    if any(not 0 <= t < T for t in order) or len(set(order)) != len(order):
        raise ValueError(f"order={order} must hold distinct task ids in [0, {T})")
    unassigned = []
    for t in order:
        holds = [t in b for b in out]
        need, bidders = {}, {}
        for k in np.flatnonzero(problem.requirement[t]):
            held = sum(1 for r in range(R) if holds[r] and problem.kinds[r] == k)
            need[k] = max(0, int(problem.requirement[t, k]) - held)
            bidders[k] = [r for r in range(R)
                          if elig[r] and not holds[r] and problem.kinds[r] == k]
        if any(len(bidders[k]) < need[k] for k in need):
            unassigned.append(t)  # assign nobody: a partial team would wait forever
            continue
        for k, n in need.items():
            bids = [(problem.reward[t] - bundle_cost(problem, r, out[r] + [t]), r)
                    for r in bidders[k]]
            for _, r in sorted(bids, key=lambda br: (-br[0], br[1]))[:n]:
                out[r].append(t)
    return out, unassigned


def _key(problem: Problem, b: Bundles) -> tuple[float, float]:
    s = _schedule(problem, b)
    return s.makespan, float(s.robot_finish.sum()) if s.feasible else math.inf


def minimize_makespan(problem: Problem, bundles: Sequence[Sequence[int]],
                      frozen: Iterable[int] = (), max_passes: int = 50) -> Bundles:
    """Alg. 2 (L1037-1081): reorder each non-frozen robot's bundle to cut the joint makespan.

    Each task of robot j is removed and tried at every position of j's bundle; a candidate is
    kept when (makespan, sum of robot finishes) of :func:`schedule` is lexicographically
    strictly smaller, so the makespan never grows. ``frozen`` robots (whose order was already
    told to now-disconnected robots) keep their bundles exactly; no robot gains or loses a
    task. Repeats whole passes until none improves (at most ``max_passes``).
    """
    cur = check_bundles(problem, bundles)
    frozen = {int(j) for j in frozen}
    if any(not 0 <= j < problem.n_robots for j in frozen):
        raise ValueError(f"frozen={sorted(frozen)} must hold robot ids in [0, "
                         f"{problem.n_robots})")
    best = _key(problem, cur)
    for _ in range(max_passes):
        improved = False
        for j in range(problem.n_robots):
            if j in frozen or len(cur[j]) < 2:
                continue
            for task in list(cur[j]):
                base = [t for t in cur[j] if t != task]
                for n in range(len(cur[j])):
                    cand = base[:n] + [task] + base[n:]
                    if cand == cur[j]:
                        continue
                    trial = cur[:j] + [cand] + cur[j + 1:]
                    k = _key(problem, trial)
                    # Exact makespan comparison; the sum only breaks ties, with a tolerance
                    # so float noise cannot make passes cycle.
                    if k[0] < best[0] or (k[0] == best[0] and k[1] < best[1] - 1e-9):
                        cur, best, improved = trial, k, True
        if not improved:
            break
    return cur


def _ids(name: str, ids: Iterable[int], n: int) -> list[int]:
    out = sorted({int(i) for i in ids})
    if any(not 0 <= i < n for i in out):
        raise ValueError(f"{name}={out} must hold robot ids in [0, {n})")
    return out


def _pos_speed(pos, speed) -> tuple[np.ndarray, np.ndarray]:
    pos = np.asarray(pos, dtype=float)
    if pos.ndim != 2 or pos.shape[1] != 2 or not np.all(np.isfinite(pos)):
        raise ValueError(f"pos must be a finite (R, 2) array, got shape {pos.shape}")
    return pos, _array("speed", np.broadcast_to(np.asarray(speed, float), (len(pos),)),
                       (len(pos),), positive=True)


def gossip_auction(informed: Iterable[int], required: Iterable[int], pos, speed,
                   bid: Callable[[int, int], float] | None = None) -> dict[int, list[int]]:
    """Alg. 3 (L1058-1100): assign who tells whom, with the cascade of new gossipers.

    D starts as ``informed``. Each round, every v in D (as at the round's start, ascending)
    picks g* = argmax over untold required g of bid(v, g) (ties: lower g). When several v pick
    the same g*, it goes to the highest bid for it (L1097: "the highest bid for robot j_g"),
    then to the v with the shorter gossip list (spreads the detours, which precede each
    robot's own tasks, L1099), then the lower v; the others wait for the next round. Every
    told robot gossips onward from the next round. Each round tells at least one robot, so
    there are at most len(required) rounds.

    The default bid is minus the time at which v could reach g: when v is free at its current
    location (its own position when told, else the last robot it told) plus the travel to
    pos[g] at speed[v]. Counting when v gets free (not only the last leg) makes a teller with
    a long route lose to a robot it has told; at equal times the load tie-break hands over.
    Returns {v: [g, ...]} for robots with a non-empty list.
    """
    pos, speed = _pos_speed(pos, speed)
    R = len(pos)
    D = set(_ids("informed", informed, R))
    todo = [g for g in _ids("required", required, R) if g not in D]
    if todo and not D:
        raise ValueError("informed is empty, so nobody can tell required robots")
    loc, free = pos.copy(), np.zeros(R)  # default-bid state: where/when v is free
    gossip: dict[int, list[int]] = {}

    def default_bid(v: int, g: int) -> float:
        return -(free[v] + float(np.linalg.norm(loc[v] - pos[g])) / speed[v])

    bid = default_bid if bid is None else bid
    for _ in range(len(todo)):
        if not todo:
            break
        claims: dict[int, tuple[tuple[float, int, int], int]] = {}
        for v in sorted(D):
            # nan bids rank last; ties go to the lower g (max over (bid, -g)).
            scored = [(float(bid(v, g)), -g) for g in todo]
            x, neg_g = max((-math.inf if math.isnan(b) else b, ng) for b, ng in scored)
            g = -neg_g
            rank = (x, -len(gossip.get(v, [])), -v)
            if g not in claims or rank > claims[g][0]:
                claims[g] = (rank, v)
        for g, (_, v) in sorted(claims.items()):
            told = free[v] + float(np.linalg.norm(loc[v] - pos[g])) / speed[v]
            free[v], loc[v], free[g] = told, pos[g], told
            gossip.setdefault(v, []).append(g)
            D.add(g)
            todo.remove(g)
    return gossip


def gossip_delays(informed: Iterable[int], gossip: dict[int, Sequence[int]], pos,
                  speed) -> np.ndarray:
    """(R,) estimated time each robot is told, for use as ``Problem.ready`` (Alg. 3 output).

    0 for ``informed``; a gossiper starts when it was told and visits its list in order at its
    speed, so each target is told at the cumulative travel time. Robots nobody tells are inf
    (they cannot act on the news: drop them via ``eligible`` before building a Problem).
    """
    pos, speed = _pos_speed(pos, speed)
    R = len(pos)
    told = np.full(R, np.inf)
    queue = _ids("informed", informed, R)
    told[queue] = 0.0
    for v, targets in gossip.items():
        _ids("gossip", [v, *targets], R)
    while queue:  # label-correcting: a robot is re-queued whenever it is told earlier
        v = queue.pop(0)
        t, at = told[v], pos[v]
        for g in gossip.get(v, []):
            t += float(np.linalg.norm(at - pos[g])) / speed[v]
            at = pos[g]
            if t < told[g]:
                told[g] = t
                queue.append(g)
    return told


def auction(cost) -> np.ndarray:
    """Ch. 2 cluster auction (L513): each robot gets at most one centroid, cheapest first.

    Repeatedly assigns the globally cheapest (robot, cluster) pair among the unassigned ones;
    ties go to the lower robot index, then the lower cluster index (L513). Robots left over
    when clusters run out get -1.
    """
    c = np.asarray(cost, dtype=float)
    if c.ndim != 2 or np.any(np.isnan(c)):
        raise ValueError(f"cost must be a (R, C) array without nan, got shape {c.shape}")
    R, C = c.shape
    out = np.full(R, -1, dtype=np.int64)
    taken = np.zeros(C, dtype=bool)
    # A stable sort of the row-major flattening orders ties by (robot, cluster).
    for flat in np.argsort(c.ravel(), kind="stable"):
        r, k = divmod(int(flat), C)
        if out[r] < 0 and not taken[k]:
            out[r], taken[k] = k, True
    return out


def _compositions(n: int, parts: int):
    """All tuples of ``parts`` non-negative ints summing to ``n``, lexicographically increasing."""
    if parts == 1:
        yield (n,)
        return
    for first in range(n + 1):
        for rest in _compositions(n - first, parts - 1):
            yield (first, *rest)


def split_robots(n_available: int, task_lengths, tau_e: float, q: float, alpha: float,
                 beta: float) -> tuple[tuple[int, ...], float]:
    """(2.12) (L582): split the rendezvoused robots between exploring and discovered tasks.

    Exhaustive over all compositions z of ``n_available`` into N_d + 1 non-negative parts
    (z[0] explorers, z[n] robots on task n with expected length L_n = task_lengths[n-1]),
    maximising A_z = beta (tau_e - q) z[0] - alpha sum_n L_n / (z[n] + 1). Compositions are
    enumerated in lexicographically increasing order and the first maximum wins ties.
    """
    if int(n_available) != n_available or n_available < 0:
        raise ValueError(f"n_available={n_available} must be a non-negative integer")
    L = np.asarray(task_lengths, dtype=float).reshape(-1)
    if not np.all(np.isfinite(L)) or np.any(L < 0):
        raise ValueError(f"task_lengths={L.tolist()} must be finite and >= 0")
    for name, x in dict(tau_e=tau_e, q=q, alpha=alpha, beta=beta).items():
        if not math.isfinite(x):
            raise ValueError(f"{name}={x} must be finite")
    best_z, best = (), -math.inf
    for z in _compositions(int(n_available), len(L) + 1):
        tasks = sum(length / (m + 1) for length, m in zip(L, z[1:], strict=True))
        a = beta * (tau_e - q) * z[0] - alpha * tasks
        if a > best:  # strict: the first maximum in enumeration order wins
            best_z, best = z, a
    return tuple(int(x) for x in best_z), float(best)


_GA_NAMES = ("GAResult", "brute_force_allocate", "feasible_solution", "ga_allocate", "val")


def __getattr__(name: str):
    # Lazy re-export: ga imports this module, so an eager import here would be circular.
    if name in _GA_NAMES:
        from epizoo.policies import ga

        return getattr(ga, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
