"""The attitude error-state EKF: closed forms, and an independent filterpy implementation."""

import numpy as np
import pytest
from filterpy.kalman import KalmanFilter

from imulib import tracking
from imulib.attitude import (
    accel_model,
    attitude_ekf,
    propagate,
    quat_exp,
    quat_multiply,
    quat_to_matrix,
    tilt_angle,
    tilt_error,
)
from imulib.sensors import STANDARD_GRAVITY_MPS2 as G


def test_pure_rotation_at_constant_rate_matches_the_closed_form():
    # Closed form: constant body rate w about z for time T is the rotation Exp(w T)
    # (Sola 2017, eq. 101). Irregular steps, no accelerometer information about yaw.
    rng = np.random.default_rng(1)
    t = np.cumsum(rng.uniform(0.002, 0.04, 2000))
    t -= t[0]
    w = np.array([0.0, 0.0, 0.7])
    gyro = np.tile(w, (t.size, 1))
    accel = np.tile([0.0, 0.0, G], (t.size, 1))
    res = attitude_ekf(t, gyro, accel, bias0_std=1e-9, bias_walk=0.0)
    expected = quat_exp(w * t[-1])
    # same rotation up to sign: |<q, q_expected>| = 1 within float rounding of 2000 steps
    assert abs(res.q[-1] @ expected) == pytest.approx(1.0, abs=1e-10)
    # heading is unobservable: its sigma grows like sigma_g sqrt(t) (random walk)
    hs = res.heading_std()
    assert hs[-1] == pytest.approx(0.04 * np.sqrt(t[-1]), rel=0.02)
    # a scale/misalignment sigma s adds (s |w|)^2 to the angle noise while turning
    res = attitude_ekf(t, gyro, accel, bias0_std=1e-9, bias_walk=0.0, gyro_scale_std=0.05)
    expected = np.sqrt(0.04**2 + (0.05 * 0.7) ** 2) * np.sqrt(t[-1])
    assert res.heading_std()[-1] == pytest.approx(expected, rel=0.02)


@pytest.mark.parametrize("roll_deg", [10.0, -35.0, 80.0])
def test_static_tilt_converges_to_the_true_tilt_and_horizontal_bias(roll_deg):
    # A still sensor rolled by phi reads f = R^T [0, 0, g]; start the filter level (q0 = 1)
    # with a 30 deg sigma: it must find the tilt (to 0.05 deg) and the x/y gyro bias.
    q_true = quat_exp([np.deg2rad(roll_deg), 0.0, 0.0])
    f = quat_to_matrix(q_true).T @ [0, 0, G]
    bias = np.array([0.01, -0.02, 0.005])
    t = np.arange(3000) * 0.01
    res = attitude_ekf(
        t, np.tile(bias, (t.size, 1)), np.tile(f, (t.size, 1)),
        q0=[1, 0, 0, 0], tilt0_std=np.deg2rad(30), accel_noise=0.05, gyro_noise=1e-3,
        bias0_std=0.05,
    )  # fmt: skip
    err = np.degrees(np.linalg.norm(tilt_error(res.q[-1:], q_true[None]), axis=1))[0]
    assert err < 0.05
    # Bias about the gravity axis is not observable from the accelerometer; the other two are.
    up = quat_to_matrix(q_true).T @ [0, 0, 1]  # gravity direction in sensor axes
    b_perp = res.bias[-1] - (res.bias[-1] @ up) * up
    np.testing.assert_allclose(b_perp, bias - (bias @ up) * up, atol=2e-4)
    assert np.sqrt(up @ res.P[-1, 3:6, 3:6] @ up) > 0.5 * 0.05  # stays near its prior sigma


@pytest.mark.parametrize("with_scale", [False, True])
def test_jacobians_against_finite_differences(with_scale):
    rng = np.random.default_rng(2)
    q = quat_exp(rng.normal(size=3))
    beta = rng.normal(scale=0.2, size=3)
    M = rng.normal(scale=0.03, size=(3, 3)) if with_scale else None
    h0, H = accel_model(q, G, beta, M)
    assert H.shape == (3, 18 if with_scale else 9)
    eps = 1e-7
    for i in range(3):
        d = np.zeros(3)
        d[i] = eps
        h1, _ = accel_model(quat_multiply(q, quat_exp(d)), G, beta, M)
        np.testing.assert_allclose((h1 - h0) / eps, H[:, i], atol=1e-5)
        h1, _ = accel_model(q, G, beta + d, M)
        np.testing.assert_allclose((h1 - h0) / eps, H[:, 6 + i], atol=1e-5)
    if with_scale:
        for j in range(9):
            dM = np.zeros(9)
            dM[j] = eps
            h1, _ = accel_model(q, G, beta, M + dM.reshape(3, 3))
            np.testing.assert_allclose((h1 - h0) / eps, H[:, 9 + j], atol=1e-5)


