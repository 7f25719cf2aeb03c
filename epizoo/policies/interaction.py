"""The interaction reward of Ch. 5.3.2, (5.3)–(5.8), and the planners built on it.

A plan's robots are simulated along their tours on a time grid and an
*interaction* is two robots within ``r_c`` (L1382). For robot i:

- (5.3) potential ``U_i(x) = x`` for ``0 < x <= Φ_i``, ``Φ_i`` for
  ``Φ_i < x <= 2Φ_i``, else 0, with ``Φ_i = (τ_i^e − τ_i^s) / 2``;
- (5.4) at every grid time t in ``[τ_i^s, τ_i^e]`` at which i interacts,
  ``R_i(t) = ρ·U_i(t − t_i^lr)`` and ``t_i^lr ← t``;
- (5.5) ``R_tot = Σ_t Σ_i R_i(t)``;
- (5.6) ``P_i = (t_i^int − σ·t_i^max)·ρ`` when ``t_i^int > σ·t_i^max``;
- (5.7) weighted: minimise ``Q − R_tot + P_tot``;
- (5.8) bilevel: with ``Q*`` the makespan-optimal plan's Q, maximise
  ``R_tot − P_tot − ΔQ`` subject to ``ΔQ = Q − Q* <= δ·Q*``.

Choices the seed leaves open (ours):

- **Time discretisation**: grid ``t_k = k·dt`` from 0 to Q with ``dt = 0.5 s``
  (the env's step, so an interaction is what the env would see as a link).
  Robots move along straight legs at their speed; a robot that has finished
  waits at its end depot and still counts as a partner for others.
- **Window**: ``[τ_i^s, τ_i^e] = [0, 0.9]·t_i^max`` (``window``), t_i^max being
  robot i's own tour time; ``t_i^lr`` starts at ``τ_i^s``. Every interaction in
  the window updates ``t_i^lr``, including one whose reward is 0, so a long
  contact earns a large reward at its first step and ``ρ·dt`` per step after
  it: redundant interactions are hardly rewarded, as the seed intends.
- **ρ** = half the mean distance between distinct tasks (L1395), or 1 with
  fewer than two tasks. It is used as a plain number: (5.7) adds seconds
  (Q) and ρ·seconds (R, P), as the seed does.
- **t_i^int** of a robot that never interacts during its tour is
  ``t_i^max`` (its penalty is then ``(1 − σ)·t_i^max·ρ``); ``σ = 0.5`` (L1401).
- **Bilevel feasibility**: a plan with ``ΔQ > δ·Q*`` scores
  ``1e6·(1 + ΔQ/Q*)``, worse than any feasible one; the GA of the second
  level is warm-started with the ``Q*`` plan, which is feasible. ``δ = 0.3`` (L1519).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from epizoo.policies import mtsp_ga as ga

VARIANTS = ("makespan", "weighted", "bilevel")


@dataclass(frozen=True)
class InteractionParams:
    """Parameters of (5.3)–(5.8); see the module docstring for each default."""

    comm_radius: float = 5.0
    dt: float = 0.5
    window: tuple[float, float] = (0.0, 0.9)
    sigma: float = 0.5
    rho: float | None = None  # None: half the mean inter-task distance

    def __post_init__(self) -> None:
        lo, hi = self.window
        if not (self.comm_radius >= 0 and self.dt > 0 and 0 <= lo <= hi <= 1
                and 0 <= self.sigma <= 1):
            raise ValueError(f"comm_radius={self.comm_radius!r} (>= 0), dt={self.dt!r} (> 0), "
                             f"window={self.window!r} (0 <= a <= b <= 1), sigma={self.sigma!r} "
                             "(in [0, 1]): some value is out of range")


def rho_of(inst: ga.Instance) -> float:
    """Half the mean distance between distinct tasks (1.0 with fewer than two tasks)."""
    m = inst.n_tasks
    if m < 2:
        return 1.0
    d = inst.dist[:m, :m]
    return float(d[np.triu_indices(m, 1)].mean() / 2.0)


def trajectories(inst: ga.Instance, routes: ga.Routes, times: np.ndarray) -> np.ndarray:
    """(K, n, 2) every robot's position at each grid time ``times`` (K,)."""
    if inst.pos is None:
        raise ValueError("the interaction reward needs a Euclidean instance (Instance.pos)")
    out = np.empty((len(times), inst.n_robots, 2))
    for r, b in enumerate(routes):
        p = inst.path(r, b)
        xy = inst.pos[p]
        cum = np.concatenate([[0.0], np.cumsum(inst.dist[p[:-1], p[1:]])])
        s = np.minimum(times * inst.speed[r], cum[-1])
        # Locate each arc length on its leg (a zero-length leg is skipped by searchsorted).
        leg = np.clip(np.searchsorted(cum, s, side="right") - 1, 0, len(p) - 2)
        span = cum[leg + 1] - cum[leg]
        frac = np.where(span > 0, (s - cum[leg]) / np.where(span > 0, span, 1.0), 0.0)
        out[:, r] = xy[leg] + frac[:, None] * (xy[leg + 1] - xy[leg])
    return out


