"""The Wiener position filter's per-sample loop with its ZUPTs, compiled (what
:func:`imulib.navigation.wiener_position` runs).

The same recursion as ``wiener_position(..., compiled=False)`` — a Python loop over
:mod:`imulib.kalman.core`'s predict and update, the readable reference — over each axis's
4-state filter [p, v, a, ℓ], compiled by numba (:mod:`imulib.jit`) with the filter core's
compiled steps (:mod:`imulib.kalman._core_compiled`): per sample, the NumPy loop makes some
twenty array calls on 4 × 4 matrices, whose dispatch costs more than their arithmetic.
tests/test_navigation.py compares the two to 1e-12 relative.
"""

from __future__ import annotations

import math

import numpy as np

from .jit import njit
from .kalman._core_compiled import correct, propagate

__all__ = ["run"]


@njit
def _scalar_update(x, P, nu, h, var):
    """The scalar update z = h x + v with innovation ν (:func:`imulib.kalman.core.update`)."""
    H = np.zeros((1, 4))
    H[0] = h
    dx, P, nis = correct(P, np.array([nu]), H, np.full((1, 1), var))
    return x + dx, P, nis


@njit
def run(a, F3, Q3, phi, Q_leak, gate_check, zupt_gate, noise_var, x0, P0,
        xs, stds, nis, applied, rejected, Ps, x_prior, P_prior, F_prior):  # fmt: skip
    """Fill the outputs of :func:`imulib.navigation.wiener_position` (module docstring).

    ``applied`` comes in as the still samples; ``noise_var`` = (σ_a², σ_zupt², σ_still²);
    ``gate_check`` marks the still samples whose
    ZUPT the gate examines (``zupt_gate`` < 0: none); ``Q_leak`` (N−1, m) is ℓ's step variance;
    ``Ps``, ``x_prior``, ``P_prior``, ``F_prior`` are (0, …) unless the predictions are kept.
    """
    n, m = a.shape
    keep = Ps.shape[0] > 0
    x, P = x0.copy(), P0.copy()
    h_a = np.array([0.0, 0.0, 1.0, 1.0])
    h_v = np.array([0.0, 1.0, 0.0, 0.0])
    h_acc = np.array([0.0, 0.0, 1.0, 0.0])
    F = np.eye(4)
    Q = np.zeros((4, 4))
    for k in range(n):
        if k:
            F[:3, :3] = F3[k - 1]
            F[3, 3] = phi[k - 1]
            Q[:3, :3] = Q3[k - 1]
            for j in range(m):
                Q[3, 3] = Q_leak[k - 1, j]
                x[j] = _matvec4(F, x[j])
                P[j] = propagate(P[j], F, Q)
            if keep:
                x_prior[k], P_prior[k], F_prior[k, 0] = x, P, F
        for j in range(m):
            nu = a[k, j] - (x[j, 2] + x[j, 3])
            x[j], P[j], nis[k, j] = _scalar_update(x[j], P[j], nu, h_a, noise_var[0])
        if gate_check[k] and zupt_gate >= 0.0:
            total = 0.0
            for j in range(m):
                total += x[j, 1] * x[j, 1] / (P[j, 1, 1] + noise_var[1])
            rejected[k] = total > zupt_gate
            applied[k] = not rejected[k]
        if applied[k]:
            for j in range(m):
                x[j], P[j], _ = _scalar_update(x[j], P[j], -x[j, 1], h_v, noise_var[1])
                x[j], P[j], _ = _scalar_update(x[j], P[j], -x[j, 2], h_acc, noise_var[2])
        xs[k] = x
        for j in range(m):
            for i in range(4):
                stds[k, j, i] = math.sqrt(P[j, i, i])
        if keep:
            Ps[k] = P


@njit
def _matvec4(F, v):
    """F v (a plain loop: numba's ``@`` would call SciPy's BLAS)."""
    out = np.zeros(4)
    for i in range(4):
        for j in range(4):
            out[i] += F[i, j] * v[j]
    return out