@pytest.mark.parametrize("accel_scale_std", [0.0, 0.02])
def test_one_step_filter_equals_filterpy_driven_with_the_same_model(accel_scale_std):
    # filterpy's linear KalmanFilter on the error state, given F, Q from propagate() and H
    # from accel_model(), must give the same covariance and correction as attitude_ekf
    # (9 states, and 18 with the accelerometer scale/misalignment states).
    rng = np.random.default_rng(3)
    t = np.cumsum(rng.uniform(0.005, 0.03, 50))
    gyro = rng.normal(scale=0.5, size=(50, 3))
    accel = rng.normal(scale=0.3, size=(50, 3)) + [0, 0, G]
    opts = dict(gyro_noise=0.05, bias_walk=1e-3, accel_noise=0.8, accel_bias0_std=0.3,
                accel_bias_walk=1e-3, gyro_scale_std=0.02,
                accel_scale_std=accel_scale_std)  # fmt: skip
    res = attitude_ekf(t, gyro, accel, **opts)
    n = 18 if accel_scale_std else 9
    assert res.P.shape == (50, n, n)
    q, b, beta, P = res.q[0], res.bias[0], res.accel_bias[0], res.P[0]
    M = res.accel_scale[0] if accel_scale_std else None
    kf = KalmanFilter(dim_x=n, dim_z=3)
    for k in range(1, 50):
        q, b, _, F, Q = propagate(q, b, P, gyro[k - 1], t[k] - t[k - 1], 0.05, 1e-3, 1e-3, 0.02)
        h, H = accel_model(q, G, beta, M)
        kf.x, kf.P = np.zeros(n), P
        kf.predict(F=F, Q=Q)
        var = 0.8**2 + (np.linalg.norm(accel[k]) - G) ** 2
        kf.update(accel[k] - h, R=np.eye(3) * var, H=H)
        q = quat_multiply(q, quat_exp(kf.x[:3]))
        q /= np.linalg.norm(q)
        b, beta = b + kf.x[3:6], beta + kf.x[6:9]
        if M is not None:
            M = M + kf.x[9:].reshape(3, 3)
            np.testing.assert_allclose(M, res.accel_scale[k], atol=1e-12)
        P = kf.P
        np.testing.assert_allclose(abs(q @ res.q[k]), 1.0, atol=1e-12)
        np.testing.assert_allclose(b, res.bias[k], atol=1e-12)
        np.testing.assert_allclose(beta, res.accel_bias[k], atol=1e-12)
        np.testing.assert_allclose(P, res.P[k], rtol=1e-9, atol=1e-15)


def _true_orientation_and_gravity(gyro, dt):
    """The orientation that the body rates ``gyro`` (rad/s, held over each step ``dt``) produce
    from level, exactly, and gravity in sensor axes, R(q)ᵀ [0, 0, g]."""
    q = np.empty((len(gyro), 4))
    q[0] = [1.0, 0.0, 0.0, 0.0]
    for k in range(1, len(gyro)):
        q[k] = quat_multiply(q[k - 1], quat_exp(gyro[k - 1] * dt))
    return q, np.einsum("nji,j->ni", quat_to_matrix(q), [0.0, 0.0, G])


