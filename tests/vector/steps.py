"""Shared checks of the vector-env tests."""

from __future__ import annotations

import numpy as np


def step_alike(venv, clones: list, actions: np.ndarray) -> tuple:
    """Step ``venv`` and every copy in ``clones`` with ``actions``; assert that each copy
    returns the same observations, rewards, terminations and truncations; return
    ``venv``'s step."""
    expected = venv.step(actions)
    for clone in clones:
        got = clone.step(actions)
        for k in expected[0]:
            np.testing.assert_array_equal(got[0][k], expected[0][k], err_msg=k)
        for a, b in zip(got[1:4], expected[1:4], strict=True):
            np.testing.assert_array_equal(a, b)
    return expected
