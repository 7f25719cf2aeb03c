"""The existing presets' episodes are bit for bit what they were before mission objects.

``tests/data/mission_golden.json`` was recorded on main before termination,
success and reward moved out of ``World``/``GossipEnv`` into per-scenario
mission objects (see ``tests/core/mission_golden.py``).
"""

import json

import pytest

from tests.core.mission_golden import CASES, GOLDEN, episode_digest

RECORDED = json.loads(GOLDEN.read_text())


@pytest.mark.parametrize(("preset", "overrides"), CASES,
                         ids=[f"{p}-{'easy' if o else 'default'}" for p, o in CASES])
def test_episode_matches_the_recording_from_before_the_refactor(preset, overrides):
    for seed in (0, 1):
        key = f"{preset}|{json.dumps(overrides, sort_keys=True)}|{seed}"
        assert episode_digest(preset, overrides, seed) == RECORDED[key], key
