"""One robot's converge-v0 belief, fed with that robot's observation dict only.

Glue between an observation of ``epizoo/converge-v0`` and the inference of
:mod:`epizoo.epistemic.intent`: it decodes the robot's own position, the
goals, everyone's sensor type and its own measurements, folds them into its
:class:`~epizoo.epistemic.tracks.TeammateTracks`, and updates the posterior
over 𝒢. Used by the ``aif_*`` policies and by the env's
``observation_level="posterior"``.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from epizoo.epistemic.intent import IntentModel
from epizoo.epistemic.tracks import TeammateTracks


class ConvergeBelief:
    """Robot ``me``'s tracks and posterior (``model``/``tracks`` exist after one ``observe``)."""

    def __init__(self, me: int, spec: Any, order: int = 3, seed: int | None = 0,
                 n_particles: int = 128, **model_params: Any) -> None:
        self.me, self.spec, self.order = me, spec, order
        self.size = np.array([spec.arena.width, spec.arena.height], dtype=float)
        self.diag = float(np.hypot(*self.size))
        self.rng = np.random.default_rng(seed)
        self.n_particles = n_particles
        self.model_params = model_params
        self.tracks: TeammateTracks | None = None
        self.model: IntentModel | None = None
        self.own_pos = np.zeros(2)

    def observe(self, obs: dict[str, np.ndarray]) -> np.ndarray:
        """Fold in one observation; returns the posterior over 𝒢."""
        own = np.asarray(obs["self"][:2], dtype=float) * self.size
        self.own_pos = own
        m = np.asarray(obs["measurements"], dtype=float)
        ranges = np.where(m[:, 3] > 0.5, m[:, 0] * self.diag, np.nan)
        bearings = np.arctan2(m[:, 2], m[:, 1])
        if self.model is None:
            sensors = np.rint(obs["sensors"]).astype(int)
            goals = own + np.asarray(obs["goals"], dtype=float) * self.size
            t, a = self.spec.team, self.spec.arena
            self.tracks = TeammateTracks(self.me, t.n_robots, int(sensors[self.me]),
                                         tuple(self.size), t.max_speed, a.dt,
                                         t.range_noise_var, t.bearing_noise_var, self.rng,
                                         n_particles=self.n_particles)
            self.model = IntentModel(self.me, sensors, goals, self.spec.configurations(),
                                     tuple(self.size), a.success_radius, t.max_speed, a.dt,
                                     order=self.order, **self.model_params)
        self.tracks.update(own, ranges, bearings)
        return self.model.update(self.tracks.pos, self.tracks.vel, self.tracks.w)

    def act(self) -> np.ndarray:
        """The least-free-energy velocity command (fraction of max speed)."""
        mean_pos, mean_vel = self.tracks.mean_state()
        return self.model.act(self.own_pos, mean_pos, mean_vel)
