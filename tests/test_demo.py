"""``make demo`` end to end on a small preset, and the belief frames it is made of."""

from __future__ import annotations

import re

import numpy as np
import pytest
from PIL import Image

from epizoo import demo, render
from epizoo.policies import make_env
from epizoo.render_beliefs import PANEL_PX, _px, belief_frame


def test_demo_writes_a_gif_and_compares_del_flock_ideal(tmp_path):
    out = tmp_path / "demo.gif"
    line = demo.run("single_task", seed=1, out=out)
    with Image.open(out) as gif:
        assert gif.format == "GIF" and gif.n_frames > 2
    for name in ("del", "flock", "ideal"):
        assert re.search(rf"\b{name} (success|timeout) [0-9]+\.[0-9] s", line), line


def test_waypoint_policies_get_one_frame_per_simulated_second():
    frames, durations, m = demo.record("laptop", 3, policy="greedy_frontier", focus=None,
                                       partition=False)
    # the first frame (t = 0), one per second, and the last
    assert abs(len(frames) - (m["mission_time"] + 2)) <= 1
    assert all(d == 100 for d in durations[1:-2])  # 1 s of mission at 10x


@pytest.fixture(scope="module")
def env():
    e = make_env("del", "laptop")
    obs, _ = e.reset(seed=2)
    for _ in range(4):  # EXPLORE where allowed, else CONTINUE
        obs, *_ = e.step({a: 1 if obs[a]["action_mask"][1] else 0 for a in e.agents})
    return e


def test_belief_frame_draws_the_focus_robots_particles(env):
    frame = belief_frame(env, "del", focus=0, partition=False)
    world_px = frame[:, :-PANEL_PX]
    view = env.agent_view("robot_0")
    scale = render.default_pixels_per_cell(env.world.occupancy.shape) / env.world.cell_size
    drawn = 0
    for j in (1, 2):
        for h, rc in enumerate(_px(np.asarray(view.beliefs)[j], scale, world_px.shape[0])):
            r, c = np.round(rc).astype(int)
            if view.alive[j, h] and 0 <= r < world_px.shape[0] and 0 <= c < world_px.shape[1]:
                drawn += tuple(world_px[r, c]) == render.robot_colour(j)
    assert drawn >= 1


def test_partition_toggle_and_focus_change_the_frame(env):
    with_part = belief_frame(env, "del", focus=0, partition=True)
    without = belief_frame(env, "del", focus=0, partition=False)
    everyone = belief_frame(env, "del", focus=None, partition=False)
    assert with_part.shape == without.shape == everyone.shape
    assert (with_part != without).any() and (everyone != without).any()
    with pytest.raises(ValueError, match="focus=7"):
        belief_frame(env, "del", focus=7)
