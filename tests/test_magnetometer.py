"""Hard/soft-iron ellipsoid fit against a synthetic field; the heading update and its gate."""

import numpy as np
import pytest

from imulib import attitude, magnetometer
from imulib.sensors import STANDARD_GRAVITY_MPS2 as G

B_EARTH = 48e-6  # T, about the field's strength at mid latitudes
DIP = np.deg2rad(58.0)
FIELD_NAV = B_EARTH * np.array([np.cos(DIP), 0.0, -np.sin(DIP)])


def _random_rotations(n, rng):
    q = rng.normal(size=(n, 4))
    return q / np.linalg.norm(q, axis=1, keepdims=True)  # uniform on SO(3) (Shoemake 1992)


def _distorted(n=2000, seed=0, noise=0.2e-6):
    rng = np.random.default_rng(seed)
    q = _random_rotations(n, rng)
    m_true = np.einsum("nji,j->ni", attitude.quat_to_matrix(q), FIELD_NAV)  # R^T m_e
    S = np.array([[1.08, 0.05, -0.03], [0.05, 0.93, 0.02], [-0.03, 0.02, 1.01]])  # symmetric
    c = np.array([30e-6, -12e-6, 85e-6])  # hard iron larger than the earth's field
    return m_true @ S.T + c + noise * rng.normal(size=(n, 3)), S, c, q


def test_ellipsoid_fit_recovers_hard_and_soft_iron():
    m, S, c, _ = _distorted()
    cal = magnetometer.fit_ellipsoid(m)
    np.testing.assert_allclose(cal.offset, c, atol=0.05e-6)  # 0.05 µT, noise 0.2 µT per axis
    # W S is a scaled rotation; with S symmetric and positive definite it is the identity scaled
    WS = cal.soft_iron @ S
    s = cal.field_norm / B_EARTH
    np.testing.assert_allclose(WS / s, np.eye(3), atol=2e-3)
    # the geometric mean radius keeps the unit: det(S)^(1/3) B
    assert cal.field_norm == pytest.approx(np.linalg.det(S) ** (1 / 3) * B_EARTH, rel=1e-3)
    # residual: noise 0.2 µT on a 48 µT field, ~0.4 % (relative, per sample)
    assert cal.residual_rms == pytest.approx(0.2e-6 / B_EARTH, rel=0.25)
    norms = np.linalg.norm(cal.apply(m), axis=1)
    assert np.std(norms) / cal.field_norm < 0.006


def test_sphere_fit_leaves_the_soft_iron_in_its_residual():
    m, _, c, _ = _distorted(seed=1)
    sphere = magnetometer.fit_ellipsoid(m, model="sphere")
    ellipsoid = magnetometer.fit_ellipsoid(m)
    np.testing.assert_allclose(sphere.offset, c, atol=1.5e-6)
    assert sphere.residual_rms > 5 * ellipsoid.residual_rms  # 8 % axis differences unmodelled


def test_a_record_that_turns_about_one_axis_is_refused():
    rng = np.random.default_rng(2)
    yaw = rng.uniform(0, 2 * np.pi, 500)
    q = attitude.quat_exp(np.column_stack([0 * yaw, 0 * yaw, yaw]))
    m = np.einsum("nji,j->ni", attitude.quat_to_matrix(q), FIELD_NAV) + 1e-7 * rng.normal(
        size=(500, 3)
    )
    with pytest.raises(ValueError):
        magnetometer.fit_ellipsoid(m)
    with pytest.raises(ValueError, match="too few axes"):
        magnetometer.fit_ellipsoid(m, model="sphere")


def test_reference_field_and_dip():
    m, S, c, q = _distorted(seed=3)
    cal = magnetometer.fit_ellipsoid(m)
    f = np.einsum("nji,j->ni", attitude.quat_to_matrix(q), [0.0, 0.0, G])
    norm, dip = magnetometer.reference_field(cal.apply(m), f)
    assert norm == pytest.approx(cal.field_norm, rel=2e-3)
    assert np.degrees(dip) == pytest.approx(58.0, abs=0.3)


