"""Tests of imulib.calibration against closed forms and Monte Carlo.

Readings are simulated with imulib.error_model (LSM303D preset noise, 150 µg/√Hz).
Expected numbers: the six-position closed form (Aggarwal et al. 2008: column j of T is
(ã(+j) − ã(−j))/(2g), b the mean of the six readings); ordinary least-squares standard
errors σ·√diag((XᵀX)⁻¹), which for the six-position design are σ/(g√(2n)) for T and
σ/√(6n) for b. Tolerances: recovered values within 4 reported standard errors; Monte
Carlo spreads of R replicates have relative standard error ≈ 1/√(2R), so the ratio of
reported to observed spread must lie within 5 of those.
"""

import math
from dataclasses import replace

import numpy as np
import pandas as pd
import pytest
from scipy.linalg import rq

from imulib.calibration import (
    SIX_POSITIONS,
    check_orientations,
    known_attitude,
    multi_position,
    six_position,
    six_position_reference,
)
from imulib.error_model import MICRO_G, AccelErrorModel, simulate_accel
from imulib.units import STANDARD_GRAVITY_MPS2

G = STANDARD_GRAVITY_MPS2
FS = 100.0
DENSITY = 150 * MICRO_G
SIGMA = DENSITY * math.sqrt(FS)  # per-sample noise, σ = N·√f_s

B_TRUE = np.array([0.30, -0.20, 0.45])  # m/s² (about 30, −20, 45 mg)
S_TRUE = np.array([5e-3, -3e-3, 8e-3])
M6_TRUE = np.array([2.0, -1.5, 1.0, 2.5, -2.0, 1.2]) * 1e-3  # E_xy, E_xz, E_yx, E_yz, E_zx, E_zy


def truth_model(misalignment=M6_TRUE):
    return AccelErrorModel(
        bias_mps2=B_TRUE,
        scale_factor=S_TRUE,
        misalignment_rad=misalignment,
        noise_density_mps2_per_rthz=DENSITY,
    )


def measure(model, forces, n, rng):
    """n decoded samples at each specific force: (k, n, 3), m/s²."""
    f = np.repeat(np.asarray(forces, dtype=float), n, axis=0)
    rec = simulate_accel(model, f, FS, rng)
    return rec.decoded_si.reshape(len(forces), n, 3)


def random_directions(k, rng):
    d = rng.standard_normal((k, 3))
    return d / np.linalg.norm(d, axis=1, keepdims=True)


def params(res):
    return res.to_frame()["estimate"], res.to_frame()["std_error"]


def true_frame(model, names):
    m = np.asarray(model.misalignment_rad)
    values = {}
    for i, c in enumerate("xyz"):
        values[f"b_{c}"] = model.bias_mps2[i]
        values[f"S_{c}"] = model.scale_factor[i]
        for j, d in enumerate("xyz"):
            if i != j:
                values[f"M_{c}{d}"] = m[i, j]
    return pd.Series([values[n] for n in names], index=names)


# --- known attitude / six positions -----------------------------------------------------------


def test_six_position_equals_the_closed_form():
    rng = np.random.default_rng(0)
    t = np.eye(3) + rng.uniform(-0.02, 0.02, (3, 3))
    b = rng.uniform(-0.5, 0.5, 3)
    ref = six_position_reference()
    means = ref @ t.T + b + rng.normal(0, 1e-3, (6, 3))  # noisy, so LS ≠ exact truth
    res = six_position(means)
    up, down = means[0::2], means[1::2]  # +x, +y, +z and −x, −y, −z rows
    t_closed = ((up - down) / (2 * G)).T  # column j from axis j up/down
    np.testing.assert_allclose(res.matrix, t_closed, rtol=0, atol=1e-13)
    np.testing.assert_allclose(res.bias, means.mean(axis=0), rtol=0, atol=1e-13)
    assert res.method == "six-position" and res.dof == 3 * (6 - 4)


def test_six_position_reference_is_plus_g_on_the_up_axis():
    ref = six_position_reference()
    assert SIX_POSITIONS == ("+x", "-x", "+y", "-y", "+z", "-z")
    np.testing.assert_array_equal(ref[4], [0, 0, G])  # z up reads +1 g
    np.testing.assert_array_equal(ref[1], [-G, 0, 0])


