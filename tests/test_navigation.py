"""Gravity removal, the per-step Wiener model, ZUPT detection, calibration against a reference."""

import numpy as np
import pandas as pd
import pytest

from imulib import attitude, datasets, models, navigation
from imulib.reference_calibration import gyro_against_reference, mounting_change
from imulib.sensors import STANDARD_GRAVITY_MPS2 as G


@pytest.mark.parametrize("dt", [0.0024, 0.01, 0.0657])
def test_wiener_steps_equal_models_constant_acceleration(dt):
    # Thesis eqs. 4.29 and 4.31 (continuous form), as imulib.models builds them.
    F, Q = navigation.wiener_steps([dt], 0.7)
    m = models.constant_acceleration(dt, 0.7, 1.0, axes=1)
    np.testing.assert_allclose(F[0], m.F, rtol=1e-14)
    np.testing.assert_allclose(Q[0], m.Q, rtol=1e-12, atol=1e-30)


def test_constant_acceleration_is_integrated_exactly_with_irregular_steps():
    # Closed form x = a t^2 / 2 for a noise-free constant acceleration after a rest lead-in.
    rng = np.random.default_rng(5)
    t = np.concatenate([[0.0], np.cumsum(rng.uniform(0.002, 0.04, 800))])
    a = np.where(t[:, None] > 1.0, [0.2, -0.1, 0.05], 0.0)
    res = navigation.wiener_position(t, a, jerk_psd=1e-6, accel_noise=1e-4)
    moving = t - 1.0
    expected = 0.5 * np.array([0.2, -0.1, 0.05]) * moving[-1] ** 2
    np.testing.assert_allclose(res.position[-1], expected, rtol=0.01)
    assert (np.diff(res.position_std[200:, 0]) > 0).all()  # position is never measured


def _attitude(q, P, accel_bias=None, accel_scale=None):
    """An AttitudeResult with the given orientation and covariance, no filter behind it."""
    n = len(q)
    return attitude.AttitudeResult(
        t_s=np.zeros(n), q=q, bias=np.zeros((n, 3)), P=P, nis=np.zeros(n),
        accel_bias=np.zeros((n, 3)) if accel_bias is None else accel_bias,
        accel_scale=np.zeros((n, 3, 3)) if accel_scale is None else accel_scale, g_mps2=G,
    )  # fmt: skip


def test_nav_acceleration_removes_gravity_at_any_attitude():
    q = attitude.quat_exp([[0.3, -0.5, 1.1], [0.0, 0.0, 0.0]])
    f = np.einsum("nji,j->ni", attitude.quat_to_matrix(q), [0.0, 0.0, G])  # R^T g
    beta = np.tile([0.1, -0.2, 0.3], (2, 1))
    M = np.tile([[0.02, 0.005, -0.01], [0.003, -0.015, 0.0], [0.0, 0.01, 0.03]], (2, 1, 1))
    # the filter's accelerometer bias and scale/misalignment are removed before the rotation:
    # f_m = (I + M) f + beta (thesis eq. 3.3)
    att = _attitude(q, np.zeros((2, 9, 9)), accel_bias=beta)
    np.testing.assert_allclose(navigation.nav_acceleration(att, f + beta), 0.0, atol=1e-12)
    att = _attitude(q, np.zeros((2, 18, 18)), accel_bias=beta, accel_scale=M)
    f_m = np.einsum("nij,nj->ni", np.eye(3) + M, f) + beta
    np.testing.assert_allclose(navigation.nav_acceleration(att, f_m), 0.0, atol=1e-12)


