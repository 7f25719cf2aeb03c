"""One robot's particle tracks of its teammates in ``converge-v0``, from its own measurements only.

The generative model of (6.1)/(6.12): robot ``i`` with sensor ω_i measures
each teammate ``j`` as

- ``range`` (ω_1): distance ‖x_j − x_i‖ + N(0, σ_r²) and bearing
  atan2(x_j − x_i) + N(0, σ_b²) — a depth sensor returns a point, so it
  abstracts the angle too (ω_1 ≻ ω_2, L1788);
- ``bearing`` (ω_2): the bearing only.

The seed does not say how a robot turns these into teammates' states; here
each teammate is a cloud of ``n_particles`` constant-velocity particles
(position, velocity), propagated with a random acceleration (speeds capped at
the known maximum), weighted by the Gaussian likelihood (6.12) of the newest
measurement and resampled systematically when the effective sample size falls
below half. A bearing-only robot starts its particles spread along the
measured ray and resolves range only through parallax as it moves (Fig. 6.5:
"small movements to gain more certainty"). The robot's own row is its exact
own state (position from its observation, velocity from its last step).
"""

from __future__ import annotations

import numpy as np

RANGE, BEARING = 1, 0


def wrap(a: np.ndarray) -> np.ndarray:
    """Angles wrapped to (−π, π]."""
    return np.angle(np.exp(1j * np.asarray(a)))


class TeammateTracks:
    """Particle clouds ``pos``/``vel`` (N, P, 2) and ``w`` (N, P) of robot ``me``'s teammates."""

    def __init__(self, me: int, n_robots: int, sensor: int, size: tuple[float, float],
                 max_speed: float, dt: float, range_var: float, bearing_var: float,
                 rng: np.random.Generator, n_particles: int = 128,
                 accel_std: float = 0.3) -> None:
        self.me, self.n, self.sensor = me, n_robots, sensor
        self.size = np.asarray(size, dtype=float)
        self.vmax, self.dt = float(max_speed), float(dt)
        # A zero noise variance would make the likelihood a delta; floor it.
        self.sr = max(np.sqrt(range_var), 0.05)
        self.sb = max(np.sqrt(bearing_var), 0.01)
        self.rng, self.P, self.accel_std = rng, int(n_particles), float(accel_std)
        self.pos = np.zeros((n_robots, self.P, 2))
        self.vel = np.zeros((n_robots, self.P, 2))
        self.w = np.full((n_robots, self.P), 1.0 / self.P)
        self.own_pos: np.ndarray | None = None
        self.own_vel = np.zeros(2)

    # -- public -----------------------------------------------------------------------
    def update(self, own_pos: np.ndarray, ranges: np.ndarray, bearings: np.ndarray) -> None:
        """Fold in one iteration's measurements (``ranges`` NaN where not measured)."""
        own_pos = np.asarray(own_pos, dtype=float)
        first = self.own_pos is None
        if not first:
            self.own_vel = (own_pos - self.own_pos) / self.dt
        self.own_pos = own_pos
        others = [j for j in range(self.n) if j != self.me]
        if first:
            for j in others:
                self._init(j, own_pos, ranges[j], bearings[j])
        else:
            self._predict(others)
            for j in others:
                self._weigh(j, own_pos, ranges[j], bearings[j])
        self.pos[self.me] = own_pos
        self.vel[self.me] = self.own_vel
        self.w[self.me] = 1.0 / self.P

    def mean_state(self) -> tuple[np.ndarray, np.ndarray]:
        """Weighted mean position and velocity of every robot, (N, 2) each."""
        return (np.einsum("np,npk->nk", self.w, self.pos),
                np.einsum("np,npk->nk", self.w, self.vel))

    # -- filter steps ------------------------------------------------------------------
    def _ray_length(self, origin: np.ndarray, angle: float) -> float:
        """Distance from ``origin`` along ``angle`` to the arena's boundary."""
        d = np.array([np.cos(angle), np.sin(angle)])
        with np.errstate(divide="ignore"):
            t = np.where(d > 0, (self.size - origin) / d, np.where(d < 0, -origin / d, np.inf))
        return float(max(np.min(t), 0.0))

    def _init(self, j: int, own: np.ndarray, r: float, b: float) -> None:
        ang = b + self.rng.normal(0.0, self.sb, self.P)
        if np.isnan(r):
            length = np.array([self._ray_length(own, a) for a in ang])
            dist = self.rng.uniform(0.0, 1.0, self.P) * length
        else:
            dist = np.maximum(r + self.rng.normal(0.0, self.sr, self.P), 0.0)
        self.pos[j] = np.clip(own + dist[:, None] * np.stack([np.cos(ang), np.sin(ang)], 1),
                              0.0, self.size)
        heading = self.rng.uniform(-np.pi, np.pi, self.P)
        speed = self.rng.uniform(0.0, self.vmax, self.P)
        self.vel[j] = speed[:, None] * np.stack([np.cos(heading), np.sin(heading)], 1)
        self.w[j] = 1.0 / self.P

    def _predict(self, others: list[int]) -> None:
        idx = np.asarray(others)
        v = self.vel[idx] + self.rng.normal(0.0, self.accel_std, self.vel[idx].shape)
        speed = np.linalg.norm(v, axis=-1, keepdims=True)
        v = np.where(speed > self.vmax, v * self.vmax / np.maximum(speed, 1e-12), v)
        self.vel[idx] = v
        self.pos[idx] = np.clip(self.pos[idx] + v * self.dt, 0.0, self.size)

    def _weigh(self, j: int, own: np.ndarray, r: float, b: float) -> None:
        d = self.pos[j] - own
        logw = -0.5 * (wrap(np.arctan2(d[:, 1], d[:, 0]) - b) / self.sb) ** 2
        if not np.isnan(r):
            logw -= 0.5 * ((np.hypot(d[:, 0], d[:, 1]) - r) / self.sr) ** 2
        logw += np.log(np.maximum(self.w[j], 1e-300))
        if not np.isfinite(logw).any() or logw.max() < -50.0:
            self._init(j, own, r, b)  # the cloud lost the teammate: start again from this fix
            return
        w = np.exp(logw - logw.max())
        self.w[j] = w / w.sum()
        if 1.0 / np.sum(self.w[j] ** 2) < self.P / 2:
            self._resample(j)

    def _resample(self, j: int) -> None:
        u = (self.rng.uniform() + np.arange(self.P)) / self.P
        idx = np.minimum(np.searchsorted(np.cumsum(self.w[j]), u), self.P - 1)
        self.pos[j], self.vel[j] = self.pos[j][idx], self.vel[j][idx]
        self.w[j] = 1.0 / self.P
