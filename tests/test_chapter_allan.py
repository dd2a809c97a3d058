"""imulib.chapters.allan: chapter 5 (the Allan variance, thesis §4.2, Figs. 4.3–4.5)."""

from types import SimpleNamespace

import matplotlib
import numpy as np
import pandas as pd
import pytest

from imulib import allan
from imulib.chapters import allan as ch5
from imulib.units import MICRO_G

matplotlib.use("Agg")

RATE_HZ = 100.0


def _white(n=2**17, sigma=1e-2, seed=0):
    return sigma * np.random.default_rng(seed).standard_normal(n)


def test_small_and_pm_format_as_the_tables_print():
    assert ch5.small(1e-13) == "< 1e-12" and ch5.small(3e-5) == "3e-05"
    assert ch5.pm(2.5e-6, 1.2e-7, 1e-6) == "2.5 ± 0.12"
    assert ch5.pm(2.5e-6, np.inf, 1e-6) == "2.5" and ch5.pm(np.nan, 1.0) == "—"


def test_standin_model_is_white_noise_plus_rounding_in_variance():
    N, lsb = 150e-6 * 9.80665, 6e-4  # m/s²/√Hz (LSM303D), m/s²
    model = SimpleNamespace(
        noise_density_mps2_per_rthz=[N] * 3,
        bias_instability_mps2=[1e-12] * 3,  # negligible (a GM σ must be positive)
        bias_corr_time_s=[100.0] * 3,
        scale_instability=[2e-5] * 3,
        scale_corr_time_s=[300.0] * 3,
    )
    tau = np.array([0.01, 1.0, 100.0])
    x = ch5.standin_model_adev(tau, model, "x", lsb, RATE_HZ)
    # Closed form (IEEE 1293 white term, rounding as white noise of LSB²/12 per sample).
    gm_b = allan.gauss_markov_adev(tau, 1e-12, 100.0)
    expected = np.sqrt(N**2 / tau + lsb**2 / 12 / (RATE_HZ * tau) + gm_b**2)
    np.testing.assert_allclose(x, expected, rtol=1e-12)
    z = ch5.standin_model_adev(tau, model, "z", lsb, RATE_HZ)
    gm = allan.gauss_markov_adev(tau, 2e-5 * 9.80665, 300.0)  # z reads 1 g: δS·g
    np.testing.assert_allclose(z**2 - x**2, gm**2, rtol=1e-6)  # a difference of squares


def test_estimator_table_agreement_and_the_overlapping_intervals_are_narrower():
    x = _white()
    taus = [0.01, 0.1, 1.0]
    nov = allan.adev_nonoverlapping(x, RATE_HZ, taus, unit="m/s^2")
    ov = allan.adev(x, RATE_HZ, taus, unit="m/s^2")
    table = ch5.estimator_table(nov, ov, nov.adev, ov.adev * (1 + 1e-3))
    assert (table["|rel. diff|"] == "< 1e-12").all()
    assert (table["|rel. diff| "] == "1e-03").all()
    # Overlapping clusters give more degrees of freedom (NIST SP 1065 §5.2): narrower intervals,
    # except at m = 1 where the two estimators are one.
    narrower = table["overlapping interval narrower by [%]"]
    assert narrower.iloc[0] == 0 and (narrower.iloc[1:] > 10).all()
    assert table["eq. 4.32 by hand [µg]"].tolist() == list(np.round(nov.adev / MICRO_G, 3))


def test_terms_table_shows_the_white_noise_density():
    sigma = 1e-2
    nt = allan.noise_terms(allan.adev(_white(sigma=sigma), RATE_HZ, unit="m/s^2"))
    table = ch5.terms_table(nt)
    assert list(table.index) == list("QNBKR")
    assert table.loc["N", "unit"] == "µg/√Hz"
    value = float(table.loc["N", "value"].split(" ± ")[0])
    # σ = N·√f_s (eq. 3.6): N = 1e-2/10 m/s²/√Hz = 1000 µg/√Hz, within 2 %.
    assert value == pytest.approx(sigma / np.sqrt(RATE_HZ) / MICRO_G, rel=0.02)


