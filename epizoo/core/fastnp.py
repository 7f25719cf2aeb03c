"""numpy ufuncs called directly on the per-step path.

``np.clip`` is a Python wrapper (``_wrapfunc`` → ``ndarray.clip`` → ``_methods._clip``,
with an ``iinfo`` lookup for integer arrays) around the ``clip`` ufunc; on the small
arrays of one env step the wrapper costs more than the work. Calling the ufunc gives
the same values (it is what the wrapper ends in) at half the cost.
"""

from __future__ import annotations

import numpy as np

_umath = (getattr(np, "_core", None) or np.core).umath  # numpy 2 renamed np.core

clip = _umath.clip
