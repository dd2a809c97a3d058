"""imulib.kalman.core, the one predict/update under every filter, against textbook loops.

The references below are written out the way Bar-Shalom et al. (2001, §5.2.4) print the
filter, one filter and one step at a time, with a linear solve for the gain; the core must give
the same numbers to rounding (1e-12 of each quantity's largest value).
"""

import math

import numpy as np
import pytest

from imulib import navigation
from imulib.kalman import core

RTOL = 1e-12


def _close(actual, expected, rtol=RTOL):
    expected = np.asarray(expected)
    np.testing.assert_allclose(actual, expected, rtol=0, atol=rtol * np.abs(expected).max())


def _textbook_update(x, P, z, H, R):
    """Bar-Shalom et al. 2001, eqs. 5.2.3-11 to 5.2.3-15 and 5.2.3-18 (Joseph), one filter."""
    S = H @ P @ H.T + R
    K = np.linalg.solve(S, H @ P).T  # P Hᵀ S⁻¹ (S and P symmetric)
    nu = z - H @ x
    A = np.eye(len(x)) - K @ H
    return x + K @ nu, A @ P @ A.T + K @ R @ K.T, float(nu @ np.linalg.solve(S, nu))


def _random_spd(rng, n, scale=1.0):
    A = rng.normal(size=(n, n))
    return scale * (A @ A.T + n * np.eye(n))


def test_predict_and_update_with_time_varying_F_and_Q_equal_the_textbook():
    rng = np.random.default_rng(1)
    n, m = 4, 2
    H, R, I = rng.normal(size=(m, n)), _random_spd(rng, m, 0.1), np.eye(n)
    x, P = np.zeros(n), np.eye(n)
    x_ref, P_ref = x.copy(), P.copy()
    for _ in range(300):
        F = np.eye(n) + 0.05 * rng.normal(size=(n, n))  # a new F and Q every step
        Q = _random_spd(rng, n, 1e-3)
        z = rng.normal(size=m)
        x_prior, P_prior = core.predict(x, P, F, Q)
        x, P, K, S, nu, nis = core.update(x_prior, P_prior, z, H, R, I)
        x_ref, P_ref = F @ x_ref, F @ P_ref @ F.T + Q
        _close(S, H @ P_ref @ H.T + R)
        _close(nu, z - H @ x_ref)
        x_ref, P_ref, nis_ref = _textbook_update(x_ref, P_ref, z, H, R)
        _close(x, x_ref)
        _close(P, P_ref)
        assert nis == pytest.approx(nis_ref, rel=1e-11)
        np.testing.assert_array_equal(P, P.T)  # symmetrised every step


def test_rows_with_their_own_covariance_are_separate_filters():
    # The Wiener filter's axes: x (A, n), P (A, n, n) with a shared scalar measurement model.
    rng = np.random.default_rng(2)
    A, n = 5, 4
    x, P = rng.normal(size=(A, n)), np.stack([_random_spd(rng, n) for _ in range(A)])
    H, R, I = np.array([[0.0, 0.0, 1.0, 1.0]]), np.array([[0.09]]), np.eye(n)
    z = rng.normal(size=(A, 1))
    x_new, P_new, K, S, nu, nis = core.update(x, P, z, H, R, I)
    assert x_new.shape == (A, n) and P_new.shape == (A, n, n) and nis.shape == (A,)
    for a in range(A):
        x_ref, P_ref, nis_ref = _textbook_update(x[a], P[a], z[a], H, R)
        _close(x_new[a], x_ref)
        _close(P_new[a], P_ref)
        assert nis[a] == pytest.approx(nis_ref, rel=1e-12)


def test_rows_sharing_one_covariance_are_runs_with_one_gain():
    rng = np.random.default_rng(3)
    n, m, runs = 3, 2, 6
    P, H, R, I = _random_spd(rng, n), rng.normal(size=(m, n)), _random_spd(rng, m), np.eye(n)
    x, z = rng.normal(size=(runs, n)), rng.normal(size=(runs, m))
    x_new, P_new, *_, nis = core.update(x, P, z, H, R, I)
    for r in range(runs):
        x_ref, P_ref, nis_ref = _textbook_update(x[r], P, z[r], H, R)
        _close(x_new[r], x_ref)
        _close(P_new, P_ref)
        assert nis[r] == pytest.approx(nis_ref, rel=1e-12)


def test_a_zero_velocity_pseudo_measurement_has_the_scalar_closed_form():
    # z = 0 = v + w, w ~ N(0, r): v⁺ = v r / (P_vv + r), P_vv⁺ = P_vv r / (P_vv + r), and the
    # position moves by −P_pv v / (P_vv + r) (the scalar Kalman filter, Bar-Shalom §5.2.4).
    x, P = (
        np.array([2.0, 0.3, -0.1]),
        np.array([[4.0, 0.5, 0.1], [0.5, 0.25, 0.02], [0.1, 0.02, 1]]),
    )
    r = 0.005**2
    H = np.array([[0.0, 1.0, 0.0]])
    x_new, P_new, *_, nis = core.update(x, P, np.zeros(1), H, np.array([[r]]), np.eye(3))
    s = P[1, 1] + r
    assert x_new[1] == pytest.approx(0.3 * r / s, rel=1e-12)
    assert P_new[1, 1] == pytest.approx(P[1, 1] * r / s, rel=1e-9)
    assert x_new[0] == pytest.approx(2.0 - P[0, 1] * 0.3 / s, rel=1e-14)
    assert nis == pytest.approx(0.3**2 / s, rel=1e-14)


