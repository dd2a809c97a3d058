"""The robot arm's ground truth, as the tracker sees it: which samples can be scored, the
sensor clock's delay behind the robot's, and the truth's orientation and position in the
tracker's navigation frame (chapter 6; :mod:`imulib.scoring`, :mod:`imulib.zupt` and
:mod:`imulib.reference_calibration` score against it, :mod:`imulib.navigation` evaluates a
track with it).
"""

from __future__ import annotations

import numpy as np

from . import quaternion
from .columns import GYRO, TRUTH_POSITION, TRUTH_QUATERNION

__all__ = ["truth_latency", "truth_ok", "truth_in_nav_frame", "on_sample_clock"]


def truth_latency(df, *, max_lag_s: float = 0.3, step_s: float = 0.005) -> float:
    """Delay of the sensor's timestamps behind the robot's clock, s, from the data.

    The robot's angular speed |ω| (from its quaternions, central differences over ±50 ms on a
    5 ms grid) is cross-correlated with the gyro's (smoothed over 100 ms); the lag of the
    peak is returned. Positive: the sensor sample stamped t was taken at robot time t − τ.
    """
    from scipy.spatial.transform import Rotation, Slerp  # lazy: SciPy only for the truth

    t, ok = df["t_s"].to_numpy(float), truth_ok(df)
    rot = Rotation.from_quat(df[list(TRUTH_QUATERNION)].to_numpy(float)[ok][:, [1, 2, 3, 0]])
    slerp = Slerp(t[ok], rot)
    h = 0.05
    grid = np.arange(t[ok][0] + h + max_lag_s, t[ok][-1] - h - max_lag_s, step_s)
    w_truth = (slerp(grid - h).inv() * slerp(grid + h)).magnitude() / (2 * h)
    w_gyro = np.interp(grid, t, np.linalg.norm(df[list(GYRO)].to_numpy(float), axis=1))
    w_gyro = np.convolve(w_gyro, np.ones(20) / 20, "same")
    lags = np.arange(-int(max_lag_s / step_s), int(max_lag_s / step_s) + 1)
    corr = [np.corrcoef(np.roll(w_truth, lag), w_gyro)[0, 1] for lag in lags]
    return float(lags[int(np.argmax(corr))] * step_s)


def truth_ok(df) -> np.ndarray:
    """(N,) bool: the samples whose truth can be scored against.

    False where the decoder renormalised the truth quaternion (``df.attrs["truth_renormalised"]``,
    1-based sample numbers: upstream interpolation across q → −q); all True otherwise.
    """
    bad = df.attrs.get("truth_renormalised", [])
    if not len(bad):
        return np.ones(len(df), bool)
    return ~np.isin(np.asarray(df.attrs["line"]), bad)


def truth_in_nav_frame(df, latency_s: float = 0.0):
    """Truth orientation and position in the tracker's navigation frame, at the sensor times.

    The navigation frame is the robot base frame turned about z to the tool's initial heading
    and with its origin at the first sample: q_nav = Rz(−ψ₀) ⊗ q_truth, p_nav = Rz(−ψ₀)(p − p₀).
    With ``latency_s`` (:func:`truth_latency`) the truth is taken at t − τ (slerp for the
    orientation, linear for the position, held at the ends).
    """
    t, ok = df["t_s"].to_numpy(float), truth_ok(df)
    q = df[list(TRUTH_QUATERNION)].to_numpy(float)
    p = df[list(TRUTH_POSITION)].to_numpy(float)
    if latency_s:
        from scipy.spatial.transform import Rotation, Slerp  # lazy: SciPy only for a shift

        tq = np.clip(t - latency_s, t[ok][0], t[ok][-1])
        slerp = Slerp(t[ok], Rotation.from_quat(q[ok][:, [1, 2, 3, 0]]))
        q = slerp(tq).as_quat()[:, [3, 0, 1, 2]]
        p = np.column_stack([np.interp(t - latency_s, t, p[:, i]) for i in range(3)])
    R0 = quaternion.matrix(q[0])
    yaw0 = np.arctan2(R0[1, 0], R0[0, 0])
    q_nav = quaternion.multiply(quaternion.exp([0.0, 0.0, -yaw0]), q)
    c, s = np.cos(yaw0), np.sin(yaw0)
    Rz_inv = np.array([[c, s, 0.0], [-s, c, 0.0], [0.0, 0.0, 1.0]])
    return q_nav, (p - p[0]) @ Rz_inv.T


def on_sample_clock(df, t_sample_s):
    """The record on another clock: ``t_s`` replaced by ``t_sample_s``, the truth taken there.

    The sensor columns belong to the samples and are kept; the truth columns were interpolated
    to the file's stamps (the robot's clock), so they are taken again at the sample times
    (:func:`imulib.quaternion.slerp` for the orientation over the samples of
    :func:`truth_ok`, linear for the position, held at the ends). For
    :mod:`imulib.sample_clock`: a backlog's samples were taken up to seconds before their
    stamps. The file's stamps are kept in ``attrs["stamps_s"]``.
    """
    t, ok = df["t_s"].to_numpy(float), truth_ok(df)
    t_new = np.asarray(t_sample_s, float)
    if t_new.shape != t.shape:
        raise ValueError(f"{t_new.size} sample times for a record of {t.size} samples")
    out = df.copy()
    out["t_s"] = t_new
    out.attrs["stamps_s"] = t
    if all(c in df.columns for c in TRUTH_QUATERNION):
        tq = np.clip(t_new, t[ok][0], t[ok][-1])
        out[list(TRUTH_QUATERNION)] = quaternion.slerp(
            t[ok], df[list(TRUTH_QUATERNION)].to_numpy(float)[ok], tq
        )
    for c in TRUTH_POSITION:
        if c in df.columns:
            out[c] = np.interp(t_new, t, df[c].to_numpy(float))
    return out
