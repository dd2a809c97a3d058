"""Tests of imulib.error_model: the simulator's statistics against its parameters.

Tolerances come from sampling theory and are 5 standard errors unless stated:
the sample standard deviation of n independent normal samples has relative standard
error 1/√(2n); a sample mean has standard error σ/√n; the Allan deviation from M
non-overlapping clusters has relative error ≈ 1/√(2(M − 1)) (IEEE Std 952-1997,
Annex C; NIST SP 1065); the lag-1 autocorrelation of an AR(1) series has standard error
√((1 − φ²)/n) and its sample variance relative standard error √(2(1 + φ²)/(n(1 − φ²)))
(Bartlett's formulas; Box, Jenkins & Reinsel, *Time Series Analysis*, ch. 2).
"""

import math

import allantools
import numpy as np
import pytest

from imulib.error_model import (
    AccelErrorModel,
    GyroErrorModel,
    gauss_markov,
    l3gd20h_gyro,
    lsm303d_accel,
    random_walk,
    simulate_accel,
    simulate_gyro,
    white_noise,
    white_noise_sigma,
)
from imulib.sensors import sensor
from imulib.units import DEG_PER_S, MICRO_G, MILLI_G, STANDARD_GRAVITY_MPS2

G = STANDARD_GRAVITY_MPS2


def rng(seed=0):
    return np.random.default_rng(seed)


def at_rest(n):
    return np.tile([0.0, 0.0, G], (n, 1))


# --- white noise ------------------------------------------------------------------------------


def test_white_noise_sample_sigma_is_density_times_sqrt_rate():
    n, fs = 200_000, 100.0
    density = 150 * MICRO_G  # LSM303D An
    model = AccelErrorModel(noise_density_mps2_per_rthz=density)
    rec = simulate_accel(model, np.zeros((n, 3)), fs, rng(1))
    expected = density * math.sqrt(fs)  # σ_sample = N·√f_s (module convention)
    std = rec.output_si.std(axis=0)
    assert np.all(np.abs(std / expected - 1) < 5 / math.sqrt(2 * n))
    assert np.all(np.abs(rec.output_si.mean(axis=0)) < 5 * expected / math.sqrt(n))
    assert white_noise_sigma(density, fs) == pytest.approx(expected, rel=1e-15)


def test_white_noise_allan_deviation_at_one_second_is_the_density():
    # The convention's point: σ_Allan(τ = 1 s) = N (IEEE Std 952, σ² = N²/τ), not N/√2.
    fs, n_clusters = 100.0, 2000
    density = 0.011 * DEG_PER_S  # L3GD20H Rn
    x = white_noise(int(fs) * n_clusters, fs, density, rng(2))
    taus, adev, *_ = allantools.adev(x, rate=fs, data_type="freq", taus=[1.0])
    assert taus[0] == pytest.approx(1.0)
    assert adev[0] == pytest.approx(density, rel=5 / math.sqrt(2 * (n_clusters - 1)))


# --- deterministic terms ----------------------------------------------------------------------


def test_mean_is_the_bias():
    n, fs = 100_000, 50.0
    bias = np.array([30.0, -20.0, 45.0]) * MILLI_G
    density = 150 * MICRO_G
    model = AccelErrorModel(bias_mps2=bias, noise_density_mps2_per_rthz=density)
    rec = simulate_accel(model, np.zeros((n, 3)), fs, rng(3))
    sigma = density * math.sqrt(fs)
    assert np.all(np.abs(rec.output_si.mean(axis=0) - bias) < 5 * sigma / math.sqrt(n))
    # The decoded counts carry the same mean: rounding adds at most ½ LSB.
    lsb = rec.lsb_si
    assert np.all(np.abs(rec.decoded_si.mean(axis=0) - bias) < 5 * sigma / math.sqrt(n) + lsb)


def test_scale_and_misalignment_applied_as_thesis_eq_3_3():
    s = np.array([5e-3, -3e-3, 8e-3])
    m6 = np.array([2.0, -1.5, 1.0, 2.5, -2.0, 1.2]) * 1e-3  # E_xy, E_xz, E_yx, E_yz, E_zx, E_zy
    b = np.array([0.1, -0.2, 0.3])
    model = AccelErrorModel(bias_mps2=b, scale_factor=s, misalignment_rad=m6)
    m = np.array([[0, m6[0], m6[1]], [m6[2], 0, m6[3]], [m6[4], m6[5], 0]])
    np.testing.assert_array_equal(np.asarray(model.misalignment_rad), m)
    a = rng(4).uniform(-15, 15, (500, 3))
    rec = simulate_accel(model, a, 100.0, rng(5))
    expected = a @ (np.eye(3) + np.diag(s) + m).T + b  # eq. 3.3 written as a matrix product
    np.testing.assert_allclose(rec.output_si, expected, rtol=0, atol=1e-13)
    # One case by hand: z up reads M_xz·g + b_x on x and (1 + S_z)·g + b_z on z.
    one = simulate_accel(model, at_rest(1), 100.0, rng(6)).output_si[0]
    assert one[0] == pytest.approx(m6[1] * G + b[0], abs=1e-14)
    assert one[2] == pytest.approx((1 + s[2]) * G + b[2], abs=1e-14)


