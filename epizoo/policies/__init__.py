"""Scripted (and learned) policies: one object per robot, acting from its own ``(obs, view)``.

    from epizoo.policies import make_env, make_team, run_episode
    env = make_env("del", "multi_task", n_robots=5)
    metrics = run_episode(env, make_team("del", env), seed=0)

See :mod:`epizoo.policies.base` for the interface and the team runner.
"""

from epizoo.policies import (  # noqa: F401  (register)
    active_inference,
    baselines,
    del_planner,
    heuristic,
    learned,
    learned_converge,
    maskable,
    mcts,
    mtsp,
)
from epizoo.policies.base import (
    REGISTRY,
    Policy,
    make,
    make_env,
    make_team,
    names,
    policy_class,
    register,
    run_episode,
)

__all__ = ["REGISTRY", "Policy", "make", "make_env", "make_team", "names", "policy_class",
           "register", "run_episode"]
