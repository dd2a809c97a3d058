"""Scoring a filter against the robot's truth by issue 23's rules: clock shifts and honesty.

* **Reference**: the robot's tool attitude (``truth_q*``), no per-record fit.
* **Clock**: a filter is scored at a constant shift s of the truth's clock (truth taken at
  t − s, slerped, :func:`imulib.navigation.truth_in_nav_frame`); its *best* shift is the one
  of a grid (default −200 … 200 ms, 5 ms steps) with the smallest tilt RMS. A best shift is
  fitted against the record's truth: it compares filters with each other, not with the clock.
* **Tilt error**: the angle between the estimated and the true "up" in the estimate's axes.
* **Honesty over a set of records** (:func:`chi2_mean_bounds`): the mean of n NEES values of
  one degree of freedom each lies inside the two-sided χ²(n)/n bounds if the σ's are right
  (Bar-Shalom et al. 2001, §5.4.2).
"""

from __future__ import annotations

import math
from statistics import NormalDist

import numpy as np

__all__ = ["SHIFT_GRID_S", "up_error_deg", "tilt_rms_at_shifts", "best_shift", "chi2_mean_bounds"]

#: The scoring rules' clock-shift grid, s: −200 … 200 ms in 5 ms steps.
SHIFT_GRID_S = np.round(np.arange(-200, 201, 5) * 1e-3, 3)


def up_error_deg(q_est, q_true) -> np.ndarray:
    """Angle between the estimated and the true "up" (navigation z in the estimate's axes), deg."""
    from .attitude import quat_to_matrix

    up_est = quat_to_matrix(q_est)[..., 2, :]
    up_true = quat_to_matrix(q_true)[..., 2, :]
    cross = np.linalg.norm(np.cross(up_est, up_true), axis=-1)
    return np.degrees(np.arctan2(cross, np.sum(up_est * up_true, axis=-1)))


def tilt_rms_at_shifts(df, q_est, shifts_s=SHIFT_GRID_S, *, samples=None) -> np.ndarray:
    """Tilt RMS (deg) of the orientation ``q_est`` (N, 4) at each clock shift of the truth.

    ``samples`` (bool, (N,)): the samples scored; default :func:`imulib.navigation.truth_ok`.
    """
    from scipy.spatial.transform import Rotation, Slerp

    from .navigation import _TRUTH_Q, truth_ok

    t = df["t_s"].to_numpy(float)
    ok = truth_ok(df)
    use = ok if samples is None else ok & np.asarray(samples, bool)
    slerp = Slerp(t[ok], Rotation.from_quat(df[_TRUTH_Q].to_numpy(float)[ok][:, [1, 2, 3, 0]]))
    q_est = np.asarray(q_est, float)[use]
    out = np.empty(len(shifts_s))
    for i, s in enumerate(shifts_s):
        q = slerp(np.clip(t[use] - s, t[ok][0], t[ok][-1])).as_quat()[:, [3, 0, 1, 2]]
        out[i] = math.sqrt(float(np.mean(up_error_deg(q_est, q) ** 2)))  # heading-free
    return out


def best_shift(df, q_est, shifts_s=SHIFT_GRID_S, **kwargs) -> tuple[float, float]:
    """(shift s, tilt RMS deg) at the grid's best clock shift (module docstring)."""
    rms = tilt_rms_at_shifts(df, q_est, shifts_s, **kwargs)
    i = int(np.argmin(rms))
    return float(shifts_s[i]), float(rms[i])


def chi2_mean_bounds(n: int, dof: int = 1, alpha: float = 0.05) -> tuple[float, float]:
    """Two-sided 1 − α bounds of the mean of n independent χ²(dof) values, divided by dof.

    Exact quantiles of χ²(n·dof)/(n·dof) from :func:`scipy.special.gammaincinv` (χ²_k quantile
    = 2 P⁻¹(k/2, p)) for k = n·dof ≤ 1000; above, the Wilson–Hilferty cube (relative error
    below 1e-5 there), which needs no SciPy import.
    """
    k = n * dof
    if k <= 0:
        raise ValueError(f"need at least one value, got n={n}, dof={dof}")
    if k <= 1000:
        from scipy.special import gammaincinv

        return (
            float(2 * gammaincinv(k / 2, alpha / 2) / k),
            float(2 * gammaincinv(k / 2, 1 - alpha / 2) / k),
        )
    z = NormalDist().inv_cdf(1 - alpha / 2)
    c = 2 / (9 * k)
    return (1 - c - z * math.sqrt(c)) ** 3, (1 - c + z * math.sqrt(c)) ** 3
