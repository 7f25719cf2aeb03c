"""Shared fixtures: thread limits, a headless SDL, and small hand-built worlds."""

from __future__ import annotations

import os

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
os.environ.setdefault("SDL_AUDIODRIVER", "dummy")

import numpy as np  # noqa: E402
import pytest  # noqa: E402

from epizoo.config import make_scenario  # noqa: E402
from epizoo.core.world import World, build_world  # noqa: E402


def layout_world(layout: list[str], **overrides) -> World:
    """A world on a hand-built map: ``.`` free, ``#`` obstacle, ``H`` home, ``T`` task."""
    defaults = dict(noise_std=0.0, n_faults=0, required_robots=(1, 1), total_required_max=None,
                    max_tasks=max(1, sum(r.count("T") for r in layout)))
    scenario = make_scenario("multi_task", layout=tuple(layout), **{**defaults, **overrides})
    return build_world(scenario, seed=0)


def place(world: World, positions) -> None:
    """Teleport robots (test setup only) and refresh sensing and communication."""
    world.positions[:] = np.asarray(positions, dtype=float)
    world._observe()
    world._communicate()


@pytest.fixture
def torch_one_thread():
    """One torch thread for the test (2 cores oversubscribe badly), restored after it."""
    import torch  # only the modules that need torch (the train extra) use this fixture

    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(threads)
