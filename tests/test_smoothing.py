"""The RTS smoother: against the batch least-squares solution, and on the attitude EKF."""

import numpy as np
import pytest

from imulib import attitude, navigation, smoothing
from imulib.sensors import STANDARD_GRAVITY_MPS2 as G


def _kalman(F, Q, H, R, m0, P0, z):
    """A plain Kalman filter that keeps its predictions (the smoother's input)."""
    n = len(z)
    d = m0.size
    xf, Pf, xp, Pp = np.empty((n, d)), np.empty((n, d, d)), np.empty((n, d)), np.empty((n, d, d))
    x, P = m0, P0
    for k in range(n):
        if k:
            x, P = F @ x, F @ P @ F.T + Q
        xp[k], Pp[k] = x, P
        S = H @ P @ H.T + R
        K = P @ H.T @ np.linalg.inv(S)
        x, P = x + K @ (z[k] - H @ x), (np.eye(d) - K @ H) @ P
        xf[k], Pf[k] = x, P
    return xf, Pf, xp, Pp


def _batch_solution(F, Q, H, R, m0, P0, z):
    """All states at once: the minimiser of the quadratic form of the joint Gaussian
    (information form, Bar-Shalom et al. 2001, §8.6), and the inverse of its Hessian."""
    n, d = len(z), m0.size
    rows, weights, targets = [], [], []

    def block(k, A):
        row = np.zeros((A.shape[0], n * d))
        row[:, k * d : (k + 1) * d] = A
        return row

    rows.append(block(0, np.eye(d)))
    weights.append(np.linalg.inv(P0))
    targets.append(m0)
    for k in range(1, n):  # x_k - F x_{k-1} ~ N(0, Q)
        rows.append(block(k, np.eye(d)) - block(k - 1, F))
        weights.append(np.linalg.inv(Q))
        targets.append(np.zeros(d))
    for k in range(n):  # z_k - H x_k ~ N(0, R)
        rows.append(block(k, H))
        weights.append(np.linalg.inv(R))
        targets.append(z[k])
    info = sum(A.T @ W @ A for A, W in zip(rows, weights, strict=True))
    vec = sum(A.T @ W @ y for A, W, y in zip(rows, weights, targets, strict=True))
    cov = np.linalg.inv(info)
    return (cov @ vec).reshape(n, d), cov


def test_rts_equals_the_batch_least_squares_solution_of_a_linear_model():
    rng = np.random.default_rng(11)
    dt = 0.1
    F = np.array([[1.0, dt, dt**2 / 2], [0.0, 1.0, dt], [0.0, 0.0, 1.0]])
    Q = 0.3 * np.array(
        [[dt**5 / 20, dt**4 / 8, dt**3 / 6], [dt**4 / 8, dt**3 / 3, dt**2 / 2],
         [dt**3 / 6, dt**2 / 2, dt]]
    )  # fmt: skip
    H = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    R = np.diag([0.05, 0.2])
    m0, P0 = np.array([0.1, -0.2, 0.0]), np.diag([1.0, 0.5, 0.3])
    z = rng.normal(size=(40, 2))
    xf, Pf, xp, Pp = _kalman(F, Q, H, R, m0, P0, z)
    Fs = np.broadcast_to(F, (40, 3, 3))
    xs, Ps = smoothing.rts_smooth(xf, Pf, xp, Pp, Fs)
    x_batch, cov = _batch_solution(F, Q, H, R, m0, P0, z)
    np.testing.assert_allclose(xs, x_batch, rtol=1e-9, atol=1e-10)
    for k in range(40):
        np.testing.assert_allclose(Ps[k], cov[3 * k : 3 * k + 3, 3 * k : 3 * k + 3], atol=1e-10)
    # the last sample is the filter's; every smoothed variance is at most the filtered one
    np.testing.assert_array_equal(xs[-1], xf[-1])
    assert (np.diagonal(Ps, axis1=1, axis2=2) <= np.diagonal(Pf, axis1=1, axis2=2) + 1e-15).all()


