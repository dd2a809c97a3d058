"""When is the sensor still? A detector from gyro and accelerometer, and its score against a truth.

The detector is Skog et al.'s stance hypothesis optimal detector (SHOE, their eq. 10) with the
noise levels measured on the record's own initial rest, so it needs no sensor-specific
threshold: over a window of W samples centred on sample k,

    T_k = 1/(6W) Σ_j ( |f_j − g f̄/|f̄||² / σ_a² + |ω_j − ω̄₀|² / σ_g² ),

f̄ the window's mean specific force, ω̄₀ the gyro's mean over the initial rest (its bias), σ_a²
and σ_g² the per-axis variances there. At rest each sum term is about a χ²(3) draw, so T ≈ 1;
a turn raises the gyro term, a push or a vibration the accelerometer term. Still: T_k below
``threshold`` and the still run at least ``min_still_s`` long (a moving robot passes through
short quiet moments).

No inertial detector can tell a constant velocity from rest (the same specific force, no
rotation). A robot gliding at constant speed therefore looks still; the position filter's own
velocity innovation is the second test (:func:`imulib.navigation.wiener_position`'s
``zupt_gate``).

References
----------
I. Skog, P. Händel, J.-O. Nilsson, J. Rantakokko, "Zero-velocity detection — an algorithm
evaluation", IEEE Trans. Biomed. Eng. 57(11), 2010.
"""

from __future__ import annotations

import numpy as np

from .sensors import STANDARD_GRAVITY_MPS2
from .truth import truth_in_nav_frame, truth_ok

__all__ = [
    "still_statistic", "detect_still", "still_precision_recall", "truth_speed", "window_difference",
]  # fmt: skip


def _window_sums(t, window_s, *columns):
    """Window bounds [lo, hi) of ±window_s/2 around each sample, and each column's window sums."""
    lo = np.searchsorted(t, t - window_s / 2)
    hi = np.searchsorted(t, t + window_s / 2, side="right")
    sums = []
    for c in columns:
        cum = np.concatenate([np.zeros((1,) + c.shape[1:]), np.cumsum(c, axis=0)])
        sums.append(cum[hi] - cum[lo])
    return hi - lo, sums


def still_statistic(
    t_s, gyro_rads, accel_mps2, *, window_s: float = 0.2, rest_s: float = 0.5,
    g_mps2: float = STANDARD_GRAVITY_MPS2,
) -> np.ndarray:  # fmt: skip
    """The SHOE statistic T_k of the module docstring, (N,), ≈ 1 at rest.

    Windows are in time (irregular sampling is handled); the record's first ``rest_s`` must
    be still: it gives σ_a, σ_g and the gyro bias.
    """
    t = np.asarray(t_s, float)
    w = np.asarray(gyro_rads, float)
    f = np.asarray(accel_mps2, float)
    rest = t < t[0] + rest_s
    if rest.sum() < 5:
        raise ValueError(
            f"the first {rest_s} s hold {rest.sum()} samples: too few to measure a rest"
        )
    var_a = max(float(np.mean(np.var(f[rest], axis=0))), 1e-12)
    bias = w[rest].mean(axis=0)
    var_g = max(float(np.mean(np.var(w[rest], axis=0))), 1e-18)
    count, (s1, s2, sg) = _window_sums(
        t, window_s, f, np.sum(f * f, axis=1), np.sum((w - bias) ** 2, axis=1)
    )
    mean = s1 / count[:, None]
    norm = np.linalg.norm(mean, axis=1)
    # Σ|f_j − g u|² = Σ|f_j|² − 2 g u·Σf_j + W g², u = f̄/|f̄|
    accel_term = s2 - 2 * g_mps2 * norm * count + count * g_mps2 * g_mps2
    return (np.clip(accel_term, 0.0, None) / var_a + sg / var_g) / (6 * count)