def test_check_orientations_refuses_swapped_or_repeated_positions():
    g = STANDARD_GRAVITY_MPS2
    ideal = dict(zip(SIX_POSITIONS, six_position_reference(g), strict=True))
    # six ideal positions: the [±g e_j, 1] rows have condition number √2·g/√6 (closed form)
    assert check_orientations(ideal, g) == pytest.approx(math.sqrt(2) * g / math.sqrt(6))
    swapped = ideal | {"+x": ideal["-x"], "-x": ideal["+x"]}
    files = {p: f"{p}.log" for p in SIX_POSITIONS}
    with pytest.raises(ValueError, match=r"files are not the six .*\+x \(\+x\.log\) reads"):
        check_orientations(swapped, g, sources=files)
    with pytest.raises(ValueError, match="averages are not .*-y and -z read the same"):
        check_orientations(ideal | {"-z": ideal["-y"]}, g)


def test_six_position_recovers_simulated_errors_within_four_standard_errors():
    model = truth_model()
    n = 2000
    data = measure(model, six_position_reference(), n, np.random.default_rng(1))
    res = six_position(data)
    est, se = params(res)
    truth = true_frame(model, res.parameter_names)
    z = (est - truth) / se
    assert np.all(np.abs(z) < 4), z
    # The reported errors are the OLS closed forms σ/√(6n) (bias) and σ/(g√(2n)) (T).
    # The residual σ̂ has 3(6n − 4) degrees of freedom: relative error ≈ 1/√(2·6n).
    tol = 5 / math.sqrt(12 * n)
    np.testing.assert_allclose(res.bias_se, SIGMA / math.sqrt(6 * n), rtol=tol)
    np.testing.assert_allclose(res.scale_factor_se, SIGMA / (G * math.sqrt(2 * n)), rtol=tol)
    off = ~np.eye(3, dtype=bool)
    np.testing.assert_allclose(res.misalignment_se[off], SIGMA / (G * math.sqrt(2 * n)), rtol=tol)
    assert np.isnan(res.misalignment_se[np.eye(3, dtype=bool)]).all()
    assert res.residual_rms == pytest.approx(SIGMA, rel=tol)


def test_six_position_accepts_a_mapping_of_positions_with_different_lengths():
    model = truth_model()
    rng = np.random.default_rng(2)
    ref = six_position_reference()
    data = {
        k: measure(model, ref[i : i + 1], 100 + 10 * i, rng)[0] for i, k in enumerate(SIX_POSITIONS)
    }
    res = six_position(data)
    assert res.n_observations == 3 * sum(len(v) for v in data.values())
    est, se = params(res)
    assert np.all(np.abs((est - true_frame(model, res.parameter_names)) / se) < 4)


def test_six_position_standard_errors_match_monte_carlo_spread():
    model = truth_model()
    ref = six_position_reference()
    reps, n = 300, 20
    rng = np.random.default_rng(3)
    est, se = [], []
    for _ in range(reps):
        res = six_position(measure(model, ref, n, rng))
        e, s = params(res)
        est.append(e)
        se.append(s)
    observed = pd.DataFrame(est).std()
    reported = pd.DataFrame(se).pow(2).mean().pow(0.5)
    ratio = reported / observed
    assert np.all(np.abs(ratio - 1) < 5 / math.sqrt(2 * reps)), ratio


def test_known_attitude_with_given_noise_uses_it():
    ref = np.vstack([six_position_reference(), [[G / math.sqrt(3)] * 3]])
    res = known_attitude(ref * 1.01, ref, measurement_std=0.01)
    x = np.column_stack([ref, np.ones(len(ref))])
    expected = 0.01 * np.sqrt(np.diag(np.linalg.inv(x.T @ x)))
    np.testing.assert_allclose(res.bias_se, expected[3], rtol=1e-12)
    np.testing.assert_allclose(res.scale_factor_se, expected[:3], rtol=1e-12)
    np.testing.assert_allclose(res.scale_factor, 0.01, atol=1e-12)


def test_correct_inverts_the_model():
    model = truth_model()
    res = six_position(measure(model, six_position_reference(), 500, np.random.default_rng(4)))
    f = six_position_reference()[[0, 3, 4]]
    rec = simulate_accel(
        replace(model, noise_density_mps2_per_rthz=0.0), f, FS, np.random.default_rng(5)
    )
    # Residual after correction: of the order of the estimates' errors (a few 1e-5 g).
    np.testing.assert_allclose(res.correct(rec.output_si), f, atol=20 * res.bias_se.max())


def test_degenerate_known_attitude_sets_raise():
    ref = six_position_reference()[:4]  # ±x and ±y only: nothing about z
    with pytest.raises(ValueError, match="degenerate"):
        known_attitude(np.vstack([ref, ref]), np.vstack([ref, ref]))
    # All references on one affine plane (a tilted cone around z): bias and T_z mix.
    ang = np.linspace(0, 2 * np.pi, 12, endpoint=False)
    cone = G * np.column_stack([0.5 * np.cos(ang), 0.5 * np.sin(ang), np.full(12, math.sqrt(0.75))])
    with pytest.raises(ValueError, match="degenerate"):
        known_attitude(cone, cone)


