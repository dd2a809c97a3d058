"""Orientation from gyro + accelerometer: a multiplicative (error-state) EKF with gyro bias.

This is the "nonlinear model" the thesis names as future work (chapter 6). The state is the
orientation quaternion q (scalar first, the rotation taking sensor-frame vectors into the
navigation frame, z up), the gyro bias b (rad/s), and the accelerometer's deterministic errors
of thesis eq. 3.3, f_m = (I + M) f + β: its bias β (m/s²) and, optionally, its constant
scale-factor/misalignment matrix M. The filter carries the *error* state δx = [δθ, δb, δβ] —
nine components, eighteen with δM (row-major) — with δθ a small rotation in the sensor frame,
q_true = q ⊗ Exp(δθ), so the quaternion keeps unit length (Sola 2017, §7; Markley & Crassidis
2014, §6.2). The accelerometer's errors are estimated on the fly: at rest a bias cannot be
told from a tilt, but once the sensor turns, gravity moves across the sensor axes while the bias
stays put and a scale error follows the new direction. With ``accel_bias0_std=0`` (the default)
β is held at zero and the filter behaves as the six-state one [δθ, δb]; with
``accel_scale_std=0`` (the default) M is not estimated.

Propagation over the step Δt_k = t_{k+1} − t_k (each sample's own interval):

    ω̂ = ω_m − b,   q ← q ⊗ Exp(ω̂ Δt),   b ← b,   β ← β              (Sola 2017, eq. 260)
    F = [[Exp(ω̂ Δt)ᵀ, −I Δt, 0], [0, I, 0], [0, 0, I]]              (Sola 2017, eq. 269)
    Q = diag((σ_g² + σ_s² |ω̂|²) Δt I, σ_b² Δt I, σ_β² Δt I)         (Sola 2017, eq. 273)
    (M, when estimated, is constant: identity rows in F, zeros in Q)
    P ← F P Fᵀ + Q

σ_s is the gyro's remaining scale-factor and misalignment error (thesis eq. 3.3) as a relative σ:
it turns a rotation by θ into an angle error of about σ_s θ, so it matters only while the sensor
turns, and grows with the rate.

Accelerometer update: at low acceleration the sensor reads the specific force of gravity,

    h(q, β) = R(q)ᵀ [0, 0, g] + β,   H = [[R(q)ᵀ g e_z]×, 0, I]       (Sola 2017, eq. 279)
    with M:  h = (I + M) g_s + β,  g_s = R(q)ᵀ g e_z,
             H = [(I + M)[g_s]×, 0, I, I ⊗ g_sᵀ]                      (thesis eq. 3.3)
    S = H P Hᵀ + R_a,   K = P Hᵀ S⁻¹,   δx = K (f_m − h)
    q ← q ⊗ Exp(δθ),   b ← b + δb,   β ← β + δβ,   M ← M + δM,
    P ← (I − K H) P (I − K H)ᵀ + K R_a Kᵀ                           (Joseph form)

(the covariance steps are :mod:`imulib.kalman.core`'s, as under every filter of imulib; the
quaternion algebra is :mod:`imulib.quaternion`'s)

R_a = σ_a² I is inflated by the squared departure of |f_m| from g (the body's own acceleration
is a measurement error for this model). Optionally a gate skips the update of a sample whose
f_m points more than a set angle away from h (x-io Fusion's "acceleration rejection"): a robust
step for heavy-tailed accelerometer errors, which cannot recover from an attitude error larger
than the gate (it has no timeout). Gravity fixes the two tilt angles (roll, pitch) and the
bias on the horizontal axes; heading is unobservable without a magnetometer: its variance grows
as σ_g² t and its error as the integrated z-gyro error.

Magnetometer (optional, :func:`heading_update`): the horizontal direction α of the calibrated
field in navigation axes, m_n = R(q) m, is measured against its direction α₀ at the start,
ν = α₀ − α, with H = [h R(q), 0, …], h = [−m_z m_x/B_h², −m_z m_y/B_h², 1] (:func:`heading_model`:
the heading error, and the tilt error's leak of the vertical field into the horizontal); a gate
(:func:`field_is_undisturbed`) skips samples whose norm or dip angle strays from calibrated values.

The step functions above are the filter as the chapter teaches it; :func:`attitude_ekf` runs the
same recursion compiled by numba (:mod:`imulib._attitude_compiled`: some 15 times faster than
the loop over them, which ``compiled=False`` still runs and the tests compare it with).

References
----------
J. Solà, "Quaternion kinematics for the error-state Kalman filter", arXiv:1711.02508 (2017).
F. L. Markley, J. L. Crassidis, *Fundamentals of Spacecraft Attitude Determination and
Control*, Springer 2014, ch. 6. D. Pınar, MSc thesis, Başkent University 2017, ch. 6.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from . import quaternion
from .kalman import core
from .quaternion import exp as quat_exp
from .quaternion import matrix as quat_to_matrix
from .quaternion import multiply as quat_multiply
from .sensors import STANDARD_GRAVITY_MPS2

__all__ = [
    "AttitudeResult",
    "attitude_ekf",
    "quat_multiply",
    "quat_exp",
    "quat_to_matrix",
    "quat_from_accel",
    "tilt_angle",
    "tilt_error",
    "skew",
    "heading_model",
    "heading_update",
    "field_is_undisturbed",
]


def skew(v) -> np.ndarray:
    """The cross-product matrix [v]×, so that [v]× u = v × u."""
    x, y, z = np.asarray(v, float).tolist()
    return np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])


def quat_from_accel(f) -> np.ndarray:
    """The level-heading quaternion (yaw 0) that tilts [0, 0, 1] onto the specific force f."""
    f = np.asarray(f, float) / np.linalg.norm(f)
    # rotation taking sensor-frame f onto navigation z: axis f × z, angle acos(f·z)
    axis = np.cross(f, [0.0, 0.0, 1.0])
    s, c = np.linalg.norm(axis), f[2]
    if s < 1e-12:
        return np.array([1.0, 0.0, 0.0, 0.0]) if c > 0 else np.array([0.0, 1.0, 0.0, 0.0])
    return quat_exp(axis / s * np.arctan2(s, c))


def _up_rotation(q_est, q_true):
    """(the true up, the axis-times-sine taking it onto the estimated up, the angle between them)
    in sensor axes: navigation z is row 2 of each R."""
    up_est = quat_to_matrix(q_est)[..., 2, :]
    up_true = quat_to_matrix(q_true)[..., 2, :]
    cross = np.cross(up_true, up_est)
    angle = np.arctan2(np.linalg.norm(cross, axis=-1), np.sum(up_true * up_est, axis=-1))
    return cross, angle


def tilt_angle(q_est, q_true) -> np.ndarray:
    """Tilt error angle, rad: the angle between the estimated and the true "up" (navigation z
    in the sensor's axes), so heading errors do not enter; the row norm of :func:`tilt_error`."""
    return _up_rotation(q_est, q_true)[1]


def tilt_error(q_est, q_true) -> np.ndarray:
    """Tilt error, rad: the horizontal (x, y) navigation-frame components of the rotation
    between the estimated and true "up" directions (heading errors do not enter).

    Returns an (N, 2) array; the tilt angle (:func:`tilt_angle`) is its row norm.
    """
    # small rotation (sensor frame) taking the true up onto the estimated one, to nav frame
    cross, angle = _up_rotation(q_est, q_true)
    s = np.linalg.norm(cross, axis=-1, keepdims=True)
    rot_sensor = np.where(s > 1e-15, cross / np.where(s > 1e-15, s, 1.0), 0.0) * angle[..., None]
    rot_nav = np.einsum("...ij,...j->...i", quat_to_matrix(q_true), rot_sensor)
    return rot_nav[..., :2]


@dataclass(frozen=True, eq=False)
class AttitudeResult:
    """Output of :func:`attitude_ekf`.

    Attributes
    ----------
    t_s : ndarray, shape (N,)
    q : ndarray, shape (N, 4)
        Orientation after each sample's update, scalar first, sensor → navigation.
    bias : ndarray, shape (N, 3)
        Gyro bias estimate, rad/s.
    P : ndarray, shape (N, 9, 9) or (N, 18, 18)
        Error-state covariance [δθ (sensor frame, rad²), δb ((rad/s)²), δβ ((m/s²)²)], and
        δM (row-major, dimensionless²) when the scale/misalignment matrix is estimated.
    nis : ndarray, shape (N,)
        Normalised innovation squared of each accelerometer update (3 degrees of freedom);
        NaN where the update was gated out.
    accel_bias : ndarray, shape (N, 3)
        Accelerometer bias estimate β, m/s², sensor axes (zeros if not estimated).
    accel_scale : ndarray, shape (N, 3, 3)
        Accelerometer scale-factor/misalignment estimate M (f = (I + M) f_true + β), zeros if
        not estimated.
    g_mps2 : float
        Gravity magnitude the filter used, m/s².
    accel_gated : ndarray of bool, shape (N,), optional
        Samples whose accelerometer update the gate skipped (``accel_gate_deg``); None when the
        result was built without one.
    q_prior, P_prior, F : ndarray, shapes (N, 4), (N, n, n), (N, n, n), optional
        With ``keep_prior=True``: each sample's predicted orientation and covariance (before
        its updates) and the transition from the previous sample (index 0: the initial state,
        F = I), for :func:`imulib.smoothing.smooth_attitude`. None otherwise.
    mag_used : ndarray of bool, shape (N,), optional
        With a magnetometer: the samples whose heading update was made (not gated out).
    mag_nis : ndarray, shape (N,), optional
        NIS of each heading update (1 degree of freedom); NaN where none was made.
    """

    t_s: np.ndarray
    q: np.ndarray
    bias: np.ndarray
    P: np.ndarray
    nis: np.ndarray
    accel_bias: np.ndarray
    accel_scale: np.ndarray
    g_mps2: float = STANDARD_GRAVITY_MPS2
    accel_gated: np.ndarray | None = None
    q_prior: np.ndarray | None = None
    P_prior: np.ndarray | None = None
    F: np.ndarray | None = None
    mag_used: np.ndarray | None = None
    mag_nis: np.ndarray | None = None

    def _nav_cov(self, block: slice) -> np.ndarray:
        """(N, 3, 3) covariance of a sensor-frame block of the error state, in the nav frame."""
        R = quat_to_matrix(self.q)
        return R @ self.P[:, block, block] @ np.swapaxes(R, -1, -2)

    def accel_bias_cov_nav(self) -> np.ndarray:
        """(N, 3, 3) covariance of the accelerometer bias seen in the navigation frame, (m/s²)²."""
        return self._nav_cov(slice(6, 9))

    def accel_error_cov_nav(self) -> np.ndarray:
        """(N, 3, 3) covariance of the accelerometer's remaining error δβ + δM g_s, nav frame.

        g_s = R(q)ᵀ [0, 0, g] is gravity in sensor axes; without scale/misalignment states
        this is :meth:`accel_bias_cov_nav`.
        """
        if self.P.shape[1] == 9:
            return self.accel_bias_cov_nav()
        R = quat_to_matrix(self.q)
        g_s = self.g_mps2 * R[:, 2, :]
        # d(β + M g_s) / d[β, vec M] = [I, I ⊗ g_sᵀ], turned into the navigation frame
        dM = np.einsum("ij,nk->nijk", np.eye(3), g_s).reshape(-1, 3, 9)
        J = R @ np.concatenate([np.broadcast_to(np.eye(3), dM.shape[:1] + (3, 3)), dM], axis=2)
        return J @ self.P[:, 6:, 6:] @ np.swapaxes(J, -1, -2)

    def tilt_cov(self) -> np.ndarray:
        """(N, 2, 2) covariance of the tilt error in navigation-frame x, y, rad²."""
        return self._nav_cov(slice(0, 3))[:, :2, :2]

    def tilt_std(self) -> np.ndarray:
        """Per-axis RMS tilt standard deviation sqrt((P_xx + P_yy)/2), rad."""
        c = self.tilt_cov()
        return np.sqrt(0.5 * (c[:, 0, 0] + c[:, 1, 1]))

    def heading_std(self) -> np.ndarray:
        """Standard deviation of the heading (rotation about navigation z), rad."""
        return np.sqrt(self._nav_cov(slice(0, 3))[:, 2, 2])


_EYE3 = np.eye(3)
#: Identities of the two error-state sizes: [δθ, δb, δβ] and with δM.
_EYE_ERROR_STATE = {9: np.eye(9), 18: np.eye(18)}
#: The diagonal of F's −I Δt block (∂δθ/∂δb: rows 0-2, columns 3-5), written by index.
_BIAS_BLOCK_DIAGONAL = (np.arange(3), np.arange(3, 6))
#: H's constant part, ∂h/∂δβ = I, per error-state size (a step writes the rest into a copy).
_H_CONSTANT = {n: np.eye(3, n, 6) for n in (9, 18)}


def _rotate(q, dq):
    """q ⊗ dq, normalised (a product of unit quaternions has unit length only to rounding)."""
    q = quaternion.multiply_single(q, dq)
    return q / math.sqrt(q.dot(q))  # .dot: half the call cost of @ (as in imulib.kalman.core)


def propagate(q, b, P, omega, dt, gyro_noise, bias_walk, accel_bias_walk=0.0, gyro_scale_std=0.0):
    """One propagation step: quaternion, gyro bias, error covariance (module docstring).

    P is 9 × 9, or 18 × 18 with the accelerometer scale/misalignment states (held constant).
    Returns q, b, P, F, Q.
    """
    n = P.shape[0]
    rate = omega - b
    dq = quaternion.exp_single(rate * dt)
    F = _EYE_ERROR_STATE[n].copy()
    F[:3, :3] = quaternion.matrix_single(dq).T
    F[_BIAS_BLOCK_DIAGONAL] = -dt
    angle_var = (gyro_noise**2 + gyro_scale_std**2 * float(rate.dot(rate))) * dt
    Q = np.diag([angle_var] * 3 + [bias_walk**2 * dt] * 3 + [accel_bias_walk**2 * dt] * 3
                + [0.0] * (n - 9))  # fmt: skip
    return _rotate(q, dq), b, core.propagate(P, F, Q), F, Q


def accel_model(q, g_mps2, accel_bias=(0.0, 0.0, 0.0), accel_scale=None):
    """h = (I + M) R(q)ᵀ [0, 0, g] + β and its Jacobian H (module docstring).

    Without ``accel_scale`` (M = 0, not estimated) H = [[g_s]×, 0, I] is 3 × 9; with it
    H = [(I + M)[g_s]×, 0, I, I ⊗ g_sᵀ] is 3 × 18 (M row-major in the state).
    """
    gravity = g_mps2 * quaternion.matrix_single(q)[2]  # g_s = R^T g e_z: the third row of R
    if accel_scale is None:
        H = _H_CONSTANT[9].copy()
        H[:, :3] = skew(gravity)
        return gravity + accel_bias, H
    scale = np.eye(3) + accel_scale
    H = _H_CONSTANT[18].copy()
    H[:, :3] = scale @ skew(gravity)
    H[:, 9:] = np.kron(np.eye(3), gravity)  # dh_i / dM_ij = g_s,j
    return scale @ gravity + accel_bias, H


def update(q, b, beta, M, P, f, accel_noise, g_mps2, gate_cos=None):
    """One accelerometer update (module docstring); returns q, b, β, M, P, NIS.

    M is the accelerometer scale/misalignment estimate, or None when it is not estimated.
    With ``gate_cos``, a sample whose f is further from h than the angle of that cosine is not
    used: the state comes back unchanged and the NIS is NaN.
    """
    h, H = accel_model(q, g_mps2, beta, M)
    if gate_cos is not None and f @ h < gate_cos * math.sqrt((f @ f) * (h @ h)):
        return q, b, beta, M, P, math.nan
    var = accel_noise**2 + (math.sqrt(f.dot(f)) - g_mps2) ** 2
    dx, P, _, _, nis = core.correct(None, P, f - h, H, var * _EYE3, _EYE_ERROR_STATE[P.shape[0]])
    return (*_inject(q, b, beta, M, dx), P, float(nis))


def _inject(q, b, beta, M, dx):
    """The error state δx into the nominal one: q ⊗ Exp(δθ), b + δb, β + δβ, M + δM."""
    if M is not None:
        M = M + dx[9:].reshape(3, 3)
    return _rotate(q, quaternion.exp_single(dx[:3])), b + dx[3:6], beta + dx[6:9], M


def heading_model(q, mag):
    """Heading innovation geometry of a magnetometer sample (module docstring).

    With m_n = R(q) m the field in navigation axes, its horizontal angle α = atan2(m_n,y,
    m_n,x) is the measurement. A rotation error δθ (sensor frame, q_true = q ⊗ Exp(δθ)) changes
    α₀ − α by H δθ, H = h R(q), h = [−m_z m_x / B_h², −m_z m_y / B_h², 1] (B_h² = m_x² + m_y²,
    navigation components): the heading error, and the tilt error's leak of the vertical field
    into the horizontal. Returns α (rad) and H (3,).
    """
    R = quaternion.matrix_single(q)
    m = R @ mag
    bh2 = m[0] * m[0] + m[1] * m[1]
    h = np.array([-m[2] * m[0] / bh2, -m[2] * m[1] / bh2, 1.0])
    return math.atan2(m[1], m[0]), h @ R


def heading_update(q, b, beta, M, P, mag, alpha0, heading_var):
    """One magnetometer heading update (scalar, Joseph form); returns q, b, β, M, P, NIS."""
    alpha, H_theta = heading_model(q, mag)
    nu = (alpha0 - alpha + math.pi) % (2 * math.pi) - math.pi
    H = np.zeros((1, P.shape[0]))
    H[0, :3] = H_theta
    R = np.array([[heading_var]])
    dx, P, _, _, nis = core.correct(None, P, np.array([nu]), H, R, _EYE_ERROR_STATE[P.shape[0]])
    return (*_inject(q, b, beta, M, dx), P, float(nis))


def field_is_undisturbed(q, mag, reference, norm_tol, dip_tol):
    """The magnetic-disturbance gate: |m| and the dip angle against their calibrated values.

    ``reference`` = (norm, dip rad) of the calibrated field (:func:`imulib.magnetometer.
    reference_field`); the dip is the angle of m below the horizontal of the filter's attitude,
    asin(−up·m/|m|) (up = R(q)ᵀ e_z in sensor axes). True when |m| is within the relative
    ``norm_tol`` of the norm and the dip within ``dip_tol`` (rad) of the reference.
    """
    norm = math.sqrt(mag @ mag)
    dip = math.asin(max(-1.0, min(1.0, -(quaternion.matrix_single(q)[2] @ mag) / norm)))
    return abs(norm / reference[0] - 1.0) <= norm_tol and abs(dip - reference[1]) <= dip_tol


def attitude_ekf(
    t_s,
    gyro_rads,
    accel_mps2,
    mag=None,
    *,
    gyro_noise: float = 0.04,
    bias_walk: float = 1e-4,
    accel_noise: float = 2.0,
    tilt0_std: float = np.deg2rad(2.0),
    heading0_std: float = 0.0,
    bias0_std: float = np.deg2rad(1.0),
    accel_bias0_std: float = 0.0,
    accel_bias_walk: float = 0.0,
    accel_scale_std: float = 0.0,
    gyro_scale_std: float = 0.0,
    accel_gate_deg: float = 0.0,
    mag_heading_std: float = np.deg2rad(5.0),
    mag_reference=None,
    mag_norm_tol: float = 0.05,
    mag_dip_tol: float = np.deg2rad(3.0),
    keep_prior: bool = False,
    q0=None,
    init_samples: int = 10,
    g_mps2: float = STANDARD_GRAVITY_MPS2,
    compiled: bool = True,
) -> AttitudeResult:
    """Run the error-state EKF over a record with its own time steps.

    Parameters
    ----------
    t_s : (N,) array_like
        Sample times, s, strictly increasing (irregular steps are used as they are).
    gyro_rads : (N, 3) array_like
        Angular rate, rad/s, sensor axes.
    accel_mps2 : (N, 3) array_like
        Specific force, m/s², sensor axes.
    mag : (N, 3) array_like, optional
        Calibrated magnetic field (hard and soft iron removed, :mod:`imulib.magnetometer`),
        sensor axes, any unit. Its horizontal direction is a heading measurement
        (:func:`heading_update`), taken relative to its direction over the first
        ``init_samples``, so the navigation frame keeps the sensor's initial heading.
    gyro_noise : float
        Gyro white noise σ_g, rad/s/√Hz (angle random walk).
    bias_walk : float
        Gyro bias random walk σ_b, rad/s/√s.
    accel_noise : float
        Accelerometer noise σ_a per axis for the gravity measurement, m/s² (it also covers
        the body's small accelerations and the accelerometer's own calibration errors).
    tilt0_std, heading0_std, bias0_std : float
        Initial standard deviations, rad and rad/s. Heading 0: the navigation frame's x axis
        is defined as the sensor's initial heading.
    accel_bias0_std : float
        Prior σ of the accelerometer bias β, m/s² (per axis). 0: β is not estimated (held at 0).
        The datasheets' zero-g offsets (LSM303D ±60 mg, MPU-6050 ±50–80 mg typical) give
        ≈ 0.5 m/s².
    accel_bias_walk : float
        Random walk of β, m/s²/√s.
    accel_scale_std : float
        Prior σ of each entry of the accelerometer's scale-factor/misalignment matrix M
        (thesis eq. 3.3), dimensionless. 0 (the default): M is not estimated (held at 0) and
        the error state has nine components; otherwise eighteen, which costs about 1.5× the
        time per sample and four times the memory of ``P`` (kept for every sample: 2.6 kB
        instead of 648 B, so 0.9 GB instead of 0.23 GB for an hour at 100 Hz).
    gyro_scale_std : float
        Relative σ_s of the gyro's remaining scale-factor and misalignment errors (after
        calibration: how far calibrations of the same board disagree), dimensionless.
    accel_gate_deg : float
        Skip the accelerometer update of a sample whose specific force is more than this angle,
        degrees, from the predicted one h (the sample's gyro is still used). 0 (the default):
        no gate. The skipped samples are listed in ``accel_gated``. Without a timeout a gate
        locks the accelerometer out after an attitude error larger than itself.
    mag_heading_std : float
        σ of one heading measurement from the magnetometer, rad.
    mag_reference : (float, float), optional
        Calibrated field norm (the unit of ``mag``) and dip angle (rad) for the disturbance
        gate (:func:`field_is_undisturbed`); None: every heading measurement is used.
    mag_norm_tol, mag_dip_tol : float
        The gate's relative norm tolerance and dip tolerance (rad).
    keep_prior : bool
        Keep each sample's prediction and transition (for :func:`imulib.smoothing.
        smooth_attitude`; three times the memory of ``P``).
    q0 : (4,) array_like, optional
        Initial orientation; default from the mean of the first ``init_samples``
        accelerometer samples with heading 0 (:func:`quat_from_accel`).
    g_mps2 : float
        Gravity magnitude, m/s².
    compiled : bool
        Run the recursion compiled (:mod:`imulib._attitude_compiled`, numba: 3,352 samples in
        0.014 s instead of 0.22 s) or as the Python loop over :func:`propagate`,
        :func:`update` and :func:`heading_update` (the readable reference; the two agree to
        rounding, 1e-12).

    Returns
    -------
    AttitudeResult
    """
    t = np.asarray(t_s, float)
    omega = np.asarray(gyro_rads, float)
    f = np.asarray(accel_mps2, float)
    n = t.size
    if omega.shape != (n, 3) or f.shape != (n, 3):
        raise ValueError(f"gyro and accel must be ({n}, 3), got {omega.shape} and {f.shape}")
    if n < 2 or not (np.diff(t) > 0).all():
        raise ValueError("t_s must have at least two strictly increasing samples")
    if not (np.isfinite(omega).all() and np.isfinite(f).all()):
        raise ValueError("gyro and accel must be finite (drop bad samples first)")
    if not 0.0 <= accel_gate_deg < 180.0:
        raise ValueError(f"accel_gate_deg must be in [0, 180), got {accel_gate_deg}")
    q = quat_from_accel(f[:init_samples].mean(axis=0)) if q0 is None else np.asarray(q0, float)
    n_states = 18 if accel_scale_std > 0 else 9
    # initial δθ covariance: tilt in nav x, y and heading about nav z, rotated to sensor frame
    R0 = quat_to_matrix(q)
    P = np.zeros((n_states, n_states))
    P[:3, :3] = R0.T @ np.diag([tilt0_std**2, tilt0_std**2, heading0_std**2]) @ R0
    P[3:6, 3:6] = np.eye(3) * bias0_std**2
    P[6:9, 6:9] = np.eye(3) * accel_bias0_std**2
    P[9:, 9:] = np.eye(n_states - 9) * accel_scale_std**2
    settings = {
        "gyro_noise": gyro_noise, "bias_walk": bias_walk, "accel_noise": accel_noise,
        "accel_bias_walk": accel_bias_walk, "gyro_scale_std": gyro_scale_std, "g_mps2": g_mps2,
        "gate_cos": math.cos(math.radians(accel_gate_deg)) if accel_gate_deg > 0 else None,
        "heading_var": mag_heading_std**2, "mag_reference": mag_reference,
        "mag_norm_tol": mag_norm_tol, "mag_dip_tol": mag_dip_tol,
    }  # fmt: skip
    if mag is not None:
        mag = np.asarray(mag, float)
        if mag.shape != (n, 3) or not np.isfinite(mag).all():
            raise ValueError(f"mag must be finite and ({n}, 3), got {mag.shape}")
        settings["alpha0"] = heading_model(q, mag[:init_samples].mean(axis=0))[0]
    out = _outputs(n, n_states, mag is not None, keep_prior, q, P)
    (_run_compiled if compiled else _run_reference)(t, omega, f, mag, q, P, settings, out)
    extra = {k: out[k] for k in ("q_prior", "P_prior", "F")} if keep_prior else {}
    if mag is not None:
        extra |= {"mag_used": out["mag_used"], "mag_nis": out["mag_nis"]}
    return AttitudeResult(
        t_s=t, q=out["q"], bias=out["bias"], P=out["P"], nis=out["nis"],
        accel_bias=out["accel_bias"], accel_scale=out["M"], g_mps2=g_mps2,
        accel_gated=np.isnan(out["nis"]),  # inputs are finite: only a gated update has no NIS
        **extra,
    )  # fmt: skip


def _outputs(n, n_states, with_mag, keep_prior, q, P):
    """The arrays the loop fills (empty (0, …) ones where a variant has nothing to keep)."""
    kept = n if keep_prior else 0
    out = {
        "q": np.empty((n, 4)), "bias": np.empty((n, 3)), "accel_bias": np.empty((n, 3)),
        "M": np.zeros((n, 3, 3)), "P": np.empty((n, n_states, n_states)), "nis": np.empty(n),
        "q_prior": np.empty((kept, 4)), "P_prior": np.empty((kept, n_states, n_states)),
        "F": np.empty((kept, n_states, n_states)),
        "mag_used": np.zeros(n if with_mag else 0, bool),
        "mag_nis": np.full(n if with_mag else 0, np.nan),
    }  # fmt: skip
    if keep_prior:
        out["q_prior"][0], out["P_prior"][0], out["F"][0] = q, P, np.eye(n_states)
    return out


def _run_reference(t, omega, f, mag, q, P, s, out):
    """The recursion as a Python loop over the step functions (the readable reference)."""
    b, beta = np.zeros(3), np.zeros(3)
    M = np.zeros((3, 3)) if P.shape[0] == 18 else None
    keep = out["q_prior"].shape[0] > 0
    noise = (s["gyro_noise"], s["bias_walk"], s["accel_bias_walk"], s["gyro_scale_std"])
    for k in range(t.size):
        if k:  # the rate measured at sample k-1 holds over [t_{k-1}, t_k] (zero-order hold)
            q, b, P, F, _ = propagate(q, b, P, omega[k - 1], t[k] - t[k - 1], *noise)
            if keep:
                out["q_prior"][k], out["P_prior"][k], out["F"][k] = q, P, F
        q, b, beta, M, P, out["nis"][k] = update(
            q, b, beta, M, P, f[k], s["accel_noise"], s["g_mps2"], s["gate_cos"]
        )
        if mag is not None and (
            s["mag_reference"] is None
            or field_is_undisturbed(
                q, mag[k], s["mag_reference"], s["mag_norm_tol"], s["mag_dip_tol"]
            )
        ):
            q, b, beta, M, P, out["mag_nis"][k] = heading_update(
                q, b, beta, M, P, mag[k], s["alpha0"], s["heading_var"]
            )
            out["mag_used"][k] = True
        out["q"][k], out["bias"][k], out["accel_bias"][k], out["P"][k] = q, b, beta, P
        if M is not None:
            out["M"][k] = M


def _run_compiled(t, omega, f, mag, q, P, s, out):
    """The same recursion compiled (:func:`imulib._attitude_compiled.run`)."""
    from . import _attitude_compiled as c  # lazy: numba only where the filter runs

    par = np.zeros(c.N_PARAMETERS)
    par[c.GYRO_NOISE], par[c.BIAS_WALK] = s["gyro_noise"], s["bias_walk"]
    par[c.ACCEL_NOISE], par[c.ACCEL_BIAS_WALK] = s["accel_noise"], s["accel_bias_walk"]
    par[c.GYRO_SCALE_STD], par[c.G] = s["gyro_scale_std"], s["g_mps2"]
    par[c.GATE_COS] = -3.0 if s["gate_cos"] is None else s["gate_cos"]
    par[c.ALPHA0], par[c.HEADING_VAR] = s.get("alpha0", 0.0), s["heading_var"]
    if s["mag_reference"] is not None:
        par[c.REF_NORM], par[c.REF_DIP] = s["mag_reference"]
    par[c.NORM_TOL], par[c.DIP_TOL] = s["mag_norm_tol"], s["mag_dip_tol"]
    # writable C-ordered float copies: one compiled signature whatever the caller passes (a
    # read-only or strided view from pandas would be another type, compiled again)
    t, omega, f = (np.array(a, float, order="C") for a in (t, omega, f))
    mag = np.zeros((0, 3)) if mag is None else np.array(mag, float, order="C")
    names = ("q", "bias", "accel_bias", "M", "P", "nis", "q_prior", "P_prior", "F", "mag_used",
             "mag_nis")  # fmt: skip
    c.run(t, omega, f, mag, np.array(q, float), P.copy(), par, *(out[k] for k in names))
