"""The attitude error-state EKF's per-sample loop, compiled (what ``attitude_ekf`` runs).

Every step depends on the one before, so the recursion cannot be vectorised, and in NumPy each
sample costs some thirty tiny array calls (≈ 65 µs). This module is the same recursion as
:func:`imulib.attitude.propagate`, :func:`~imulib.attitude.update`,
:func:`~imulib.attitude.heading_update` and :func:`~imulib.attitude.field_is_undisturbed` (the
readable reference, which chapter 6 teaches and ``attitude_ekf(..., compiled=False)`` runs),
over scalars and small arrays, compiled by numba (:mod:`imulib.jit`). The quaternion algebra is
:mod:`imulib.quaternion`'s own scalar functions, compiled; the covariance steps are the filter
core's (:mod:`imulib.kalman._core_compiled`). tests/test_attitude.py runs both loops on a robot
record and on synthetic input, for every variant, and compares q, P, NIS and biases to 1e-12.
"""

from __future__ import annotations

import math

import numpy as np

from . import quaternion
from .jit import njit
from .kalman._core_compiled import correct, matmul, propagate

__all__ = ["run"]

_product = njit(quaternion._product)
_exp_parts = njit(quaternion._exp_parts)
_matrix_rows = njit(quaternion._matrix_rows)
_SMALL_ANGLE = quaternion._SMALL_ANGLE

# positions in the parameter vector of :func:`run`
GYRO_NOISE, BIAS_WALK, ACCEL_NOISE, ACCEL_BIAS_WALK, GYRO_SCALE_STD, G = range(6)
GATE_COS, ALPHA0, HEADING_VAR, REF_NORM, REF_DIP, NORM_TOL, DIP_TOL = range(6, 13)
N_PARAMETERS = 13


@njit
def _dot(a, b):
    """a · b of two vectors (a plain loop: numba's ``@`` would call SciPy's BLAS)."""
    s = 0.0
    for i in range(a.size):
        s += a[i] * b[i]
    return s


@njit
def _matvec(A, v):
    """A v (a plain loop)."""
    out = np.empty(A.shape[0])
    for i in range(A.shape[0]):
        out[i] = _dot(A[i], v)
    return out


@njit
def _matrix(q):
    """R(q), 3 × 3 (:func:`imulib.quaternion.matrix_single`)."""
    rows = _matrix_rows(q[0], q[1], q[2], q[3])
    R = np.empty((3, 3))
    for i in range(3):
        R[i, 0], R[i, 1], R[i, 2] = rows[i]
    return R


@njit
def _rotate(q, v):
    """q ⊗ Exp(v), normalised (:func:`imulib.quaternion.exp_single`, ``multiply_single``)."""
    angle = math.sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2])
    k = math.sin(0.5 * angle) / angle if angle > _SMALL_ANGLE else 0.5
    d = _exp_parts(math.cos(0.5 * angle), k, v[0], v[1], v[2])
    p = _product(q[0], q[1], q[2], q[3], d[0], d[1], d[2], d[3])
    norm = math.sqrt(p[0] * p[0] + p[1] * p[1] + p[2] * p[2] + p[3] * p[3])
    return np.array([p[0] / norm, p[1] / norm, p[2] / norm, p[3] / norm]), d


@njit
def _propagate(q, b, P, omega, dt, par):
    """:func:`imulib.attitude.propagate`; returns q, P, F."""
    n = P.shape[0]
    rate = omega - b
    q, dq = _rotate(q, rate * dt)
    F = np.eye(n)
    R = _matrix(np.array([dq[0], dq[1], dq[2], dq[3]]))
    for i in range(3):
        for j in range(3):
            F[i, j] = R[j, i]
        F[i, 3 + i] = -dt
    angle_var = (par[GYRO_NOISE] ** 2 + par[GYRO_SCALE_STD] ** 2 * _dot(rate, rate)) * dt
    Q = np.zeros((n, n))
    for i in range(3):
        Q[i, i] = angle_var
        Q[3 + i, 3 + i] = par[BIAS_WALK] ** 2 * dt
        Q[6 + i, 6 + i] = par[ACCEL_BIAS_WALK] ** 2 * dt
    return q, propagate(P, F, Q), F


@njit
def _inject(q, b, beta, M, dx):
    """:func:`imulib.attitude._inject` in place of b, β, M; returns q."""
    for i in range(3):
        b[i] += dx[3 + i]
        beta[i] += dx[6 + i]
    if dx.size > 9:
        for i in range(3):
            for j in range(3):
                M[i, j] += dx[9 + 3 * i + j]
    return _rotate(q, dx[:3])[0]


