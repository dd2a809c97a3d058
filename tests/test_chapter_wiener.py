"""imulib.chapters.wiener: chapter 4 (the Wiener filter, thesis §4.3, Figs. 5.29–5.32)."""

import matplotlib
import numpy as np
import pandas as pd
import pytest

from imulib import kalman, models
from imulib.chapters import wiener as ch4
from imulib.chapters.kalman_cv import simulate_model
from imulib.units import MILLI_G

matplotlib.use("Agg")

DT = 0.02  # s


def _draws(q=1e-4, r=1e-4, steps=3000, seed=4):
    model = models.constant_acceleration(DT, q, r)
    x0, P0 = np.zeros(6), np.diag([0.0, 0.0, 1.0] * 2)
    X, Z = simulate_model(model, steps, 1, np.random.default_rng(seed), x0, P0)
    return model, x0, P0, X[0], Z[0]


def test_matrix_table_writes_zeros_as_zero():
    table = ch4.matrix_table(np.array([[1.0, 0.0], [0.02, 2e-4]]), ["a", "b"], ["c", "d"])
    assert (
        table.loc["a", "d"] == "0"
        and table.loc["b", "c"] == "0.02"
        and table.loc["b", "d"] == "0.0002"
    )


def test_tuning_scan_accepts_the_true_q_and_the_nis_falls_with_q():
    model, x0, P0, X, Z = _draws()
    qs = [1e-6, 1e-4, 1e-2]
    scan = ch4.tuning_scan(lambda q: models.constant_acceleration(DT, q, 1e-4), qs, Z, x0=x0, P0=P0)
    assert list(scan.columns) == [
        "NIS mean", "95 % lower", "95 % upper", "NIS inside", "ρ(1) x", "ρ(1) y",
        "Ljung–Box p (smaller)", "white",
    ]  # fmt: skip
    assert np.all(np.diff(scan["NIS mean"]) < 0)
    # On the model's own data the true q passes both tests; q ÷ 100 lags (ρ(1) > 0), fails.
    assert scan.loc[1e-4, "NIS inside"] and scan.loc[1e-4, "white"]
    assert not (scan.loc[1e-6, "NIS inside"] and scan.loc[1e-6, "white"])
    assert scan.loc[1e-6, "ρ(1) x"] > 0.1
    short = ch4.tuning_scan(
        lambda q: models.constant_acceleration(DT, q, 1e-4),
        qs,
        Z,
        x0=x0,
        P0=P0,
        axes=("y", "z"),
        bounds=False,
    )
    assert list(short.columns[:4]) == ["NIS mean", "NIS inside", "ρ(1) y", "ρ(1) z"]
    np.testing.assert_array_equal(short["NIS mean"], scan["NIS mean"])


def test_state_table_against_a_perfect_truth():
    model, x0, P0, X, Z = _draws(steps=1000)
    res = kalman.run(model, Z, x0=x0, P0=P0)
    names = list(model.state_names)
    measured = {"x": res.x[:, 0] + 1e-3, "vx": res.x[:, 1]}
    truth = pd.DataFrame({"x_m": res.x[:, 0], "vx_mps": res.x[:, 1]})
    table = ch4.state_table(res, names, measured, truth, {"x": "x_m", "vx": "vx_mps"}, 50.0)
    assert table.loc["x", "max |estimate − measured|"] == 0.001
    assert table.loc["x", "share of steps inside ±σ"] == 1.0  # |0| ≤ σ everywhere
    assert table.loc["vx", "σ at 10 s"] == round(res.std[500, 1], 4)
    assert "share of steps inside ±σ" not in ch4.state_table(res, names, measured, None, {}, 50.0)


def test_bias_drift_table_residual_bias_and_crossover_time():
    model, x0, P0, X, Z = _draws(steps=500)
    a_true = X[:, [2, 5]]
    t_s = np.arange(500) * DT
    corrected = {"none": a_true + 1e-2, "lead-in": a_true + 1e-4}
    runs = {k: kalman.run(model, z, x0=x0, P0=P0) for k, z in corrected.items()}
    truth = pd.DataFrame({"vx_mps": X[:, 1], "x_m": X[:, 0]})
    res = runs["none"]
    N = 1e-3  # m/s²/√Hz
    fig, table = ch4.plot_bias_drift(
        t_s, DT, runs, corrected, a_true, truth, (res.std[:, 1], res.std[:, 0]),
        {"none": "raw", "lead-in": "lead-in"}, N, "test",
    )  # fmt: skip
    assert table.loc["raw", "residual bias δb [µg]"] == pytest.approx(
        1e-2 / MILLI_G * 1e3, abs=1e-4
    )
    # t* = 4N²/(3δb²): where δb·t²/2 outgrows the position noise N·t^1.5/√3.
    assert table.loc["lead-in", "t* position [s]"] == pytest.approx(round(4 * N**2 / (3 * 1e-8), 4))
    assert table.loc["raw", "δb·T²/2 [m]"] == pytest.approx(round(1e-2 * t_s[-1] ** 2 / 2, 4))
    assert len(fig.axes) == 2


def test_error_figure_and_growth():
    model, x0, P0, X, Z = _draws(steps=300)
    res = kalman.run(model, Z, x0=x0, P0=P0)
    labels = ("position X", "m", "mm", 1e3)
    fig = ch4.plot_error_figure(
        "5.29", res.x[:, 0], res.std[:, 0], X[:, 0], None, 50.0, labels, "d"
    )
    assert fig.axes[0].get_title().startswith("Fig. 5.29")  # the thesis caption (FIGURES.csv)
    one = models.constant_acceleration(DT, 1e-4, 1e-4, axes=1)
    long = kalman.run(one, np.zeros(300), x0=np.zeros(3), P0=np.diag([0.0, 0.0, 1.0]))
    t = np.arange(1, 301) * DT
    exps = {"x": 3.0, "vx": 1.0, "ax": 0.0}
    steady = kalman.steady_state(one)
    fig = ch4.plot_growth(
        t, long.std**2, long.K[:, :, 0], steady, 10, {"x": t**3, "vx": t}, exps, one.state_names
    )
    assert [ln.get_label() for ln in fig.axes[0].lines][:1] == [
        "P[x,x]: position, m², fitted ∝ t^3.000"
    ]
