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

__all__ = ["burst_structure"]

#: Smallest share of intervals in each group, and smallest ratio of the groups' medians, for
#: bursty stamps: a 150 Hz millis() clock (6 and 7 ms, ratio 1.17) or a few gaps are not bursts.
_BURST_MIN_SHARE = 0.1
_BURST_MIN_RATIO = 2.5
#: Smallest share of the variance of log(dt) between the two groups (Otsu's separability).
_BURST_MIN_SEPARATION = 0.7


def burst_structure(dt_s) -> dict | None:
    """Recognise bursty arrival stamps in the intervals ``dt_s``; None when they are not.

    The intervals' logarithms are split into two groups at the threshold that maximises the
    variance between the groups (Otsu 1979). The stamps are bursty when each group holds at
    least 10 % of the intervals, the long group's median is at least 2.5 times the short one's,
    and the split explains at least 70 % of the variance of log(dt) (two distinct modes, not one
    broad one). A burst is a run of samples joined by short intervals.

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
    dt = np.asarray(dt_s, float)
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
    starts = np.asarray(dt_s, float) > threshold  # a long interval starts a new burst
    bursts = int(starts.sum()) + 1
    duration = float(np.sum(dt_s))
    return {
        "short_median_s": float(np.median(short)),
        "long_median_s": float(np.median(long_)),
        "long_p90_s": float(np.percentile(long_, 90)),
        "threshold_s": threshold,
        "short_share": float(share),
        "separation": separation,
        "bursts": bursts,
        "mean_burst_samples": (len(dt_s) + 1) / bursts,
        "burst_rate_hz": bursts / duration if duration > 0 else float("nan"),
    }
