"""Heterogeneous allocation (L1102-1172): Alg. 4 warm starts and the GA of (4.17)-(4.19).

The chromosome (Fig. 4.5) has one gene per requirement slot (task t, kind k, copy c) holding a
robot id and a priority; decoding sorts each robot's tasks by priority into its bundle. The
fitness is the penalty form (4.19) of (4.17), :func:`val`. :func:`brute_force_allocate` is the
exact optimum of the same ``val`` for tiny instances (a test oracle).
"""

from __future__ import annotations

import heapq
import itertools
import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass

import numpy as np

from epizoo.policies.allocation import (
    Bundles,
    Problem,
    _ids,
    _schedule,
    check_bundles,
    minimize_makespan,
    ssi_bundle,
)


def _shortfall(problem: Problem, b: Bundles) -> int:
    """Missing robots summed over (staffable task, kind): the (4.17) capability constraint.

    A robot of the wrong kind in a slot, or one robot in two slots of a task, each leave one
    robot missing. Extra robots break no constraint of (4.17); they only cost time. Tasks the
    whole team cannot staff are skipped: every solution misses them alike.
    """
    K = problem.requirement.shape[1]
    have = np.zeros((problem.n_tasks, K + 1), dtype=np.int64)  # column K: kinds >= K
    for r, bl in enumerate(b):
        have[bl, min(int(problem.kinds[r]), K)] += 1
    missing = np.maximum(problem.requirement - have[:, :K], 0)
    return int(missing[problem.staffable].sum())


def _val(problem: Problem, b: Bundles, penalty: float) -> float:
    s = _schedule(problem, b)
    finish = s.robot_finish
    # A deadlock is one violation of (4.18), costed at the penalty instead of inf.
    time = float(finish[np.isfinite(finish)].sum()) + (0.0 if s.feasible else penalty)
    return time + penalty * _shortfall(problem, b)


def val(problem: Problem, bundles: Sequence[Sequence[int]], penalty: float = 1e6) -> float:
    """(4.19) (L1161): sum of robot finish times + ``penalty`` per violated constraint.

    Violations: each robot missing from a (staffable task, kind) requirement of (4.17)
    (capability mismatches and duplicates show up this way) and a deadlocked schedule
    ((4.18) has no solution; the blocked robots' inf finish times are left out).
    """
    if not penalty > 0:
        raise ValueError(f"penalty={penalty} must be > 0")
    return _val(problem, check_bundles(problem, bundles), penalty)


def _by_global_order(problem: Problem, holders: dict[int, list[int]],
                     rng: np.random.Generator) -> Bundles:
    # Every robot visits its tasks in one shared random order: a global order admits no
    # cyclic wait, so the schedule is deadlock-free by construction.
    rank = rng.permutation(problem.n_tasks)
    b: Bundles = [[] for _ in range(problem.n_robots)]
    for t in sorted(holders, key=lambda t: rank[t]):
        for r in holders[t]:
            b[r].append(t)
    return b


def feasible_solution(problem: Problem, rng: np.random.Generator,
                      informed: Iterable[int] | None = None, threshold: float = 0.5) -> Bundles:
    """Alg. 4 (L1126-1154): a random allocation that meets (4.17)-(4.18), to seed the GA.

    v_r starts as the ``informed`` robots (all robots if None). Each round, every pending task
    that v_r can staff is, if v_r is everyone or ``rng.random() > threshold``, given uniformly
    drawn distinct robots of v_r of each required kind (line 6); otherwise it waits. Each
    informed robot left without a task this round gossips to a random uninformed robot
    (lines 14-18), so v_r grows until it is the whole team and every staffable task is
    placed. Bundles follow one random task order shared by all robots (no deadlock); tasks the
    team cannot staff are skipped. Falls back to SSI if the result were ever infeasible.
    """
    R, K = problem.n_robots, problem.requirement.shape[1]
    if not 0.0 <= threshold <= 1.0:
        raise ValueError(f"threshold={threshold} must be in [0, 1]")
    v_r = set(range(R)) if informed is None else set(_ids("informed", informed, R))
    pending = [t for t in np.flatnonzero(problem.staffable) if problem.requirement[t].any()]
    holders: dict[int, list[int]] = {}
    while pending:
        pool = sorted(v_r)
        busy: set[int] = set()
        waiting = []
        for t in rng.permutation(pending):
            t = int(t)
            by_kind = [[r for r in pool if problem.kinds[r] == k] for k in range(K)]
            can = all(len(by_kind[k]) >= problem.requirement[t, k] for k in range(K))
            if can and (len(v_r) == R or rng.random() > threshold):
                holders[t] = sorted(int(r) for k in range(K)
                                    for r in rng.choice(by_kind[k], problem.requirement[t, k],
                                                        replace=False))
                busy.update(holders[t])
            else:
                waiting.append(t)
        pending = waiting
        outside = sorted(set(range(R)) - v_r)
        if pending and outside:
            # At least one new robot per round, so the loop ends even with nobody informed.
            n_new = max(1, sum(1 for v in pool if v not in busy))
            v_r.update(int(rng.choice(outside)) for _ in range(n_new))
    b = _by_global_order(problem, holders, rng)
    if _schedule(problem, b).feasible and _shortfall(problem, b) == 0:
        return b
    return ssi_bundle(problem)[0]  # defensive: unreachable by construction