def potential(x: np.ndarray, phi: float) -> np.ndarray:
    """(5.3) ``U_i(x)``."""
    x = np.asarray(x, dtype=float)
    return np.where((x > 0) & (x <= phi), x, np.where((x > phi) & (x <= 2 * phi), phi, 0.0))


@dataclass(frozen=True)
class InteractionScore:
    rewards: np.ndarray  # (n,) Σ_t R_i(t)
    penalties: np.ndarray  # (n,) P_i
    first_contact: np.ndarray  # (n,) t_i^int
    makespan: float

    @property
    def reward(self) -> float:
        return float(self.rewards.sum())

    @property
    def penalty(self) -> float:
        return float(self.penalties.sum())


def score(inst: ga.Instance, routes: ga.Routes, params: InteractionParams,
          rho: float | None = None) -> InteractionScore:
    """R_i (5.4)–(5.5) and P_i (5.6) of a plan on the ``params.dt`` grid."""
    rho = (params.rho if params.rho is not None else rho_of(inst)) if rho is None else rho
    t_max = ga.route_times(inst, routes)
    q = float(t_max.max())
    times = np.arange(int(np.floor(q / params.dt + 1e-9)) + 1) * params.dt
    xy = trajectories(inst, routes, times)
    d2 = ((xy[:, :, None, :] - xy[:, None, :, :]) ** 2).sum(-1)
    n = inst.n_robots
    contact = (d2 <= params.comm_radius ** 2) & ~np.eye(n, dtype=bool)[None]
    interacts = contact.any(axis=2)  # (K, n)
    lo, hi = params.window
    rewards, penalties, first = np.zeros(n), np.zeros(n), t_max.copy()
    for i in range(n):
        ts, te = lo * t_max[i], hi * t_max[i]
        phi = (te - ts) / 2.0
        hits = times[interacts[:, i] & (times >= ts - 1e-9) & (times <= te + 1e-9)]
        rewards[i] = rho * potential(np.diff(np.concatenate([[ts], hits])), phi).sum()
        during = times[interacts[:, i] & (times <= t_max[i] + 1e-9)]
        if len(during):
            first[i] = during[0]
        if first[i] > params.sigma * t_max[i]:
            penalties[i] = (first[i] - params.sigma * t_max[i]) * rho
    return InteractionScore(rewards, penalties, first, q)


def weighted_objective(inst: ga.Instance, params: InteractionParams) -> ga.Objective:
    """(5.7) as a GA objective (lower is better): ``Q − R_tot + P_tot``."""
    rho = params.rho if params.rho is not None else rho_of(inst)

    def objective(routes: ga.Routes, times: np.ndarray) -> float:
        s = score(inst, routes, params, rho)
        return s.makespan - s.reward + s.penalty

    return objective


def bilevel_objective(inst: ga.Instance, params: InteractionParams, q_star: float,
                      delta: float) -> ga.Objective:
    """(5.8) as a GA objective: ``−(R_tot − P_tot − ΔQ)`` if ``ΔQ <= δ·Q*``, else a penalty."""
    if not 0.0 <= delta <= 1.0:
        raise ValueError(f"delta={delta!r}; allowed: a fraction in [0, 1]")
    rho = params.rho if params.rho is not None else rho_of(inst)

    def objective(routes: ga.Routes, times: np.ndarray) -> float:
        dq = float(times.max()) - q_star
        if dq > delta * q_star + 1e-9:
            return 1e6 * (1.0 + dq / max(q_star, 1e-9))
        s = score(inst, routes, params, rho)
        return -(s.reward - s.penalty - dq)

    return objective


def plan(inst: ga.Instance, rng: np.random.Generator, variant: str = "bilevel",
         params: InteractionParams | None = None, delta: float = 0.3,
         **ga_args) -> ga.GAResult:
    """A centralized mission plan: ``"makespan"`` (5.2), ``"weighted"`` (5.7) or ``"bilevel"``
    (5.8, the seed's experiments with ``δ = 0.3``). ``ga_args`` go to :func:`ga.ga_plan`."""
    if variant not in VARIANTS:
        raise ValueError(f"variant={variant!r}; allowed: {VARIANTS}")
    params = InteractionParams() if params is None else params
    if variant == "weighted":
        base = ga.ga_plan(inst, rng, **ga_args)
        ga_args = {**ga_args, "warm_start": [base.routes]}
        return ga.ga_plan(inst, rng, objective=weighted_objective(inst, params), **ga_args)
    base = ga.ga_plan(inst, rng, **ga_args)
    if variant == "makespan":
        return base
    obj = bilevel_objective(inst, params, base.makespan, delta)
    return ga.ga_plan(inst, rng, objective=obj, warm_start=[base.routes], **ga_args)