def test_accelerometer_bias_is_found_once_the_sensor_turns():
    # A sensor that rests, then turns 90 deg about x and rests again, with a constant
    # accelerometer bias beta. At rest alone beta cannot be told from a tilt (the first rest);
    # after the turn gravity lies along another sensor axis and beta is observable (thesis
    # eq. 3.3's bias, estimated on the fly): the filter must find it to 0.02 m/s^2 and the tilt
    # to 0.1 deg. Along the turn axis x, which gravity never crosses, beta_x and the pitch
    # stay confounded: its sigma is the combination of the two priors, 1/sigma^2 =
    # 1/0.5^2 + 1/(g sigma_tilt0)^2 (the 2 deg default tilt prior), within 2 %.
    beta = np.array([0.0, 0.3, -0.2])
    dt, rate = 0.01, np.deg2rad(45.0)
    t = np.arange(0, 30.0, dt)
    turning = (t >= 10.0) & (t < 12.0)
    gyro = np.where(turning[:, None], [rate, 0.0, 0.0], 0.0)
    q, gravity_sensor = _true_orientation_and_gravity(gyro, dt)
    accel = gravity_sensor + beta
    res = attitude_ekf(t, gyro, accel, accel_noise=0.05, gyro_noise=1e-4, bias_walk=0.0,
                       bias0_std=1e-6, accel_bias0_std=0.5)  # fmt: skip
    assert np.abs(res.accel_bias[-1, 1:] - beta[1:]).max() < 0.02
    combined = 1 / np.sqrt(1 / 0.5**2 + 1 / (G * np.deg2rad(2.0)) ** 2)
    assert np.sqrt(res.P[-1, 6, 6]) == pytest.approx(combined, rel=0.02)
    before = np.abs(res.accel_bias[int(9.0 / dt), 1:] - beta[1:]).max()
    assert before > 0.1  # during the first rest the bias hides in the tilt
    err = np.degrees(np.linalg.norm(tilt_error(res.q[-1:], q[-1:]), axis=1))[0]
    assert err < 0.1


def test_accelerometer_scale_and_misalignment_are_found_as_gravity_visits_the_axes():
    # Thesis eq. 3.3 in full, f_m = (I + M) f + beta, estimated on the fly: a sensor that
    # rests and turns by 90 deg about x and y in turn, so gravity visits +z, +y, -z, +x, ...
    # (the poses of chapter 2's multi-position calibration, with the attitude carried from
    # pose to pose by the gyro). The filter must find every entry of M to 0.002 and beta to
    # 0.01 m/s^2, each inside 3 of its own sigma, and the tilt to 0.05 deg. In the first rest
    # gravity lies along z, so the columns of M that multiply g_x, g_y are unobservable and
    # keep their prior sigma (to 0.1 %; no process noise moves them).
    beta = np.array([0.1, -0.2, 0.15])
    M = np.array([[0.02, 0.004, -0.006], [0.004, -0.015, 0.003], [-0.006, 0.003, 0.01]])
    dt, rate = 0.01, np.deg2rad(45.0)
    gyro = [np.zeros((500, 3))]
    for axis in (0, 1, 0, 1, 0, 0):
        turn = np.zeros((200, 3))
        turn[:, axis] = rate
        gyro += [turn, np.zeros((500, 3))]
    gyro = np.concatenate(gyro)
    t = np.arange(len(gyro)) * dt
    q, gravity_sensor = _true_orientation_and_gravity(gyro, dt)
    accel = gravity_sensor @ (np.eye(3) + M).T + beta
    res = attitude_ekf(t, gyro, accel, accel_noise=0.05, gyro_noise=1e-4, bias_walk=0.0,
                       bias0_std=1e-6, accel_bias0_std=0.5, accel_scale_std=0.03)  # fmt: skip
    err_M = res.accel_scale[-1] - M
    err_beta = res.accel_bias[-1] - beta
    assert np.abs(err_M).max() < 0.002 and np.abs(err_beta).max() < 0.01
    sigma = np.sqrt(np.diag(res.P[-1]))
    assert (np.abs(err_M.ravel()) < 3 * sigma[9:]).all()
    assert (np.abs(err_beta) < 3 * sigma[6:9]).all()
    err = np.degrees(np.linalg.norm(tilt_error(res.q[-1:], q[-1:]), axis=1))[0]
    assert err < 0.05
    first_rest = np.sqrt(np.diag(res.P[400])[9:]).reshape(3, 3)
    np.testing.assert_allclose(first_rest[:, :2], 0.03, rtol=1e-3)


def _still_level(duration_s=5.0, dt=0.01):
    t = np.arange(0.0, duration_s, dt)
    return t, np.zeros((t.size, 3)), np.tile([0.0, 0.0, G], (t.size, 1))


def _tilt_deg(q, q_true=(1.0, 0.0, 0.0, 0.0)):
    return np.degrees(np.linalg.norm(tilt_error(q[None], np.asarray(q_true)[None]), axis=1))[0]