def test_innovation_gives_the_gate_the_updates_own_nis():
    rng = np.random.default_rng(4)
    x, P = rng.normal(size=(3, 4)), np.stack([_random_spd(rng, 4) for _ in range(3)])
    H, R, z = np.eye(4)[1:2], np.array([[0.01]]), np.zeros((3, 1))
    nu, S, nis = core.innovation(x, P, z, H, R)
    np.testing.assert_array_equal(nu[:, 0], -x[:, 1])
    _close(nis, x[:, 1] ** 2 / (P[:, 1, 1] + 0.01))
    _close(nis, core.update(x, P, z, H, R, np.eye(4))[5])


def test_correct_of_an_error_state_is_the_gain_times_the_innovation():
    # An EKF passes its own innovation (z − h(x̂)) and no state (its error state is 0).
    rng = np.random.default_rng(5)
    P, H, R = _random_spd(rng, 9), rng.normal(size=(3, 9)), 4.0 * np.eye(3)
    nu = rng.normal(size=3)
    dx, P_new, K, S, nis = core.correct(None, P, nu, H, R, np.eye(9))
    x_ref, P_ref, nis_ref = _textbook_update(np.zeros(9), P, nu, H, R)
    _close(dx, x_ref)
    _close(P_new, P_ref)
    assert nis == pytest.approx(nis_ref, rel=1e-12)


def _textbook_wiener(t, a, leak, tau, q, r_a, still, r_v, r_acc, gate):
    """wiener_position written out for one axis at a time: thesis eqs. 4.29 and 4.31 with
    the Gauss–Markov leaked-gravity state, the acceleration update, the gated ZUPT."""
    N, A = a.shape
    xs, Ps, zupt = np.empty((N, A, 4)), np.empty((N, A, 4, 4)), still.copy()
    x = np.zeros((A, 4))
    P = np.zeros((A, 4, 4))
    P[:, 0, 0] = P[:, 1, 1] = 1e-6
    P[:, 2, 2] = r_a
    P[:, 3, 3] = leak[0] ** 2
    H_a, H_v, H_acc = np.array([[0, 0, 1.0, 1]]), np.eye(4)[1:2], np.eye(4)[2:3]
    for k in range(N):
        if k:
            d = t[k] - t[k - 1]
            phi = math.exp(-d / tau)
            F = np.array([[1, d, d * d / 2, 0], [0, 1, d, 0], [0, 0, 1, 0], [0, 0, 0, phi]])
            for i in range(A):
                Q = np.zeros((4, 4))
                Q[:3, :3] = q * np.array([[d**5 / 20, d**4 / 8, d**3 / 6],
                                          [d**4 / 8, d**3 / 3, d**2 / 2],
                                          [d**3 / 6, d**2 / 2, d]])  # fmt: skip
                Q[3, 3] = max(leak[k, i] ** 2 - phi**2 * leak[k - 1, i] ** 2,
                              (1 - phi**2) * leak[k, i] ** 2)  # fmt: skip
                x[i], P[i] = F @ x[i], F @ P[i] @ F.T + Q
        for i in range(A):
            x[i], P[i], _ = _textbook_update(x[i], P[i], a[k, i : i + 1], H_a, [[r_a]])
        if still[k] and t[k] >= t[0] + 0.5:
            zupt[k] = sum(x[i, 1] ** 2 / (P[i, 1, 1] + r_v) for i in range(A)) <= gate
        if zupt[k]:
            for i in range(A):
                x[i], P[i], _ = _textbook_update(x[i], P[i], np.zeros(1), H_v, [[r_v]])
                x[i], P[i], _ = _textbook_update(x[i], P[i], np.zeros(1), H_acc, [[r_acc]])
        xs[k], Ps[k] = x, P
    return xs, Ps, zupt


def _glide():
    """Irregular steps; there and back between 2 and 3 s (at rest again at 4-5 s: ZUPTs pass),
    then a glide at constant speed from 6 s that the detector calls still at 7-7.5 s (the gate
    refuses it). Returns t, a, leak σ, still."""
    rng = np.random.default_rng(6)
    t = np.concatenate([[0.0], np.cumsum(rng.uniform(0.005, 0.03, 600))])
    push = np.where((t > 2.0) & (t < 2.5), 1.0, 0.0) - np.where((t > 2.5) & (t < 3.0), 1.0, 0.0)
    push += np.where((t > 5.5) & (t < 6.0), 1.0, 0.0)
    a = 0.05 * rng.normal(size=(t.size, 3)) + push[:, None] * [0.4, -0.2, 0.1]
    leak = 0.02 + 0.01 * np.abs(np.sin(t))[:, None] * [1.0, 2.0, 0.5]
    still = (t < 1.0) | ((t > 4.0) & (t < 5.0)) | ((t > 7.0) & (t < 7.5))
    return t, a, leak, still