def test_gyro_g_sensitivity_diagonal_and_general():
    d = np.array([1e-4, 2e-4, 3e-4])
    model = GyroErrorModel(bias_rads=[0.01, 0.02, 0.03], g_sensitivity_rads_per_mps2=d)
    f = rng(7).uniform(-12, 12, (100, 3))
    rec = simulate_gyro(model, np.zeros((100, 3)), 100.0, rng(8), specific_force_mps2=f)
    np.testing.assert_allclose(rec.output_si, [0.01, 0.02, 0.03] + f * d, rtol=0, atol=1e-15)
    full = rng(9).uniform(-1e-4, 1e-4, (3, 3))
    model = GyroErrorModel(g_sensitivity_rads_per_mps2=full)
    rec = simulate_gyro(model, np.zeros((100, 3)), 100.0, rng(8), specific_force_mps2=f)
    np.testing.assert_allclose(rec.output_si, f @ full.T, rtol=0, atol=1e-15)
    # At rest the gyro feels +1 g on z: a (3,) specific force broadcasts.
    rec = simulate_gyro(model, np.zeros((4, 3)), 100.0, rng(8), specific_force_mps2=[0, 0, G])
    np.testing.assert_allclose(rec.output_si, np.tile(full[:, 2] * G, (4, 1)), atol=1e-15)


def test_gyro_with_g_sensitivity_needs_the_specific_force():
    with pytest.raises(ValueError, match="specific_force_mps2"):
        simulate_gyro(l3gd20h_gyro(), np.zeros((10, 3)), 100.0, rng())


def test_record_terms_add_up_to_the_output():
    n = 5000
    acc = lsm303d_accel(random_walk_mps2_per_rts=1e-4)
    a = at_rest(n) + rng(10).normal(0, 0.1, (n, 3))
    rec = simulate_accel(acc, a, 100.0, rng(11))
    m = np.asarray(acc.misalignment_rad)
    recomposed = a * (1 + rec.scale_factor) + a @ m.T + rec.bias_si + rec.white_noise_si
    np.testing.assert_allclose(rec.output_si, recomposed, rtol=0, atol=1e-12)


# --- ADC: quantisation and saturation ---------------------------------------------------------


def test_counts_quantise_at_the_full_scale_lsb():
    model = lsm303d_accel(noise_density_mps2_per_rthz=0.0)
    rec = simulate_accel(model, at_rest(1000), 100.0, rng(12))
    lsb = 0.061e-3 * G  # LSM303D LA_So at ±2 g (datasheet Table 3)
    assert rec.lsb_si == pytest.approx(lsb, rel=1e-12)
    np.testing.assert_array_equal(rec.counts, np.rint(rec.output_si / lsb).astype(np.int16))
    assert np.abs(rec.decoded_si - rec.output_si).max() <= lsb / 2 * (1 + 1e-12)
    # ±4 g halves the resolution: 0.122 mg/LSB.
    assert lsm303d_accel(4).lsb_si == pytest.approx(0.122e-3 * G, rel=1e-12)


def test_counts_saturate_at_int16():
    model = AccelErrorModel()  # ideal sensor at ±2 g: 32767 counts ≈ 1.999 g
    a = np.array([[3 * G, -3 * G, 1.0 * G], [1.99 * G, -2.0 * G, 0.0]])
    rec = simulate_accel(model, a, 100.0, rng())
    assert rec.counts.dtype == np.int16
    np.testing.assert_array_equal(rec.counts[0], [32767, -32768, round(G / (0.061e-3 * G))])
    np.testing.assert_array_equal(rec.saturated, [[True, True, False], [False, True, False]])
    # -2 g is -32787 LSB at 0.061 mg/LSB: just beyond -32768.
    assert rec.counts[1, 1] == -32768 and rec.counts[1, 0] == round(1.99 / 0.061e-3)


# --- stochastic processes ---------------------------------------------------------------------


def test_gauss_markov_variance_and_lag1_autocorrelation():
    n, fs, sigma, tc = 400_000, 100.0, 2.0, 0.5
    x = gauss_markov(n, fs, [sigma] * 3, tc, rng(13))
    phi = math.exp(-1 / (fs * tc))
    # Var of the sample variance of AR(1): 2σ⁴(1 + φ²)/(n(1 − φ²)) (Bartlett).
    rel_se_var = math.sqrt(2 * (1 + phi**2) / (n * (1 - phi**2)))
    var = x.var(axis=0)
    assert np.all(np.abs(var / sigma**2 - 1) < 5 * rel_se_var)
    xc = x - x.mean(axis=0)
    r1 = (xc[1:] * xc[:-1]).sum(axis=0) / (xc**2).sum(axis=0)
    assert np.all(np.abs(r1 - phi) < 5 * math.sqrt((1 - phi**2) / n))


