"""Bursty arrival stamps: samples stamped when a wireless link delivers them, in packets.

:func:`burst_structure` tells such intervals (short ones inside a burst, long ones between
bursts) from a clock's gaps; :func:`imulib.sampling.describe_sampling` uses it for its
``"bursty"`` verdict.

References
----------
Otsu, N. (1979). A threshold selection method from gray-level histograms. *IEEE Trans.
Systems, Man, and Cybernetics* 9(1), 62–66.
"""

from __future__ import annotations

import numpy as np

from .intervals import Intervals

__all__ = ["burst_structure"]

#: Smallest share of intervals in each group, and smallest ratio of the groups' medians, for
#: bursty stamps: a 150 Hz millis() clock (6 and 7 ms, ratio 1.17) or a few gaps are not bursts.
_BURST_MIN_SHARE = 0.1
_BURST_MIN_RATIO = 2.5
#: Smallest share of the variance of log(dt) between the two groups (Otsu's separability).
_BURST_MIN_SEPARATION = 0.7
#: The two groups are found on at most this many evenly spread intervals (all of them in a
#: shorter record), so that a long record's intervals are not copied: see the docstring.
BURST_SAMPLE = 200_000


def burst_structure(dt_s) -> dict | None:
    """Recognise bursty arrival stamps in the intervals ``dt_s``; None when they are not.

    ``dt_s`` is an array of intervals (s) or an :class:`~imulib.intervals.Intervals` (what
    :func:`~imulib.sampling.describe_sampling` passes: a record's intervals are never held).

    The intervals' logarithms are split into two groups at the threshold that maximises the
    variance between the groups (Otsu 1979). The stamps are bursty when each group holds at
    least 10 % of the intervals, the long group's median is at least 2.5 times the short one's,
    and the split explains at least 70 % of the variance of log(dt) (two distinct modes, not one
    broad one). A burst is a run of samples joined by short intervals.

    Memory: the groups, their medians and the threshold come from every interval of a record of
    up to :data:`BURST_SAMPLE` intervals, and from that many evenly spread ones of a longer
    record (the sorted logarithms and their sums would otherwise be four more copies of the
    intervals); the burst count and the duration always use every interval, a block at a time.

    Returns
    -------
    dict or None
        ``short_median_s``, ``long_median_s``, ``long_p90_s``, ``threshold_s``,
        ``short_share`` (of the intervals), ``separation``, ``bursts`` (count),
        ``mean_burst_samples`` and ``burst_rate_hz`` (bursts per second).

    Examples
    --------
    >>> import numpy as np
    >>> dt = np.tile([0.002, 0.002, 0.012], 200)[:-1]  # 200 packets of three samples, 16 ms apart
    >>> b = burst_structure(dt)
    >>> b["bursts"], round(b["mean_burst_samples"], 2), round(b["short_share"], 3)
    (200, 3.0, 0.668)
    """
    intervals = dt_s if isinstance(dt_s, Intervals) else Intervals.of_differences(dt_s)
    dt = intervals.spread(BURST_SAMPLE)
    dt = dt[dt > 0]
    if dt.size < 20:
        return None
    x = np.sort(np.log(dt))
    n = x.size
    k = np.arange(1, n)  # split after sample k-1: k values low, n-k high
    csum = np.cumsum(x)
    mean_lo = csum[:-1] / k
    mean_hi = (csum[-1] - csum[:-1]) / (n - k)
    between = k * (n - k) * (mean_lo - mean_hi) ** 2 / n**2
    total = x.var()
    if total <= 0:
        return None
    i = int(np.argmax(between))
    threshold = float(np.exp(0.5 * (x[i] + x[i + 1])))
    short, long_ = dt[dt <= threshold], dt[dt > threshold]
    share = short.size / dt.size
    separation = float(between[i] / total)
    if (
        min(share, 1 - share) < _BURST_MIN_SHARE
        or np.median(long_) < _BURST_MIN_RATIO * np.median(short)
        or separation < _BURST_MIN_SEPARATION
    ):
        return None
    bursts = intervals.count_above(threshold) + 1  # a long interval starts one
    duration = intervals.total()
    return {
        "short_median_s": float(np.median(short)),
        "long_median_s": float(np.median(long_)),
        "long_p90_s": float(np.percentile(long_, 90)),
        "threshold_s": threshold,
        "short_share": float(share),
        "separation": separation,
        "bursts": bursts,
        "mean_burst_samples": (intervals.size + 1) / bursts,
        "burst_rate_hz": bursts / duration if duration > 0 else float("nan"),
    }