@njit
def _accel_update(q, b, beta, M, P, f, par):
    """:func:`imulib.attitude.update` (with :func:`~imulib.attitude.accel_model`); q, P, NIS."""
    n = P.shape[0]
    gravity = par[G] * _matrix(q)[2]
    skew = np.array([[0.0, -gravity[2], gravity[1]], [gravity[2], 0.0, -gravity[0]],
                     [-gravity[1], gravity[0], 0.0]])  # fmt: skip
    H = np.zeros((3, n))
    if n == 9:
        h = gravity + beta
        H[:, :3] = skew
    else:
        scale = np.eye(3) + M
        h = _matvec(scale, gravity) + beta
        H[:, :3] = matmul(scale, skew)
        for i in range(3):
            H[i, 9 + 3 * i : 12 + 3 * i] = gravity
    for i in range(3):
        H[i, 6 + i] = 1.0
    if par[GATE_COS] > -2.0 and _dot(f, h) < par[GATE_COS] * math.sqrt(_dot(f, f) * _dot(h, h)):
        return q, P, math.nan
    var = par[ACCEL_NOISE] ** 2 + (math.sqrt(_dot(f, f)) - par[G]) ** 2
    dx, P, nis = correct(P, f - h, H, var * np.eye(3))
    return _inject(q, b, beta, M, dx), P, nis


@njit
def _undisturbed(q, mag, par):
    """:func:`imulib.attitude.field_is_undisturbed` (True without a reference)."""
    if par[REF_NORM] <= 0.0:
        return True
    norm = math.sqrt(_dot(mag, mag))
    dip = math.asin(max(-1.0, min(1.0, -_dot(_matrix(q)[2], mag) / norm)))
    return abs(norm / par[REF_NORM] - 1.0) <= par[NORM_TOL] and (
        abs(dip - par[REF_DIP]) <= par[DIP_TOL]
    )


@njit
def _heading_update(q, b, beta, M, P, mag, par):
    """:func:`imulib.attitude.heading_update` (with :func:`~imulib.attitude.heading_model`)."""
    R = _matrix(q)
    m = _matvec(R, mag)
    bh2 = m[0] * m[0] + m[1] * m[1]
    h = np.array([-m[2] * m[0] / bh2, -m[2] * m[1] / bh2, 1.0])
    nu = (par[ALPHA0] - math.atan2(m[1], m[0]) + math.pi) % (2 * math.pi) - math.pi
    H = np.zeros((1, P.shape[0]))
    H[0, :3] = _matvec(R.T.copy(), h)
    dx, P, nis = correct(P, np.array([nu]), H, np.full((1, 1), par[HEADING_VAR]))
    return _inject(q, b, beta, M, dx), P, nis


@njit
def run(t, omega, f, mag, q, P, par, out_q, out_b, out_beta, out_M, out_P, out_nis,
        q_prior, P_prior, F_prior, mag_used, mag_nis):  # fmt: skip
    """The whole recursion of :func:`imulib.attitude.attitude_ekf`, filling the output arrays.

    ``mag`` is (N, 3) or (0, 3) without a magnetometer; ``q_prior``, ``P_prior``, ``F_prior``
    are (N, …) with ``keep_prior`` and (0, …) without. ``par`` holds the settings at the
    positions named above (``GATE_COS`` −3: no gate; ``REF_NORM`` 0: no disturbance gate).
    P is 9 × 9, or 18 × 18 with the accelerometer scale/misalignment states.
    """
    b, beta, M = np.zeros(3), np.zeros(3), np.zeros((3, 3))
    keep = q_prior.shape[0] > 0
    for k in range(t.size):
        if k:  # zero-order hold of the rate measured at sample k-1
            q, P, F = _propagate(q, b, P, omega[k - 1], t[k] - t[k - 1], par)
            if keep:
                q_prior[k], P_prior[k], F_prior[k] = q, P, F
        q, P, out_nis[k] = _accel_update(q, b, beta, M, P, f[k], par)
        if mag.shape[0] > 0 and _undisturbed(q, mag[k], par):
            q, P, mag_nis[k] = _heading_update(q, b, beta, M, P, mag[k], par)
            mag_used[k] = True
        out_q[k], out_b[k], out_beta[k], out_P[k], out_M[k] = q, b, beta, P, M
