"""The vector env's batched epistemic update (``EpistemicState.after_step_all``) leaves
every env's knowledge and particles exactly as the single env's own update does."""

from __future__ import annotations

import numpy as np
import pytest

from epizoo.envs.gossip import GossipEnv
from epizoo.vector import GossipVectorEnv

# Refutations need a teammate out of comm range whose believed place a robot sweeps:
# wide maps, short comm range; faults make hypotheses inconsistent with what robots are told.
CASES = {
    "primitive_faults": ("multi_task", "primitive", dict(
        n_robots=5, width=30.0, height=30.0, comm_radius=6.0, n_faults=2,
        fault_window=(0.0, 0.1), max_time=400.0)),
    "primitive_sight_second_order": ("hetero", "primitive", dict(
        width=30.0, height=30.0, comm_radius=6.0, line_of_sight=True, belief_order=2,
        n_faults=1, fault_window=(0.0, 0.1), max_time=400.0)),
    "macro_rollout": ("multi_task", "macro", dict(
        n_robots=4, width=30.0, height=30.0, comm_radius=6.0, n_faults=1,
        fault_window=(0.0, 0.2), max_time=400.0)),
    # Plan-model particles: disconnected teammates (and my empathy particles) move along
    # their announced plans, not the convention rollout, so every plan rollout is read.
    "macro_plan_second_order": ("multi_task", "macro", dict(
        n_robots=3, width=30.0, height=30.0, comm_radius=6.0, n_faults=1, belief_order=2,
        belief_model="plan", fault_window=(0.0, 0.2), max_time=400.0)),
}
PARTICLES = ("refuted", "n_refuted", "belief", "empathy", "empathy_age", "_last_time")
KNOWLEDGE = ("kb_plan", "kb_arc", "kb_macro", "snap_time", "snap_pos", "snap_plan",
             "snap_arc", "snap_factor", "snap_macro", "told")


def assert_same_epistemic(a: GossipEnv, b: GossipEnv) -> None:
    pa, pb = a._epi.particles, b._epi.particles
    for name in PARTICLES:
        np.testing.assert_array_equal(getattr(pa, name), getattr(pb, name), err_msg=name)
    if a._epi.knowledge.second_order:
        np.testing.assert_array_equal(pa.second, pb.second, err_msg="second")
    for name in KNOWLEDGE:
        np.testing.assert_array_equal(getattr(a._epi.knowledge, name),
                                      getattr(b._epi.knowledge, name), err_msg=name)
    for name in ("kb_time", "kb_pos", "kb_factor", "sync_time", "labels", "task_known"):
        np.testing.assert_array_equal(getattr(a.world, name), getattr(b.world, name),
                                      err_msg=name)


def vector_and_singles(case: str, n_envs: int, seed: int):
    """A vector env of ``CASES[case]`` and the single envs of its rows, all reset."""
    scenario, mode, kw = CASES[case]
    venv = GossipVectorEnv(scenario, n_envs, action_mode=mode, **kw)
    singles = [GossipEnv(scenario, action_mode=mode, **kw) for _ in range(n_envs)]
    venv.reset(seed=seed)
    for e, env in enumerate(singles):
        env.reset(seed=seed + e)  # Gymnasium's vector rule: env e gets seed + e
    return venv, singles


@pytest.mark.parametrize("case", sorted(CASES))
def test_batched_epistemic_update_equals_each_envs_own(case: str) -> None:
    mode = CASES[case][1]
    venv, singles = vector_and_singles(case, 3, seed=40)
    rng = np.random.default_rng(1)
    refutations = merges = 0
    for _ in range(120 if mode == "macro" else 250):
        actions = venv.sample_actions(rng)
        if mode == "primitive":  # headings held for a while, so robots drift apart
            actions = np.where(rng.random(actions.shape) < 0.9, actions % 5, actions)
        _, _, term, trunc, info = venv.step(actions)
        for e, env in enumerate(singles):
            env.step_arrays(actions[e])
            assert_same_epistemic(venv.envs[e], env)
            merges += len(env.world.groups)
        refutations = int(info["refuted"].sum())
        if (term | trunc).any():
            break
    assert refutations > 0 and merges > 0  # the refutation test and merges were exercised


def test_envs_that_reset_midway_keep_equal_to_single_envs() -> None:
    """Partial resets give some envs new epistemic states while the others keep theirs:
    the batched update (and the stacks it keeps across steps) still matches each env."""
    E = 3
    venv, singles = vector_and_singles("primitive_faults", E, seed=70)
    rng = np.random.default_rng(2)
    for t in range(90):
        if t in (20, 45, 70):  # a different env each time, the others keep running
            e = (t // 25) % E
            venv.reset(mask=np.arange(E) == e)
            singles[e].reset()  # the vector env's rule: each env's own stream continued
        actions = venv.sample_actions(rng)
        venv.step(actions)
        for e, env in enumerate(singles):
            env.step_arrays(actions[e])
            assert_same_epistemic(venv.envs[e], env)
