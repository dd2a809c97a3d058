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
:func:`imulib.kalman.run`: the zero-velocity pseudo-measurements come and go mid-record. It runs
compiled by numba (:mod:`imulib._navigation_compiled`, the filter core's compiled steps);
``wiener_position(..., compiled=False)`` runs the readable Python loop the tests compare it with.

References
----------
D. Pınar, MSc thesis, Başkent University 2017, §4.1.2 (model 2). E. Foxlin, "Pedestrian
tracking with shoe-mounted inertial sensors", IEEE CG&A 25(6), 2005. I. Skog, P. Händel,
J.-O. Nilsson, J. Rantakokko, "Zero-velocity detection — an algorithm evaluation", IEEE TBME
57(11), 2010. D. Titterton, J. Weston, *Strapdown Inertial Navigation Technology*, 2004.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from . import quaternion
from .attitude import AttitudeResult
from .kalman import core
from .models import constant_acceleration, discretize
from .sensors import STANDARD_GRAVITY_MPS2
from .truth import truth_in_nav_frame, truth_latency, truth_ok

__all__ = [
    "PositionResult", "nav_acceleration", "detect_still", "leaked_gravity_std",
    "simulate_leaked_gravity", "wiener_position", "wiener_steps", "smooth_position",
    "truth_latency", "truth_in_nav_frame", "truth_ok",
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
    compiled: bool = True,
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
    compiled : bool
        Run the recursion compiled (:mod:`imulib._navigation_compiled`, numba) or as the
        Python loop over :mod:`imulib.kalman.core`'s steps (the readable reference; the two
        agree to rounding, 1e-12).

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
    kept = n if keep_prior else 0  # the stored predictions: (0, …) arrays without keep_prior
    out = {
        "x": np.empty((n, m, 4)), "std": np.empty((n, m, 4)), "nis": np.empty((n, m)),
        "applied": still.copy(), "rejected": np.zeros(n, bool), "P": np.empty((kept, m, 4, 4)),
        "x_prior": np.empty((kept, m, 4)), "P_prior": np.empty((kept, m, 4, 4)),
        "F": np.tile(np.eye(4), (kept, 1, 1, 1)),
    }  # fmt: skip
    if keep_prior:
        out["x_prior"][0], out["P_prior"][0] = x, P
    settings = {
        "noise_var": np.array([accel_noise**2, zupt_std**2, still_accel_std**2]),
        "gate_check": still & (t >= t[0] + rest_s), "zupt_gate": zupt_gate,
        "Q_leak": _leak_step_var(leak[:-1], leak[1:], phi[:, None]),
    }  # fmt: skip
    run = _wiener_compiled if compiled else _wiener_reference
    run(a, F3, Q3, phi, x, P, settings, out)
    extra = {k: out[k] for k in ("P", "x_prior", "P_prior", "F")} if keep_prior else {}
    return PositionResult(
        t_s=t, x=out["x"], std=out["std"], zupt=out["applied"], nis=out["nis"],
        zupt_rejected=out["rejected"], **extra,
    )  # fmt: skip


def _wiener_reference(a, F3, Q3, phi, x, P, s, out):
    """The recursion of :func:`wiener_position` as a Python loop over the filter core's steps."""
    n, m = a.shape
    keep = out["P"].shape[0] > 0
    applied, rejected = out["applied"], out["rejected"]
    F, Q, I = np.eye(4), np.zeros((m, 4, 4)), np.eye(4)
    # z = a + ℓ + v; the zero-velocity update's pseudo-measurements v = 0 and a = 0
    H_a, R_a = np.array([[0.0, 0.0, 1.0, 1.0]]), s["noise_var"][0:1, None]
    H_v, R_v = np.eye(4)[1:2], s["noise_var"][1:2, None]
    H_acc, R_acc = np.eye(4)[2:3], s["noise_var"][2:3, None]
    zero = np.zeros((m, 1))
    for k in range(n):
        if k:  # F and Q of this sample's own interval (thesis eqs. 4.29, 4.31), every axis
            F[:3, :3], F[3, 3] = F3[k - 1], phi[k - 1]
            Q[:, :3, :3], Q[:, 3, 3] = Q3[k - 1], s["Q_leak"][k - 1]
            x, P = core.predict(x, P, F, Q)
            if keep:
                out["x_prior"][k], out["P_prior"][k], out["F"][k, 0] = x, P, F
        x, P, _, _, _, out["nis"][k] = core.update(x, P, a[k][:, None], H_a, R_a, I)
        if s["gate_check"][k] and s["zupt_gate"] is not None:
            # the velocity innovation's NIS, summed over the axes, against the χ² gate
            rejected[k] = core.innovation(x, P, zero, H_v, R_v)[2].sum() > s["zupt_gate"]
            applied[k] = not rejected[k]
        if applied[k]:
            x, P = core.update(x, P, zero, H_v, R_v, I)[:2]
            x, P = core.update(x, P, zero, H_acc, R_acc, I)[:2]
        out["x"][k] = x
        out["std"][k] = np.sqrt(np.diagonal(P, axis1=1, axis2=2))
        if keep:
            out["P"][k] = P


def _wiener_compiled(a, F3, Q3, phi, x, P, s, out):
    """The same recursion compiled (:func:`imulib._navigation_compiled.run`)."""
    from . import _navigation_compiled  # lazy: numba only where the filter runs

    zupt_gate = -1.0 if s["zupt_gate"] is None else float(s["zupt_gate"])
    a, F3, Q3, phi, Q_leak = (np.array(v, float, order="C") for v in (a, F3, Q3, phi, s["Q_leak"]))
    _navigation_compiled.run(
        a, F3, Q3, phi, Q_leak, s["gate_check"], zupt_gate, s["noise_var"],
        x, P, out["x"], out["std"], out["nis"], out["applied"], out["rejected"], out["P"],
        out["x_prior"], out["P_prior"], out["F"],
    )  # fmt: skip


def smooth_position(pos: PositionResult, *, compiled: bool = True) -> PositionResult:
    """Fixed-interval RTS smoother of a :func:`wiener_position` run (``keep_prior=True``).

    Each axis's [p, v, a, ℓ] given the whole record (:func:`imulib.smoothing.rts_smooth`):
    between two stops the position σ now shrinks towards the second stop as well.
    ``compiled``: the backward pass compiled or the Python reference loop (as ``rts_smooth``).
    """
    from .smoothing import rts_smooth

    if pos.P is None:
        raise ValueError("the position run has no stored predictions: run it with keep_prior=True")
    x, P = rts_smooth(pos.x, pos.P, pos.x_prior, pos.P_prior, pos.F, compiled=compiled)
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