@dataclass(frozen=True)
class GAResult:
    """The GA's best bundles, their (4.19) ``cost``, the warm start's cost, generations run."""

    bundles: Bundles
    cost: float
    warm_cost: float
    generations_run: int


class _Codec:
    """Slots (t, k) of staffable tasks and the bundle <-> (robots, priorities) maps."""

    def __init__(self, problem: Problem) -> None:
        self.problem = problem
        req = problem.requirement
        slots = [(int(t), k) for t in np.flatnonzero(problem.staffable)
                 for k in range(req.shape[1]) for _ in range(int(req[t, k]))]
        self.task = np.array([t for t, _ in slots], dtype=np.int64)
        self.kind = np.array([k for _, k in slots], dtype=np.int64)

    def decode(self, robots: np.ndarray, prio: np.ndarray) -> Bundles:
        # A task's priority is the mean of its slots' priorities and every robot sorts its
        # tasks by it: one global order, so no chromosome decodes to a cyclic wait. That loses
        # no solution: any deadlock-free bundle set is consistent with some global task order
        # (a topological order of its precedences), and it spares the GA the deadlocks that
        # per-slot orders of co-held tasks would breed.
        T = self.problem.n_tasks
        total = np.bincount(self.task, weights=prio, minlength=T)
        count = np.bincount(self.task, minlength=T)
        task_prio = (total / np.maximum(count, 1)).tolist()
        held = sorted({(task_prio[t], t, r)
                       for r, t in zip(robots.tolist(), self.task.tolist(), strict=True)})
        b: Bundles = [[] for _ in range(self.problem.n_robots)]
        for _, t, r in held:  # a robot in two slots of one task does it once
            b[r].append(t)
        return b

    def encode(self, b: Bundles, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
        kinds = self.problem.kinds
        robots = np.empty(len(self.task), dtype=np.int64)
        rank = _global_order(self.problem, b)
        for (t, k), idx in itertools.groupby(range(len(self.task)),
                                             key=lambda i: (self.task[i], self.kind[i])):
            idx = list(idx)
            have = [r for r in range(len(b)) if kinds[r] == k and t in b[r]][:len(idx)]
            spare = [r for r in np.flatnonzero(kinds == k) if r not in have]
            # Missing holders (an under-staffed warm start) are filled with random robots.
            extra = (rng.choice(spare, len(idx) - len(have), replace=False).tolist()
                     if len(idx) > len(have) else [])
            robots[idx] = have + extra
        return robots, (rank[self.task] + 0.5) / max(1, self.problem.n_tasks)


def _global_order(problem: Problem, b: Bundles) -> np.ndarray:
    """(T,) rank of each task in a topological order of the bundles' precedences (Kahn).

    Ready tasks are taken lowest id first; tasks on a cycle (a deadlocked ``b``) go last.
    """
    T = problem.n_tasks
    succ: list[set[int]] = [set() for _ in range(T)]
    for bl in b:
        for a, c in itertools.pairwise(bl):
            succ[a].add(c)
    indeg = np.zeros(T, dtype=np.int64)
    for a in range(T):
        for c in succ[a]:
            indeg[c] += 1
    heap = [t for t in range(T) if indeg[t] == 0]
    heapq.heapify(heap)
    order = []
    while heap:
        a = heapq.heappop(heap)
        order.append(a)
        for c in succ[a]:
            indeg[c] -= 1
            if indeg[c] == 0:
                heapq.heappush(heap, c)
    order += [t for t in range(T) if t not in order]
    rank = np.empty(T)
    rank[order] = np.arange(T)
    return rank


def ga_allocate(problem: Problem, rng: np.random.Generator, population: int = 30,
                generations: int = 40, mutation_rate: float = 0.2,
                warm_start: Sequence[Sequence[int]] | None = None,
                penalty: float = 1e6) -> GAResult:
    """GA for (4.17)-(4.19) (L1119-1165): point mutation, one-point crossover, roulette wheel.

    The initial population is the warm start (default: SSI, Alg. 1, then Alg. 2) encoded as a
    chromosome plus :func:`feasible_solution` (Alg. 4) samples. Each child is a one-point
    crossover of two roulette-selected parents (weight 1 / (1 + val - min val)); with
    probability ``mutation_rate`` one gene is mutated (its robot redrawn from all robots, or
    its priority redrawn). Elitism keeps the best so far, and the warm start itself competes at
    the end, so ``cost <= warm_cost``. Deterministic given ``rng``.
    """
    if int(population) != population or population < 2:
        raise ValueError(f"population={population} must be an integer >= 2")
    if int(generations) != generations or generations < 0:
        raise ValueError(f"generations={generations} must be a non-negative integer")
    if not 0.0 <= mutation_rate <= 1.0:
        raise ValueError(f"mutation_rate={mutation_rate} must be in [0, 1]")
    if not penalty > 0:
        raise ValueError(f"penalty={penalty} must be > 0")
    if warm_start is None:
        warm = minimize_makespan(problem, ssi_bundle(problem)[0])
    else:
        warm = check_bundles(problem, warm_start)
    warm_cost = _val(problem, warm, penalty)
    codec = _Codec(problem)
    S, R = len(codec.task), problem.n_robots
    if S == 0:  # nothing to allocate: the warm start is as good as anything
        return GAResult(warm, warm_cost, warm_cost, 0)

    pop = [codec.encode(warm, rng)]
    while len(pop) < population:
        pop.append(codec.encode(feasible_solution(problem, rng), rng))
    cost = np.array([_val(problem, codec.decode(*c), penalty) for c in pop])
    best_i = int(np.argmin(cost))
    best, best_cost = pop[best_i], float(cost[best_i])
    for _ in range(int(generations)):
        weight = 1.0 / (1.0 + cost - cost.min())
        parents = rng.choice(len(pop), size=(population - 1, 2), p=weight / weight.sum())
        children = [best]  # elitism
        for a, c in parents:
            cut = int(rng.integers(1, S)) if S > 1 else 0
            robots = np.concatenate([pop[a][0][:cut], pop[c][0][cut:]])
            prio = np.concatenate([pop[a][1][:cut], pop[c][1][cut:]])
            for i in np.flatnonzero(rng.random(S) < mutation_rate):
                if rng.random() < 0.5:
                    robots[i] = rng.integers(R)
                else:
                    prio[i] = rng.random()
            children.append((robots, prio))
        pop = children
        cost = np.array([_val(problem, codec.decode(*c), penalty) for c in pop])
        i = int(np.argmin(cost))
        if cost[i] < best_cost:
            best, best_cost = pop[i], float(cost[i])
    bundles = codec.decode(*best)
    if warm_cost <= best_cost:
        bundles, best_cost = warm, warm_cost
    return GAResult(bundles, best_cost, warm_cost, int(generations))


def brute_force_allocate(problem: Problem, penalty: float = 1e6) -> tuple[Bundles, float]:
    """Exact minimum of (4.19) :func:`val` for tiny instances (<= 4 robots, <= 3 tasks).

    Enumerates every capability-feasible choice of distinct robots of each kind for each
    staffable task and every task order per robot; the first minimum found wins ties.
    """
    R, T, K = problem.n_robots, problem.n_tasks, problem.requirement.shape[1]
    if R > 4 or T > 3:
        raise ValueError(f"brute force is for n_robots <= 4 and n_tasks <= 3, got {R}, {T}")
    tasks = [int(t) for t in np.flatnonzero(problem.staffable)]
    choices = []
    for t in tasks:
        per_kind = [itertools.combinations(np.flatnonzero(problem.kinds == k).tolist(),
                                           int(problem.requirement[t, k])) for k in range(K)]
        choices.append([sum(c, ()) for c in itertools.product(*per_kind)])
    best: tuple[Bundles, float] = ([[] for _ in range(R)], math.inf)
    for assignment in itertools.product(*choices):
        held: list[list[int]] = [[] for _ in range(R)]
        for t, team in zip(tasks, assignment, strict=True):
            for r in team:
                held[r].append(t)
        for orders in itertools.product(*(itertools.permutations(h) for h in held)):
            b = [list(o) for o in orders]
            v = _val(problem, b, penalty)
            if v < best[1]:
                best = (b, v)
    return best
