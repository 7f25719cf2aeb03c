"""Goal-configuration inference of Ch. 6 (converge-v0): evidence, goal distributions, EFE.

Everything here is one robot ``i``'s computation from its own observation
(its position, the goals, everyone's sensor type, and its own measurements
folded into :class:`~epizoo.epistemic.tracks.TeammateTracks`). The pipeline,
with the choices the seed leaves open stated where they are made:

- **Evidence** (6.18)–(6.19): ``e = exp(−h/η)`` per goal, ``η = eta``
  (default 0.25). ``h`` of observer ``o`` on a target robot with position
  ``x`` and velocity ``v`` (particle expectations over my track of it)
  depends on ``o``'s sensor type (Fig. 6.4: a camera gives angles, a depth
  sensor also distances):
  ``h_b(g) = (1 − cos∠(v, g − x))/2 + (1 − cos(β_ox − β_og))/2`` — is the target
  heading at ``g``, and does it lie in ``g``'s direction as seen from ``o``
  (the heading term is 0 within ``success_radius`` of ``g`` and 1/2 when
  ``v = 0``; the sight-line term is 1/2 when ``o`` stands on ``g``);
  ``h_r(g) = h_b(g) + ‖g − x‖/diag`` for a range observer (range ≻ bearing: it
  computes everything a bearing sensor can). About *itself* (zero order) a
  robot uses its exact state: heading term plus distance term. ``h`` is taken
  *relative* — minus its minimum over goals, so the best-aligned goal has
  ``h = 0``, ``e = 1`` — because ``e ∈ (0, 1]`` enters a softmax (6.20): with raw
  ``h`` of order 1 every ``e`` is near 0 and the softmax is nearly flat.
- **Perspectives** (order ``k``, (6.19), L1700): order 1 is my own view of
  everyone. Order 2 adds what each teammate ``a`` believes about me, order 3
  also what ``a`` believes about each other robot ``j``: I simulate ``a``'s
  first-order view (6.24) from my own tracks — ``a`` at my estimate of its
  position, through ``a``'s sensor type — and add its expectation to my
  evidence (6.25). A perspective I cannot compute (ω_a ≻ ω_i: ``a``
  ranges, I only take bearings) is zeroed, ``h = 0``, so ``e = 1`` for every goal: a uniform
  term that leaves the softmax unchanged, i.e. no information (L1702). So a
  bearing robot among range robots reasons exactly at first order, and a
  range robot's belief moves toward what its bearing teammates can see.
- **Per-robot goal distribution** (6.20): ``P[j] = softmax(Σ_k e^(k)[j])``.
- **Likelihood over 𝒢** (6.21)–(6.23): ``L(c) = Π_j P[j, c_j]``, renormalised
  over the valid configurations.
- **Posterior** (6.15): ``q ∝ L · prior`` with ``prior = (1 − ε) q_prev + ε/|𝒢|``
  (``ε = forget``, default 0.05): the seed gives no forgetting rule; without
  one the product of 100 likelihoods freezes the belief after a few steps.
- **Goal subset** (6.30)–(6.31): ``G_c = {argmax_g P[j, g] : j}``; higher
  order considers only headings toward goals of the configurations inside
  ``G_c`` (every goal when no configuration lies inside it, as happens in a
  distinct-goals mission whenever two robots' favourites coincide).
- **Action** (6.16)–(6.17): candidate policies are one step at full speed
  toward each goal (stopping on it; no "stay" candidate — staying would tie
  with moving whenever the belief is settled, and a robot already on its goal
  stays by heading to it). For each, the robot predicts one step (itself
  exactly, teammates at their mean tracked velocity), the predicted posterior
  ``q'`` and ``F = H[q'] + KL[q' ‖ p_x]``, where ``p_x(c) ∝ exp(−T(c)/τ)`` is the
  distribution the (predicted) state implies — ``T(c)`` the time for the team
  to occupy ``c`` at full speed, ``τ = tau`` (default 5 s). Higher order adds
  the same ``F`` of every measurable teammate's simulated posterior (nested
  beliefs over 𝒢, updated each iteration from their simulated first-order
  views): the robot prefers moves that leave *the others* confident too
  (legibility). It picks the least ``F``; ties go to the earlier candidate.
"""

from __future__ import annotations

import numpy as np

from epizoo.epistemic.tracks import RANGE


def softmax(x: np.ndarray, axis: int = -1) -> np.ndarray:
    z = np.exp(x - np.max(x, axis=axis, keepdims=True))
    return z / z.sum(axis=axis, keepdims=True)


def entropy(q: np.ndarray) -> float:
    q = q[q > 0]
    return float(-(q * np.log(q)).sum())


def kl(q: np.ndarray, p: np.ndarray) -> float:
    m = q > 0
    return float((q[m] * (np.log(q[m]) - np.log(np.maximum(p[m], 1e-300)))).sum())


