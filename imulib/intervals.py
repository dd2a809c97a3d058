"""The intervals between a record's timestamps, a block at a time.

A 2-million-sample record's ``numpy.diff(t)`` is 16 MB, and every mask or deviation made from it
another 2–16 MB: :class:`Intervals` gives :mod:`imulib.sampling` and :mod:`imulib.bursts` the
intervals in blocks of :data:`BLOCK`, and an evenly spread sample of them, so that describing a
record's sampling costs a constant beyond the record itself (issue 25: "output arrays plus a
constant").
"""

from __future__ import annotations

import numpy as np

__all__ = ["BLOCK", "Intervals"]

#: Intervals per block (512 KiB of float64).
BLOCK = 1 << 16


class Intervals:
    """``diff(t_s)`` without holding it: from the times (:meth:`of_times`) or from intervals
    already computed (:meth:`of_differences`).

    Examples
    --------
    >>> import numpy as np
    >>> iv = Intervals.of_times(np.array([0.0, 0.01, 0.02, 0.05]))
    >>> iv.size, iv.count_above(0.015), round(iv.total(), 12)
    (3, 1, 0.05)
    >>> iv.spread(2)  # every other interval
    array([0.01, 0.03])
    """

    def __init__(self, t_s=None, dt_s=None):
        self._t, self._dt = t_s, dt_s
        self.size = int(dt_s.size) if dt_s is not None else max(int(t_s.size) - 1, 0)

    @classmethod
    def of_times(cls, t_s) -> Intervals:
        """The intervals of a time column (s), computed block by block when asked for."""
        return cls(t_s=np.asarray(t_s, dtype=np.float64))

    @classmethod
    def of_differences(cls, dt_s) -> Intervals:
        """Intervals already held as an array (s)."""
        return cls(dt_s=np.asarray(dt_s, dtype=np.float64))

    def blocks(self, block: int = BLOCK):
        """Yield ``(start, dt[start : start + block])`` over all the intervals."""
        for s in range(0, self.size, block):
            if self._dt is not None:
                yield s, self._dt[s : s + block]
            else:
                yield s, np.diff(self._t[s : s + block + 1])

    def spread(self, count: int) -> np.ndarray:
        """At most about ``count`` evenly spread intervals: ``dt[:: size // count + 1]``
        (exactly those values; all of them when there are at most ``count``)."""
        k = self.size // count + 1
        if self._dt is not None:
            return self._dt[::k]
        return self._t[1:][::k] - self._t[:-1][::k]

    def count_above(self, limit: float) -> int:
        """Number of intervals longer than ``limit``."""
        return sum(int(np.count_nonzero(d > limit)) for _, d in self.blocks())

    def first_below(self, limit: float) -> int | None:
        """Index of the first interval shorter than ``limit`` (None if there is none)."""
        for s, d in self.blocks():
            below = np.flatnonzero(d < limit)
            if below.size:
                return s + int(below[0])
        return None

    def total(self) -> float:
        """The sum of the intervals: ``t[-1] - t[0]`` (or the sum of the array given)."""
        if self._dt is not None:
            return float(np.sum(self._dt))
        return float(self._t[-1] - self._t[0]) if self.size else 0.0