def test_gauss_markov_starts_stationary():
    # 20,000 independent short series: the first samples already have variance σ².
    k, sigma = 20_000, 3.0
    x = gauss_markov(3, 10.0, np.full(k, sigma), 2.0, rng(14))
    var = x.var(axis=1)
    assert np.all(np.abs(var / sigma**2 - 1) < 5 * math.sqrt(2 / k))


def test_random_walk_variance_grows_as_k_squared_t():
    k_walks, n, fs, kk = 5000, 1000, 100.0, 0.3
    x = random_walk(n, fs, np.full(k_walks, kk), rng(15))
    np.testing.assert_array_equal(x[0], 0.0)
    for i in (10, 100, 999):
        t = i / fs
        assert x[i].var() == pytest.approx(kk**2 * t, rel=5 * math.sqrt(2 / k_walks))


def test_bias_instability_in_the_simulator_has_its_sigma():
    n, fs = 200_000, 100.0
    sigma, tc = 20 * MICRO_G, 1.0
    model = AccelErrorModel(bias_instability_mps2=sigma, bias_corr_time_s=tc)
    rec = simulate_accel(model, np.zeros((n, 3)), fs, rng(16))
    phi = math.exp(-1 / (fs * tc))
    rel_se = math.sqrt(2 * (1 + phi**2) / (n * (1 - phi**2)))
    assert np.all(np.abs(rec.bias_si.var(axis=0) / sigma**2 - 1) < 5 * rel_se)


def test_scale_instability_multiplies_the_input():
    n, fs = 100_000, 100.0
    sigma = 1e-3
    model = AccelErrorModel(scale_instability=sigma, scale_corr_time_s=0.1)
    rec = simulate_accel(model, at_rest(n), fs, rng(17))
    np.testing.assert_allclose(rec.output_si[:, 2], G * (1 + rec.scale_factor[:, 2]), rtol=1e-15)
    np.testing.assert_array_equal(rec.output_si[:, :2], 0.0)  # no input on x, y: no error
    phi = math.exp(-1 / (fs * 0.1))
    rel_se = math.sqrt(2 * (1 + phi**2) / (n * (1 - phi**2)))
    assert rec.scale_factor[:, 2].var() == pytest.approx(sigma**2, rel=5 * rel_se)


# --- reproducibility --------------------------------------------------------------------------


def test_same_seed_same_record_and_terms_have_their_own_streams():
    a = at_rest(2000)
    r1 = simulate_accel(lsm303d_accel(), a, 100.0, rng(18))
    r2 = simulate_accel(lsm303d_accel(), a, 100.0, rng(18))
    np.testing.assert_array_equal(r1.counts, r2.counts)
    np.testing.assert_array_equal(r1.output_si, r2.output_si)
    r3 = simulate_accel(lsm303d_accel(), a, 100.0, rng(19))
    assert not np.array_equal(r1.white_noise_si, r3.white_noise_si)
    # Switching off the Gauss–Markov terms leaves the white noise draws unchanged.
    quiet = lsm303d_accel(bias_instability_mps2=0.0, scale_instability=0.0)
    r4 = simulate_accel(quiet, a, 100.0, rng(18))
    np.testing.assert_array_equal(r1.white_noise_si, r4.white_noise_si)
    # A shorter record is the beginning of a longer one.
    r5 = simulate_accel(lsm303d_accel(), a[:500], 100.0, rng(18))
    np.testing.assert_array_equal(r5.counts, r1.counts[:500])


def test_records_are_read_only():
    rec = simulate_accel(lsm303d_accel(), at_rest(10), 100.0, rng())
    with pytest.raises(ValueError):
        rec.counts[0, 0] = 0


# --- presets ----------------------------------------------------------------------------------


def test_presets_carry_the_datasheet_values():
    acc, gyr = lsm303d_accel(), l3gd20h_gyro()
    # LSM303D An = 150 µg/√Hz, L3GD20H Rn = 0.011 °/s/√Hz (datasheet Tables 3).
    assert acc.noise_density_mps2_per_rthz == pytest.approx((150e-6 * G,) * 3, rel=1e-12)
    assert gyr.noise_density_rads_per_rthz == pytest.approx((0.011 * math.pi / 180,) * 3)
    assert acc.full_scale == 2 and gyr.full_scale == 245
    assert gyr.lsb_si == pytest.approx(8.75e-3 * math.pi / 180, rel=1e-12)
    # Fixed biases inside the typical offsets: ±60 mg, ±25 °/s.
    assert np.all(np.abs(acc.bias_mps2) <= sensor("LSM303D-accel").offset_typ_native * G)
    assert np.all(np.abs(gyr.bias_rads) <= 25 * DEG_PER_S)


