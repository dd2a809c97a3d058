"""The filter core: the one predict and update step under every Kalman filter of imulib.

:func:`imulib.kalman.run` (the linear filter of chapters 3 and 4), the Wiener position filter
with its zero-velocity updates (:func:`imulib.navigation.wiener_position`) and the attitude
error-state EKF (:func:`imulib.attitude.attitude_ekf`) all call these functions (the
constant-gain fast path of :mod:`imulib.kalman.exact` is the one exception: past convergence it
replaces the recursion by exact closed forms):

    predict:  x⁻ = F x,   P⁻ = F P Fᵀ + Q                        (thesis eqs. 4.8-4.9)
    update:   ν = z − H x⁻ (or an EKF's own innovation),  S = H P⁻ Hᵀ + R,
              K = P⁻ Hᵀ S⁻¹,  x = x⁻ + K ν,                        (eqs. 4.10-4.12)
              P = (I − K H) P⁻ (I − K H)ᵀ + K R Kᵀ, symmetrised    (Joseph form)
    NIS:      νᵀ S⁻¹ ν                                               (Bar-Shalom §5.4.2)

F and Q are passed at every step, so they may change from step to step (irregular sampling,
an EKF's Jacobians). A measurement may be a vector or a scalar (m = 1), real or a
pseudo-measurement (a zero-velocity update is z = 0 with H picking the velocity); gating is
deciding from :func:`innovation`'s NIS whether to call :func:`update` at all.

Shapes: x is (n,) or (..., n), P is (n, n) or (..., n, n); H (m, n) and R (m, m) are shared.
The leading axes of x are independent rows: with one P they are runs that share the covariance
(:func:`imulib.kalman.run_many`); with a P per row (P (..., n, n)) they are separate filters
(the Wiener filter's axes), each with its own gain.

References
----------
Thesis eqs. 4.8-4.13 (corrected); Y. Bar-Shalom, X. R. Li, T. Kirubarajan, *Estimation with
Applications to Tracking and Navigation*, Wiley 2001, §5.2.4 and eq. 5.2.3-18 (Joseph form),
§5.4.2 (NIS).
"""

from __future__ import annotations

import numpy as np

__all__ = ["propagate", "predict", "update_covariance", "innovation", "correct", "update"]


def _product(P):
    """The matrix product for the shape of P: ``np.dot`` for one matrix (the same BLAS call as
    ``@`` at two thirds of its dispatch cost, which on the EKF's 9 × 9 matrices is most of the
    time), ``np.matmul`` for a stack of them."""
    return np.dot if P.ndim == 2 else np.matmul


def propagate(P, F, Q) -> np.ndarray:
    """P⁻ = F P Fᵀ + Q (thesis eq. 4.9)."""
    mul = _product(P)
    return mul(mul(F, P), F.mT) + Q


def predict(x, P, F, Q):
    """x⁻ = F x (each row of x), P⁻ = F P Fᵀ + Q (thesis eqs. 4.8-4.9). Returns x⁻, P⁻.

    Examples
    --------
    >>> F, Q = np.array([[1.0, 0.1], [0.0, 1.0]]), np.diag([0.0, 0.01])
    >>> x, P = predict(np.array([0.0, 1.0]), np.eye(2), F, Q)
    >>> x.tolist(), P.tolist()
    ([0.1, 1.0], [[1.01, 0.1], [0.1, 1.01]])
    """
    return x @ F.mT, propagate(P, F, Q)


def _inverse(S: np.ndarray) -> np.ndarray:
    # numpy's LAPACK call costs more than the arithmetic for the 1 x 1 to 3 x 3 innovation
    # covariances of imulib's filters (5 µs against 2 µs for 3 x 3); the closed forms
    # (adjugate over determinant, as imulib.kalman._core_compiled.inverse_small) are as accurate
    # for these well-conditioned S.
    m = S.shape[-1]
    if m == 1:
        return 1.0 / S
    if m == 2 and S.ndim == 2:
        a, b, c, d = S.ravel().tolist()
        det = a * d - b * c
        return np.array([[d / det, -b / det], [-c / det, a / det]])
    if m == 3 and S.ndim == 2:
        (a, b, c), (d, e, f), (g, h, i) = S.tolist()
        adjugate = [[e * i - f * h, c * h - b * i, b * f - c * e],
                    [f * g - d * i, a * i - c * g, c * d - a * f],
                    [d * h - e * g, b * g - a * h, a * e - b * d]]  # fmt: skip
        det = a * adjugate[0][0] + b * adjugate[1][0] + c * adjugate[2][0]
        return np.array(adjugate) / det
    return np.linalg.inv(S)


def _rows_times(v, A):
    """Each row of v times the matrix A (shared) or its own matrix (A (..., k, l))."""
    if A.ndim == 2:
        return v.dot(A)  # np.dot: see _product
    return (v[..., None, :] @ A)[..., 0, :]


def _nis(nu, S_inv):
    """νᵀ S⁻¹ ν of each row of ν."""
    if nu.ndim == 1:  # one filter, one innovation vector
        return nu.dot(S_inv).dot(nu)
    return (_rows_times(nu, S_inv) * nu).sum(axis=-1)


def update_covariance(P_prior, H, R, I):
    """Measurement update of the covariance, Joseph form, symmetrised. Returns P, K, S, S⁻¹.

    ``I`` is the n × n identity (passed in so that a loop builds it once).
    """
    mul = _product(P_prior)
    PHT = mul(P_prior, H.T)
    S = mul(H, PHT) + R
    # S is small and well conditioned (R is positive definite): an explicit inverse is as
    # accurate as a solve here, and it is reused for the NIS.
    S_inv = _inverse(S)
    K = mul(PHT, S_inv)
    IKH = I - mul(K, H)
    P = mul(mul(IKH, P_prior), IKH.mT) + mul(mul(K, R), K.mT)
    return (P + P.mT) * 0.5, K, S, S_inv


def innovation(x, P, z, H, R):
    """ν = z − H x, S = H P Hᵀ + R and the NIS νᵀ S⁻¹ ν of each row, before any update.

    For a gate: a measurement whose NIS exceeds a χ² quantile is not used.
    """
    nu = z - x @ H.T
    S = H @ P @ H.T + R
    return nu, S, _nis(nu, _inverse(S))


def correct(x, P, nu, H, R, I):
    """The update with a given innovation ν (an EKF's z − h(x̂), or a wrapped angle).

    ``x`` is the prior state; an error-state filter passes None (its error state is 0 before
    the update) and gets δx = K ν. Returns x (or δx), P, K, S and the NIS.
    """
    P, K, S, S_inv = update_covariance(P, H, R, I)
    dx = _rows_times(nu, K.mT)
    return dx if x is None else x + dx, P, K, S, _nis(nu, S_inv)


def update(x, P, z, H, R, I):
    """The linear update with z = H x + v, v ~ N(0, R): returns x, P, K, S, ν and the NIS.

    Examples
    --------
    >>> H, R, I = np.array([[1.0, 0.0]]), np.array([[1.0]]), np.eye(2)
    >>> x, P, K, S, nu, nis = update(np.zeros(2), np.eye(2), np.array([2.0]), H, R, I)
    >>> x.tolist(), P.tolist(), float(nis)
    ([1.0, 0.0], [[0.5, 0.0], [0.0, 1.0]], 2.0)
    """
    nu = z - x @ H.T
    x, P, K, S, nis = correct(x, P, nu, H, R, I)
    return x, P, K, S, nu, nis
