"""How imulib compiles the loops NumPy cannot vectorise: the one owner of numba's settings.

A recursion whose every step depends on the previous one (an EKF's per-sample update, a long
Allan sum over a streamed record) runs at Python's speed however it is written in NumPy:
each step is a handful of tiny array calls. Those loops are written once as plain Python
over scalars and small arrays and compiled by numba with :data:`njit`.

The settings, and why:

- ``cache=True``: the machine code is kept next to the module (``__pycache__``, or numba's
  user cache when the package folder is read-only), so only the first run on a machine pays
  the compilation; later processes load it in milliseconds.
- ``fastmath=False``: no reassociation and no fused multiply-adds that the source does not
  spell, so a compiled loop computes what its docstring says, in that order (the tests
  compare each one with its NumPy counterpart to 1e-12).
- ``error_model="numpy"``: a division by zero gives inf/NaN as NumPy does, not an exception.
- ``nogil=True``: a compiled loop releases the GIL, so two threads can run two of them on
  two cores.

Import this module only where a compiled loop runs: importing numba costs about 0.35 s,
which a command that does not need it should not pay.
"""

from __future__ import annotations

import functools

import numba

__all__ = ["njit", "prange"]

#: numba.njit with imulib's settings (module docstring); use as ``@njit`` or ``@njit(parallel=True)``.
njit = functools.partial(numba.njit, cache=True, fastmath=False, error_model="numpy", nogil=True)

#: numba.prange: a loop whose iterations :data:`njit` (``parallel=True``) may share among cores.
prange = numba.prange