def detect_still(
    t_s, gyro_rads, accel_mps2, *, threshold: float = 3.0, window_s: float = 0.2,
    min_still_s: float = 0.3, rest_s: float = 0.5, g_mps2: float = STANDARD_GRAVITY_MPS2,
) -> np.ndarray:  # fmt: skip
    """Samples at which the sensor is still (boolean, (N,)): T_k < ``threshold`` for at least
    ``min_still_s`` in a row (:func:`still_statistic`; the initial rest is always still).

    Parameters
    ----------
    threshold : float
        Threshold on T (1 = the rest's own noise). Larger calls more samples still.
    window_s, min_still_s, rest_s : float
        Window length, shortest still run and initial rest, s.
    """
    t = np.asarray(t_s, float)
    quiet = still_statistic(
        t_s, gyro_rads, accel_mps2, window_s=window_s, rest_s=rest_s, g_mps2=g_mps2
    )
    quiet = (quiet < threshold) | (t < t[0] + rest_s)
    edges = np.flatnonzero(np.diff(np.concatenate([[0], quiet.astype(np.int8), [0]])))
    for start, stop in zip(edges[::2], edges[1::2], strict=True):
        if t[stop - 1] - t[start] < min_still_s:
            quiet[start:stop] = False
    return quiet


def window_difference(t, x, half_window_s: float):
    """Central differences of ``x`` (N, k) over ±``half_window_s`` at irregular times ``t``.

    Returns the change of each column over the window (linear interpolation; (N, k)) and the
    window's start and end times (the window cut at the record's ends), s: the change over the
    window's length is the mean rate of change. On
    stamps that jitter (the robot's values interpolated to a sensor's bursty times) a difference
    of neighbours would be noise.
    """
    ahead, behind = np.minimum(t + half_window_s, t[-1]), np.maximum(t - half_window_s, t[0])
    step = np.column_stack([np.interp(ahead, t, c) - np.interp(behind, t, c) for c in x.T])
    return step, behind, ahead


def truth_speed(df, latency_s: float = 0.0, *, half_window_s: float = 0.05):
    """The robot's speed and angular speed at the sensor times, m/s and rad/s, (N,) each.

    Central differences over ±``half_window_s`` of the truth positions (linear interpolation)
    and orientations (slerp) in the navigation frame, taken at the sensor's times shifted by
    ``latency_s`` (:func:`imulib.truth.truth_in_nav_frame`); the robot's values are
    interpolated to the sensor's bursty stamps, so sample-to-sample differences would be noise.
    """
    from scipy.spatial.transform import Rotation, Slerp  # lazy: SciPy only for the truth

    t = df["t_s"].to_numpy(float)
    ok = truth_ok(df)
    q, p = truth_in_nav_frame(df, latency_s)
    step, behind, ahead = window_difference(t, p, half_window_s)
    span = ahead - behind
    slerp = Slerp(t[ok], Rotation.from_quat(q[ok][:, [1, 2, 3, 0]]))
    lo, hi = np.clip(behind, t[ok][0], t[ok][-1]), np.clip(ahead, t[ok][0], t[ok][-1])
    turn = (slerp(lo).inv() * slerp(hi)).magnitude()
    return np.linalg.norm(step, axis=1) / span, turn / span


def still_precision_recall(still, speed_mps, *, speed_max: float = 0.02, rate=None,
                           rate_max: float = np.deg2rad(2.0)) -> dict:  # fmt: skip
    """Score a still detector against the truth: precision, recall, F1 and the counts.

    A sample is truly still when its speed is at most ``speed_max`` (m/s; the issue's 2 cm/s)
    and, when ``rate`` is given, its angular speed at most ``rate_max`` (rad/s).
    Precision = the share of samples called still that are still; recall = the share of still
    samples called still (NaN where there is nothing to share).
    """
    still = np.asarray(still, bool)
    true = np.asarray(speed_mps, float) <= speed_max
    if rate is not None:
        true &= np.asarray(rate, float) <= rate_max
    hit = int(np.sum(still & true))
    called, actual = int(still.sum()), int(true.sum())
    precision = hit / called if called else np.nan
    recall = hit / actual if actual else np.nan
    f1 = 2 * precision * recall / (precision + recall) if hit else 0.0
    return {
        "precision": precision, "recall": recall, "f1": f1, "called_still": called,
        "truly_still": actual, "n": int(still.size), "called_share": called / still.size,
    }  # fmt: skip
