"""The compiled attitude EKF loop against the Python loop over the step functions it compiles.

``attitude_ekf(..., compiled=False)`` is the readable reference (a loop over
:func:`imulib.attitude.propagate`, ``update``, ``heading_update``, ``field_is_undisturbed``);
the compiled loop (:mod:`imulib._attitude_compiled`) must give the same run to rounding. The
tolerance, 1e-12 relative to each array's largest entry, is about 10⁴ times the double
precision rounding of one step: the two differ only in summation order (plain loops against
NumPy's BLAS), and a stable filter does not amplify that.
"""

import functools

import numpy as np
import pytest

import imulib
from imulib import columns, datasets, tracking
from imulib.attitude import attitude_ekf, quat_exp, quat_to_matrix
from imulib.magnetometer import fit_ellipsoid, reference_field
from imulib.sensors import STANDARD_GRAVITY_MPS2 as G

RTOL = 1e-12

#: Each variant of the loop: the tracker's defaults, the accelerometer gate, 18 states, the
#: stored predictions, the magnetometer with and without its disturbance gate.
VARIANTS = {
    "defaults": {},
    "gate": {"accel_gate_deg": 2.0},
    "18-states": {"accel_scale_std": 0.02, "accel_bias_walk": 1e-3, "gyro_scale_std": 0.01},
    "keep-prior": {"keep_prior": True, "accel_gate_deg": 5.0},
    "mag": {"mag": True},
    "mag-gated": {"mag": True, "gate_field": True, "mag_dip_tol": np.deg2rad(1.0)},
    "all": {"mag": True, "gate_field": True, "accel_scale_std": 0.02, "keep_prior": True,
            "accel_gate_deg": 3.0},
}  # fmt: skip


@functools.cache
def _robot_record():
    df = imulib.read_log(datasets.path("robot-mpu9150-path1"), "robot-mat", sensor="MPU9150")
    m = fit_ellipsoid(df[list(columns.MAG)].to_numpy()).apply(df[list(columns.MAG)].to_numpy())
    df = df.iloc[:1500]  # 14 s: still, turning and moving (the reference loop is slow)
    t = df["t_s"].to_numpy()
    w, f = df[list(columns.GYRO)].to_numpy(), df[list(columns.ACCEL)].to_numpy()
    return t, w, f, m[:1500]


@functools.cache
def _synthetic_record(n=1200, seed=3):
    # irregular steps, a rotation about a wandering axis, noisy gravity with body accelerations
    # (some beyond the gates), a tilted magnetic field with disturbed stretches
    rng = np.random.default_rng(seed)
    t = np.cumsum(rng.uniform(0.004, 0.03, n))
    rate = 0.8 * np.sin(np.outer(t, [0.3, 0.5, 0.7]) + [0.0, 1.0, 2.0])
    q = np.array([1.0, 0.0, 0.0, 0.0])
    f, m = np.empty((n, 3)), np.empty((n, 3))
    field = np.array([20e-6, 0.0, -40e-6])
    for k in range(n):
        R = quat_to_matrix(q)
        f[k] = R.T @ [0.0, 0.0, G] + rng.normal(0, 0.05, 3) + (k % 97 < 5) * rng.normal(0, 3, 3)
        m[k] = R.T @ field * (1.3 if k % 211 < 20 else 1.0) + rng.normal(0, 0.3e-6, 3)
        if k + 1 < n:
            q = imulib.quaternion.multiply_single(q, quat_exp(rate[k] * (t[k + 1] - t[k])))
    w = rate + [0.01, -0.02, 0.005] + rng.normal(0, 0.01, (n, 3))
    return t, w, f, m


RECORDS = {"robot": _robot_record, "synthetic": _synthetic_record}


def _close(a, b, name):
    a, b = np.asarray(a, float), np.asarray(b, float)
    np.testing.assert_array_equal(np.isnan(a), np.isnan(b), err_msg=name)
    scale = np.nanmax(np.abs(b))
    err = np.nanmax(np.abs(a - b)) / scale if scale > 0 else np.nanmax(np.abs(a))
    assert err <= RTOL, f"{name}: relative difference {err:.2e}"


@pytest.mark.parametrize("variant", VARIANTS)
@pytest.mark.parametrize("record", RECORDS)
def test_the_compiled_loop_is_the_reference_loop(record, variant):
    t, w, f, m = RECORDS[record]()
    options = tracking.ATTITUDE_DEFAULTS | dict(VARIANTS[variant])
    use_mag, gate_field = options.pop("mag", False), options.pop("gate_field", False)
    if gate_field:
        options["mag_reference"] = reference_field(m, f)
    runs = [
        attitude_ekf(t, w, f, m if use_mag else None, compiled=c, **options) for c in (True, False)
    ]
    fast, slow = runs
    fields = ["q", "P", "nis", "bias", "accel_bias", "accel_scale"]
    if options.get("keep_prior"):
        fields += ["q_prior", "P_prior", "F"]
    if use_mag:
        fields += ["mag_nis"]
        np.testing.assert_array_equal(fast.mag_used, slow.mag_used)
        # the variant exercises the heading update, and its gate where there is one
        assert slow.mag_used.any() and (slow.mag_used.all() != gate_field)
    for name in fields:
        _close(getattr(fast, name), getattr(slow, name), name)
    np.testing.assert_array_equal(fast.accel_gated, slow.accel_gated)
    if "accel_gate_deg" in options:
        assert 0 < slow.accel_gated.sum() < t.size  # the gate did skip some samples
