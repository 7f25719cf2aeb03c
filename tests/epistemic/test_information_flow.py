"""No leakage: a robot's observation and view change only when information could reach it.

Two envs share a seed and every action, except that robot j, once it is out
of touch with some teammate i, acts differently in env B. Information about
j's deviation spreads only by sensing (j itself, or a task whose progress j
changed) and by merging inside a comm component. Every robot it has not
reached must see bit-identical observations and views in A and B.
"""

import numpy as np
import pettingzoo
import pytest

T0 = 40  # steps of fanning out before the deviation
STEPS = 260


# Read on first access (cached properties), so compared by name; the common-belief object
# they come from is compared through them.
DERIVED = ("_reachable", "common_particles", "common_belief")


def _views_equal(va, vb) -> bool:
    for name in DERIVED:
        a, b = getattr(va, name), getattr(vb, name)
        if (a is None) != (b is None) or (a is not None and not np.array_equal(a, b)):
            return False
    for name, a in vars(va).items():
        if name == "_common":
            continue
        b = getattr(vb, name)
        if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
            if not np.array_equal(a, b):
                return False
        elif name == "tasks":
            if len(a) != len(b):
                return False
            for ta, tb in zip(a, b, strict=True):
                if not all(np.array_equal(x, y) for x, y in zip(vars(ta).values(),
                                                                 vars(tb).values(),
                                                                 strict=True)):
                    return False
        elif name == "kb_plans":
            if not all((x is None and y is None) or (x is not None and y is not None
                                                     and np.array_equal(x, y))
                       for x, y in zip(a, b, strict=True)):
                return False
        elif name == "_anchor_model":  # the (3.9) anchor model: same worlds, same designated
            if (a.valuation, a.designated) != (b.valuation, b.designated):
                return False
        elif name != "_weights" and a != b:
            return False
    return True


def _spread(taint, wa, wb):
    """Robots that sensed a tainted robot or a task that differs, or share a component."""
    n = wa.n_robots
    for w in (wa, wb):
        taint |= w.sees[:, taint].any(axis=1)
    differs = ~np.isclose(wa.tasks.remaining, wb.tasks.remaining)
    if differs.any():
        for w in (wa, wb):
            d2 = ((w.positions[:, None] - w.tasks.pos[None, differs]) ** 2).sum(-1)
            taint |= (d2 <= w.sensing_radius ** 2).any(axis=1)
    for w in (wa, wb):
        for lab in np.unique(w.labels):
            members = w.labels == lab
            if (members & taint).any():
                taint |= members
    return taint if len(taint) == n else None


@pytest.mark.parametrize("preset", ["coverage", "multi_task", "hetero"])
@pytest.mark.parametrize("belief_order", [1, 2])
@pytest.mark.parametrize("mode", ["primitive", "waypoint"])
def test_deviation_of_a_disconnected_robot_stays_invisible_until_it_can_be_known(
        preset, belief_order, mode):
    kw = dict(scenario=preset, action_mode=mode, belief_order=belief_order, comm_radius=8.0,
              max_time=1e4)
    envs = [pettingzoo.make("parallel", "epizoo/gossip-v0", **kw) for _ in range(2)]
    obs = [e.reset(seed=4)[0] for e in envs]
    wa, wb = envs[0].world, envs[1].world
    n, agents = wa.n_robots, envs[0].possible_agents
    rng = np.random.default_rng(0)
    space = envs[0].action_space(agents[0])
    j, taint, compared, leaked_later = None, None, 0, False
    for t in range(STEPS):
        if mode == "primitive":
            acts = {a: (k % 8) + 1 if t < T0 else int(rng.integers(9))
                    for k, a in enumerate(agents)}
        elif t < T0 or t % 20 == 0:  # fan out to far targets, then new ones now and then
            fan = [space.high * [(k + 1) / (n + 1), 0.95 if k % 2 else 0.5]
                   for k in range(n)] if t < T0 else None
            acts = {a: (fan[k] if fan else rng.uniform(space.low, space.high)).astype(np.float32)
                    for k, a in enumerate(agents)}
        if t == T0:
            apart = [k for k in range(n) if (wa.labels != wa.labels[k]).any()]
            assert apart, "the team never split; the test would prove nothing"
            j = apart[0]
            taint = np.zeros(n, dtype=bool)
            taint[j] = True
        acts_b = dict(acts)
        if j is not None:
            acts_b[agents[j]] = 0 if mode == "primitive" else wb.positions[j].astype(np.float32)
        obs = [envs[0].step(acts)[0], envs[1].step(acts_b)[0]]
        if j is None:
            continue
        taint = _spread(taint, wa, wb)
        for i in np.flatnonzero(~taint):
            a = agents[i]
            for key in obs[0][a]:
                assert np.array_equal(obs[0][a][key], obs[1][a][key]), (t, i, key)
            assert _views_equal(envs[0].agent_view(a), envs[1].agent_view(a)), (t, i)
            compared += 1
        leaked_later |= any(not np.array_equal(obs[0][agents[i]]["team"], obs[1][agents[i]]["team"])
                            for i in np.flatnonzero(taint) if i != j)
    assert not np.allclose(wa.positions[j], wb.positions[j])  # j really did act differently
    assert compared > 0
    if taint.sum() > 1:  # once it could, the deviation did reach someone (test is sensitive)
        assert leaked_later