def test_bad_known_attitude_input_raises():
    ref = six_position_reference()
    with pytest.raises(ValueError, match="same shape"):
        known_attitude(ref[:5], ref)
    with pytest.raises(ValueError, match="5 or more"):
        known_attitude(ref[:4], ref[:4])
    with pytest.raises(ValueError, match="expected 6 positions"):
        six_position(ref[:5])
    with pytest.raises(ValueError, match="keys"):
        six_position({"+x": ref[0]})
    bad = ref.copy()
    bad[0, 0] = np.nan
    with pytest.raises(ValueError, match="NaN"):
        six_position(bad)
    with pytest.raises(ValueError, match="measurement_std"):
        six_position(ref, measurement_std=-1.0)


# --- many orientations ------------------------------------------------------------------------

UPPER = np.array([2.0, -1.5, 0.0, 2.5, 0.0, 0.0]) * 1e-3  # M_xy, M_xz, M_yz only


def test_multi_position_recovers_an_upper_triangular_model():
    model = truth_model(UPPER)
    rng = np.random.default_rng(6)
    dirs = random_directions(30, rng)
    data = measure(model, G * dirs, 200, rng).mean(axis=1)
    res = multi_position(data)
    est, se = params(res)
    truth = true_frame(model, res.parameter_names)
    assert res.parameter_names == (
        "b_x", "b_y", "b_z", "S_x", "S_y", "S_z", "M_xy", "M_xz", "M_yz",
    )  # fmt: skip
    assert np.all(np.abs((est - truth) / se) < 4), (est - truth) / se
    np.testing.assert_array_equal(np.tril(res.misalignment), 0.0)
    assert np.isnan(res.misalignment_se[np.tril_indices(3)]).all()
    # The corrected readings have length g to within the noise of a 200-sample average.
    norms = np.linalg.norm(res.correct(data), axis=1)
    assert np.abs(norms - G).max() < 5 * SIGMA / math.sqrt(200)
    assert res.residual_rms < 2 * SIGMA / math.sqrt(200)


def test_multi_position_recovers_the_rq_factor_of_a_general_model():
    # T = U·Q: without known attitudes only the upper-triangular U is identifiable.
    model = truth_model()
    t = np.eye(3) + np.diag(S_TRUE) + np.asarray(model.misalignment_rad)
    u, q = rq(t)
    signs = np.sign(np.diag(u))
    u = u * signs  # positive diagonal (columns scaled, Q's rows compensate)
    rng = np.random.default_rng(7)
    data = measure(model, G * random_directions(40, rng), 200, rng).mean(axis=1)
    res = multi_position(data)
    se_t = np.where(np.isnan(res.misalignment_se), 0, res.misalignment_se) + np.diag(
        res.scale_factor_se
    )
    upper = np.triu_indices(3)
    assert np.all(np.abs(res.matrix - u)[upper] < 4 * se_t[upper])
    assert np.all(np.abs(res.bias - B_TRUE) < 4 * res.bias_se)


def test_multi_position_standard_errors_match_monte_carlo_spread():
    model = truth_model(UPPER)
    reps, k, n = 200, 24, 20
    rng = np.random.default_rng(8)
    dirs = random_directions(k, np.random.default_rng(9))  # one orientation set, new noise
    est, se = [], []
    for _ in range(reps):
        res = multi_position(measure(model, G * dirs, n, rng).mean(axis=1))
        e, s = params(res)
        est.append(e)
        se.append(s)
    observed = pd.DataFrame(est).std()
    reported = pd.DataFrame(se).pow(2).mean().pow(0.5)
    ratio = reported / observed
    assert np.all(np.abs(ratio - 1) < 5 / math.sqrt(2 * reps)), ratio


def test_degenerate_orientation_sets_raise_for_multi_position():
    model = truth_model(UPPER)
    rng = np.random.default_rng(10)
    # Turned about the x axis only: the specific force stays in the y–z plane.
    ang = np.linspace(0, 2 * np.pi, 24, endpoint=False)
    circle = G * np.column_stack([np.zeros(24), np.cos(ang), np.sin(ang)])
    data = measure(model, circle, 50, rng).mean(axis=1)
    with pytest.raises(ValueError, match="degenerate"):
        multi_position(data)
    # Turned about the vertical with a fixed tilt: a small circle, still one plane.
    tilt = G * np.column_stack([0.3 * np.cos(ang), 0.3 * np.sin(ang), np.full(24, 0.954)])
    with pytest.raises(ValueError, match="degenerate"):
        multi_position(measure(model, tilt, 50, rng).mean(axis=1))
    with pytest.raises(ValueError, match="at least 10"):
        multi_position(data[:9])