class IntentModel:
    """Robot ``me``'s belief over 𝒢 and its expected-free-energy heading choice."""

    def __init__(self, me: int, sensors: np.ndarray, goals: np.ndarray,
                 configurations: np.ndarray, size: tuple[float, float], success_radius: float,
                 max_speed: float, dt: float, order: int = 3, eta: float = 0.25,
                 forget: float = 0.05, tau: float = 5.0, goal_subset: bool = True,
                 legibility: bool = True) -> None:
        if order not in (1, 2, 3):
            raise ValueError(f"order={order!r}; allowed: 1, 2, 3")
        for name, v in (("eta", eta), ("tau", tau)):
            if not v > 0:
                raise ValueError(f"{name}={v!r}; allowed: > 0")
        if not 0.0 <= forget < 1.0:
            raise ValueError(f"forget={forget!r}; allowed: [0, 1)")
        self.me, self.sensors = me, np.asarray(sensors, dtype=int)
        self.n = len(self.sensors)
        self.goals = np.asarray(goals, dtype=float)
        self.configs = np.asarray(configurations, dtype=int)  # (C, N)
        self.size = np.asarray(size, dtype=float)
        self.diag = float(np.hypot(*self.size))
        self.radius, self.vmax, self.dt = float(success_radius), float(max_speed), float(dt)
        self.order, self.eta, self.forget, self.tau = order, float(eta), float(forget), float(tau)
        self.goal_subset = goal_subset and order > 1
        self.legibility = legibility and order > 1
        c = len(self.configs)
        self.q = np.full(c, 1.0 / c)
        # Nested beliefs: my simulation of each measurable teammate's posterior over 𝒢.
        self.others = ([a for a in range(self.n) if a != me and self.sensors[a] <= self.sensors[me]]
                       if self.legibility else [])
        self.q_nested = {a: np.full(c, 1.0 / c) for a in self.others}
        self.last_P = np.full((self.n, len(self.goals)), 1.0 / len(self.goals))

    # -- evidence and goal distributions ------------------------------------------------
    def row_kind(self, viewer: int, j: int) -> int:
        """Evidence type ``viewer`` applies to ``j``: full about itself, its sensor otherwise."""
        return RANGE if viewer == j else int(self.sensors[viewer])

    def geometry(self, pos: np.ndarray, vel: np.ndarray, w: np.ndarray,
                 observers: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Particle-expected evidence terms from target states (N, P, 2), weights (N, P).

        Returns ``heading`` (N, G), ``dist`` (N, G) (already / diag) and ``los``
        (N_obs, N, G): the line-of-sight term of observer ``o`` (at
        ``observers[o]``) on target ``j``.
        """
        d = self.goals[None, None] - pos[:, :, None]  # (N, P, G, 2)
        dist = np.linalg.norm(d, axis=-1)
        speed = np.linalg.norm(vel, axis=-1)[..., None]
        dot = np.einsum("npk,npgk->npg", vel, d)
        with np.errstate(invalid="ignore", divide="ignore"):
            cos = np.where((speed > 1e-9) & (dist > 1e-9), dot / (speed * dist), 0.0)
        heading = np.where(dist <= self.radius, 0.0, (1.0 - cos) / 2.0)
        rel = pos[None] - observers[:, None, None]  # (O, N, P, 2)
        b_target = np.arctan2(rel[..., 1], rel[..., 0])
        to_goal = self.goals[None] - observers[:, None]  # (O, G, 2)
        b_goal = np.arctan2(to_goal[..., 1], to_goal[..., 0])
        los = (1.0 - np.cos(b_target[..., None] - b_goal[:, None, None])) / 2.0
        # An observer standing on a goal sees no direction to it: uninformative there.
        on_goal = np.linalg.norm(to_goal, axis=-1) <= self.radius  # (O, G)
        los = np.where(on_goal[:, None, None], 0.5, los)
        return (np.einsum("np,npg->ng", w, heading),
                np.einsum("np,npg->ng", w, dist) / self.diag,
                np.einsum("np,onpg->ong", w, los))

    def goal_distributions(self, geom: tuple[np.ndarray, np.ndarray, np.ndarray],
                           viewer: int | None = None, order: int | None = None) -> np.ndarray:
        """(6.18)–(6.20) and (6.25): ``P`` (N, G), viewer's goal distribution per robot."""
        v = self.me if viewer is None else viewer
        order = self.order if order is None else order
        heading, dist, los = geom
        n, g = heading.shape
        eye = np.eye(n, dtype=bool)
        rng_obs = (self.sensors == RANGE)[:, None, None] | eye[:, :, None]
        # h of observer o on target j through o's sensor (full knowledge of itself).
        h = heading[None] + np.where(eye[:, :, None], 0.0, los) + rng_obs * dist[None]
        # Relative evidence: the best-aligned goal of each (observer, target) gets h = 0.
        h = h - h.min(axis=-1, keepdims=True)
        total = np.exp(-h[v] / self.eta)  # e^(1): my own view of everyone (and me)
        if order >= 2:
            target = np.ones((n, n), dtype=bool) if order == 3 else np.zeros((n, n), bool)
            target[:, v] = True  # second order: what a believes about me
            mask = target & ~eye
            mask[v] = False  # a ≠ me
            measurable = self.sensors <= self.sensors[v]
            e_a = np.where(measurable[:, None, None], np.exp(-h / self.eta),
                           1.0)  # ω_a ≻ ω_i: h = 0, e = 1 (L1702)
            total = total + np.einsum("aj,ajg->jg", mask, softmax(e_a))  # E[P_a^(1)], (6.25)
        return softmax(total, axis=1)

    def likelihood(self, P: np.ndarray, configs: np.ndarray | None = None) -> np.ndarray:
        """(6.22)–(6.23): ``L(c) ∝ Π_j P[j, c_j]`` over ``configs`` (default 𝒢)."""
        configs = self.configs if configs is None else configs
        joint = np.prod(P[np.arange(self.n)[None, :], configs], axis=1)
        s = joint.sum()
        return joint / s if s > 0 else np.full(len(configs), 1.0 / len(configs))

    def _bayes(self, q: np.ndarray, L: np.ndarray) -> np.ndarray:
        """(6.15) with the forgetting prior."""
        prior = (1.0 - self.forget) * q + self.forget / len(q)
        post = L * prior
        s = post.sum()
        return post / s if s > 0 else prior

    # -- the per-iteration update --------------------------------------------------------
    def update(self, pos: np.ndarray, vel: np.ndarray, w: np.ndarray) -> np.ndarray:
        """Fold in this iteration's tracks (N, P, 2); returns the posterior ``q`` over 𝒢."""
        observers = np.einsum("np,npk->nk", w, pos)
        geom = self.geometry(pos, vel, w, observers)
        P = self.goal_distributions(geom)
        self.last_P = P
        self.q = self._bayes(self.q, self.likelihood(P))
        for a in self.others:
            Pa = self.goal_distributions(geom, viewer=a, order=1)
            self.q_nested[a] = self._bayes(self.q_nested[a], self.likelihood(Pa))
        return self.q

    def chosen_goals(self) -> np.ndarray:
        """(6.30)–(6.31): ``G_c``, every robot's most likely goal under my last ``P``."""
        return np.unique(np.argmax(self.last_P, axis=1))

    def reach_distribution(self, pos: np.ndarray) -> np.ndarray:
        """``p_x(c) ∝ exp(−T(c)/τ)``, ``T(c)`` the full-speed time to occupy ``c`` from ``pos``."""
        d = np.linalg.norm(self.goals[self.configs] - pos[None, :, :], axis=-1)
        t = np.maximum(d - self.radius, 0.0).max(axis=1) / self.vmax
        return softmax(-t / self.tau)

    def free_energy(self, q: np.ndarray, P: np.ndarray, p_x: np.ndarray) -> float:
        """(6.16)–(6.17) for one predicted step: ``H[q'] + KL[q' ‖ p_x]``."""
        qn = self._bayes(q, self.likelihood(P))
        return entropy(qn) + kl(qn, p_x)

    def candidates(self) -> list[int | None]:
        """Candidate policies: one heading (toward it, stopping on it) per goal.

        With the goal subset (6.31) only goals of the configurations that lie inside
        ``G_c``; all goals when no configuration does (e.g. two robots' favourites
        coincide in a distinct-goals mission).
        """
        if self.goal_subset:
            gc = set(self.chosen_goals().tolist())
            inside = [c for c in self.configs.tolist() if set(c) <= gc]
            if inside:
                return sorted({g for c in inside for g in c})
        return list(range(len(self.goals)))

    def heading(self, own_pos: np.ndarray, goal: int | None) -> np.ndarray:
        """Velocity command (fraction of max speed) for one candidate; stops on the goal."""
        if goal is None:
            return np.zeros(2)
        d = self.goals[goal] - own_pos
        return d / max(float(np.linalg.norm(d)), self.vmax * self.dt)

    def act(self, own_pos: np.ndarray, mean_pos: np.ndarray, mean_vel: np.ndarray) -> np.ndarray:
        """The least-free-energy heading (6.17) as a velocity command in [−1, 1]²."""
        pred_pos = np.clip(mean_pos + mean_vel * self.dt, 0.0, self.size)
        pred_vel = mean_vel.copy()
        best, best_f = np.zeros(2), np.inf
        ones = np.ones((self.n, 1))
        for goal in self.candidates():
            u = self.heading(own_pos, goal)
            pos, vel = pred_pos.copy(), pred_vel.copy()
            vel[self.me] = u * self.vmax
            pos[self.me] = np.clip(own_pos + vel[self.me] * self.dt, 0.0, self.size)
            p_x = self.reach_distribution(pos)
            geom = self.geometry(pos[:, None], vel[:, None], ones, pos)
            f = self.free_energy(self.q, self.goal_distributions(geom), p_x)
            for a in self.others:
                Pa = self.goal_distributions(geom, viewer=a, order=1)
                f += self.free_energy(self.q_nested[a], Pa, p_x)
            if f < best_f - 1e-12:
                best, best_f = u, f
        return best
