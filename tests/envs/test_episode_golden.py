"""Every env episode and planner mission is bit for bit what it was before the speedups.

``tests/data/episode_golden.json`` was recorded on main before issue 13's exact
single-env speedups (see ``tests/envs/episode_golden.py``).
"""

import json

import pytest

from tests.envs.episode_golden import (
    ENV_CASES,
    GOLDEN,
    MISSION_CASES,
    env_digest,
    env_key,
    mission_digest,
)

RECORDED = json.loads(GOLDEN.read_text())


@pytest.mark.parametrize(("preset", "mode", "args"), ENV_CASES,
                         ids=[f"{p}-{m}-{json.dumps(a, sort_keys=True)}" for p, m, a in ENV_CASES])
def test_env_episode_matches_the_recording(preset, mode, args):
    for seed in (0, 1):
        key = env_key(preset, mode, args, seed)
        assert env_digest(preset, mode, args, seed) == RECORDED[key], key


@pytest.mark.parametrize(("policy", "preset"), MISSION_CASES,
                         ids=[f"{pol}-{p}" for pol, p in MISSION_CASES])
def test_planner_mission_matches_the_recording(policy, preset):
    key = f"mission|{policy}|{preset}|0"
    assert mission_digest(policy, preset, 0) == RECORDED[key], key
