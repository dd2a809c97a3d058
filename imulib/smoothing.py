"""Fixed-interval Rauch–Tung–Striebel smoothing: for a linear filter and for the attitude EKF.

A recording is offline: every sample's estimate can use the samples after it too. The RTS
smoother (Rauch, Tung & Striebel 1965; Bar-Shalom et al. 2001, §8.6) runs backwards over a
filter's stored results,

    C_k = P_{k|k} F_{k+1}ᵀ P_{k+1|k}⁻¹
    x_{k|N} = x_{k|k} + C_k (x_{k+1|N} − x_{k+1|k})
    P_{k|N} = P_{k|k} + C_k (P_{k+1|N} − P_{k+1|k}) C_kᵀ,

with F_{k+1} the transition from sample k to k+1 and x_{k+1|k}, P_{k+1|k} its prediction. Its
result is the mean and covariance of each state given the whole record: for a linear Gaussian
model it equals the batch (information-form) least-squares solution over all states at once
(the tests check that).

For the error-state EKF of :mod:`imulib.attitude` the difference x_{k+1|N} − x_{k+1|k} is an
error state: the rotation Log(q_{k+1|k}⁻¹ ⊗ q_{k+1|N}) and the differences of the additive
states, taken at the predicted nominal state; C_k maps it onto the error state at sample k,
which is applied to the filtered nominal state as the filter's own update is (q ⊗ Exp(δθ))
(the multiplicative EKF smoother of Markley & Crassidis 2014, §6.2, to first order).

The gains are one batched solve; the backward passes run compiled by numba
(:mod:`imulib._smoothing_compiled`), and ``compiled=False`` runs the Python loops below, the
readable reference the tests compare them with.

References
----------
H. E. Rauch, F. Tung, C. T. Striebel, "Maximum likelihood estimates of linear dynamic
systems", AIAA J. 3(8), 1965. Y. Bar-Shalom, X. R. Li, T. Kirubarajan, *Estimation with
Applications to Tracking and Navigation*, Wiley 2001, §8.6. F. L. Markley, J. L. Crassidis,
*Fundamentals of Spacecraft Attitude Determination and Control*, Springer 2014.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from . import quaternion

__all__ = ["smoother_gains", "rts_smooth", "smooth_attitude", "quat_log"]


def smoother_gains(P_filt, P_pred, F) -> np.ndarray:
    """C_k = P_{k|k} F_{k+1}ᵀ P_{k+1|k}⁻¹ for k = 0 … N−2, shape (N−1, …, n, n).

    ``P_filt`` (N, …, n, n); ``P_pred[k]`` and ``F[k]`` are the prediction of sample k from
    sample k−1 and its transition (index 0 unused). Leading axes after the first are batch axes.
    """
    P_filt, P_pred, F = (np.asarray(a, float) for a in (P_filt, P_pred, F))
    FP = np.broadcast_to(F[1:] @ P_filt[:-1], P_pred[1:].shape)
    # states held constant at zero variance (not estimated) take no part: C is 0 there
    diag = np.diagonal(P_pred[1:], axis1=-2, axis2=-1)
    live = np.flatnonzero(np.any(diag > 0, axis=tuple(range(diag.ndim - 1))))
    C = np.zeros(P_pred[1:].shape)
    sub = np.ix_(live, live)
    # P_pred symmetric: C = (P_pred⁻¹ F P)ᵀ, one batched solve
    C[(..., *sub)] = np.swapaxes(np.linalg.solve(P_pred[1:][(..., *sub)], FP[(..., *sub)]), -1, -2)
    return C


def rts_smooth(x_filt, P_filt, x_pred, P_pred, F, *, compiled: bool = True):
    """RTS smoother of a linear Kalman filter's results (module docstring).

    Parameters
    ----------
    x_filt : (N, …, n) array_like
        Filtered means x_{k|k}; axes between the first and the last are batch axes (e.g. one
        filter per navigation axis).
    P_filt : (N, …, n, n) array_like
        Filtered covariances.
    x_pred, P_pred : (N, …, n), (N, …, n, n) array_like
        Predictions x_{k|k−1}, P_{k|k−1} (index 0 unused).
    F : (N, …, n, n) array_like
        Transition from sample k−1 to k (index 0 unused).
    compiled : bool
        Run the backward pass compiled (:mod:`imulib._smoothing_compiled`, numba) or as the
        Python loop below it (the readable reference; the two agree to rounding).

    Returns
    -------
    x_smooth, P_smooth : ndarray
        x_{k|N} and P_{k|N}, shaped as the inputs; the last sample equals the filter's.
    """
    x_filt, x_pred = np.asarray(x_filt, float), np.asarray(x_pred, float)
    P_filt, P_pred = np.asarray(P_filt, float), np.asarray(P_pred, float)
    C = smoother_gains(P_filt, P_pred, F)
    x_s, P_s = x_filt.copy(), P_filt.copy()
    if compiled:
        from ._smoothing_compiled import rts_backward  # lazy: numba only where it runs

        N = x_s.shape[0]  # (N, …, n) as (N, B, n): B filters side by side
        flat = [np.array(a, float, order="C").reshape(N - i, -1, *a.shape[-d:])
                for a, i, d in ((x_s, 0, 1), (P_s, 0, 2), (x_pred, 0, 1), (P_pred, 0, 2),
                                (np.broadcast_to(C, P_pred[1:].shape), 1, 2))]  # fmt: skip
        rts_backward(*flat)
        return flat[0].reshape(x_s.shape), flat[1].reshape(P_s.shape)
    for k in range(len(x_filt) - 2, -1, -1):
        x_s[k] += (C[k] @ (x_s[k + 1] - x_pred[k + 1])[..., None])[..., 0]
        P_s[k] += C[k] @ (P_s[k + 1] - P_pred[k + 1]) @ np.swapaxes(C[k], -1, -2)
    return x_s, P_s


#: Log(q), the rotation vector of a unit quaternion: :func:`imulib.quaternion.log`.
quat_log = quaternion.log


def smooth_attitude(att, *, compiled: bool = True):
    """Fixed-interval smoother of an :func:`imulib.attitude.attitude_ekf` run.

    The run must have been made with ``keep_prior=True`` (its predictions and transitions).
    Returns an :class:`imulib.attitude.AttitudeResult` of the same shape whose q, biases and
    P are the smoothed ones (NIS and gate flags are the filter's). ``compiled``: the backward
    pass compiled (:mod:`imulib._smoothing_compiled`) or the Python reference loop.
    """
    if att.q_prior is None:
        raise ValueError("the attitude run has no stored predictions: run it with keep_prior=True")
    C = smoother_gains(att.P, att.P_prior, att.F)
    q_s, b_s, beta_s = att.q.copy(), att.bias.copy(), att.accel_bias.copy()
    M_s, P_s = att.accel_scale.copy(), att.P.copy()
    if compiled:
        from ._smoothing_compiled import attitude_backward  # lazy: numba only where it runs

        arrays = [q_s, b_s, beta_s, M_s, P_s, att.q_prior, att.bias, att.accel_bias,
                  att.accel_scale, att.P_prior, C]  # fmt: skip
        attitude_backward(*(np.array(a, float, order="C") if i > 4 else a
                            for i, a in enumerate(arrays)))  # fmt: skip
    else:
        _smooth_attitude_reference(att, C, q_s, b_s, beta_s, M_s, P_s)
    return dataclasses.replace(att, q=q_s, bias=b_s, accel_bias=beta_s, accel_scale=M_s, P=P_s)


def _smooth_attitude_reference(att, C, q_s, b_s, beta_s, M_s, P_s):
    """The backward pass of :func:`smooth_attitude` as a Python loop, in place of q_s … P_s."""
    n_states = P_s.shape[1]
    # rotation part of x_{k+1|N} ⊖ x_{k+1|k}; the prediction keeps b, β and M
    conj = quaternion.conjugate(att.q_prior)
    d = np.empty(n_states)
    for k in range(len(q_s) - 2, -1, -1):
        d[:3] = quaternion.log(quaternion.multiply_single(conj[k + 1], q_s[k + 1]))
        d[3:6] = b_s[k + 1] - att.bias[k]
        d[6:9] = beta_s[k + 1] - att.accel_bias[k]
        if n_states > 9:
            d[9:] = (M_s[k + 1] - att.accel_scale[k]).ravel()
        dx = C[k] @ d
        q = quaternion.multiply_single(q_s[k], quaternion.exp_single(dx[:3]))
        q_s[k] = q / np.linalg.norm(q)
        b_s[k] += dx[3:6]
        beta_s[k] += dx[6:9]
        if n_states > 9:
            M_s[k] += dx[9:].reshape(3, 3)
        P_s[k] += C[k] @ (P_s[k + 1] - att.P_prior[k + 1]) @ C[k].T