def test_accel_error_cov_maps_scale_states_through_gravity():
    # With M estimated, the accelerometer's remaining error is dbeta + dM g_s, g_s = R^T g e_z.
    # A level sensor (g_s = [0, 0, g]) with sigma 0.01 on M_xz and M_yz and 0.05 m/s^2 on
    # beta_z: closed form diag((0.01 g)^2, (0.01 g)^2, 0.05^2), turned by the heading.
    q = attitude.quat_exp([[0.0, 0.0, 0.4]])
    P = np.zeros((1, 18, 18))
    P[0, 8, 8] = 0.05**2
    P[0, 9 + 2, 9 + 2] = P[0, 9 + 5, 9 + 5] = 0.01**2  # row-major: M_xz, M_yz
    R = attitude.quat_to_matrix(q)[0]
    expected = R @ np.diag([(0.01 * G) ** 2, (0.01 * G) ** 2, 0.05**2]) @ R.T
    np.testing.assert_allclose(_attitude(q, P).accel_error_cov_nav()[0], expected, atol=1e-15)
    # without the scale states it is the bias covariance alone
    P9 = P[:, :9, :9]
    np.testing.assert_allclose(_attitude(q, P9).accel_error_cov_nav(),
                               _attitude(q, P9).accel_bias_cov_nav())  # fmt: skip


def test_leaked_gravity_std_maps_each_tilt_axis_onto_the_other_horizontal_axis():
    # A rotation error dtheta (navigation frame) leaks dtheta x [0, 0, g] = g [dtheta_y,
    # -dtheta_x, 0]: a tilt sigma about nav x only must appear on the y axis, g * sigma * share,
    # and the vertical carries the scale-error term g * sigma_s (closed forms).
    q = attitude.quat_exp([[0.0, 0.0, 0.7]])  # any heading: the covariance is rotated to nav
    R = attitude.quat_to_matrix(q)[0]
    P = np.zeros((1, 9, 9))
    P[0, :3, :3] = R.T @ np.diag([0.01**2, 0.0, 0.0]) @ R  # sigma 0.01 rad about nav x
    att = _attitude(q, P)
    leak = navigation.leaked_gravity_std(att, tilt_fraction=0.5, scale_std=0.01, g_mps2=G)
    np.testing.assert_allclose(leak[0], [0.0, 0.5 * G * 0.01, 0.01 * G], atol=1e-12)


def test_detect_still_uses_time_windows():
    t = np.concatenate([np.arange(0, 1, 0.01), 1.0 + np.arange(0, 1, 0.05)])
    w = np.zeros((t.size, 3))
    w[(t > 0.5) & (t < 0.6)] = [0.0, 0.0, 0.5]
    f = np.tile([0.0, 0.0, G], (t.size, 1))
    still = navigation.detect_still(t, w, f, window_s=0.3, rest_s=0.3)
    assert not still[(t > 0.4) & (t < 0.7)].any()  # within half a window of the motion
    assert still[t > 0.8].all() and still[t < 0.3].all()


def test_detect_still_tells_vibration_from_rest():
    # A constant-velocity leg and rest have the same mean specific force and no rotation;
    # the leg's motor vibration (accelerometer scatter 3x the rest's) must keep the ZUPT off,
    # with the threshold taken from the record's own initial rest.
    rng = np.random.default_rng(11)
    t = np.arange(0, 6.0, 0.01)
    moving = (t > 2.0) & (t < 4.0)
    scatter = np.where(moving, 0.3, 0.1)[:, None]
    f = [0.0, 0.0, G] + scatter * rng.normal(size=(t.size, 3))
    still = navigation.detect_still(t, np.zeros((t.size, 3)), f, window_s=0.2, rest_s=0.5)
    assert not still[(t > 2.1) & (t < 3.9)].any()
    assert still[(t < 1.9) | (t > 4.1)].mean() > 0.95


