"""With ``line_of_sight=True`` walls hide robots, tasks and refutations, not only map cells
(issue 15, item 8)."""

from __future__ import annotations

import numpy as np
import pytest

from epizoo.envs.gossip import GossipEnv
from tests.conftest import place

# A wall at column 10 (x 10-11 m), open below row 8; a task just behind it.
LAYOUT = tuple(["H" + "." * 9 + "#" + "." * 9]
               + ["." * 10 + "#" + "." * 9] * 3
               + ["." * 10 + "#" + ".T" + "." * 7]
               + ["." * 10 + "#" + "." * 9] * 3
               + ["." * 20] * 2)
OBSERVER = [8.5, 4.5]
BEHIND = [12.5, 2.5]  # 4.5 m from the observer, behind the wall
FAR = [18.5, 9.5]


def _env(los: bool) -> GossipEnv:
    env = GossipEnv("multi_task", action_mode="primitive", layout=LAYOUT, line_of_sight=los,
                    n_robots=2, max_tasks=1, required_robots=(1, 1), total_required_max=None,
                    sensing_radius=5.0, comm_radius=1.0, noise_std=0.0, n_faults=0)
    env.reset(seed=0)
    return env


@pytest.mark.parametrize("los", [True, False])
def test_a_robot_and_a_task_behind_a_wall_are_seen_only_without_line_of_sight(los):
    env = _env(los)
    w = env.world
    place(w, [OBSERVER, BEHIND])
    assert np.hypot(*(w.tasks.pos[0] - w.positions[0])) < 5.0  # in range either way
    assert w.labels[0] != w.labels[1]  # no link: only sensing could tell
    assert bool(w.sees[0, 1]) is (not los)
    assert bool(w.sees[1, 0]) is (not los)
    assert bool(w.task_known[0, 0]) is (not los)
    assert bool(w.task_known[1, 0])  # robot 1 stands next to it, same side


@pytest.mark.parametrize("los", [True, False])
def test_a_particle_behind_a_wall_is_not_refuted_by_not_seeing_it(los):
    env = _env(los)
    w, p = env.world, env._epi.particles
    place(w, [OBSERVER, FAR])
    env._epi.after_step(w)
    assert not p.refuted[0, 1].any()
    w.kb_pos[0, 1] = BEHIND  # robot 0 last "knew" robot 1 behind the wall; it is far away
    env._epi.after_step(w)
    assert np.allclose(p.belief[0, 1], BEHIND)
    assert bool(p.refuted[0, 1].all()) is (not los)


def test_a_robot_in_plain_sight_is_still_seen_with_line_of_sight():
    env = _env(True)
    w = env.world
    place(w, [OBSERVER, [8.5, 1.5]])
    assert w.sees[0, 1] and w.sees[1, 0]
