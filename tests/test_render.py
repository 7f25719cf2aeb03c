"""Tests for epizoo.render: frames, GIF export, lazy imports, the pygame window."""

from __future__ import annotations

import os
import subprocess
import sys
import types
from pathlib import Path

import numpy as np
import pytest

from epizoo import render

REPO = Path(__file__).resolve().parents[1]
H, W = 20, 30
PPC = 10


def make_world(**overrides: object) -> types.SimpleNamespace:
    """20 x 30 grid, 1 m cells, 3 robots (UGV, UAV, faulted UGV), 2 tasks (one done).

    Robot 2 senses nothing, so its surroundings stay unknown; obstacle block in
    the top-right corner is far from every overlay.
    """
    occupancy = np.zeros((H, W), dtype=bool)
    occupancy[0:4, 25:30] = True
    positions = np.array([[3.5, 4.5], [12.5, 6.5], [20.5, 15.5]])
    sensed = np.zeros((3, H, W), dtype=bool)
    sensed[0, 2:7, 1:6] = True
    sensed[1, 4:9, 10:15] = True
    links = np.zeros((3, 3), dtype=bool)
    links[0, 1] = links[1, 0] = True
    world = types.SimpleNamespace(
        occupancy=occupancy,
        cell_size=1.0,
        sensed_by=sensed,
        positions=positions,
        kinds=np.array([0, 1, 0]),
        links=links,
        sensing_radius=3.0,
        comm_radius=10.0,
        task_pos=np.array([[22.5, 6.5], [8.5, 16.5]]),
        task_requirement=np.array([[2, 1], [1, 0]]),
        task_progress=np.array([0.4, 1.0]),
        task_done=np.array([False, True]),
        task_radius=1.5,
        home=np.array([27.0, 17.0]),
        home_radius=2.0,
        faulted=np.array([False, False, True]),
    )
    for key, value in overrides.items():
        setattr(world, key, value)
    return world


def raw_frame(world, **kw):
    """The grid layout (image row 0 = grid row 0), which these pixel checks are written in."""
    return render.render_frame(world, north_up=False, **kw)


def cell_centre_px(row: int, col: int, ppc: int = PPC) -> tuple[int, int]:
    return row * ppc + ppc // 2, col * ppc + ppc // 2


def test_frame_dtype_and_shape() -> None:
    frame = raw_frame(make_world(), pixels_per_cell=PPC)
    assert frame.dtype == np.uint8
    assert frame.shape == (H * PPC, W * PPC, 3)


def test_default_size_is_moderate() -> None:
    frame = raw_frame(make_world())
    assert 400 <= max(frame.shape[:2]) <= 600
    assert render.default_pixels_per_cell((1000, 1000)) == 2


def test_obstacle_pixels_have_obstacle_colour() -> None:
    frame = raw_frame(make_world(), pixels_per_cell=PPC)
    block = frame[0 : 4 * PPC, 25 * PPC : 30 * PPC]
    assert (block == render.OBSTACLE_COLOUR).all()


def test_obstacle_drawn_over_sensed_tint() -> None:
    world = make_world()
    world.sensed_by[0, 0:4, 25:30] = True
    frame = raw_frame(world, pixels_per_cell=PPC)
    assert tuple(frame[cell_centre_px(1, 27)]) == render.OBSTACLE_COLOUR


@pytest.mark.parametrize("robot", [0, 1, 2])
def test_robot_pixel_has_robot_colour(robot: int) -> None:
    world = make_world()
    frame = raw_frame(world, pixels_per_cell=PPC)
    x, y = world.positions[robot] * PPC / world.cell_size
    assert tuple(frame[int(y), int(x)]) == render.robot_colour(robot)


def test_faulted_robot_has_red_rim() -> None:
    world = make_world()
    frame = raw_frame(world, pixels_per_cell=PPC)
    x, y = (world.positions[2] * PPC).astype(int)
    ring = frame[y - 15 : y + 16, x - 15 : x + 16].reshape(-1, 3)
    assert (ring == render.FAULT_COLOUR).all(axis=1).any()
    x0, y0 = (world.positions[0] * PPC).astype(int)
    healthy = frame[y0 - 15 : y0 + 16, x0 - 15 : x0 + 16].reshape(-1, 3)
    assert not (healthy == render.FAULT_COLOUR).all(axis=1).any()


def test_unknown_and_sensed_cells() -> None:
    frame = raw_frame(make_world(), pixels_per_cell=PPC)
    unknown = frame[cell_centre_px(18, 2)]  # sensed by nobody, far from overlays
    sensed = frame[cell_centre_px(2, 1)]  # sensed by robot 0 only
    assert tuple(unknown) == render.UNKNOWN_COLOUR
    assert tuple(sensed) != render.UNKNOWN_COLOUR
    assert sensed.astype(int).sum() > unknown.astype(int).sum()  # sensed is lighter


