"""Property tests over random presets, team sizes and seeds (300 steps each)."""

import numpy as np
import pettingzoo
from hypothesis import given, settings
from hypothesis import strategies as st

import epizoo  # noqa: F401
from epizoo.config import PRESETS
from epizoo.core.world import UGV

SETTINGS = settings(max_examples=25, deadline=None, derandomize=True)


@st.composite
def episodes(draw, comm_radius=None):
    preset = PRESETS[draw(st.sampled_from(sorted(PRESETS)))]
    need = preset.tasks.required_robots[1] if preset.tasks.progress == "simultaneous" else 1
    n = draw(st.integers(max(need, 1), 8))
    overrides = dict(n_robots=n, n_faults=min(preset.faults.n_faults, n))
    if preset.tasks.total_required_max is not None:
        overrides["total_required_max"] = max(n, preset.tasks.total_required_max)
    if comm_radius is not None:
        overrides["comm_radius"] = comm_radius
    env = pettingzoo.make("parallel", "epizoo/gossip-v0", scenario=preset.name, **overrides)
    return env, draw(st.integers(0, 2**31 - 1))


def run(env, seed, steps=300):
    """Yield the world after reset and after every step of seeded random actions."""
    env.reset(seed=seed)
    rng = np.random.default_rng(seed)
    yield env.world
    for _ in range(steps):
        if not env.agents:
            env.reset(seed=seed + 1)
        env.step({a: int(rng.integers(9)) for a in env.agents})
        yield env.world


@SETTINGS
@given(episodes())
def test_world_invariants_hold_every_step(case):
    env, seed = case
    prev_known = prev_cov = None
    for w in run(env, seed):
        truth = w.occupancy.astype(np.int8)
        # UGVs never stand in an obstacle cell.
        cells = (w.positions[:, ::-1] // w.cell_size).astype(int)
        ugv = w.kinds == UGV
        assert not w.occupancy[cells[ugv, 0], cells[ugv, 1]].any()
        # A robot's known map never contradicts the truth.
        known = w.known != -1
        assert (w.known[known] == np.broadcast_to(truth, w.known.shape)[known]).all()
        # Explored area only grows (within an episode).
        if prev_known is not None and w.steps > 0:
            assert (known | ~prev_known).all() and (w.covered | ~prev_cov).all()
        prev_known, prev_cov = known, w.covered.copy()
        # Connected robots hold identical merged maps and task lists.
        for lab in np.unique(w.labels):
            members = np.flatnonzero(w.labels == lab)
            assert (w.known[members] == w.known[members[0]]).all()
            assert (w.task_known[members] == w.task_known[members[0]]).all()


@SETTINGS
@given(episodes(comm_radius=0.0))
def test_without_comm_a_robot_learns_only_what_it_sensed(case):
    env, seed = case
    seen_tasks = last_seen = None
    for w in run(env, seed):
        if w.steps == 0:
            seen_tasks = w.task_known.copy()  # a priori tasks, if the preset has them
            last_seen = np.zeros((w.n_robots, w.n_robots))
        last_seen[w.sees] = w.time
        d2 = ((w.positions[:, None] - w.tasks.pos[None]) ** 2).sum(-1)
        seen_tasks |= d2 <= w.sensing_radius ** 2
        assert ((w.known != -1) == w.sensed_by).all()
        assert not (w.task_known & ~seen_tasks).any()
        assert not w.links.any()
        # What it knows of a teammate dates from its own last sighting (or the start).
        off = ~np.eye(w.n_robots, dtype=bool)
        assert (w.kb_time[off] == last_seen[off]).all()
