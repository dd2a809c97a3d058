"""Calibration against a reference motion: gyro scale and mounting, accelerometer at rest poses.

The thesis names the calibration of deterministic errors as future work (chapter 6). With a
robot's pose as the reference, three error sources can be measured on real recordings:

* **Gyro scale and mounting** (:func:`gyro_against_reference`). Over short windows the robot's
  rotation increment in tool axes, Δθ_ref = Log(R(t₀)ᵀ R(t₁)), is regressed on the gyro's
  integrated rate, Δθ_ref ≈ A Σ ω_k Δt_k − b T, one linear least-squares problem per axis
  (the thesis's error model eq. 3.3 for the gyro, with T = A⁻¹). A = C·S (polar decomposition:
  C a rotation, the mounting misalignment; S symmetric, the scale factors on its diagonal).
* **Has the board moved?** (:func:`mounting_change`). A calibration carried over from other
  recordings assumes the board sits on the tool as it did then. On a new recording, the small
  rotation D with Δθ_ref ≈ D Σ(Aω − b)Δt (three parameters, Gauss–Newton) is what the mounting
  changed by; D = I if the board was not moved. The sensor's own attitude is then the robot's
  turned by D, R_sensor = R_tool D.
* **Sensor-to-robot latency** (:func:`imulib.truth.truth_latency`), applied first.
* **Accelerometer bias, scale, misalignment** (:func:`specific_force_windows`): over short
  windows the robot's specific force in tool axes is known from its orientation and its
  positions; with the window means of the accelerometer these are known-attitude pairs for
  :func:`imulib.calibration.known_attitude` (twelve parameters, T including the mounting) or,
  for the quasi-static windows and without the robot, :func:`imulib.calibration.multi_position`
  (nine).

Standard errors: σ̂²(XᵀX)⁻¹ of ordinary least squares (Seber & Wild 1989, ch. 2); windows do not
overlap, so their errors are treated as independent.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.linalg import polar
from scipy.spatial.transform import Rotation

from . import quaternion
from .attitude import skew
from .columns import ACCEL, GYRO
from .truth import truth_in_nav_frame, truth_ok
from .units import STANDARD_GRAVITY_MPS2

__all__ = [
    "GyroCalibration", "MountingChange", "gyro_against_reference", "mounting_change",
    "specific_force_windows", "rotation_angles_deg",
]  # fmt: skip


@dataclass(frozen=True, eq=False)
class GyroCalibration:
    """Result of :func:`gyro_against_reference`.

    Attributes
    ----------
    A : (3, 3) ndarray
        Δθ_ref ≈ A ∫ω dt − b T; apply as ω_corrected = A ω − b.
    A_se : (3, 3) ndarray
    bias : (3,) ndarray
        rad/s (in reference axes).
    bias_se : (3,) ndarray
    scale : (3,) ndarray
        Diagonal of S (A = C S): the factor the gyro's reading must be multiplied by.
    mounting : (3, 3) ndarray
        C, the rotation from the sensor axes to the reference axes.
    residual_rms : float
        RMS of the regression residuals, rad (per window and axis).
    n_windows : int
    """

    A: np.ndarray
    A_se: np.ndarray
    bias: np.ndarray
    bias_se: np.ndarray
    scale: np.ndarray
    mounting: np.ndarray
    residual_rms: float
    n_windows: int

    def correct(self, gyro_rads) -> np.ndarray:
        """ω_corrected = A ω − b, (N, 3)."""
        return np.asarray(gyro_rads, float) @ self.A.T - self.bias


@dataclass(frozen=True, eq=False)
class MountingChange:
    """Result of :func:`mounting_change`.

    Attributes
    ----------
    rotation_vector : (3,) ndarray
        φ, rad: D = Exp(φ) takes the calibrated axes into the tool axes of this recording.
    rotation_vector_se : (3,) ndarray
        Standard errors of φ, rad.
    n_windows : int
    """

    rotation_vector: np.ndarray
    rotation_vector_se: np.ndarray
    n_windows: int

    @property
    def matrix(self) -> np.ndarray:
        """D, (3, 3)."""
        return Rotation.from_rotvec(self.rotation_vector).as_matrix()


def rotation_angles_deg(R) -> np.ndarray:
    """Small-angle rotation vector of a rotation matrix, degrees (x, y, z)."""
    return np.degrees(Rotation.from_matrix(R).as_rotvec())


def _gyro_windows(df, latency_s, window_s, min_rate):
    """Rows [∫ω dt, −T] and targets Δθ_ref of the non-overlapping rotating windows of a record."""
    t = df["t_s"].to_numpy(float)
    w = df[list(GYRO)].to_numpy(float)
    q_nav, _ = truth_in_nav_frame(df, latency_s)
    R = Rotation.from_quat(q_nav[:, [1, 2, 3, 0]])
    ok = truth_ok(df)
    rows_x, rows_y = [], []
    edges = np.searchsorted(t, np.arange(t[0], t[-1], window_s))
    for i0, i1 in zip(edges[:-1], edges[1:], strict=True):
        if i1 - i0 < 3 or not ok[i0 : i1 + 1].all():
            continue
        dtheta = (R[i0].inv() * R[i1]).as_rotvec()
        T = t[i1] - t[i0]
        if np.linalg.norm(dtheta) / T < min_rate:
            continue
        integral = np.sum(w[i0:i1] * np.diff(t[i0 : i1 + 1])[:, None], axis=0)
        rows_x.append(np.concatenate([integral, [-T]]))
        rows_y.append(dtheta)
    return np.array(rows_x).reshape(-1, 4), np.array(rows_y).reshape(-1, 3)


def gyro_against_reference(
    records, latency_s=0.0, *, window_s: float = 0.1, min_rate: float = 0.05
) -> GyroCalibration:
    """Fit the gyro's scale, mounting and bias against the robot's rotation (module docstring).

    Parameters
    ----------
    records : DataFrame or list of DataFrame
        Robot-mat recordings of one board (``t_s``, ``g*_rads``, ``truth_q*``), pooled.
    latency_s : float or list of float
        Sensor latency behind the robot clock per record
        (:func:`imulib.truth.truth_latency`).
    window_s : float
        Window length, s (non-overlapping windows, short enough that rotation increments
        nearly commute: at 90 °/s a 0.1 s window turns 9°).
    min_rate : float
        Windows whose reference rotation is slower than this (rad/s) are left out.

    Returns
    -------
    GyroCalibration
    """
    records = [records] if hasattr(records, "columns") else list(records)
    latencies = np.broadcast_to(np.asarray(latency_s, float), (len(records),))
    parts = [
        _gyro_windows(d, lat, window_s, min_rate) for d, lat in zip(records, latencies, strict=True)
    ]
    X = np.concatenate([p[0] for p in parts])
    Y = np.concatenate([p[1] for p in parts])
    if len(X) < 20:
        raise ValueError(f"only {len(X)} rotating windows: too little rotation to calibrate")
    coef, *_ = np.linalg.lstsq(X, Y, rcond=None)  # (4, 3): column j fits axis j
    resid = Y - X @ coef
    dof = len(X) - 4
    se = np.sqrt(np.outer(np.diag(np.linalg.inv(X.T @ X)), np.sum(resid**2, axis=0) / dof))
    A, b = coef[:3].T, coef[3]
    C, S = polar(A)  # A = C S: C a rotation (mounting), S symmetric (scale on its diagonal)
    return GyroCalibration(
        A=A, A_se=se[:3].T, bias=b, bias_se=se[3], scale=np.diag(S).copy(), mounting=C,
        residual_rms=float(np.sqrt(np.mean(resid**2))), n_windows=len(X),
    )  # fmt: skip


def mounting_change(
    df, calibration: GyroCalibration, latency_s: float = 0.0, *, window_s: float = 0.1,
    min_rate: float = 0.05, iterations: int = 4,
) -> MountingChange:  # fmt: skip
    """How far one recording's mounting differs from a calibration's (module docstring).

    Over the rotating windows of :func:`gyro_against_reference`, u = Σ(Aω − b)Δt is the
    calibrated gyro's rotation increment and Δθ_ref the robot's. The rotation D = Exp(φ) that
    best takes u into Δθ_ref is found by Gauss–Newton on Δθ_ref − Exp(φ)u ≈ −[Exp(φ)u]ₓ δφ;
    standard errors σ̂²(JᵀJ)⁻¹ at the solution, as in :func:`gyro_against_reference`. The
    calibration's scale and bias are taken as they are: only the rotation is refitted, so a
    recording with too little rotation to calibrate on its own still tells whether the board
    was turned about the axes it rotated about (a rotation about the only axis the robot turns
    about cannot be seen: its standard error says so).

    Parameters
    ----------
    df : DataFrame
        One robot-mat recording (``t_s``, ``g*_rads``, ``truth_q*``).
    calibration : GyroCalibration
        Fitted on other recordings of the same board.
    latency_s : float
        Sensor latency behind the robot clock (:func:`imulib.truth.truth_latency`).
    window_s, min_rate : float
        As in :func:`gyro_against_reference`.
    iterations : int
        Gauss–Newton steps (on the robot files two steps agree with six to 0.002°).

    Returns
    -------
    MountingChange
    """
    X, Y = _gyro_windows(df, latency_s, window_s, min_rate)
    if len(X) < 10:
        raise ValueError(f"only {len(X)} rotating windows: too little rotation to compare")
    u = X[:, :3] @ calibration.A.T + X[:, 3:] * calibration.bias  # Σ(Aω − b)Δt; X[:, 3] is −T

    def linearised(phi):
        turned = Rotation.from_rotvec(phi).apply(u)
        return -np.concatenate([skew(v) for v in turned]), (Y - turned).ravel()

    phi = np.zeros(3)
    for _ in range(iterations):
        J, r = linearised(phi)
        step = np.linalg.lstsq(J, r, rcond=None)[0]
        phi = (Rotation.from_rotvec(step) * Rotation.from_rotvec(phi)).as_rotvec()
    J, r = linearised(phi)
    sigma2 = r @ r / (r.size - 3)
    se = np.sqrt(sigma2 * np.diag(np.linalg.inv(J.T @ J)))
    return MountingChange(rotation_vector=phi, rotation_vector_se=se, n_windows=len(X))


def specific_force_windows(df, latency_s: float = 0.0, *, window_s: float = 0.2):
    """Window means of the accelerometer and of the robot's specific force in tool axes.

    The reference specific force is f_ref = R_refᵀ (a_ref + [0, 0, g]), a_ref the robot's
    acceleration from its positions (second differences of the window-mean positions). It
    gives the known-attitude pairs of :func:`imulib.calibration.known_attitude` on the whole
    path, not only at the stops.

    Returns
    -------
    measured, reference : (n, 3) ndarray
        m/s², tool axes.
    rate : (n,) ndarray
        Mean gyro norm of each window, rad/s (to select quasi-static windows).
    """
    t = df["t_s"].to_numpy(float)
    f = df[list(ACCEL)].to_numpy(float)
    w = np.linalg.norm(df[list(GYRO)].to_numpy(float), axis=1)
    q_nav, p_nav = truth_in_nav_frame(df, latency_s)
    ok = truth_ok(df)
    edges = np.searchsorted(t, np.arange(t[0], t[-1], window_s))
    idx = [(i0, i1) for i0, i1 in zip(edges[:-1], edges[1:], strict=True) if i1 - i0 >= 3]
    tm = np.array([t[i0:i1].mean() for i0, i1 in idx])
    pm = np.array([p_nav[i0:i1].mean(axis=0) for i0, i1 in idx])
    acc = np.zeros_like(pm)
    acc[1:-1] = (
        2
        * (
            (pm[2:] - pm[1:-1]) / (tm[2:] - tm[1:-1])[:, None]
            - (pm[1:-1] - pm[:-2]) / (tm[1:-1] - tm[:-2])[:, None]
        )
        / (tm[2:] - tm[:-2])[:, None]
    )
    measured, reference, rate = [], [], []
    for j, (i0, i1) in enumerate(idx[1:-1], start=1):
        if not ok[i0:i1].all():
            continue
        Rm = quaternion.matrix(q_nav[(i0 + i1) // 2])
        measured.append(f[i0:i1].mean(axis=0))
        reference.append(Rm.T @ (acc[j] + [0.0, 0.0, STANDARD_GRAVITY_MPS2]))
        rate.append(w[i0:i1].mean())
    return np.array(measured), np.array(reference), np.array(rate)
