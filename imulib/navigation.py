"""Gravity removal and position: the thesis's Wiener model on real motion, with ZUPTs.

After :func:`imulib.attitude.attitude_ekf` the specific force is rotated into the navigation
frame (z up) and gravity removed, a_n = R(q) f − [0, 0, g] (Titterton & Weston 2004, eq. 3.28
at low speed). Each axis then runs the thesis's constant-acceleration ("Wiener") model
(thesis eqs. 4.22–4.31) with each sample's own Δt: F and Q are rebuilt per step by
:func:`imulib.models.constant_acceleration`. The measurement variance of a_n is honest about
the attitude and the accelerometer's deterministic errors: R_k = σ_a² + g² (σ_tilt,k² + σ_s²)
(a tilt error δ leaks g·δ of gravity into the horizontal axes; a scale or misalignment error
σ_s leaks g·σ_s into any axis once the sensor has turned).

Zero-velocity updates (Foxlin 2005; Skog et al. 2010): when the sensor itself says it is still
(gyro norm and the departure of |f| from g both small over a window), velocity is measured as
0 with a small variance. Position is never measured, so its σ keeps growing between stops.

The loop is written out here (one step at a time) rather than calling
:func:`imulib.kalman.run`, whose models have one fixed Δt; F and Q per step are the closed
forms of :func:`imulib.models.constant_acceleration`, vectorised (:func:`wiener_steps`).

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
from .sensors import STANDARD_GRAVITY_MPS2

__all__ = [
    "PositionResult", "TRACK_COLUMNS", "nav_acceleration", "detect_still", "wiener_position",
    "wiener_steps",
    "track", "truth_latency", "truth_in_nav_frame", "evaluate", "nis_verdict", "track_command",
]  # fmt: skip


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
    gyro_max: float = np.deg2rad(3.0),
    accel_max: float = 0.3,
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
    accel_noise: float = 0.3,
    still=None,
    zupt_std: float = 0.005,
    rest_s: float = 0.5,
    scale_std: float = 0.02,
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
    scale_std : float
        Relative σ of the accelerometer's scale and misalignment errors: adds (g σ)² to R on
        every axis (once the sensor has turned, they leak gravity into all three).
    rest_s : float
        Length of the rest at the start of the record, s: the mean of ``a_nav`` over it is
        removed (the record must start still).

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
    # Level the record on its own start: the mean of a_nav over the first rest window (the
    # accelerometer's bias and scale error on gravity, seen in the navigation frame).
    rest = t < t[0] + rest_s
    a = a - a[rest].mean(axis=0)
    xs, stds, nis = np.empty((n, 3, 3)), np.empty((n, 3, 3)), np.empty((n, 3))
    F, Q = wiener_steps(np.diff(t), jerk_psd)
    x = np.zeros(9)
    x[2::3] = a[0]
    P = np.diag([1e-6, 1e-6, accel_noise**2] * 3)
    rows = np.eye(9)
    for k in range(n):
        if k:  # F and Q of this sample's own interval (thesis eqs. 4.29, 4.31), every axis
            x = (F[k - 1] @ x.reshape(3, 3).T).T.ravel()
            P = _blocks(F[k - 1]) @ P @ _blocks(F[k - 1]).T + _blocks(Q[k - 1])
        # attitude and accelerometer scale errors leak gravity into every axis
        r = accel_noise**2 + g**2 * (tilt_var[k] + scale_std**2)
        for axis in range(3):
            x, P, nis[k, axis] = _scalar_update(x, P, rows[3 * axis + 2], a[k, axis], r)
            if still[k]:
                x, P, _ = _scalar_update(x, P, rows[3 * axis + 1], 0.0, zupt_std**2)
        xs[k] = x.reshape(3, 3)
        stds[k] = np.sqrt(np.diag(P)).reshape(3, 3)
    return PositionResult(t_s=t, x=xs, std=stds, zupt=still, nis=nis)


def wiener_steps(dt, jerk_psd: float):
    """F and Q of the per-axis constant-acceleration model for each interval in ``dt``.

    The closed forms of :func:`imulib.models.constant_acceleration` (``q_form="continuous"``,
    thesis eqs. 4.29 and 4.31), vectorised over the steps of an irregular record; the tests
    check them against that function step by step.

    Returns
    -------
    F, Q : (len(dt), 3, 3) ndarray
    """
    d = np.asarray(dt, float)[:, None, None]
    one, zero = np.ones_like(d), np.zeros_like(d)
    F = np.block([[one, d, d**2 / 2], [zero, one, d], [zero, zero, one]])
    Q = jerk_psd * np.block(
        [[d**5 / 20, d**4 / 8, d**3 / 6], [d**4 / 8, d**3 / 3, d**2 / 2], [d**3 / 6, d**2 / 2, d]]
    )
    return F, Q


def _blocks(block):
    """Three copies of a per-axis 3×3 block on the diagonal (state x, vx, ax, y, …)."""
    out = np.zeros((9, 9))
    for i in range(3):
        out[3 * i : 3 * i + 3, 3 * i : 3 * i + 3] = block
    return out


def _scalar_update(x, P, h, z, r):
    """Kalman update with one scalar measurement z = h·x + v, v ~ N(0, r) (Joseph form)."""
    ph = P @ h
    s = h @ ph + r
    K = ph / s
    nu = z - h @ x
    IKH = np.eye(x.size) - np.outer(K, h)
    return x + K * nu, IKH @ P @ IKH.T + np.outer(K, K) * r, nu * nu / s


#: Columns of :func:`track`'s output (the ``imulib track --csv`` contract).
TRACK_COLUMNS = (
    "t_s", "qw", "qx", "qy", "qz", "tilt_std_deg",
    "x_m", "y_m", "z_m", "std_x_m", "std_y_m", "std_z_m",
)  # fmt: skip
_ACCEL = ["ax_mps2", "ay_mps2", "az_mps2"]
_GYRO = ["gx_rads", "gy_rads", "gz_rads"]
_TRUTH_Q = ["truth_qw", "truth_qx", "truth_qy", "truth_qz"]
_TRUTH_P = ["truth_x_m", "truth_y_m", "truth_z_m"]


def track(df, *, zupt: bool = True, attitude_options=None, position_options=None):
    """The chapter's tracker on a log: attitude EKF, gravity removal, Wiener position + ZUPTs.

    Only the sensor columns (``ax_mps2 … gz_rads``, ``t_s``) are used to estimate; truth
    columns, when present (``truth_q*``, ``truth_*_m``), are used for :func:`evaluate` only.

    Returns
    -------
    out : pandas.DataFrame
        Columns :data:`TRACK_COLUMNS`: orientation (scalar first, sensor → navigation, z up,
        heading = the sensor's initial heading), its tilt σ, position relative to the first
        sample and its σ.
    att : AttitudeResult
    pos : PositionResult
    """
    import pandas as pd

    missing = [c for c in ["t_s", *_ACCEL, *_GYRO] if c not in df.columns]
    if missing:
        raise ValueError(f"the log has no column(s) {missing}: track needs t_s, accel and gyro")
    from .attitude import attitude_ekf

    t = df["t_s"].to_numpy(float)
    f, w = df[_ACCEL].to_numpy(float), df[_GYRO].to_numpy(float)
    att = attitude_ekf(t, w, f, **(attitude_options or {}))
    still = detect_still(t, w, f) if zupt else None
    pos = wiener_position(
        t, nav_acceleration(att, f), tilt_std=att.tilt_std(), still=still,
        **(position_options or {}),
    )  # fmt: skip
    out = pd.DataFrame(
        np.column_stack([t, att.q, np.degrees(att.tilt_std()), pos.position, pos.position_std]),
        columns=list(TRACK_COLUMNS),
    )
    return out, att, pos


def truth_latency(df, *, max_lag_s: float = 0.3, step_s: float = 0.005) -> float:
    """Delay of the sensor's timestamps behind the robot's clock, s, from the data.

    The robot's angular speed |ω| (from its quaternions, central differences over ±50 ms on a
    5 ms grid) is cross-correlated with the gyro's (smoothed over 100 ms); the lag of the
    peak is returned. Positive: the sensor sample stamped t was taken at robot time t − τ.
    """
    from scipy.spatial.transform import Rotation, Slerp

    t, ok = df["t_s"].to_numpy(float), _truth_ok(df)
    rot = Rotation.from_quat(df[_TRUTH_Q].to_numpy(float)[ok][:, [1, 2, 3, 0]])
    slerp = Slerp(t[ok], rot)
    h = 0.05
    grid = np.arange(t[ok][0] + h + max_lag_s, t[ok][-1] - h - max_lag_s, step_s)
    w_truth = (slerp(grid - h).inv() * slerp(grid + h)).magnitude() / (2 * h)
    w_gyro = np.interp(grid, t, np.linalg.norm(df[_GYRO].to_numpy(float), axis=1))
    w_gyro = np.convolve(w_gyro, np.ones(20) / 20, "same")
    lags = np.arange(-int(max_lag_s / step_s), int(max_lag_s / step_s) + 1)
    corr = [np.corrcoef(np.roll(w_truth, lag), w_gyro)[0, 1] for lag in lags]
    return float(lags[int(np.argmax(corr))] * step_s)


def _truth_ok(df):
    """Samples whose truth quaternion was not renormalised by the decoder."""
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
    from scipy.spatial.transform import Rotation, Slerp

    from .attitude import quat_exp, quat_multiply

    t, ok = df["t_s"].to_numpy(float), _truth_ok(df)
    q = df[_TRUTH_Q].to_numpy(float)
    p = df[_TRUTH_P].to_numpy(float)
    if latency_s:
        tq = np.clip(t - latency_s, t[ok][0], t[ok][-1])
        slerp = Slerp(t[ok], Rotation.from_quat(q[ok][:, [1, 2, 3, 0]]))
        q = slerp(tq).as_quat()[:, [3, 0, 1, 2]]
        p = np.column_stack([np.interp(t - latency_s, t, p[:, i]) for i in range(3)])
    R0 = quat_to_matrix(q[0])
    yaw0 = np.arctan2(R0[1, 0], R0[0, 0])
    q_nav = quat_multiply(quat_exp([0.0, 0.0, -yaw0]), q)
    c, s = np.cos(yaw0), np.sin(yaw0)
    Rz_inv = np.array([[c, s, 0.0], [-s, c, 0.0], [0.0, 0.0, 1.0]])
    return q_nav, (p - p[0]) @ Rz_inv.T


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
    ok = _truth_ok(df)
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
        "samples_evaluated": int(ok.sum()),
        "truth_latency_s": latency,
    }


def nis_verdict(nis_values, dof: int, *, alpha: float = 0.05) -> dict:
    """Mean NIS against its two-sided χ² bounds (Bar-Shalom et al. 2001, §5.4.2).

    Returns ``{"mean_nis", "nis_bounds": [lo, hi], "fits": bool, "verdict": text}``; the text
    says "the model does not fit this data" when the mean is outside the bounds.
    """
    from scipy.stats import chi2

    v = np.asarray(nis_values, float).ravel()
    count = v.size
    lo = float(chi2.ppf(alpha / 2, dof * count) / count)
    hi = float(chi2.ppf(1 - alpha / 2, dof * count) / count)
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


def track_command(df, *, plot=False, title=""):
    """What ``imulib track`` computes: :func:`track`, its summary and, optionally, its figure.

    Returns
    -------
    summary : dict
        Length, time steps, ZUPT share, the attitude NIS verdict and, when the truth columns
        are present, the errors against the truth (:func:`evaluate`).
    table : pandas.DataFrame
        The CSV columns of ``imulib track`` (see :func:`track`).
    figure : matplotlib.figure.Figure or None
        Tilt σ and position with ±2σ (and the robot's), if ``plot``.
    """
    out, att, pos = track(df)
    summary = {"n": len(out), "duration_s": float(out["t_s"].iloc[-1] - out["t_s"].iloc[0])}
    dt = np.diff(out["t_s"].to_numpy())
    summary["dt_s"] = {
        "min": float(dt.min()),
        "median": float(np.median(dt)),
        "max": float(dt.max()),
    }
    summary["zupt_share"] = float(pos.zupt.mean())
    summary["attitude_nis"] = nis_verdict(att.nis, 3)
    has_truth = all(c in df.columns for c in (*_TRUTH_Q, *_TRUTH_P))
    if has_truth:
        summary.update(evaluate(df, out, att))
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
