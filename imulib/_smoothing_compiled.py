"""The RTS smoothers' backward passes, compiled (what :mod:`imulib.smoothing` runs).

The gains C_k are one batched NumPy solve (:func:`imulib.smoothing.smoother_gains`); the
backward recursion that applies them depends on the sample after, so it is a loop of small
matrix products — in NumPy some ten array calls per sample. This module is the same recursion
as the Python loops of :func:`imulib.smoothing.rts_smooth` and
:func:`~imulib.smoothing.smooth_attitude` (the readable reference, ``compiled=False``), compiled
by numba (:mod:`imulib.jit`), with :mod:`imulib.quaternion`'s own scalar algebra.
tests/test_smoothing.py compares the two to 1e-12 relative.
"""

from __future__ import annotations

import math

import numpy as np

from . import quaternion
from .jit import njit
from .kalman._core_compiled import matmul, matmul_transposed

__all__ = ["rts_backward", "attitude_backward"]

_product = njit(quaternion._product)
_exp_parts = njit(quaternion._exp_parts)
_SMALL_ANGLE = quaternion._SMALL_ANGLE


@njit
def rts_backward(x_s, P_s, x_pred, P_pred, C):
    """x_{k|N} and P_{k|N} in place, k = N−2 … 0, for (N, B, n) means and (N, B, n, n)
    covariances (B independent filters) with gains C (N−1, B, n, n)."""
    N, B, n = x_s.shape
    for k in range(N - 2, -1, -1):
        for j in range(B):
            Ck = C[k, j]
            for i in range(n):
                s = 0.0
                for c in range(n):
                    s += Ck[i, c] * (x_s[k + 1, j, c] - x_pred[k + 1, j, c])
                x_s[k, j, i] += s
            P_s[k, j] += matmul_transposed(matmul(Ck, P_s[k + 1, j] - P_pred[k + 1, j]), Ck)


@njit
def _log_of_difference(q_prior, q):
    """Log(q_prior⁻¹ ⊗ q) (:func:`imulib.quaternion.log`, ``conjugate``, ``multiply_single``)."""
    p = _product(q_prior[0], -q_prior[1], -q_prior[2], -q_prior[3], q[0], q[1], q[2], q[3])
    sign = -1.0 if p[0] < 0 else 1.0
    w, x, y, z = sign * p[0], sign * p[1], sign * p[2], sign * p[3]
    s = math.sqrt(x * x + y * y + z * z)
    k = 2 * math.atan2(s, w) / s if s > 1e-12 else 2.0
    return np.array([k * x, k * y, k * z])


@njit
def attitude_backward(q_s, b_s, beta_s, M_s, P_s, q_prior, bias, accel_bias, accel_scale,
                      P_prior, C):  # fmt: skip
    """The backward pass of :func:`imulib.smoothing.smooth_attitude` in place of q_s … P_s
    (which come in as the filter's values); ``bias``, ``accel_bias``, ``accel_scale`` are the
    filter's (the prediction keeps them)."""
    n_states = P_s.shape[1]
    d = np.empty(n_states)
    for k in range(q_s.shape[0] - 2, -1, -1):
        d[:3] = _log_of_difference(q_prior[k + 1], q_s[k + 1])
        d[3:6] = b_s[k + 1] - bias[k]
        d[6:9] = beta_s[k + 1] - accel_bias[k]
        if n_states > 9:
            for i in range(3):
                for j in range(3):
                    d[9 + 3 * i + j] = M_s[k + 1, i, j] - accel_scale[k, i, j]
        dx = np.zeros(n_states)
        for i in range(n_states):
            for j in range(n_states):
                dx[i] += C[k, i, j] * d[j]
        v = dx[:3]
        angle = math.sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2])
        kk = math.sin(0.5 * angle) / angle if angle > _SMALL_ANGLE else 0.5
        e = _exp_parts(math.cos(0.5 * angle), kk, v[0], v[1], v[2])
        q = q_s[k]
        p = _product(q[0], q[1], q[2], q[3], e[0], e[1], e[2], e[3])
        norm = math.sqrt(p[0] * p[0] + p[1] * p[1] + p[2] * p[2] + p[3] * p[3])
        for i in range(4):
            q_s[k, i] = p[i] / norm
        b_s[k] += dx[3:6]
        beta_s[k] += dx[6:9]
        if n_states > 9:
            for i in range(3):
                for j in range(3):
                    M_s[k, i, j] += dx[9 + 3 * i + j]
        P_s[k] += matmul_transposed(matmul(C[k], P_s[k + 1] - P_prior[k + 1]), C[k])
