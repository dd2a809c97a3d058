"""The filter core's predict and Joseph update, compiled: for the per-sample loops of the EKFs.

The same arithmetic as :mod:`imulib.kalman.core` (the readable reference, and what the linear
filter of chapters 3 and 4 runs), written over explicit loops so that numba (:mod:`imulib.jit`)
compiles it into the loops that call it once per sample: the attitude error-state EKF
(:mod:`imulib._attitude_compiled`) and the Wiener position filter with its zero-velocity updates
(:mod:`imulib._navigation_compiled`). A NumPy call on a 9 × 9 matrix costs more in dispatch than
in arithmetic, so a loop over those calls runs at Python's speed; compiled, a sample costs a few
microseconds. The loops are plain (no BLAS, which numba would fetch from SciPy at run time), so
only the summation order can differ from NumPy's: tests/test_kalman_core.py compares the two to
1e-12 relative.

    propagate:  P⁻ = F P Fᵀ + Q                                      (thesis eq. 4.9)
    correct:    S = H P⁻ Hᵀ + R,  K = P⁻ Hᵀ S⁻¹,  δx = K ν,
                P = (I − K H) P⁻ (I − K H)ᵀ + K R Kᵀ, symmetrised     (Joseph form)
    NIS:        νᵀ S⁻¹ ν                                               (Bar-Shalom §5.4.2)

S⁻¹ is the closed form for m ≤ 3 (the EKFs' innovations are of size 1 and 3).
"""

from __future__ import annotations

import numpy as np

from ..jit import njit

__all__ = ["matmul", "matmul_transposed", "propagate", "inverse_small", "correct"]


@njit
def matmul(A, B):
    """A B for small dense matrices (explicit loops)."""
    n, k, m = A.shape[0], A.shape[1], B.shape[1]
    out = np.zeros((n, m))
    for i in range(n):
        for j in range(k):
            a = A[i, j]
            if a != 0.0:
                for c in range(m):
                    out[i, c] += a * B[j, c]
    return out


@njit
def matmul_transposed(A, B):
    """A Bᵀ for small dense matrices (explicit loops, rows of both contiguous)."""
    n, k, m = A.shape[0], A.shape[1], B.shape[0]
    out = np.empty((n, m))
    for i in range(n):
        for c in range(m):
            s = 0.0
            for j in range(k):
                s += A[i, j] * B[c, j]
            out[i, c] = s
    return out


@njit
def propagate(P, F, Q):
    """P⁻ = F P Fᵀ + Q (thesis eq. 4.9; :func:`imulib.kalman.core.propagate`)."""
    return matmul_transposed(matmul(F, P), F) + Q


@njit
def inverse_small(S):
    """S⁻¹ of a 1 × 1, 2 × 2 or 3 × 3 matrix by its closed form (adjugate over determinant)."""
    m = S.shape[0]
    out = np.empty((m, m))
    if m == 1:
        out[0, 0] = 1.0 / S[0, 0]
    elif m == 2:
        det = S[0, 0] * S[1, 1] - S[0, 1] * S[1, 0]
        out[0, 0], out[0, 1] = S[1, 1] / det, -S[0, 1] / det
        out[1, 0], out[1, 1] = -S[1, 0] / det, S[0, 0] / det
    elif m == 3:
        for i in range(3):
            for j in range(3):
                # cofactor of S[j, i]
                a, b = (j + 1) % 3, (j + 2) % 3
                c, d = (i + 1) % 3, (i + 2) % 3
                out[i, j] = S[a, c] * S[b, d] - S[a, d] * S[b, c]
        det = S[0, 0] * out[0, 0] + S[0, 1] * out[1, 0] + S[0, 2] * out[2, 0]
        for i in range(3):
            for j in range(3):
                out[i, j] /= det
    else:
        raise ValueError("inverse_small: innovations of size 1 to 3 only")
    return out


@njit
def correct(P, nu, H, R):
    """The update with a given innovation ν (:func:`imulib.kalman.core.correct` with x None).

    Returns δx = K ν, the Joseph-form P (symmetrised) and the NIS νᵀ S⁻¹ ν.
    """
    n, m = P.shape[0], H.shape[0]
    PHT = matmul_transposed(P, H)
    S = matmul(H, PHT) + R
    S_inv = inverse_small(S)
    K = matmul(PHT, S_inv)
    IKH = -matmul(K, H)
    for i in range(n):
        IKH[i, i] += 1.0
    P_new = matmul_transposed(matmul(IKH, P), IKH) + matmul_transposed(matmul(K, R), K)
    for i in range(n):
        for j in range(i + 1, n):
            s = (P_new[i, j] + P_new[j, i]) * 0.5
            P_new[i, j] = s
            P_new[j, i] = s
    dx = np.zeros(n)
    for i in range(n):
        for j in range(m):
            dx[i] += K[i, j] * nu[j]
    nis = 0.0
    for i in range(m):
        s = 0.0
        for j in range(m):
            s += nu[j] * S_inv[j, i]
        nis += s * nu[i]
    return dx, P_new, nis