def test_rts_batch_axes_are_independent_filters():
    # Two axes in one call give what each gives alone.
    rng = np.random.default_rng(3)
    F = np.array([[1.0, 0.1], [0.0, 1.0]])
    Q, H, R = np.diag([1e-4, 1e-2]), np.array([[1.0, 0.0]]), np.array([[0.1]])
    runs = [_kalman(F, Q, H, R, np.zeros(2), np.eye(2), rng.normal(size=(25, 1))) for _ in "ab"]
    Fs = np.broadcast_to(F, (25, 1, 2, 2))
    stacked = [np.stack([r[i] for r in runs], axis=1) for i in range(4)]
    xs, Ps = smoothing.rts_smooth(*stacked, Fs)
    for j, r in enumerate(runs):
        x1, P1 = smoothing.rts_smooth(*r, Fs[:, 0])
        np.testing.assert_allclose(xs[:, j], x1, rtol=1e-12)
        np.testing.assert_allclose(Ps[:, j], P1, rtol=1e-12)


def test_quat_log_inverts_quat_exp():
    rng = np.random.default_rng(4)
    v = rng.normal(size=(50, 3))
    v *= (rng.uniform(0, np.pi - 1e-3, 50) / np.linalg.norm(v, axis=1))[:, None]
    np.testing.assert_allclose(smoothing.quat_log(attitude.quat_exp(v)), v, atol=1e-12)
    np.testing.assert_allclose(smoothing.quat_log(-attitude.quat_exp(v)), v, atol=1e-12)


def _rotating_record(seed, n=3000, dt=0.01):
    """A sensor turning about changing axes, with gyro noise and bias and a noisy accelerometer."""
    rng = np.random.default_rng(seed)
    t = np.arange(n) * dt
    w_true = 0.6 * np.column_stack([np.sin(0.7 * t), np.cos(0.45 * t), 0.5 * np.sin(0.3 * t + 1.0)])
    q = np.empty((n, 4))
    q[0] = [1.0, 0.0, 0.0, 0.0]
    for k in range(1, n):
        q[k] = attitude.quat_multiply(q[k - 1], attitude.quat_exp(w_true[k - 1] * dt))
    f = np.einsum("nji,j->ni", attitude.quat_to_matrix(q), [0.0, 0.0, G])
    gyro = w_true + [0.01, -0.005, 0.008] + 0.003 / np.sqrt(dt) * rng.normal(size=(n, 3))
    return t, q, gyro, f + 0.3 * rng.normal(size=(n, 3))


def test_smoothed_attitude_is_more_accurate_and_its_sigma_is_honest():
    # Simulated with the filter's own noise model: the smoothed tilt error is smaller than the
    # filtered one, and its tilt NEES (2 degrees of freedom per sample) stays near 2 over the
    # record (time-averaged, one run: 0.5–4 covers the correlation of the error in time).
    t, q_true, gyro, f = _rotating_record(21)
    kw = dict(gyro_noise=0.003, bias_walk=1e-6, accel_noise=0.3, q0=q_true[0], keep_prior=True)
    att = attitude.attitude_ekf(t, gyro, f, **kw)
    smooth = smoothing.smooth_attitude(att)
    rms = [
        np.sqrt(np.mean(np.sum(attitude.tilt_error(r.q, q_true) ** 2, axis=1)))
        for r in (att, smooth)
    ]
    assert rms[1] < 0.7 * rms[0]
    e = attitude.tilt_error(smooth.q, q_true)
    nees = np.einsum("ni,nij,nj->n", e, np.linalg.inv(smooth.tilt_cov()), e)
    assert 0.5 * 2 < nees[100:].mean() < 4 * 2
    assert (smooth.tilt_std() <= att.tilt_std() + 1e-12).all()
    np.testing.assert_array_equal(smooth.q[-1], att.q[-1])
    # the bias is recovered from both ends of the record: better at the start than the filter's
    assert np.linalg.norm(smooth.bias[50] - [0.01, -0.005, 0.008]) < np.linalg.norm(
        att.bias[50] - [0.01, -0.005, 0.008]
    )


