"""numpy ufuncs called directly, and arrays computed once, on the per-step path.

``np.clip`` is a Python wrapper (``_wrapfunc`` → ``ndarray.clip`` → ``_methods._clip``,
with an ``iinfo`` lookup for integer arrays) around the ``clip`` ufunc; on the small
arrays of one env step the wrapper costs more than the work. Calling the ufunc gives
the same values (it is what the wrapper ends in) at half the cost.
"""

from __future__ import annotations

import functools

import numpy as np

_umath = (getattr(np, "_core", None) or np.core).umath  # numpy 2 renamed np.core

clip = _umath.clip


@functools.lru_cache(maxsize=256)
def unit_steps(n: int) -> np.ndarray:
    """``np.linspace(0.0, 1.0, n)``, read-only and computed once per ``n``: rays and moves
    are sampled at the same few counts every step, and ``linspace`` is slow Python."""
    out = np.linspace(0.0, 1.0, n)
    out.flags.writeable = False
    return out