def test_position_sigma_is_honest_for_a_slowly_varying_leaked_gravity():
    # Monte Carlo consistency (Bar-Shalom et al. 2001, §5.4): a still lead-in, then 6 s of
    # motion whose measured acceleration carries a Gauss-Markov error l (sigma 0.05 m/s^2,
    # tau 20 s) and white noise. Over 200 runs the position error at the end must be inside
    # +-2 sigma about 95 % of the time (binomial 2-sigma band for 200 runs: 91.9-98.1 %), and
    # without the leak state (l treated as absent) far less often.
    rng = np.random.default_rng(13)
    t = np.arange(0, 7.0, 0.02)
    n, runs, sigma_l, tau = t.size, 200, 0.05, 20.0
    inside = {True: 0, False: 0}
    for _ in range(runs):
        leak = np.empty(n)
        leak[0] = sigma_l * rng.normal()
        phi = np.exp(-0.02 / tau)
        for k in range(1, n):
            leak[k] = phi * leak[k - 1] + sigma_l * np.sqrt(1 - phi**2) * rng.normal()
        a_true = np.where(t > 1.0, 0.2 * np.sin(t), 0.0)
        p_true = np.concatenate([[0.0], np.cumsum(np.diff(t) * np.cumsum(a_true)[:-1] * 0.02)])
        meas = a_true + leak + 0.05 * rng.normal(size=n)
        a_nav = np.column_stack([meas, np.zeros(n), np.zeros(n)])
        for modelled in (True, False):
            res = navigation.wiener_position(
                t, a_nav, leak_std=sigma_l if modelled else None, leak_tau_s=tau,
                jerk_psd=1.0, accel_noise=0.05, rest_s=1.0,
            )  # fmt: skip
            err = res.position[-1, 0] - p_true[-1]
            inside[modelled] += abs(err) < 2 * res.position_std[-1, 0]
    assert 0.90 <= inside[True] / runs <= 0.99
    assert inside[False] / runs < 0.7


def test_simulated_leaked_gravity_has_the_filters_variance_and_correlation():
    # Gauss-Markov closed forms: Var(l_k) = sigma_k^2 (stationary, also when sigma changes
    # upward), Corr(l_k, l_{k+1}) = phi = exp(-dt/tau). 4000 runs: the standard error of a
    # variance estimate is sigma^2 sqrt(2/4000) = 2.2 %, so 8 % is a 3.5-sigma tolerance.
    t = np.arange(0, 5.0, 0.01)
    std = np.column_stack([np.full(t.size, 0.2), np.where(t < 2.5, 0.1, 0.3)])
    sim = navigation.simulate_leaked_gravity(
        t, std, leak_tau_s=2.0, runs=4000, rng=np.random.default_rng(17)
    ).reshape(t.size, 4000, 2)
    np.testing.assert_allclose(sim[[0, 100, 499]].var(axis=1), std[[0, 100, 499]] ** 2, rtol=0.08)
    rho = np.mean(sim[100, :, 0] * sim[101, :, 0]) / np.mean(sim[100, :, 0] ** 2)
    assert rho == pytest.approx(np.exp(-0.01 / 2.0), abs=0.01)


def test_wiener_position_filters_each_column_on_its_own():
    # Many columns (a Monte Carlo batch) give exactly what one column at a time gives.
    rng = np.random.default_rng(19)
    t = np.cumsum(rng.uniform(0.005, 0.02, 300))
    a = rng.normal(scale=0.1, size=(t.size, 5))
    still = np.zeros(t.size, bool)
    still[150:170] = True
    both = navigation.wiener_position(t, a, leak_std=0.05, still=still)
    for j in range(5):
        one = navigation.wiener_position(t, a[:, [j]], leak_std=0.05, still=still)
        np.testing.assert_allclose(both.x[:, j], one.x[:, 0], rtol=1e-12, atol=1e-15)
        np.testing.assert_allclose(both.std[:, j], one.std[:, 0], rtol=1e-12)


def _rotating_record(C, S, seed=7, gyro_noise=0.0):
    """A robot-mat-like record: the gyro reads S^-1 C^T omega_tool (+ white noise, rad/s), the
    truth is the exact rotation of the tool."""
    rng = np.random.default_rng(seed)
    t = np.concatenate([[0.0], np.cumsum(rng.uniform(0.005, 0.02, 4000))])
    omega = np.column_stack([np.sin(0.7 * t), np.cos(0.5 * t), 0.6 * np.sin(0.3 * t + 1)])
    gyro = omega @ np.linalg.inv(C @ S).T + rng.normal(scale=gyro_noise, size=omega.shape)
    q = np.empty((t.size, 4))
    q[0] = [1, 0, 0, 0]
    for k in range(1, t.size):
        q[k] = attitude.quat_multiply(q[k - 1], attitude.quat_exp(omega[k - 1] * (t[k] - t[k - 1])))
    df = pd.DataFrame({"t_s": t, **{f"g{a}_rads": gyro[:, i] for i, a in enumerate("xyz")},
                       **{f"truth_q{c}": q[:, i] for i, c in enumerate("wxyz")},
                       **{f"truth_{a}_m": np.zeros(t.size) for a in "xyz"}})  # fmt: skip
    df.attrs["line"] = np.arange(1, t.size + 1)
    return df


