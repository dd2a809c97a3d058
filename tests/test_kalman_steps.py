"""imulib.kalman.run with time-varying steps (dt_s): F and Q from each interval (issue 14)."""

import numpy as np
import pytest
from filterpy.kalman import KalmanFilter

from imulib import kalman, models


def _filterpy(model, z, dt_s, x0, P0):
    """filterpy's predict/update loop with each step's own F and Q (the reference)."""
    F, Q, index = models.discretize(model, dt_s)
    kf = KalmanFilter(dim_x=model.n, dim_z=model.m)
    kf.H, kf.R = model.H, model.R
    kf.x, kf.P = x0.reshape(-1, 1).copy(), P0.copy()
    out = np.empty((len(z), model.n))
    for k in range(len(z)):
        kf.predict(F=F[index[k]], Q=Q[index[k]])
        kf.update(z[k].reshape(-1, 1))
        out[k] = kf.x[:, 0]
    return out


def test_irregular_steps_match_filterpy_with_per_step_matrices():
    rng = np.random.default_rng(14)
    model = models.constant_acceleration(0.01, q=1e-2, r=1e-3, axes=2, measure="acceleration")
    dt_s = rng.choice([0.002, 0.01, 0.01, 0.065, 0.0], size=400)  # 0: a repeated timestamp
    z = rng.normal(0.5, 0.03, size=(400, 2))
    x0, P0 = np.zeros(model.n), np.eye(model.n)
    result = kalman.run(model, z, x0=x0, P0=P0, dt_s=dt_s)
    ref = _filterpy(model, z, dt_s, x0, P0)
    assert result.method == "recursive"
    # the same arithmetic up to the Joseph form and symmetrisation: agreement to ~1e-12
    np.testing.assert_allclose(result.x, ref, rtol=0, atol=1e-10 * np.abs(ref).max())


def test_constant_steps_keep_the_fast_path():
    model = models.constant_velocity(0.02, q=0.1, r=1e-4, axes=1)
    z = np.full(2000, 0.5)
    plain = kalman.run(model, z, x0=np.zeros(2), P0=np.eye(2))
    stepped = kalman.run(model, z, x0=np.zeros(2), P0=np.eye(2), dt_s=np.full(2000, 0.02))
    assert plain.method == stepped.method == "steady-state"
    np.testing.assert_array_equal(plain.x, stepped.x)


def test_velocity_integrates_over_a_gap():
    # 1 m/s² for 5 s at 100 Hz, a 60 s gap, 5 s more: v(69.99 s) = 69.99 m/s (closed form).
    t = np.r_[np.arange(500) * 0.01, 65.0 + np.arange(500) * 0.01]
    model = models.constant_acceleration(0.01, q=1e-4, r=1e-4, axes=1, measure="acceleration")
    dt_s = np.diff(t, prepend=t[0] - 0.01)
    result = kalman.run(model, np.ones(t.size), x0=np.zeros(3), P0=np.eye(3), dt_s=dt_s)
    assert result.x[-1, 1] == pytest.approx(t[-1], rel=1e-3)
    uniform = kalman.run(model, np.ones(t.size), x0=np.zeros(3), P0=np.eye(3))
    assert uniform.x[-1, 1] == pytest.approx(10.0, rel=1e-2)  # what ignoring the gap gives


def test_bad_steps():
    model = models.constant_velocity(0.02, q=0.1, r=1e-4, axes=1)
    z = np.zeros(10)
    with pytest.raises(ValueError, match="one interval per measurement"):
        kalman.run(model, z, x0=np.zeros(2), P0=np.eye(2), dt_s=np.full(9, 0.02))
    with pytest.raises(ValueError, match="finite intervals"):
        kalman.run(model, z, x0=np.zeros(2), P0=np.eye(2), dt_s=np.r_[np.full(9, 0.02), -1])
    with pytest.raises(ValueError, match="constant step"):
        kalman.run(model, z, x0=np.zeros(2), P0=np.eye(2), dt_s=np.arange(10) * 0.01,
                   method="steady-state")  # fmt: skip