def test_accelerometer_gate_skips_exactly_the_samples_beyond_it():
    # x-io Fusion's "acceleration rejection", in the EKF. A still, level sensor whose
    # accelerometer reads 30 deg off gravity for 0.5 s (a knock): with a 10 deg gate exactly
    # those samples are gated and their NIS is NaN; over them the attitude is the gyro's alone
    # (zero rate: unchanged, to rounding) and, with the bias known (prior 0), the covariance
    # follows P <- P + Q with F = I: its trace grows by 3 sigma_g^2 per second (closed form).
    # Without the gate the knock tilts the filter by more than a degree.
    t, gyro, accel = _still_level()
    knock = (t >= 2.0) & (t < 2.5)
    accel[knock] = G * np.array([np.sin(np.radians(30.0)), 0.0, np.cos(np.radians(30.0))])
    opts = dict(accel_noise=0.5, gyro_noise=1e-3, bias0_std=0.0, bias_walk=0.0)
    gated = attitude_ekf(t, gyro, accel, accel_gate_deg=10.0, **opts)
    np.testing.assert_array_equal(gated.accel_gated, knock)
    assert np.isnan(gated.nis[knock]).all() and np.isfinite(gated.nis[~knock]).all()
    before, last = np.flatnonzero(knock)[0] - 1, np.flatnonzero(knock)[-1]
    assert abs(gated.q[last] @ gated.q[before]) == pytest.approx(1.0, abs=1e-12)
    grow = np.trace(gated.P[last, :3, :3]) - np.trace(gated.P[before, :3, :3])
    assert grow == pytest.approx(3 * 1e-3**2 * (t[last] - t[before]), rel=1e-9)
    assert _tilt_deg(gated.q[last]) < 1e-6
    plain = attitude_ekf(t, gyro, accel, **opts)
    assert not plain.accel_gated.any() and _tilt_deg(plain.q[last]) > 1.0
    # the NIS verdict counts the updates made, not the gated samples
    v = tracking.nis_verdict(gated.nis, 3)
    assert v["mean_nis"] == pytest.approx(np.mean(gated.nis[~knock]))
    assert v["nis_bounds"] == tracking.nis_verdict(gated.nis[~knock], 3)["nis_bounds"]


def test_a_gate_never_recovers_from_an_error_larger_than_itself():
    # The price of a gate without a timeout (chapter 6, MPU6050RM3100 path 1): started 20 deg
    # off with a 10 deg gate, every update is gated and the error stays 20 deg; without the
    # gate the same start converges to the level attitude.
    t, gyro, accel = _still_level()
    opts = dict(q0=quat_exp([np.radians(20.0), 0.0, 0.0]), tilt0_std=np.radians(30.0),
                accel_noise=0.5, gyro_noise=1e-3, bias0_std=0.0, bias_walk=0.0)  # fmt: skip
    gated = attitude_ekf(t, gyro, accel, accel_gate_deg=10.0, **opts)
    assert gated.accel_gated.all()
    assert tracking.nis_verdict(gated.nis, 3)["fits"] is False  # nothing to judge, not a fit
    assert _tilt_deg(gated.q[-1]) == pytest.approx(20.0, abs=1e-9)
    assert _tilt_deg(attitude_ekf(t, gyro, accel, **opts).q[-1]) < 0.1


def test_bad_input_is_refused():
    with pytest.raises(ValueError, match="increasing"):
        attitude_ekf([0, 0], np.zeros((2, 3)), np.ones((2, 3)))
    with pytest.raises(ValueError, match="finite"):
        attitude_ekf([0, 1], np.full((2, 3), np.nan), np.ones((2, 3)))
    with pytest.raises(ValueError, match="accel_gate_deg"):
        attitude_ekf([0, 1], np.zeros((2, 3)), np.ones((2, 3)), accel_gate_deg=-1.0)


def test_tilt_angle_is_the_row_norm_of_the_tilt_error_and_ignores_heading():
    # Closed form: a turn θ about a horizontal axis tilts "up" by θ; a turn about z does not.
    # The tilt error's components are a rotation of a vector of length θ: same norm (1e-12).
    rng = np.random.default_rng(3)
    q_true = np.array([quat_exp(v) for v in rng.normal(0.0, 1.0, (50, 3))])
    tilt = np.deg2rad(10.0)
    q_tilted = np.array([quat_multiply(quat_exp([tilt, 0.0, 0.0]), q) for q in q_true])
    q_turned = np.array([quat_multiply(quat_exp([0.0, 0.0, 0.7]), q) for q in q_true])
    np.testing.assert_allclose(tilt_angle(q_tilted, q_true), tilt, rtol=1e-12)
    np.testing.assert_allclose(tilt_angle(q_turned, q_true), 0.0, atol=1e-12)
    np.testing.assert_allclose(
        tilt_angle(q_tilted, q_true), np.linalg.norm(tilt_error(q_tilted, q_true), axis=1),
        rtol=1e-12,
    )  # fmt: skip
