"""Ch. 6 policies for ``epizoo/converge-v0``: first/higher-order active inference, nearest goal.

    from epizoo.policies import make_env, make_team, run_episode
    env = make_env("aif_higher", "rendezvous", n_robots=4, n_goals=5)
    metrics = run_episode(env, make_team("aif_higher", env), seed=1000)

- ``aif_higher`` — the seed's method: evidence (6.18)–(6.19) from every
  perspective the robot can measure up to third order, zeroed where it
  cannot (ω_a ≻ ω_i), per-robot goal distributions (6.20) with the
  second-order recursion (6.25), the joint over robots renormalised on 𝒢
  (6.21)–(6.23), the posterior (6.15), the goal subset (6.30)–(6.31), and the
  heading of least expected free energy (6.16)–(6.17) summed over its own
  and its measurable teammates' simulated posteriors (legibility).
- ``aif_first`` — the baseline after Maisto [53] and Priorelli [72]: the same
  pipeline at first order only (its own view of everyone, no simulated
  perspectives, no goal subset, free energy of its own posterior only).
- ``nearest_goal`` — no inference: head for the nearest goal (``goal`` macros).

Every open choice (the form of ``h`` per sensor, η, the forgetting prior,
the candidate policies, the preference distribution, how teammates are
tracked, variance vs standard deviation) is stated in
:mod:`epizoo.epistemic.intent` and :mod:`epizoo.epistemic.tracks`; the
defaults are η = 0.25, ε = 0.05, τ = 5 s, 128 particles per teammate, and the
noise figures N(0, 0.5) / N(0, 0.1) of L1786 read as variances. Candidate
policies: one heading toward each goal (at full speed, stopping on it);
``aif_higher`` keeps only the goals of configurations inside ``G_c``.

The ``aif_*`` policies act in ``action_mode="heading"`` (velocity commands),
from their own observation only (``needs_view=False``; the env has no views).
"""

from __future__ import annotations

from typing import Any, ClassVar

import numpy as np

from epizoo.epistemic.belief_filter import ConvergeBelief
from epizoo.epistemic.intent import IntentModel
from epizoo.policies.base import Policy, register

CONVERGE_ID = "epizoo/converge-v0"


class _ActiveInference(Policy):
    env_id: ClassVar[str] = CONVERGE_ID
    action_mode: ClassVar[str] = "heading"
    needs_view: ClassVar[bool] = False
    order: ClassVar[int] = 1

    def __init__(self, agent: str, spec: Any, **params: Any) -> None:
        super().__init__(agent, spec, **params)
        p = self.params
        if not (isinstance(p["n_particles"], int) and p["n_particles"] >= 1):
            raise ValueError(f"n_particles={p['n_particles']!r}; allowed: an int >= 1")
        # Fail on bad eta/forget/tau at construction, not at the first act.
        n, c = self.spec.team.n_robots, self.spec.configurations()
        IntentModel(self.index, np.zeros(n, int), np.zeros((self.spec.goals.n_goals, 2)), c,
                    (1.0, 1.0), 1.0, 1.0, 1.0, order=self.order, eta=p["eta"],
                    forget=p["forget"], tau=p["tau"])
        self._make_belief(0)

    @classmethod
    def parameters(cls) -> dict[str, Any]:
        """``eta`` (6.18), ``forget`` (prior mixing), ``tau`` (s, preference), ``n_particles``."""
        return {"eta": 0.25, "forget": 0.05, "tau": 5.0, "n_particles": 128}

    def _make_belief(self, seed: int | None) -> None:
        p, higher = self.params, self.order > 1
        self.belief = ConvergeBelief(self.index, self.spec, order=self.order, seed=seed,
                                     n_particles=p["n_particles"], eta=p["eta"],
                                     forget=p["forget"], tau=p["tau"], goal_subset=higher,
                                     legibility=higher)

    def reset(self, seed: int | None = None) -> None:
        super().reset(seed)
        self._make_belief(seed)

    def act(self, obs: dict[str, np.ndarray], view: Any) -> np.ndarray:
        """Fold in this observation, then the least-free-energy heading (float32 (2,))."""
        self.belief.observe(obs)
        return np.clip(self.belief.act(), -1.0, 1.0).astype(np.float32)

    @property
    def posterior(self) -> np.ndarray:
        """The robot's current posterior over 𝒢 (uniform before the first observation)."""
        m = self.belief.model
        c = len(self.spec.configurations())
        return np.full(c, 1.0 / c) if m is None else m.q.copy()


@register
class AifFirst(_ActiveInference):
    """First-order active inference (baseline after Maisto [53], Priorelli [72])."""

    name: ClassVar[str] = "aif_first"
    order: ClassVar[int] = 1


@register
class AifHigher(_ActiveInference):
    """Higher-order (up to third-order) active inference, the seed's Ch. 6 method."""

    name: ClassVar[str] = "aif_higher"
    order: ClassVar[int] = 3


@register
class NearestGoal(Policy):
    """Head for the nearest goal (a ``goal`` macro); no inference, no coordination."""

    name: ClassVar[str] = "nearest_goal"
    env_id: ClassVar[str] = CONVERGE_ID
    action_mode: ClassVar[str] = "goal"
    needs_view: ClassVar[bool] = False

    def act(self, obs: dict[str, np.ndarray], view: Any) -> int:
        size = np.array([self.spec.arena.width, self.spec.arena.height])
        return int(np.argmin(np.linalg.norm(obs["goals"] * size, axis=1)))