def test_cells_sensed_by_two_robots_blend_colours() -> None:
    world = make_world()
    world.sensed_by[:2, 16:19, 20:23] = True
    frame = raw_frame(world, pixels_per_cell=PPC)
    both = frame[cell_centre_px(17, 21)].astype(int)
    only0 = frame[cell_centre_px(2, 1)].astype(int)
    only1 = frame[cell_centre_px(5, 12)].astype(int)
    assert not np.array_equal(both, only0) and not np.array_equal(both, only1)


def test_link_drawn_between_linked_robots() -> None:
    world = make_world()
    with_link = raw_frame(world, pixels_per_cell=PPC)
    world.links = np.zeros((3, 3), dtype=bool)
    without = raw_frame(world, pixels_per_cell=PPC)
    # midpoint of robots 0 and 1
    x, y = ((world.positions[0] + world.positions[1]) / 2 * PPC).astype(int)
    assert not np.array_equal(with_link[y, x], without[y, x])


def test_no_tasks_and_infinite_comm_radius() -> None:
    world = make_world(
        task_pos=np.zeros((0, 2)),
        task_requirement=np.zeros((0, 2), dtype=int),
        task_progress=np.zeros(0),
        task_done=np.zeros(0, dtype=bool),
        comm_radius=np.inf,
        sensing_radius=np.inf,
        links=~np.eye(3, dtype=bool),
    )
    frame = raw_frame(world)
    assert frame.dtype == np.uint8 and frame.ndim == 3


def test_objects_outside_image_are_clipped() -> None:
    world = make_world(
        positions=np.array([[-1.0, -1.0], [29.9, 19.9], [40.0, 3.0]]),
        task_pos=np.array([[0.0, 0.0], [31.0, 21.0]]),
        home=np.array([0.0, 20.0]),
        sensing_radius=1e9,
    )
    frame = raw_frame(world, pixels_per_cell=2)
    assert frame.shape == (H * 2, W * 2, 3)


def test_bad_world_shape_raises() -> None:
    with pytest.raises(ValueError, match="sensed_by"):
        raw_frame(make_world(sensed_by=np.zeros((2, H, W), dtype=bool)))


def test_save_gif_round_trip(tmp_path: Path) -> None:
    from PIL import Image

    world = make_world()
    frames = []
    for _step in range(4):  # distinct frames: Pillow merges identical ones
        world.positions = world.positions + np.array([1.0, 0.0])
        frames.append(raw_frame(world, pixels_per_cell=4))
    out = render.save_gif(frames, tmp_path / "run.gif", fps=5)
    assert out == tmp_path / "run.gif" and out.is_file()
    with Image.open(out) as gif:
        assert gif.n_frames == 4
        assert gif.size == (W * 4, H * 4)
        assert gif.info["duration"] == 200


@pytest.mark.parametrize(
    ("frames", "message"),
    [
        ([], "at least one frame"),
        ([np.zeros((4, 5, 3), dtype=np.float32)], "float32"),
        ([np.zeros((4, 5), dtype=np.uint8)], r"\(4, 5\)"),
        ([np.zeros((4, 5, 4), dtype=np.uint8)], r"\(4, 5, 4\)"),
        ([np.zeros((4, 5, 3), np.uint8), np.zeros((6, 5, 3), np.uint8)], r"\(6, 5, 3\)"),
    ],
)
def test_save_gif_rejects_bad_frames(tmp_path: Path, frames: list, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        render.save_gif(frames, tmp_path / "bad.gif")
    assert not (tmp_path / "bad.gif").exists()


def test_import_does_not_load_pygame_or_pil() -> None:
    code = (
        "import sys, epizoo.render\n"
        "gfx = ('pygame', 'PIL', 'matplotlib')\n"
        "bad = sorted(m for m in sys.modules if m.split('.')[0] in gfx)\n"
        "print(','.join(bad))\n"
    )
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    result = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, env=env, check=True
    )
    assert result.stdout.strip() == ""


def test_human_window_dummy_driver(monkeypatch: pytest.MonkeyPatch) -> None:
    pytest.importorskip("pygame")
    monkeypatch.setenv("SDL_VIDEODRIVER", "dummy")
    frame = raw_frame(make_world(), pixels_per_cell=4)
    window = render.HumanWindow(title="test")
    try:
        assert window.show(frame) is True
        assert window.show(frame) is True  # second frame reuses the surface
        import pygame

        assert pygame.display.get_surface().get_size() == (W * 4, H * 4)
        assert tuple(pygame.display.get_surface().get_at((0, 0)))[:3] == tuple(frame[0, 0])
    finally:
        window.close()
    window.close()  # idempotent
    assert window.show(frame) is False


def test_human_window_without_pygame(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setitem(sys.modules, "pygame", None)  # makes `import pygame` fail
    with pytest.raises(ImportError, match=r'pip install "epizoo\[render\]"'):
        render.HumanWindow()


def test_default_frame_is_north_up() -> None:
    # +y is north in the env's docs: the default frame is the grid layout flipped,
    # so a robot at large y is drawn near the top of the image.
    world = make_world()
    assert np.array_equal(render.render_frame(world, pixels_per_cell=PPC),
                          raw_frame(world, pixels_per_cell=PPC)[::-1])