def test_smoother_needs_the_filters_predictions():
    t, _, gyro, f = _rotating_record(1, n=50)
    with pytest.raises(ValueError, match="keep_prior"):
        smoothing.smooth_attitude(attitude.attitude_ekf(t, gyro, f))
    pos = navigation.wiener_position(t, np.zeros((50, 3)))
    with pytest.raises(ValueError, match="keep_prior"):
        navigation.smooth_position(pos)


def test_smoothed_position_between_two_stops_is_tighter_than_the_filtered():
    # Rest, a push back and forth, rest: the ZUPTs at the second rest reach back.
    t = np.arange(0, 6, 0.01)
    a = np.zeros((t.size, 3))
    a[(t > 1) & (t < 2), 0] = 0.5
    a[(t > 2) & (t < 3), 0] = -0.5
    still = (t < 1) | (t > 3.2)
    rng = np.random.default_rng(2)
    pos = navigation.wiener_position(
        t, a + 0.05 * rng.normal(size=a.shape), still=still, accel_noise=0.05, keep_prior=True
    )
    smooth = navigation.smooth_position(pos)
    mid = np.searchsorted(t, 2.5)
    # velocity σ mid-push: measured 4.2 against 7.3 mm/s
    assert (smooth.std[mid, :, 1] < 0.7 * pos.std[mid, :, 1]).all()
    np.testing.assert_allclose(smooth.x[-1], pos.x[-1])
    true_x = 0.25 * 1.0  # closed form: 0.5·0.5·1² up, then decelerated over the same second
    assert smooth.position[mid, 0] == pytest.approx(true_x * 1.75, abs=0.05)


@pytest.mark.parametrize("accel_scale_std", [0.0, 0.02])
def test_the_compiled_smoothers_are_the_reference_loops(accel_scale_std):
    # smoothing's compiled backward passes (numba) against their Python loops (compiled=False),
    # on a robot record (MPU9150 path 1, imulib track's settings, 9 and 18 states) and its
    # position filter with ZUPTs; 1e-12 of each array's largest value
    import imulib
    from imulib import columns, datasets, tracking, zupt

    df = imulib.read_log(datasets.path("robot-mpu9150-path1"), "robot-mat", sensor="MPU9150")
    t = df["t_s"].to_numpy()
    w, f = df[list(columns.GYRO)].to_numpy(), df[list(columns.ACCEL)].to_numpy()
    options = tracking.ATTITUDE_DEFAULTS | {"accel_scale_std": accel_scale_std}
    att = attitude.attitude_ekf(t, w, f, keep_prior=True, **options)
    fast, slow = (smoothing.smooth_attitude(att, compiled=c) for c in (True, False))
    for name in ("q", "bias", "accel_bias", "accel_scale", "P"):
        a, b = getattr(fast, name), getattr(slow, name)
        assert np.abs(a - b).max() <= 1e-12 * np.abs(b).max(), name
    assert np.abs(slow.q - att.q).max() > 1e-3  # the smoother did move the estimate
    pos = navigation.wiener_position(
        t, navigation.nav_acceleration(att, f), leak_std=navigation.leaked_gravity_std(att),
        still=zupt.detect_still(t, w, f), keep_prior=True,
    )  # fmt: skip
    fast, slow = (smoothing.rts_smooth(pos.x, pos.P, pos.x_prior, pos.P_prior, pos.F, compiled=c)
                  for c in (True, False))  # fmt: skip
    for a, b in zip(fast, slow, strict=True):
        assert np.abs(a - b).max() <= 1e-12 * np.abs(b).max()