def test_last_octaves_table_counts_clusters_and_the_rule_of_thumb():
    x = _white(n=10_000)
    res = allan.adev(x, RATE_HZ, unit="m/s^2")
    nov = allan.adev_nonoverlapping(x, RATE_HZ, res.tau_s[res.m <= len(x) // 3], unit="m/s^2")
    table = ch5.last_octaves_table(res, len(x), nov)
    np.testing.assert_allclose(table["clusters N/m"], np.round(10_000 / res.m, 1))
    rule = np.round(100 / np.sqrt(2 * (10_000 / res.m - 1)), 0)
    np.testing.assert_array_equal(table["rule 1/√(2(N/m−1)) [%]"], rule)
    assert table["edf non-overlapping"].isna().sum() == (res.m > len(x) // 3).sum()


def test_held_samples_table_finds_repeated_samples():
    # Every value held for 5 samples at 10 Hz: 4 of 5 differences are zero, stretches of 0.4 s.
    v = np.repeat(np.arange(200, dtype=float), 5)
    df = pd.DataFrame({"az_mps2": v})
    row = ch5.held_samples_table(df, ["az_mps2"], 10.0).loc["az_mps2"]
    assert row["held samples [%]"] == pytest.approx(100 * 800 / 999, abs=0.05)
    assert row["held stretches"] == 200 and row["median stretch [s]"] == 0.4


def test_decimation_picking_samples_keeps_one_samples_noise():
    # Picking every 10th white sample keeps its σ: √10 above the 10-sample means at τ = 0.1 s;
    # the boxcar mean of 10 samples is the 100 Hz record's τ = 0.1 s cluster: ratio 1.
    x = _white(n=200_000)
    tau = 0.1 * 2.0 ** np.arange(6)
    ref = allan.adev(x, RATE_HZ, tau, unit="m/s^2")
    ways = {"pick": x[::10], "box": x.reshape(-1, 10).mean(axis=1)}
    table = ch5.decimation_table(ways, ref, 10.0, tau)
    ratio = table["σ(0.1 s) / σ_100 Hz(0.1 s)"]
    assert ratio["pick"] == pytest.approx(np.sqrt(10), rel=0.05)
    assert ratio["box"] == pytest.approx(1.0, rel=0.05)
    assert table.loc["box", "slope at 0.1 s"] == pytest.approx(-0.5, abs=0.05)


def test_minimum_table_units_and_minimum():
    rng = np.random.default_rng(1)
    walk = np.cumsum(1e-5 * rng.standard_normal(2**17))  # random walk: the curve turns up
    results = {
        "az_mps2": allan.adev(_white() + walk, RATE_HZ, unit="m/s^2"),
        "gz_rads": allan.adev(_white() * 1e-2 + walk * 1e-2, RATE_HZ, unit="rad/s"),
    }
    terms = {c: allan.noise_terms(r) for c, r in results.items()}
    table = ch5.minimum_table(results, terms)
    r = results["az_mps2"]
    k = int(np.argmin(r.adev))
    assert 0 < k < r.tau_s.size - 1  # a real minimum inside the range
    assert table.loc["az_mps2", "τ of the minimum [s]"] == round(float(r.tau_s[k]), 1)
    assert table.loc["az_mps2", "σ_min"].endswith("µg") and table.loc["gz_rads", "σ_min"].endswith(
        "°/h"
    )


def test_figures_draw_the_terms_and_the_clusters():
    coef = dict(
        Q=15 * MICRO_G, N=150 * MICRO_G, B=71 * MICRO_G, K=0.82 * MICRO_G, R=2.1e-3 * MICRO_G
    )
    terms = [(s, s, "?", 1.0, (0, 0)) for s in "QNBKR"]
    fig = ch5.plot_terms(np.logspace(-3, 6, 50), coef, terms)
    assert len(fig.axes[0].lines) == 6  # the sum and the five terms
    fig = ch5.plot_clusters(_white(n=1000), RATE_HZ, (0.1, 0.4), 2.0, "z")
    assert len(fig.axes) == 2  # one panel per cluster length
    assert fig.axes[1].get_title().startswith("τ = 0.4 s: 5 clusters of m = 40 samples")
