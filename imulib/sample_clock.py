"""The clock behind arrival stamps: when each sample was taken, not when it arrived.

A wireless sensor stamps nothing itself: the receiver stamps each sample when it arrives
(:mod:`imulib.bursts`). In steady state a sample arrives some tens of milliseconds after it was
taken. But a link that stalls (and at the start of the robot recordings, every link did)
holds a **backlog**: the queued samples then arrive at the link's full speed, one every 2.5 ms
where the sensor takes one every 10-12 ms, and the stamps of up to four seconds of motion are
squeezed into a fraction of that. A filter that believes those stamps integrates the rotation
of those seconds over a fraction of their time.

The sensor samples at a constant rate (its output data rate), so its sample times lie on a
line t = a + kT in the sample number k, and no sample arrives before it was taken: every stamp
lies on or above the line. :func:`lower_line` is the line under all stamps that is closest to
them (the linear programme of Moon, Skelly & Towsley 1999 for a clock's skew from one-way
delays; its optimum is the lower convex hull's edge above the mean sample number).
:func:`sample_clock` keeps each stamp, except that no sample is taken to be delayed by more than
the link's steady delay: a stamp more than ``median + mad_factor · 1.4826 MAD`` of the delays
above the line is moved down onto the line plus that limit. Those are the backlog's samples.

Assumptions: one constant sample rate over the record, and no sample lost. A lost sample
shifts every later sample number by one, so every later stamp lies a period T further above
the line; when those shifts exceed the delay limit the samples up to the record's end all count
as queued, which :func:`sample_clock` refuses (a backlog drains before the record ends). Lost
samples whose shifts stay within the limit move no stamp. A record with no backlog (stamped by
the sensor's own clock, or with no stall) comes back with its stamps unchanged.

References
----------
S. B. Moon, P. Skelly, D. Towsley, "Estimation and removal of clock skew from network delay
measurements", Proc. IEEE INFOCOM 1999, 227-234.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["SampleClock", "lower_line", "sample_clock", "MAD_FACTOR"]

#: How many robust standard deviations (1.4826 MAD) above the median delay a sample may arrive
#: before it counts as queued: the robot recordings' backlogs lie up to 4 s above the line,
#: their steady delays 0-80 ms. 3, 6 and 12 move nearly the same samples: the EKF's tilt RMS
#: averaged over the 14 recordings (at the held-out settings of the stamps) is 2.390°, 2.392°
#: and 2.403°, against 2.681° on the stamps.
MAD_FACTOR = 6.0


@dataclass(frozen=True, eq=False)
class SampleClock:
    """Sample times of a record stamped on arrival (:func:`sample_clock`).

    Attributes
    ----------
    t_s : (N,) ndarray
        The sample times: the stamps, with the backlog's moved down.
    stamps_s : (N,) ndarray
        The stamps as the file gives them.
    rate_hz : float
        1 / T of the line under the stamps.
    line_s : (N,) ndarray
        a + kT.
    delay_limit_s : float
        Largest delay above the line that a stamp keeps.
    moved : (N,) bool ndarray
        The samples whose time was moved (the backlog).
    """

    t_s: np.ndarray
    stamps_s: np.ndarray
    rate_hz: float
    line_s: np.ndarray
    delay_limit_s: float
    moved: np.ndarray

    def summary(self) -> dict:
        """What the clock did, for a report: rate, delay limit, moved samples and by how much."""
        shift = self.stamps_s - self.t_s
        return {
            "clock": "sample clock: the stamps, with queued samples moved onto the constant-rate "
            "line under all stamps plus the steady delay limit",
            "rate_hz": self.rate_hz,
            "delay_limit_s": self.delay_limit_s,
            "samples_moved": int(self.moved.sum()),
            "largest_move_s": float(shift.max()),
        }


def lower_line(t_s) -> tuple[float, float]:
    """The line a + kT under all stamps t_k (k = 0 … N−1) with the least total distance to them.

    Maximises Σ(a + kT) subject to a + kT ≤ t_k (Moon et al. 1999): the line's value at the
    mean sample number k̄, g(T) = min_k (t_k − T(k − k̄)), is concave in T, and T is found by
    bisection on its subgradient −(k* − k̄), k* the stamp the line touches. T lies between the
    smallest and the largest interval (the lower hull's edges have those slopes).

    Returns
    -------
    a, T : float
        s, s per sample.
    """
    t = np.asarray(t_s, float)
    if t.ndim != 1 or t.size < 3:
        raise ValueError(f"lower_line needs at least 3 stamps, got shape {t.shape}")
    dt = np.diff(t)
    if not np.all(dt > 0):
        raise ValueError("lower_line needs strictly increasing stamps")
    k = np.arange(t.size, dtype=float)
    k -= k.mean()
    lo, hi = float(dt.min()), float(dt.max())
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if mid <= lo or mid >= hi:
            break
        if k[int(np.argmin(t - mid * k))] > 0:  # touches right of the mean: too steep
            hi = mid
        else:
            lo = mid
    T = 0.5 * (lo + hi)
    at_mean = float(np.min(t - T * k))
    return at_mean - T * (t.size - 1) / 2, T


def sample_clock(t_s, *, mad_factor: float = MAD_FACTOR, source: str = "the record") -> SampleClock:
    """The sample times behind arrival stamps (module docstring): backlogs moved down.

    Parameters
    ----------
    t_s : (N,) array_like
        Stamps, s, strictly increasing.
    mad_factor : float
        The delay limit is median + ``mad_factor`` · 1.4826 MAD of the delays above the line.
    source : str
        Named in the error.

    Raises
    ------
    ValueError
        When one constant rate does not explain the stamps: the last sample arrives more than
        the delay limit after the line (samples lost, the rate changed, or a backlog that
        never drained).
    """
    t = np.asarray(t_s, float)
    a, T = lower_line(t)
    line = a + T * np.arange(t.size)
    delay = t - line
    median = float(np.median(delay))
    limit = median + mad_factor * 1.4826 * float(np.median(np.abs(delay - median)))
    moved = delay > limit
    if moved[-1]:
        first = t.size - int(np.argmin(moved[::-1]))  # the run of moved samples at the end
        raise ValueError(
            f"{source}: the stamps are not one constant-rate clock: from sample {first + 1} of "
            f"{t.size} to the end every sample arrives more than {limit * 1e3:.0f} ms after the "
            f"line under the stamps ({1 / T:.4g} Hz), a delay that never drains: samples were "
            "lost or the rate changed. Use the file's stamps (clock 'stamps')"
        )
    sample_t = np.where(moved, line + limit, t)
    return SampleClock(t_s=sample_t, stamps_s=t, rate_hz=1 / T, line_s=line,
                       delay_limit_s=limit, moved=moved)  # fmt: skip
