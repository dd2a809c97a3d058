"""imulib.chapters.error_model and error_model_plots: chapter 2 (the error model, thesis §3)."""

from types import SimpleNamespace

import matplotlib
import numpy as np
import pandas as pd
import pytest
import scipy.linalg

from imulib import calibration, sensors
from imulib import error_model as em
from imulib.chapters import error_model as ch2
from imulib.chapters import error_model_plots as ch2p
from imulib.units import DEG_PER_S, MICRO_G, MILLI_G, STANDARD_GRAVITY_MPS2

matplotlib.use("Agg")


def test_each_demonstration_has_its_own_reproducible_stream():
    rng_for = ch2.demo_streams(2017, ("a", "b", "c"))
    np.testing.assert_array_equal(rng_for("b").random(5), rng_for("b").random(5))
    assert not np.array_equal(rng_for("a").random(5), rng_for("b").random(5))
    # Stream i is child i of the seed, as SeedSequence.spawn numbers them.
    child = np.random.SeedSequence(2017).spawn(3)[2]
    np.testing.assert_array_equal(rng_for("c").random(5), np.random.default_rng(child).random(5))
    with pytest.raises(ValueError):
        rng_for("d")


def test_averages_of_white_noise_scatter_by_one_over_root_m():
    x = np.random.default_rng(0).standard_normal(400_000)
    got = ch2.std_of_averages(x, [1, 4, 100])
    # σ/√m; relative standard error of a std over K means ≈ 1/√(2K): 3 % at K = 4000.
    np.testing.assert_allclose(got, [1.0, 0.5, 0.1], rtol=0.05)
    alternating = np.tile([0.0, 1.0], 10)
    assert ch2.std_of_averages(np.r_[alternating, 7.0], [2])[0] == 0.0  # the tail is dropped


def test_time_window_is_half_open():
    df = pd.DataFrame({"t_s": np.arange(10) * 0.5})
    assert ch2.time_window(df, 1.0, 2.0)["t_s"].tolist() == [1.0, 1.5]


def test_noise_summary_reads_density_and_lsb_of_white_noise():
    rate_hz, sigma = 100.0, 2e-2  # m/s²
    x = 9.8 + sigma * np.random.default_rng(1).standard_normal(100_000)
    df = pd.DataFrame({"az_mps2": x})
    df.attrs["sensors"] = {"accel": ("LSM303D-accel", 2)}
    row = ch2.noise_summary(df, rate_hz).loc["az_mps2"]
    lsb = sensors.sensor("LSM303D-accel").sensitivity_si(2)
    assert row["mean"] == pytest.approx(9.8 / MILLI_G, abs=0.01)
    assert row["σ per sample"] == pytest.approx(sigma / MILLI_G, rel=0.01)
    assert row["σ from differences"] == pytest.approx(sigma / MILLI_G, rel=0.01)  # white: equal
    # Eq. 3.6, σ = N·√f_s: N = σ/√f_s.
    assert row["N = σ_diff/√f_s [unit/√Hz]"] == pytest.approx(sigma / 10 / MILLI_G, rel=0.01)
    assert row["σ / LSB"] == pytest.approx(sigma / lsb, rel=0.01)
    assert list(ch2.noise_summary(df, rate_hz).index) == ["az_mps2"]  # no gyro: no gyro rows


def test_model_check_is_eq_3_3_and_3_5_at_rest():
    T = np.eye(3) + np.diag([0.01, -0.02, 0.03])
    b_a, b_g = np.array([0.3, -0.2, 0.1]), np.array([1e-3, 2e-3, -3e-3])
    D = np.zeros((3, 3))
    D[0, 2] = 1e-4  # rad/s per m/s²
    card = SimpleNamespace(
        accel_model=SimpleNamespace(matrix=T, bias_mps2=b_a),
        gyro_model=SimpleNamespace(bias_rads=b_g, g_sensitivity_rads_per_mps2=D),
    )
    g = STANDARD_GRAVITY_MPS2
    a = T[:, 2] * g + b_a + [MICRO_G, 0, 0]  # one µg off on x
    w = b_g + D[:, 2] * g
    record = pd.DataFrame(
        [[*a, *w]] * 3, columns=["ax_mps2", "ay_mps2", "az_mps2", "gx_rads", "gy_rads", "gz_rads"]
    )
    check = ch2.model_check(card, record)
    assert check.loc["a_z", "model [mg or °/s]"] == pytest.approx(
        round((1.03 * g + 0.1) / MILLI_G, 3)
    )
    assert check.loc["ω_x", "model [mg or °/s]"] == pytest.approx(
        round((1e-3 + 1e-4 * g) / DEG_PER_S, 3)
    )
    assert check["difference [µg or °/h]"].tolist() == [1.0, 0, 0, 0, 0, 0]


def test_calibration_table_truth_and_z_scores():
    model = em.lsm303d_accel()
    rng = np.random.default_rng(3)
    reference = calibration.six_position_reference()
    six = [
        em.simulate_accel(model, np.tile(f, (2000, 1)), 100.0, rng).decoded_si for f in reference
    ]
    directions = rng.standard_normal((24, 3))
    directions /= np.linalg.norm(directions, axis=1, keepdims=True)
    means = np.array(
        [
            em.simulate_accel(model, np.tile(9.80665 * d, (2000, 1)), 100.0, rng).decoded_si.mean(
                axis=0
            )
            for d in directions
        ]
    )
    U, _ = scipy.linalg.rq(model.matrix)
    U = U * np.sign(np.diag(U))
    table = ch2.calibration_table(
        calibration.six_position(six),
        calibration.multi_position(means),
        model.matrix,
        U,
        model.bias_mps2,
    )
    assert table.loc["b_x", "true"] == pytest.approx(round(model.bias_mps2[0] / MILLI_G, 4))
    assert table.loc["S_y", "unit"] == "%" and table.loc["M_xz", "unit"] == "mrad"
    assert table.loc["S_y", "true"] == pytest.approx(round(100 * (model.matrix[1, 1] - 1), 4))
    # Unbiased estimates with correct standard errors: |z| below 4 for every parameter.
    assert np.abs(table["z (six)"]).max() < 4
    assert np.nanmax(np.abs(table["z (multi)"])) < 4


def test_figures_have_their_panels():
    t = np.arange(200) / 100.0
    a = np.sin(t)
    assert len(ch2p.plot_bias(t, a, a + 0.3, 0.3).axes) == 2
    fig = ch2p.plot_scale_factor(t, a, 1.1 * a, 0.1)
    # The error panel shows output − input = S·a, in mg.
    error_line = fig.axes[1].lines[0].get_ydata()
    np.testing.assert_allclose(error_line, 0.1 * a / MILLI_G)
    gz = np.zeros(6000)
    fig = ch2p.plot_g_sensitivity(np.arange(6000) / 100, gz, np.zeros(60), 0.0, 0.1)
    assert fig.axes[0].get_ylim() == pytest.approx((-0.75, 0.45))