def test_preset_bias_draw_stays_within_typical_offset():
    draws = np.array([lsm303d_accel(rng=rng(s)).bias_mps2 for s in range(200)])
    assert np.all(np.abs(draws) <= 60 * MILLI_G)
    assert draws.std() > 20 * MILLI_G  # uniform on ±60 mg: σ = 34.6 mg, not a fixed value
    gyros = np.array([l3gd20h_gyro(rng=rng(s)).bias_rads for s in range(50)])
    assert np.all(np.abs(gyros) <= 25 * DEG_PER_S)


def test_preset_overrides_and_noise_only():
    acc = lsm303d_accel(4, bias_mps2=0.0)
    assert acc.full_scale == 4 and acc.bias_mps2 == (0.0, 0.0, 0.0)
    q = l3gd20h_gyro().noise_only()
    assert q.bias_rads == (0.0,) * 3 and not np.any(q.g_sensitivity_rads_per_mps2)
    assert q.noise_density_rads_per_rthz == l3gd20h_gyro().noise_density_rads_per_rthz
    rec = simulate_gyro(q, np.zeros((5, 3)), 100.0, rng())  # no specific force needed now
    np.testing.assert_array_equal(rec.output_si, rec.white_noise_si)


def test_models_are_frozen_and_hashable():
    acc = lsm303d_accel()
    with pytest.raises(AttributeError):
        acc.bias_mps2 = (0, 0, 0)
    assert hash(acc) == hash(lsm303d_accel()) and acc == lsm303d_accel()


# --- bad input --------------------------------------------------------------------------------


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(noise_density_mps2_per_rthz=-1e-3), "noise_density"),
        (dict(bias_instability_mps2=[0, -1, 0]), "bias_instability"),
        (dict(bias_corr_time_s=0.0), "bias_corr_time_s"),
        (dict(scale_corr_time_s=-5.0), "scale_corr_time_s"),
        (dict(scale_factor=[-1.0, 0, 0]), "singular"),
        (dict(misalignment_rad=np.eye(3) * 1e-3), "diagonal"),
        (dict(misalignment_rad=np.zeros((2, 2))), "misalignment_rad"),
        (dict(bias_mps2=[1.0, 2.0]), "bias_mps2"),
        (dict(bias_mps2=[np.nan, 0, 0]), "finite"),
        (dict(sensor="L3GD20H-gyro"), "not acceleration"),
        (dict(full_scale=3), "full scale"),
    ],
)
def test_bad_model_parameters_raise(kwargs, match):
    with pytest.raises(ValueError, match=match):
        AccelErrorModel(**kwargs)


def test_singular_misalignment_raises():
    # Rows x and y identical: det(I + M) = 0.
    with pytest.raises(ValueError, match="singular"):
        AccelErrorModel(misalignment_rad=[[0, 1, 0], [1, 0, 0], [0, 0, 0]])


def test_bad_simulation_input_raises():
    m = AccelErrorModel()
    with pytest.raises(ValueError, match="rate_hz"):
        simulate_accel(m, np.zeros((5, 3)), 0.0, rng())
    with pytest.raises(ValueError, match="rate_hz"):
        simulate_accel(m, np.zeros((5, 3)), float("nan"), rng())
    with pytest.raises(ValueError, match=r"\(N, 3\)"):
        simulate_accel(m, np.zeros((5, 2)), 100.0, rng())
    bad = np.zeros((5, 3))
    bad[2, 1] = np.inf
    with pytest.raises(ValueError, match="1 sample"):
        simulate_accel(m, bad, 100.0, rng())
    with pytest.raises(TypeError, match="Generator"):
        simulate_accel(m, np.zeros((5, 3)), 100.0, 42)
    with pytest.raises(TypeError, match="AccelErrorModel"):
        simulate_accel(GyroErrorModel(), np.zeros((5, 3)), 100.0, rng())
    with pytest.raises(ValueError, match="samples"):
        simulate_gyro(
            GyroErrorModel(), np.zeros((5, 3)), 100.0, rng(), specific_force_mps2=np.zeros((4, 3))
        )
    with pytest.raises(ValueError, match="≥ 0"):
        white_noise(10, 100.0, -1.0, rng())
    with pytest.raises(ValueError, match="> 0"):
        gauss_markov(10, 100.0, 1.0, 0.0, rng())
    with pytest.raises(ValueError, match="n_samples"):
        random_walk(0, 100.0, 1.0, rng())
