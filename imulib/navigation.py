"""Gravity removal and position: the thesis's Wiener model on real motion, with ZUPTs.

After :func:`imulib.attitude.attitude_ekf` the specific force, corrected by the filter's
accelerometer bias and scale/misalignment estimates, is rotated into the navigation frame (z up)
and gravity removed, a_n = R(q)(I + M)⁻¹(f − β) − [0, 0, g] (Titterton & Weston 2004, eq. 3.28
at low speed). Each axis then runs the thesis's constant-acceleration ("Wiener") model (thesis
eqs. 4.22–4.31) with each sample's own Δt (F and Q are the closed forms of
:func:`imulib.models.constant_acceleration`, :func:`wiener_steps`), augmented by one state: the
slowly varying error ℓ of a_n — gravity leaked by the attitude error (a tilt δ leaks g·δ into
the horizontal axes) and what remains of the accelerometer's bias and scale errors — a
Gauss–Markov process whose σ comes from the attitude filter's own covariance
(:func:`leaked_gravity_std`). Treated as white noise, as a plain Wiener filter would, this error
averages out in the filter's mind while in fact it is integrated twice; the position σ is then
far too narrow.

Zero-velocity updates (Foxlin 2005; Skog et al. 2010): when the sensor itself says it is still
(no rotation, and no more accelerometer scatter than at the record's initial rest: a moving
machine vibrates), velocity and acceleration are measured as 0, which also measures ℓ.
Position is never measured, so its σ keeps growing between stops.

The loop steps :mod:`imulib.kalman.core`'s predict and update itself rather than calling
:func:`imulib.kalman.run`: the zero-velocity pseudo-measurements come and go mid-record.

References
----------
D. Pınar, MSc thesis, Başkent University 2017, §4.1.2 (model 2). E. Foxlin, "Pedestrian
tracking with shoe-mounted inertial sensors", IEEE CG&A 25(6), 2005. I. Skog, P. Händel,
J.-O. Nilsson, J. Rantakokko, "Zero-velocity detection — an algorithm evaluation", IEEE TBME
57(11), 2010. D. Titterton, J. Weston, *Strapdown Inertial Navigation Technology*, 2004.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from . import quaternion
from .attitude import AttitudeResult
from .columns import ACCEL, GYRO, MAG, TRUTH_POSITION, TRUTH_QUATERNION
from .kalman import core
from .models import constant_acceleration, discretize
from .sensors import STANDARD_GRAVITY_MPS2
from .truth import truth_in_nav_frame, truth_latency, truth_ok

__all__ = [
    "PositionResult", "TRACK_COLUMNS", "TRACK_EXTRA_COLUMNS", "ATTITUDE_DEFAULTS",
    "nav_acceleration", "detect_still", "leaked_gravity_std", "simulate_leaked_gravity",
    "wiener_position", "wiener_steps", "smooth_position", "track", "truth_latency",
    "truth_in_nav_frame", "truth_ok", "evaluate", "nis_verdict", "track_command",
]  # fmt: skip


def nav_acceleration(att: AttitudeResult, accel_mps2, g_mps2: float = STANDARD_GRAVITY_MPS2):
    """Kinematic acceleration in the navigation frame, R(q)(I + M)⁻¹(f − β) − [0, 0, g], m/s².

    β and M are the attitude filter's accelerometer bias and scale/misalignment estimates
    (zero where it did not estimate them). Returns (N, 3).
    """
    f = np.asarray(accel_mps2, float) - att.accel_bias
    f = np.linalg.solve(np.eye(3) + att.accel_scale, f[..., None])[..., 0]
    return np.einsum("nij,nj->ni", quaternion.matrix(att.q), f) - [0.0, 0.0, g_mps2]


def detect_still(
    t_s,
    gyro_rads,
    accel_mps2,
    *,
    window_s: float = 0.2,
    gyro_max: float = np.deg2rad(5.0),
    vibration_ratio: float = 2.0,
    rest_s: float = 0.5,
) -> np.ndarray:
    """Samples at which the sensor is still, from the sensor alone (boolean, (N,)).

    A constant velocity and rest give the same mean specific force and zero rate, so no
    inertial detector can tell them apart by their means (Skog et al. 2010). What differs
    on a machine is vibration: while its motors drive it, the accelerometer's scatter
    rises. Still: over the ``window_s`` centred on the sample, (1) every gyro norm is below
    ``gyro_max`` (rad/s) and (2) the accelerometer's variance (summed over the axes) is at
    most ``vibration_ratio``² times its variance over the record's first ``rest_s`` (which
    must be at rest: the record's own noise floor, so no sensor-specific threshold). The
    windows are in time, so irregular sampling is handled.
    """
    t = np.asarray(t_s, float)
    w = np.asarray(gyro_rads, float)
    f = np.asarray(accel_mps2, float)
    lo = np.searchsorted(t, t - window_s / 2)
    hi = np.searchsorted(t, t + window_s / 2, side="right")
    count = (hi - lo)[:, None]
    s1 = np.concatenate([np.zeros((1, 3)), np.cumsum(f, axis=0)])
    s2 = np.concatenate([np.zeros((1, 3)), np.cumsum(f * f, axis=0)])
    mean = (s1[hi] - s1[lo]) / count
    variance = np.clip((s2[hi] - s2[lo]) / count - mean**2, 0.0, None).sum(axis=1)
    floor = np.median(variance[t < t[0] + rest_s])
    turning = np.concatenate([[0], np.cumsum(np.linalg.norm(w, axis=1) >= gyro_max)])
    return ((turning[hi] - turning[lo]) == 0) & (variance <= vibration_ratio**2 * floor)


def leaked_gravity_std(
    att: AttitudeResult,
    *,
    tilt_fraction: float = 0.5,
    scale_std: float = 0.01,
    g_mps2: float = STANDARD_GRAVITY_MPS2,
) -> np.ndarray:
    """σ of the slowly varying error of :func:`nav_acceleration`, per axis, m/s², (N, 3).

    A tilt error δ leaks g·δ of gravity into the horizontal axes; the accelerometer error
    left after the attitude filter's estimate (bias, and scale/misalignment where it estimates
    them) adds its own navigation-frame variance; a scale error σ_s it does not know of leaks
    g·σ_s into the vertical. ``tilt_fraction`` is
    the part of the attitude filter's tilt σ that is such a slow error: the rest is the
    body's own acceleration that the filter's σ_a covers, which is white at this scale.
    """
    tilt = att.tilt_cov()
    beta = att.accel_error_cov_nav()
    # a rotation error δθ (navigation frame) leaks δθ × [0, 0, g] = g [δθ_y, −δθ_x, 0]:
    # the tilt about y into x, the tilt about x into y
    var = np.stack(
        [
            (tilt_fraction * g_mps2) ** 2 * tilt[:, 1, 1] + beta[:, 0, 0],
            (tilt_fraction * g_mps2) ** 2 * tilt[:, 0, 0] + beta[:, 1, 1],
            beta[:, 2, 2] + (scale_std * g_mps2) ** 2,
        ],
        axis=1,
    )
    return np.sqrt(np.clip(var, 0.0, None))  # rounding can leave −1e-20 where a variance is 0


@dataclass(frozen=True, eq=False)
class PositionResult:
    """Output of :func:`wiener_position`: per axis x, y, z (navigation frame).

    Attributes
    ----------
    t_s : (N,)
    x : (N, 3, 4)
        [position m, velocity m/s, acceleration m/s², leaked gravity m/s²] per axis after
        each update.
    std : (N, 3, 4)
        Their standard deviations.
    zupt : (N,) bool
        Samples at which a zero-velocity update was applied.
    nis : (N, 3)
        NIS of the acceleration update per axis (1 degree of freedom).
    zupt_rejected : (N,) bool, optional
        Samples the detector called still whose zero-velocity update the gate refused.
    P : (N, 3, 4, 4), optional
        Full covariance per axis (with ``keep_prior=True``, as the next three).
    x_prior, P_prior, F : (N, 3, 4), (N, 3, 4, 4), (N, 1, 4, 4), optional
        Each sample's prediction and the transition from the previous one (index 0 unused),
        for :func:`smooth_position`.
    """

    t_s: np.ndarray
    x: np.ndarray
    std: np.ndarray
    zupt: np.ndarray
    nis: np.ndarray
    zupt_rejected: np.ndarray | None = None
    P: np.ndarray | None = None
    x_prior: np.ndarray | None = None
    P_prior: np.ndarray | None = None
    F: np.ndarray | None = None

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
    leak_std=None,
    leak_tau_s: float = 200.0,
    jerk_psd: float = 1.0,
    accel_noise: float = 0.3,
    still=None,
    zupt_std: float = 0.005,
    still_accel_std: float = 0.1,
    rest_s: float = 0.5,
    zupt_gate: float | None = None,
    keep_prior: bool = False,
) -> PositionResult:
    """Per-axis Wiener (constant-acceleration) filter with a leaked-gravity state and ZUPTs.

    Per axis the state is [p, v, a, ℓ]: the thesis's model 2 (eqs. 4.22–4.31) for p, v, a
    with each sample's own Δt, and ℓ the slowly varying error of the measured acceleration
    (gravity leaked by the attitude error, the accelerometer's remaining bias), a first-order
    Gauss–Markov process, ℓ_{k+1} = φ ℓ_k + w_k, φ = exp(−Δt/τ), whose stationary σ follows
    ``leak_std`` (:func:`leaked_gravity_std`). The measurement is z = a + ℓ + v. Because ℓ is
    correlated in time, its effect on position is integrated twice instead of averaging out:
    the position σ grows with it (a white-noise R cannot do that, and its σ is then too narrow).

    At a still sample (``still``, and every sample in the first ``rest_s``, which must be at
    rest), v = 0 (σ ``zupt_std``) and a = 0 (σ ``still_accel_std``) are measured: the zero-
    velocity update, which also makes ℓ observable (at rest, the measurement is ℓ).

    Parameters
    ----------
    t_s : (N,) array_like
    a_nav : (N, 3) array_like
        Navigation-frame acceleration, m/s² (:func:`nav_acceleration`). Any number of
        columns is accepted: each is filtered on its own (a Monte Carlo run can pass many).
    leak_std : (N, 3) or (N,) array_like or float, optional
        Stationary σ of ℓ, m/s²; None: ℓ is not modelled (held at 0).
    leak_tau_s : float
        Correlation time τ of ℓ, s.
    jerk_psd : float
        Power spectral density of the white jerk, m²/s⁵ (thesis eq. 4.31, continuous form).
    accel_noise : float
        σ of the white part of the acceleration measurement, m/s².
    still : (N,) bool, optional
        Samples for a zero-velocity update (:func:`detect_still`); None: only the first rest.
    zupt_std, still_accel_std : float
        σ of the zero-velocity (m/s) and zero-acceleration (m/s²) pseudo-measurements.
    rest_s : float
        Length of the rest at the start of the record, s.
    zupt_gate : float, optional
        Refuse a still sample's zero-velocity update when the velocity innovation's NIS summed
        over the axes, Σ v̂²/(P_vv + σ_zupt²), exceeds this (a χ² quantile with as many degrees of
        freedom as columns): a robot gliding at constant speed looks still to any inertial
        detector, but the filter's own velocity says otherwise. None: no gate.
    keep_prior : bool
        Keep full covariances, predictions and transitions for :func:`smooth_position`.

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
    still = still | (t < t[0] + rest_s)
    m = a.shape[1]
    leak = np.zeros((n, m)) if leak_std is None else np.asarray(leak_std, float)
    leak = np.broadcast_to(leak[:, None] if leak.ndim == 1 else leak, (n, m))
    F3, Q3 = wiener_steps(np.diff(t), jerk_psd)
    phi = np.exp(-np.diff(t) / leak_tau_s)
    x = np.zeros((m, 4))  # axis × [p, v, a, ℓ]
    P = np.zeros((m, 4, 4))
    P[:, 0, 0] = P[:, 1, 1] = 1e-6
    P[:, 2, 2] = accel_noise**2
    P[:, 3, 3] = leak[0] ** 2
    xs, stds, nis = np.empty((n, m, 4)), np.empty((n, m, 4)), np.empty((n, m))
    if keep_prior:
        Ps, x_prior, P_prior = np.empty((n, m, 4, 4)), np.empty((n, m, 4)), np.empty((n, m, 4, 4))
        x_prior[0], P_prior[0], Fs = x, P, np.tile(np.eye(4), (n, 1, 1, 1))
    applied, rejected = still.copy(), np.zeros(n, bool)
    F, Q, I = np.eye(4), np.zeros((m, 4, 4)), np.eye(4)
    # z = a + ℓ + v; the zero-velocity update's pseudo-measurements v = 0 and a = 0
    H_a, R_a = np.array([[0.0, 0.0, 1.0, 1.0]]), np.array([[accel_noise**2]])
    H_v, R_v = np.eye(4)[1:2], np.array([[zupt_std**2]])
    H_acc, R_acc = np.eye(4)[2:3], np.array([[still_accel_std**2]])
    zero = np.zeros((m, 1))
    for k in range(n):
        if k:  # F and Q of this sample's own interval (thesis eqs. 4.29, 4.31), every axis
            F[:3, :3], F[3, 3] = F3[k - 1], phi[k - 1]
            Q[:, :3, :3], Q[:, 3, 3] = Q3[k - 1], _leak_step_var(leak[k - 1], leak[k], phi[k - 1])
            x, P = core.predict(x, P, F, Q)
            if keep_prior:
                x_prior[k], P_prior[k], Fs[k, 0] = x, P, F
        x, P, _, _, _, nis[k] = core.update(x, P, a[k][:, None], H_a, R_a, I)
        if still[k] and zupt_gate is not None and t[k] >= t[0] + rest_s:
            # the velocity innovation's NIS, summed over the axes, against the χ² gate
            rejected[k] = core.innovation(x, P, zero, H_v, R_v)[2].sum() > zupt_gate
            applied[k] = not rejected[k]
        if applied[k]:
            x, P = core.update(x, P, zero, H_v, R_v, I)[:2]
            x, P = core.update(x, P, zero, H_acc, R_acc, I)[:2]
        xs[k] = x
        stds[k] = np.sqrt(np.diagonal(P, axis1=1, axis2=2))
        if keep_prior:
            Ps[k] = P
    extra = {"P": Ps, "x_prior": x_prior, "P_prior": P_prior, "F": Fs} if keep_prior else {}
    return PositionResult(
        t_s=t, x=xs, std=stds, zupt=applied, nis=nis, zupt_rejected=rejected, **extra
    )


def smooth_position(pos: PositionResult) -> PositionResult:
    """Fixed-interval RTS smoother of a :func:`wiener_position` run (``keep_prior=True``).

    Each axis's [p, v, a, ℓ] given the whole record (:func:`imulib.smoothing.rts_smooth`):
    between two stops the position σ now shrinks towards the second stop as well.
    """
    from .smoothing import rts_smooth

    if pos.P is None:
        raise ValueError("the position run has no stored predictions: run it with keep_prior=True")
    x, P = rts_smooth(pos.x, pos.P, pos.x_prior, pos.P_prior, pos.F)
    std = np.sqrt(np.clip(np.diagonal(P, axis1=-2, axis2=-1), 0.0, None))
    return dataclasses.replace(pos, x=x, std=std, P=P)


def _leak_step_var(std_before, std_now, phi):
    """Variance of the Gauss–Markov step that keeps ℓ on its time-varying stationary σ.

    Q = σ_k² − φ² σ_{k−1}² when σ grows or holds, and at least (1 − φ²) σ_k² (the
    time-invariant value) when it shrinks.
    """
    return np.maximum(std_now**2 - phi**2 * std_before**2, (1 - phi**2) * std_now**2)


def simulate_leaked_gravity(t_s, leak_std, *, leak_tau_s: float = 200.0, runs: int = 1, rng=None):
    """Realisations of the leaked-gravity process ℓ that :func:`wiener_position` assumes.

    For a Monte Carlo check of the filter's σ against its own model (Bar-Shalom et al. 2001,
    §5.4): ℓ₀ ~ N(0, σ₀²), ℓ_{k+1} = φ ℓ_k + w_k with the filter's own φ and Q.

    Parameters
    ----------
    t_s : (N,) array_like
    leak_std : (N, m) array_like
        The stationary σ of each column (:func:`leaked_gravity_std`).
    runs : int
    rng : numpy.random.Generator, optional

    Returns
    -------
    (N, runs * m) ndarray
        Run r's columns are ``r * m … r * m + m − 1``.
    """
    rng = np.random.default_rng() if rng is None else rng
    t = np.asarray(t_s, float)
    std = np.tile(np.asarray(leak_std, float), (1, runs))
    phi = np.exp(-np.diff(t) / leak_tau_s)
    out = np.empty_like(std)
    out[0] = std[0] * rng.standard_normal(std.shape[1])
    noise = rng.standard_normal(std.shape)
    for k in range(1, t.size):
        step = np.sqrt(_leak_step_var(std[k - 1], std[k], phi[k - 1]))
        out[k] = phi[k - 1] * out[k - 1] + step * noise[k]
    return out


def wiener_steps(dt, jerk_psd: float):
    """F and Q of the per-axis constant-acceleration model for each interval in ``dt``.

    :func:`imulib.models.discretize` of the one-axis :func:`imulib.models.constant_acceleration`
    model (``q_form="continuous"``, thesis eqs. 4.29 and 4.31), for the steps of an irregular
    record.

    Returns
    -------
    F, Q : (len(dt), 3, 3) ndarray
    """
    model = constant_acceleration(1.0, jerk_psd, 1.0, axes=1)  # dt and r are not used here
    F, Q, index = discretize(model, dt)
    return F[index], Q[index]


#: Columns of :func:`track`'s output (the ``imulib track --csv`` contract).
TRACK_COLUMNS = (
    "t_s", "qw", "qx", "qy", "qz", "tilt_std_deg",
    "x_m", "y_m", "z_m", "std_x_m", "std_y_m", "std_z_m",
)  # fmt: skip
#: Columns :func:`track` adds after the contract's: velocity and its σ, heading (about
#: navigation z from the initial heading) and its σ, and the per-sample flags (0/1).
TRACK_EXTRA_COLUMNS = (
    "vx_mps", "vy_mps", "vz_mps", "std_vx_mps", "std_vy_mps", "std_vz_mps",
    "heading_deg", "heading_std_deg", "still", "zupt", "zupt_rejected", "accel_gated",
    "mag_used",
)  # fmt: skip


#: The tracker's attitude settings beyond :func:`imulib.attitude.attitude_ekf`'s defaults (which
#: are for uncalibrated input): the accelerometer bias is estimated, with a prior of the order
#: of the datasheets' zero-g offsets (LSM303D ±60 mg, MPU-6050 ±50–80 mg typical).
ATTITUDE_DEFAULTS = {"accel_bias0_std": 0.5}
#: χ²(3) 99.9 % quantile: the velocity-innovation gate on a still sample's ZUPT (3 axes).
ZUPT_GATE_DEFAULT = 16.27


def track(
    df, *, zupt="auto", zupt_threshold: float = 3.0, zupt_gate: float | None = ZUPT_GATE_DEFAULT,
    smooth: bool = False, mag: bool = False, calibration=None, attitude_options=None,
    leak_options=None, position_options=None,
):  # fmt: skip
    """The chapter's tracker on a log: attitude EKF, gravity removal, Wiener position + ZUPTs.

    Only the sensor columns (``ax_mps2 … gz_rads``, ``t_s``, with ``mag`` also ``mx_T …``) are
    used to estimate; truth columns, when present, are used for :func:`evaluate` only.

    Parameters
    ----------
    zupt : {"auto", "off"} or bool
        "auto": zero-velocity updates where :func:`imulib.zupt.detect_still` (threshold
        ``zupt_threshold``) calls the sensor still and the filter's velocity agrees
        (``zupt_gate``, see :func:`wiener_position`); "off": only the initial rest.
    smooth : bool
        Fixed-interval RTS smoothing of attitude and position (:mod:`imulib.smoothing`):
        orientation and position given the whole record.
    mag : bool
        Heading from the magnetometer (:func:`imulib.attitude.heading_update`), with its
        hard/soft iron from ``calibration`` or else fitted on the record itself
        (:func:`imulib.magnetometer.fit_ellipsoid`), and the disturbance gate against the
        calibrated field's median norm and dip (:func:`imulib.magnetometer.reference_field`).
    calibration : imulib.track_inputs.TrackCalibration, optional
        Applied to the inputs first: the estimate is then in the calibration's (tool) axes.
    attitude_options, leak_options, position_options : dict, optional
        Passed to :func:`imulib.attitude.attitude_ekf`, :func:`leaked_gravity_std`,
        :func:`wiener_position`.

    Returns
    -------
    out : pandas.DataFrame
        :data:`TRACK_COLUMNS` (orientation scalar first, sensor → navigation, z up, heading =
        the sensor's initial heading; tilt σ; position from the first sample and its σ), then
        :data:`TRACK_EXTRA_COLUMNS`.
    att : AttitudeResult
        The one written (smoothed with ``smooth``).
    pos : PositionResult
    info : dict
        What the run decided: magnetometer calibration and its residual, gate shares.
    """
    import pandas as pd

    from .attitude import attitude_ekf

    missing = [c for c in ["t_s", *ACCEL, *GYRO] if c not in df.columns]
    if missing:
        raise ValueError(f"the log has no column(s) {missing}: track needs t_s, accel and gyro")
    if zupt not in ("auto", "off", True, False):
        raise ValueError(f"zupt must be 'auto' or 'off', got {zupt!r}")
    t = df["t_s"].to_numpy(float)
    f, w = df[list(ACCEL)].to_numpy(float), df[list(GYRO)].to_numpy(float)
    info = {"axes": "sensor" if calibration is None else "calibration (tool)"}
    options = ATTITUDE_DEFAULTS | (attitude_options or {})
    m = None
    if mag:
        if any(c not in df.columns for c in MAG):
            raise ValueError(f"--mag needs the magnetometer columns {list(MAG)}")
        m, info["mag"] = _calibrated_field(df[list(MAG)].to_numpy(float), f, calibration)
        options |= {"mag_reference": info["mag"]["reference"]}
    if calibration is not None:
        w, f, _ = calibration.apply(w, f)
        if m is not None:
            m = m @ calibration.mounting.T
    att = attitude_ekf(t, w, f, m, keep_prior=smooth, **options)
    if smooth:
        from .smoothing import smooth_attitude

        att = smooth_attitude(att)
    from .zupt import detect_still

    still = detect_still(t, w, f, threshold=zupt_threshold) if zupt in ("auto", True) else None
    leak = leaked_gravity_std(att, **(leak_options or {}))
    pos = wiener_position(
        t, nav_acceleration(att, f), leak_std=leak, still=still, zupt_gate=zupt_gate,
        keep_prior=smooth, **(position_options or {}),
    )  # fmt: skip
    if smooth:
        pos = smooth_position(pos)
    R = quaternion.matrix(att.q)
    heading = np.unwrap(np.arctan2(R[:, 1, 0], R[:, 0, 0]))
    n = t.size
    flags = [
        np.zeros(n, bool) if still is None else still, pos.zupt, pos.zupt_rejected,
        att.accel_gated, np.zeros(n, bool) if att.mag_used is None else att.mag_used,
    ]  # fmt: skip
    out = pd.DataFrame(
        np.column_stack(
            [t, att.q, np.degrees(att.tilt_std()), pos.position, pos.position_std,
             pos.x[:, :, 1], pos.std[:, :, 1], np.degrees(heading),
             np.degrees(att.heading_std())]
        ),
        columns=list(TRACK_COLUMNS + TRACK_EXTRA_COLUMNS[:8]),
    )  # fmt: skip
    for name, flag in zip(TRACK_EXTRA_COLUMNS[8:], flags, strict=True):
        out[name] = flag.astype(np.int8)
    info["still_share"] = float(flags[0].mean())
    info["zupt_share"] = float(pos.zupt.mean())
    info["zupt_rejected_share"] = float(pos.zupt_rejected.mean())
    if mag:
        info["mag"]["used_share"] = float(att.mag_used.mean())
    return out, att, pos, info


def _calibrated_field(mag, accel, calibration):
    """Hard/soft-iron corrected field (sensor axes) and what was used: the calibration's, or a
    fit on this record; with the gate's reference norm and dip."""
    from .magnetometer import MagCalibration, fit_ellipsoid, reference_field

    if calibration is not None and calibration.mag is not None:
        c = calibration.mag
        cal = MagCalibration(
            offset=np.asarray(c["offset"], float), soft_iron=np.asarray(c["soft_iron"], float),
            field_norm=float(c["field_norm"]), residual_rms=float(c["residual_rms"]),
            model=c["model"], n=int(c["n"]),
        )  # fmt: skip
        source = "calibration file"
    else:
        try:
            cal = fit_ellipsoid(mag)
        except ValueError as e:
            raise ValueError(
                f"--mag: {e}; give a magnetometer calibration from other records (--calibration)"
            ) from None
        source = "this record (ellipsoid fit)"
    m = cal.apply(mag)
    norm, dip = reference_field(m, accel)
    residual = float(np.sqrt(np.mean((np.linalg.norm(m, axis=1) / cal.field_norm - 1) ** 2)))
    return m, {
        "source": source, "model": cal.model, "offset_T": cal.offset.tolist(),
        "field_norm_T": cal.field_norm, "fit_residual_rms": cal.residual_rms,
        "residual_rms_this_record": residual, "reference": [norm, dip],
        "reference_dip_deg": math.degrees(dip),
    }  # fmt: skip


def evaluate(df, out, att: AttitudeResult, *, latency_s: float | None = None) -> dict:
    """Errors against the truth columns: tilt RMS/max (deg), position RMS (m), 2σ shares, NEES.

    The truth is taken at t − τ, τ the sensor's latency behind the robot's clock
    (:func:`truth_latency` of this record unless ``latency_s`` is given; reported as
    ``truth_latency_s``). Samples whose truth quaternion the decoder renormalised
    (``df.attrs["truth_renormalised"]``, upstream interpolation across q → −q) are left out.
    ``within_2sigma["tilt"]`` is the share of
    the two horizontal tilt components inside ±2σ of their own σ (95.4 % if the σ is honest).
    """
    from .attitude import tilt_error

    latency = truth_latency(df) if latency_s is None else latency_s
    q_nav, p_nav = truth_in_nav_frame(df, latency)
    ok = truth_ok(df)
    e_tilt = tilt_error(att.q, q_nav)[ok]
    c = att.tilt_cov()[ok]
    s_tilt = np.sqrt(np.stack([c[:, 0, 0], c[:, 1, 1]], axis=1))
    angle = np.degrees(np.linalg.norm(e_tilt, axis=1))
    e_pos = (out[["x_m", "y_m", "z_m"]].to_numpy() - p_nav)[ok]
    s_pos = out[["std_x_m", "std_y_m", "std_z_m"]].to_numpy()[ok]
    within = {"tilt": float(np.mean(np.abs(e_tilt) < 2 * s_tilt))}
    within.update(
        {a: float(np.mean(np.abs(e_pos[:, i]) < 2 * s_pos[:, i])) for i, a in enumerate("xyz")}
    )
    return {
        "tilt_rms_deg": float(np.sqrt(np.mean(angle**2))),
        "tilt_max_deg": float(angle.max()),
        "position_rms_m": np.sqrt(np.mean(e_pos**2, axis=0)).tolist(),
        "within_2sigma": within,
        "tilt_nees": float(np.mean(np.einsum("ni,nij,nj->n", e_tilt, np.linalg.inv(c), e_tilt))),
        "position_nees": np.mean((e_pos / s_pos) ** 2, axis=0).tolist(),
        "position_nees_end": ((e_pos[-1] / s_pos[-1]) ** 2).tolist(),
        "samples_evaluated": int(ok.sum()),
        "truth_latency_s": latency,
    }


def nis_verdict(nis_values, dof: int, *, alpha: float = 0.05) -> dict:
    """Mean NIS against its two-sided χ² bounds (Bar-Shalom et al. 2001, §5.4.2).

    Returns ``{"mean_nis", "nis_bounds": [lo, hi], "fits": bool, "verdict": text}``; the text
    says "the model does not fit this data" when the mean is outside the bounds. NaN values
    (updates not made, e.g. gated out by :func:`imulib.attitude.attitude_ekf`) are not counted.
    """
    from .scoring import chi2_mean_bounds

    v = np.asarray(nis_values, float).ravel()
    v = v[~np.isnan(v)]
    count = v.size
    if count == 0:
        verdict = "no updates were made, so the NIS says nothing about the model"
        return {
            "mean_nis": math.nan,
            "nis_bounds": [math.nan] * 2,
            "fits": False,
            "verdict": verdict,
        }
    lo, hi = (dof * b for b in chi2_mean_bounds(count, dof, alpha))
    mean = float(v.mean())
    fits = lo <= mean <= hi
    verdict = (
        f"mean NIS {mean:.3g} is inside its {100 * (1 - alpha):.0f} % chi-square bounds "
        f"[{lo:.3g}, {hi:.3g}]"
        if fits
        else f"the model does not fit this data: mean NIS {mean:.3g} is outside its "
        f"{100 * (1 - alpha):.0f} % chi-square bounds [{lo:.3g}, {hi:.3g}] (expected {dof})"
    )
    return {"mean_nis": mean, "nis_bounds": [lo, hi], "fits": fits, "verdict": verdict}


#: What every score in ``imulib track --json`` is measured against.
REFERENCE = (
    "the robot's tool attitude (truth_q*) and tool position (truth_*_m), robot base axes "
    "turned about z to the initial heading, origin at the first sample; no per-record fit"
)


def track_command(df, *, plot=False, title="", calibration=None, **options):
    """What ``imulib track`` computes: :func:`track`, its summary and, optionally, its figure.

    ``options`` go to :func:`track`. With truth columns the summary scores the run three ways,
    each saying its clock: at the file's own timestamps (shift 0), at the calibration's latency
    (with ``calibration``; measured on other records), and at the best constant shift of
    :data:`imulib.scoring.SHIFT_GRID_S` (a diagnostic: fitted against this record's truth). The
    top-level scores are the calibration's clock if there is one, else the file's.

    Returns
    -------
    summary : dict
    table : pandas.DataFrame
        The CSV of ``imulib track`` (see :func:`track`).
    figure : matplotlib.figure.Figure or None
        Tilt σ and position with ±2σ (and the robot's), if ``plot``.
    """
    out, att, pos, info = track(df, calibration=calibration, **options)
    summary = {"n": len(out), "duration_s": float(out["t_s"].iloc[-1] - out["t_s"].iloc[0])}
    dt = np.diff(out["t_s"].to_numpy())
    summary["dt_s"] = {
        "min": float(dt.min()),
        "median": float(np.median(dt)),
        "max": float(dt.max()),
    }
    summary |= info
    summary["attitude_nis"] = nis_verdict(att.nis, 3)
    has_truth = all(c in df.columns for c in (*TRUTH_QUATERNION, *TRUTH_POSITION))
    if has_truth:
        from .scoring import best_shift

        scores = {"file_clock": evaluate(df, out, att, latency_s=0.0)}
        scores["file_clock"]["clock"] = "the file's own timestamps (shift 0)"
        if calibration is not None:
            lat = calibration.latency_s
            scores["calibration_clock"] = evaluate(df, out, att, latency_s=lat)
            scores["calibration_clock"]["clock"] = (
                f"truth at t - {lat:.3f} s: the calibration file's latency (other records)"
            )
        shift, rms = best_shift(df, att.q)
        scores["best_shift"] = {
            "shift_s": shift, "tilt_rms_deg": rms,
            "clock": "the best constant shift in [-0.2, 0.2] s (5 ms grid), fitted against "
            "this record's truth: a diagnostic for comparing filters, not a headline",
        }  # fmt: skip
        headline = scores.get("calibration_clock", scores["file_clock"])
        summary |= headline
        summary["reference"] = REFERENCE
        summary["scores"] = scores
    figure = _plot_track(out, df if has_truth else None, title) if plot else None
    return summary, out, figure


def _plot_track(out, truth_df, title):
    from matplotlib.figure import Figure  # no pyplot: no global backend or figure state

    fig = Figure(figsize=(7, 7))
    axes = fig.subplots(4, 1, sharex=True)
    t = out["t_s"].to_numpy()
    axes[0].plot(t, out["tilt_std_deg"], label="tilt σ")
    axes[0].set_ylabel("tilt σ [deg]")
    p_nav = truth_in_nav_frame(truth_df)[1] if truth_df is not None else None
    for i, a in enumerate("xyz"):
        ax = axes[i + 1]
        x, s = out[f"{a}_m"].to_numpy(), out[f"std_{a}_m"].to_numpy()
        ax.plot(t, x, label="estimate")
        ax.fill_between(t, x - 2 * s, x + 2 * s, alpha=0.25, label="±2σ")
        if p_nav is not None:
            ax.plot(t, p_nav[:, i], "k--", lw=1, label="robot")
        ax.set_ylabel(f"{a} [m]")
    axes[1].legend(loc="upper left", fontsize=8)
    axes[0].set_title(title)
    axes[-1].set_xlabel("time [s]")
    fig.tight_layout()
    return fig