MOUNTING = attitude.quat_to_matrix(attitude.quat_exp([0.01, -0.02, 0.06]))
GYRO_SCALE = np.diag([1.14, 1.16, 1.10])


def test_gyro_calibration_recovers_a_known_scale_and_mounting():
    cal = gyro_against_reference(_rotating_record(MOUNTING, GYRO_SCALE), window_s=0.1)
    np.testing.assert_allclose(cal.scale, np.diag(GYRO_SCALE), atol=2e-3)
    np.testing.assert_allclose(cal.mounting, MOUNTING, atol=2e-3)
    np.testing.assert_allclose(cal.bias, 0.0, atol=1e-3)


def test_mounting_change_finds_a_board_turned_between_recordings():
    # Chapter 6: three boards sit about 3.4 deg differently about z on path 4. Simulate it: the
    # calibration comes from one recording; on the next the board is turned by D (the gyro then
    # reads (D C S)^-1 omega_tool), with white gyro noise of 0.2 rad/s per sample (sigma_g =
    # 0.02 rad/s/sqrt(Hz) at ~100 Hz, twice the chapter's). The change must be found within 3 of
    # its standard errors, and with no change the estimate must be zero within 3 of them.
    cal = gyro_against_reference(_rotating_record(MOUNTING, GYRO_SCALE), window_s=0.1)
    phi_true = np.array([0.004, -0.006, -0.059])
    D = attitude.quat_to_matrix(attitude.quat_exp(phi_true))
    errors, ses = [], []
    for seed in range(30):
        moved = mounting_change(
            _rotating_record(D @ MOUNTING, GYRO_SCALE, seed=100 + seed, gyro_noise=0.2), cal
        )
        errors.append(moved.rotation_vector - phi_true)
        ses.append(moved.rotation_vector_se)
    errors, ses = np.array(errors), np.array(ses)
    assert (np.abs(errors) < 3 * ses).mean() >= 0.95
    # the standard errors are honest: the spread over 30 noise draws agrees with them (a sample
    # standard deviation from 30 draws is within 30 % of the true one with ~95 % probability)
    np.testing.assert_allclose(errors.std(axis=0), ses.mean(axis=0), rtol=0.3)
    np.testing.assert_allclose(moved.matrix, D, atol=5 * ses.max())
    same = mounting_change(_rotating_record(MOUNTING, GYRO_SCALE, seed=99, gyro_noise=0.2), cal)
    assert (np.abs(same.rotation_vector) < 3 * same.rotation_vector_se).all()


def test_mounting_change_refuses_a_record_without_rotation():
    # A robot at rest has no rotating window: there is nothing to compare, and it says so.
    cal = gyro_against_reference(_rotating_record(MOUNTING, GYRO_SCALE), window_s=0.1)
    still = _rotating_record(MOUNTING, GYRO_SCALE)
    still[["gx_rads", "gy_rads", "gz_rads"]] = 0.0
    still[["truth_qw", "truth_qx", "truth_qy", "truth_qz"]] = [1.0, 0.0, 0.0, 0.0]
    with pytest.raises(ValueError, match="only 0 rotating windows"):
        mounting_change(still, cal)


def test_truth_latency_of_the_robot_files_is_about_95_ms():
    # Chapter 6: 85-105 ms on all 14 files (cross-correlation of angular speeds).
    df = datasets.load("robot-mpu9150-path1")
    assert 0.07 <= navigation.truth_latency(df) <= 0.12