def test_wiener_position_equals_the_textbook_loop_with_zupts_and_a_gate():
    t, a, leak, still = _glide()
    pos = navigation.wiener_position(
        t,
        a,
        leak_std=leak,
        still=still,
        zupt_gate=16.27,
        keep_prior=True,
        jerk_psd=0.8,
        accel_noise=0.05,
    )
    xs, Ps, zupt = _textbook_wiener(t, a, leak, 200.0, 0.8, 0.05**2, still, 0.005**2, 0.1**2, 16.27)
    np.testing.assert_array_equal(pos.zupt, zupt)
    assert pos.zupt[(t > 4.0) & (t < 5.0)].any() and pos.zupt_rejected[t > 7.0].any()  # both ways
    for i in range(4):  # each state on its own scale (m, m/s, m/s², m/s²)
        _close(pos.x[:, :, i], xs[:, :, i])
    _close(pos.P, Ps)


@pytest.mark.parametrize("n, m", [(4, 1), (9, 3), (18, 3), (18, 1), (6, 2)])
def test_the_compiled_core_is_the_numpy_core(n, m):
    # kalman._core_compiled (plain loops, for the EKFs' compiled per-sample recursions) against
    # kalman.core (NumPy), on random symmetric positive definite P, R and dense F, Q, H
    from imulib.kalman import _core_compiled

    rng = np.random.default_rng(n * 10 + m)
    for _ in range(20):
        A, B = rng.normal(size=(n, n)), rng.normal(size=(m, m))
        P, R = A @ A.T + 0.1 * np.eye(n), B @ B.T + 0.1 * np.eye(m)
        F, Q, H = rng.normal(size=(n, n)), np.diag(rng.uniform(0, 1, n)), rng.normal(size=(m, n))
        nu = rng.normal(size=m)
        _close(_core_compiled.propagate(P, F, Q), core.propagate(P, F, Q))
        dx, P_new, nis = _core_compiled.correct(P, nu, H, R)
        dx_ref, P_ref, _, _, nis_ref = core.correct(None, P, nu, H, R, np.eye(n))
        _close(dx, dx_ref)
        _close(P_new, P_ref)
        assert nis == pytest.approx(float(nis_ref), rel=RTOL)
        np.testing.assert_array_equal(P_new, P_new.T)  # symmetrised, as the NumPy core


@pytest.mark.parametrize("gate", [16.27, None])
@pytest.mark.parametrize("keep_prior", [True, False])
def test_the_compiled_wiener_position_is_the_reference_loop(gate, keep_prior):
    # navigation._wiener_compiled (numba) against wiener_position(..., compiled=False), the
    # Python loop over kalman.core checked against the textbook above, on the same
    # synthetic glide, and on a robot record's navigation-frame acceleration (imulib track)
    import imulib
    from imulib import attitude, columns, datasets, tracking, zupt

    t, a, leak, still = _glide()
    df = imulib.read_log(datasets.path("robot-mpu9150-path1"), "robot-mat", sensor="MPU9150")
    t_r = df["t_s"].to_numpy()
    w, f = df[list(columns.GYRO)].to_numpy(), df[list(columns.ACCEL)].to_numpy()
    att = attitude.attitude_ekf(t_r, w, f, **tracking.ATTITUDE_DEFAULTS)
    cases = [
        (t, a, {"leak_std": leak, "still": still, "jerk_psd": 0.8, "accel_noise": 0.05}),
        (t_r, navigation.nav_acceleration(att, f),
         {"leak_std": navigation.leaked_gravity_std(att), "still": zupt.detect_still(t_r, w, f)}),
    ]  # fmt: skip
    for time_s, accel, options in cases:
        fast, slow = (
            navigation.wiener_position(
                time_s, accel, zupt_gate=gate, keep_prior=keep_prior, compiled=c, **options
            )  # fmt: skip
            for c in (True, False)
        )
        np.testing.assert_array_equal(fast.zupt, slow.zupt)
        np.testing.assert_array_equal(fast.zupt_rejected, slow.zupt_rejected)
        assert slow.zupt.any()
        if time_s is t:  # the glide: the gate refuses its ZUPTs
            assert slow.zupt_rejected.any() == (gate is not None)
        for i in range(4):
            _close(fast.x[:, :, i], slow.x[:, :, i])
            _close(fast.std[:, :, i], slow.std[:, :, i])
        _close(fast.nis, slow.nis)
        if keep_prior:
            for name in ("P", "x_prior", "P_prior", "F"):
                _close(getattr(fast, name), getattr(slow, name))
