"""Gravity removal and position: the thesis's Wiener model on real motion, with ZUPTs.

After :func:`imulib.attitude.attitude_ekf` the specific force is rotated into the navigation
frame (z up) and gravity removed, a_n = R(q) f − [0, 0, g] (Titterton & Weston 2004, eq. 3.28
at low speed). Each axis then runs the thesis's constant-acceleration ("Wiener") model
(thesis eqs. 4.22–4.31) with each sample's own Δt: F and Q are rebuilt per step by
:func:`imulib.models.constant_acceleration`. The measurement variance of a_n is honest about
the attitude: R_k = σ_a² + g² σ_tilt,k² on the horizontal axes (a tilt error δ leaks g·δ of
gravity into them), σ_a² on z.

Zero-velocity updates (Foxlin 2005; Skog et al. 2010): when the sensor itself says it is still
(gyro norm and the departure of |f| from g both small over a window), velocity is measured as
0 with a small variance. Position is never measured, so its σ keeps growing between stops.

The loop is written out here (one step at a time) rather than calling
:func:`imulib.kalman.run`, whose models have one fixed Δt.

References
----------
D. Pınar, MSc thesis, Başkent University 2017, §4.1.2 (model 2). E. Foxlin, "Pedestrian
tracking with shoe-mounted inertial sensors", IEEE CG&A 25(6), 2005. I. Skog, P. Händel,
J.-O. Nilsson, J. Rantakokko, "Zero-velocity detection — an algorithm evaluation", IEEE TBME
57(11), 2010. D. Titterton, J. Weston, *Strapdown Inertial Navigation Technology*, 2004.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .attitude import AttitudeResult, quat_to_matrix
from .models import constant_acceleration
from .sensors import STANDARD_GRAVITY_MPS2

__all__ = ["PositionResult", "nav_acceleration", "detect_still", "wiener_position"]


def nav_acceleration(att: AttitudeResult, accel_mps2, g: float = STANDARD_GRAVITY_MPS2):
    """Kinematic acceleration in the navigation frame, R(q) f − [0, 0, g], m/s², (N, 3)."""
    f = np.asarray(accel_mps2, float)
    return np.einsum("nij,nj->ni", quat_to_matrix(att.q), f) - [0.0, 0.0, g]


def detect_still(
    t_s,
    gyro_rads,
    accel_mps2,
    *,
    window_s: float = 0.3,
    gyro_max: float = np.deg2rad(2.0),
    accel_max: float = 0.15,
    g: float = STANDARD_GRAVITY_MPS2,
) -> np.ndarray:
    """Samples at which the sensor is still, from the sensor alone (boolean, (N,)).

    Still: over the ``window_s`` centred on the sample, the largest gyro norm is below
    ``gyro_max`` (rad/s) and the largest | |f| − g | below ``accel_max`` (m/s²). The window is
    in time, so irregular sampling is handled.
    """
    t = np.asarray(t_s, float)
    wn = np.linalg.norm(np.asarray(gyro_rads, float), axis=1)
    an = np.abs(np.linalg.norm(np.asarray(accel_mps2, float), axis=1) - g)
    quiet = (wn < gyro_max) & (an < accel_max)
    lo = np.searchsorted(t, t - window_s / 2)
    hi = np.searchsorted(t, t + window_s / 2, side="right")
    c = np.concatenate([[0], np.cumsum(~quiet)])
    return (c[hi] - c[lo]) == 0


@dataclass(frozen=True, eq=False)
class PositionResult:
    """Output of :func:`wiener_position`: per axis x, y, z (navigation frame).

    Attributes
    ----------
    t_s : (N,)
    x : (N, 3, 3)
        [position m, velocity m/s, acceleration m/s²] per axis after each update.
    std : (N, 3, 3)
        Their standard deviations.
    zupt : (N,) bool
        Samples at which a zero-velocity update was applied.
    nis : (N, 3)
        NIS of the acceleration update per axis (1 degree of freedom).
    """

    t_s: np.ndarray
    x: np.ndarray
    std: np.ndarray
    zupt: np.ndarray
    nis: np.ndarray

    @property
    def position(self) -> np.ndarray:
        return self.x[:, :, 0]

    @property
    def position_std(self) -> np.ndarray:
        return self.std[:, :, 0]


def wiener_position(
    t_s,
    a_nav,
    *,
    tilt_std=None,
    jerk_psd: float = 1.0,
    accel_noise: float = 0.1,
    still=None,
    zupt_std: float = 0.005,
    g: float = STANDARD_GRAVITY_MPS2,
) -> PositionResult:
    """Per-axis Wiener (constant-acceleration) filter with the record's own time steps.

    Parameters
    ----------
    t_s : (N,) array_like
    a_nav : (N, 3) array_like
        Navigation-frame acceleration, m/s² (:func:`nav_acceleration`).
    tilt_std : (N,) array_like, optional
        Tilt σ of the attitude filter, rad: adds (g σ)² to the horizontal axes' R.
    jerk_psd : float
        Power spectral density of the white jerk, m²/s⁵ (thesis eq. 4.31, continuous form).
    accel_noise : float
        σ of the acceleration measurement, m/s² (accelerometer noise and bias).
    still : (N,) bool, optional
        Samples for a zero-velocity update (:func:`detect_still`); None: no ZUPTs.
    zupt_std : float
        σ of the zero-velocity pseudo-measurement, m/s.

    Returns
    -------
    PositionResult
        Position starts at 0 (relative to the first sample), velocity at 0 (the record starts
        at rest), with σ 1 mm and 1 mm/s.
    """
    t = np.asarray(t_s, float)
    a = np.asarray(a_nav, float)
    n = t.size
    still = np.zeros(n, bool) if still is None else np.asarray(still, bool)
    tilt_var = np.zeros(n) if tilt_std is None else np.asarray(tilt_std, float) ** 2
    xs, stds, nis = np.empty((n, 3, 3)), np.empty((n, 3, 3)), np.empty((n, 3))
    H_a = np.array([[0.0, 0.0, 1.0]])
    H_v = np.array([[0.0, 1.0, 0.0]])
    for axis in range(3):
        x = np.array([0.0, 0.0, a[0, axis]])
        P = np.diag([1e-6, 1e-6, accel_noise**2])
        for k in range(n):
            if k:
                model = constant_acceleration(t[k] - t[k - 1], jerk_psd, 1.0, axes=1)
                x = model.F @ x
                P = model.F @ P @ model.F.T + model.Q
            r = accel_noise**2 + (g**2 * tilt_var[k] if axis < 2 else 0.0)
            x, P, nis[k, axis] = _scalar_update(x, P, H_a, a[k, axis], r)
            if still[k]:
                x, P, _ = _scalar_update(x, P, H_v, 0.0, zupt_std**2)
            xs[k, axis] = x
            stds[k, axis] = np.sqrt(np.diag(P))
    return PositionResult(t_s=t, x=xs, std=stds, zupt=still, nis=nis)


def _scalar_update(x, P, H, z, r):
    s = (H @ P @ H.T).item() + r
    K = (P @ H.T)[:, 0] / s
    nu = z - (H @ x).item()
    x = x + K * nu
    IKH = np.eye(3) - np.outer(K, H)
    P = IKH @ P @ IKH.T + np.outer(K, K) * r
    return x, P, nu * nu / s