def test_heading_jacobian_against_finite_differences():
    # The innovation α0 − α changes by H δθ when the truth is q ⊗ Exp(δθ).
    rng = np.random.default_rng(4)
    q = attitude.quat_exp([0.4, -0.3, 1.0])
    for _ in range(5):
        m_sensor = attitude.quat_to_matrix(q).T @ FIELD_NAV
        alpha, H = attitude.heading_model(q, m_sensor)
        d = 1e-6 * rng.normal(size=3)
        q_true = attitude.quat_multiply(q, attitude.quat_exp(d))
        m_true_sensor = attitude.quat_to_matrix(q_true).T @ FIELD_NAV  # what the sensor reads
        alpha1, _ = attitude.heading_model(q, m_true_sensor)
        assert alpha - alpha1 == pytest.approx(H @ d, rel=1e-4, abs=1e-13)
        q = attitude.quat_multiply(q, attitude.quat_exp(rng.normal(size=3)))


def test_disturbance_gate_by_norm_and_dip():
    q = attitude.quat_exp([0.2, 0.1, 0.5])
    R = attitude.quat_to_matrix(q)
    ref = (B_EARTH, DIP)
    assert attitude.field_is_undisturbed(q, R.T @ FIELD_NAV, ref, 0.05, np.deg2rad(3))
    assert not attitude.field_is_undisturbed(q, 1.07 * R.T @ FIELD_NAV, ref, 0.05, np.deg2rad(3))
    steeper = B_EARTH * np.array([np.cos(DIP + 0.07), 0.0, -np.sin(DIP + 0.07)])  # 4° more dip
    assert not attitude.field_is_undisturbed(q, R.T @ steeper, ref, 0.05, np.deg2rad(3))
    assert attitude.field_is_undisturbed(q, R.T @ steeper, ref, 0.05, np.deg2rad(5))


def test_magnetometer_holds_the_heading_that_the_gyro_bias_turns_away():
    # Level sensor turning about z with a z gyro bias of 0.5 °/s (30° over the minute if not
    # found). With the magnetometer the bias is found and the heading error stays within 3σ
    # of its own σ; without it the heading σ grows (only gravity: heading unobservable).
    rng = np.random.default_rng(5)
    dt, n = 0.01, 6000
    t = np.arange(n) * dt
    rate = 0.5 * np.sin(0.2 * t)
    yaw = np.concatenate([[0.0], np.cumsum(rate[:-1] * dt)])
    q_true = attitude.quat_exp(np.column_stack([0 * t, 0 * t, yaw]))
    gyro = np.column_stack([0 * t, 0 * t, rate + np.deg2rad(0.5)]) + 1e-3 * rng.normal(size=(n, 3))
    f = np.tile([0.0, 0.0, G], (n, 1)) + 0.05 * rng.normal(size=(n, 3))
    m = np.einsum("nji,j->ni", attitude.quat_to_matrix(q_true), FIELD_NAV)
    m += 0.3e-6 * rng.normal(size=(n, 3))
    kw = dict(gyro_noise=1e-3, bias0_std=np.deg2rad(1.0), bias_walk=0.0, accel_noise=0.05)
    without = attitude.attitude_ekf(t, gyro, f, **kw)
    with_mag = attitude.attitude_ekf(t, gyro, f, m, mag_heading_std=np.deg2rad(2), **kw)

    def heading_error(q):
        R = attitude.quat_to_matrix(attitude.quat_multiply(q_true * [1, -1, -1, -1], q))
        return np.arctan2(R[:, 1, 0], R[:, 0, 0])

    err = heading_error(with_mag.q)
    sigma = with_mag.heading_std()
    assert np.degrees(np.abs(err[1000:]).max()) < 2.0
    assert (np.abs(err[1000:]) < 3 * sigma[1000:]).mean() > 0.99
    assert with_mag.mag_used.all() and np.degrees(sigma[-1]) < 1.0
    assert np.degrees(with_mag.bias[-1, 2]) == pytest.approx(0.5, abs=0.02)
    assert without.heading_std()[-1] > 3 * sigma[-1]
