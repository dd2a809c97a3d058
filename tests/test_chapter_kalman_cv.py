"""imulib.chapters.kalman_cv and kalman_cv_plots: chapter 3 (model 1, thesis §4, §5.1–5.3)."""

from types import SimpleNamespace

import matplotlib
import numpy as np
import pandas as pd
import pytest

from imulib import kalman, models
from imulib.chapters import kalman_cv as cv
from imulib.chapters import kalman_cv_plots as cvp

matplotlib.use("Agg")

DT = 0.02  # s: the stand-ins' 50 Hz
SIGMA_V0 = 1e-3  # m/s


def _log(t, a):
    return pd.DataFrame({"t_s": t, "ax_mps2": a[:, 0], "ay_mps2": a[:, 1], "az_mps2": a[:, 2]})


def _model_data(q=1e-6, r=1e-6, steps=2000, runs=1, seed=1):
    model = models.constant_velocity(DT, q, r)
    x0, P0 = np.zeros(4), np.diag([0.0, SIGMA_V0**2] * 2)
    X, Z = cv.simulate_model(model, steps, runs, np.random.default_rng(seed), x0, P0)
    return model, x0, P0, X, Z


def _chain(n=2000, seed=3, q=1e-6):
    # White acceleration of 1 mg per sample on both axes, through the chapter's chain.
    rng = np.random.default_rng(seed)
    t = np.arange(n) * DT
    a = 1e-2 * rng.standard_normal((n, 2))
    chain = cv.cv_chain(t, a, q, cv.r_from_noise(1e-2, DT), "continuous", DT, SIGMA_V0)
    chain["q"] = q
    return chain


def test_lead_in_removes_the_window_mean_and_calibration_inverts_the_model():
    rng = np.random.default_rng(0)
    t = np.arange(500) * DT
    a_true = np.column_stack([np.sin(t), np.cos(t), np.full_like(t, 9.8)])
    T = np.eye(3) + 1e-2 * rng.standard_normal((3, 3))  # scale factors and misalignments
    b = np.array([0.3, -0.2, 0.1])  # m/s²
    log = _log(t, a_true @ T.T + b)  # thesis eq. 3.3: ã = T a + b
    got = cv.horizontal_acceleration(log, "calibration", SimpleNamespace(matrix=T, bias_mps2=b))
    np.testing.assert_allclose(got, a_true[:, :2], rtol=0, atol=1e-12)
    lead = cv.horizontal_acceleration(log, "lead-in", window_s=(0.0, 2.0))
    assert np.abs(lead[t < 2.0].mean(axis=0)).max() < 1e-12
    raw = cv.horizontal_acceleration(log, "none")
    np.testing.assert_allclose(raw - lead, np.broadcast_to(raw[t < 2.0].mean(axis=0), raw.shape))
    with pytest.raises(ValueError, match="'perfect'"):
        cv.horizontal_acceleration(log, "perfect")


def test_still_window_is_the_parameter_else_the_stand_ins_lead_in():
    assert cv.still_window("moving-2000", (1.0, 3.0)) == (1.0, 3.0)
    # Data card (imulib.standin): moving-2000 lies still 5 s, moving-50000 10 s.
    assert cv.still_window("moving-2000") == (0.0, 5.0)
    assert cv.still_window("moving-50000") == (0.0, 10.0)


def test_r_is_one_sample_of_noise_integrated_over_one_step():
    # r = (σΔt)² per axis: σ = 0.01 m/s², Δt = 0.02 s -> (2e-4 m/s)² = 4e-8 (m/s)².
    np.testing.assert_allclose(cv.r_from_noise([0.01, 0.02], DT), [4e-8, 1.6e-7], rtol=1e-12)


def test_simulated_states_have_the_covariance_of_the_model_recursion():
    model, x0, P0, X, Z = _model_data(q=1e-4, steps=50, runs=4000)
    assert X.shape == (4000, 50, 4) and Z.shape == (4000, 50, 2)
    P = P0.copy()
    for _ in range(50):
        P = model.F @ P @ model.F.T + model.Q
    # Sample variances of 4000 draws: relative standard error √(2/4000) ≈ 2.2 %.
    np.testing.assert_allclose(X[:, -1].var(axis=0), np.diag(P), rtol=0.1)
    innov = Z[:, -1] - X[:, -1] @ model.H.T
    np.testing.assert_allclose(innov.var(axis=0), np.diag(model.R), rtol=0.1)


def test_nis_tuned_q_sets_the_nis_to_two_and_finds_the_true_q():
    q_true = 1e-6
    model, x0, P0, X, Z = _model_data(q=q_true, steps=5000)
    q = cv.nis_tuned_q(Z[0], DT, float(model.R[0, 0]), "continuous", P0)
    res = kalman.run(models.constant_velocity(DT, q, float(model.R[0, 0])), Z[0], x0=x0, P0=P0)
    assert abs(kalman.nis(res).mean - 2) < 1e-6
    assert q_true / 2 < q < 2 * q_true  # on the model's own data the NIS recovers its q


def test_cv_chain_integrates_a_constant_acceleration_exactly():
    t = np.arange(200) * DT
    a = np.column_stack([np.full_like(t, 0.02), np.zeros_like(t)])
    chain = cv.cv_chain(t, a, 1e-6, 1e-8, "continuous", DT, SIGMA_V0)
    # The trapezoid rule is exact for a line: v = a t, p = a t²/2.
    np.testing.assert_allclose(chain["v"][:, 0], 0.02 * t, atol=1e-15)
    np.testing.assert_allclose(chain["p"][:, 0], 0.01 * t**2, atol=1e-15)
    np.testing.assert_array_equal(np.diag(chain["P0"]), [0.0, SIGMA_V0**2, 0.0, SIGMA_V0**2])
    assert chain["result"].x.shape == (200, 4) and chain["model"].dt == DT


def test_line_fit_and_deviation_of_a_parabola_are_one_sixth():
    # The least-squares line of t² on [0, 1] is t − 1/6; its largest distance is 1/6 (at the ends).
    t = np.linspace(0.0, 1.0, 100_001)
    assert cv.line_deviation(t, t**2) == pytest.approx(1 / 6, abs=1e-4)
    seg, fit, share = cv.line_fit(t, (1 - t) ** 2, 0.0)  # falls to its lowest point at t = 1
    assert seg[0] == 0 and seg[-1] == t.size - 1 and share == pytest.approx(1 / 6, abs=1e-4)
    assert cv.line_fit(t, -3 * t, 0.25)[2] < 1e-10 and cv.line_fit(t, -3 * t, 0.25)[0][0] == 25_000


def test_marks_for_marks_the_first_turn_and_the_line():
    n = 400
    t = np.arange(n) * DT
    y = np.where(np.arange(n) < 100, -1e-4 * np.arange(n), -1e-2 + 1e-4 * (np.arange(n) - 100))
    x = np.column_stack([-t, np.zeros(n), y, np.zeros(n)])
    chain = {"t": t, "result": SimpleNamespace(x=x)}
    marks = cv.marks_for(chain, None, 0.0, turn_m=5e-3, line_share=0.05)
    ((k, values, style),) = marks[("position", "Y")]
    assert k[0] == 101 and values[0] == pytest.approx(-1e-2)  # iteration = index + 1
    assert "turns at iteration 101" in style["label"]
    ((k_line, fit, style),) = marks[("position", "X")]
    np.testing.assert_allclose(fit, -t[k_line - 1], atol=1e-9)
    assert "largest distance 0.0 %" in style["label"]


def test_agreement_table_flags_a_difference_above_the_tolerance():
    x = np.ones((3, 4))
    ref = (x, x, x)
    table = cv.agreement_table(ref, {"same": ref, "off": (x * (1 + 1e-9), x, x)})
    assert table.loc["same"].all()
    assert not table.loc["off", "max |Δx| / max |x| < 1e-12"]
    assert table.loc["off", "max |ΔP| / max |P| < 1e-12"]


def test_consistency_table_trapezoid_increments_correlate_by_one_half():
    # Δv_k = (a_k + a_{k+1})Δt/2 for white a: consecutive increments share one sample, ρ(1) = 1/2.
    table, white = cv.consistency_table({"g": _chain(n=20_000)})
    assert table.loc["g", "ρ(1) of Δz, x (r → 0)"] == pytest.approx(0.5, abs=0.03)
    assert table.loc["g", "ρ(1) of Δz, y (r → 0)"] == pytest.approx(0.5, abs=0.03)
    assert bool(table.loc["g", "both"]) == bool(table.loc["g", "NIS inside"] and white.white)


def test_gain_table_reaches_the_dare_gain():
    chain = _chain()
    table = cv.gain_table({"run": chain})["run"]
    ss = kalman.steady_state(chain["model"])
    assert table["max |K_last − K_DARE| < 1e-12"] and table["var(vx) = DARE to 1e-9 (relative)"]
    assert table["velocity gain"] == pytest.approx(ss.K[1, 0], abs=1e-6)
    assert 0 < table["convergence factor ρ"] < 1


def test_q_form_table_discrete_over_continuous_q_vv_is_dt():
    # Same number q: discrete Q_vv = qΔt², continuous Q_vv = qΔt (eq. 4.21), ratio Δt.
    q, r = 100.0, 1.0
    forms, z = {}, np.zeros((50, 2))
    P0 = np.diag([0.0, 1e-6] * 2)
    for form in ("continuous", "discrete"):
        m = models.constant_velocity(DT, q, r, q_form=form)
        forms[form] = (m, kalman.run(m, z, x0=np.zeros(4), P0=P0))
    table = cv.q_form_table(forms, P0, z)
    assert table.loc["Q_vv / R", "continuous"] == pytest.approx(q * DT / r)
    assert table.loc["Q_vv / R", "discrete"] == pytest.approx(q * DT**2 / r)
    assert table.loc["RMS(v̂ − truth) [mm/s]", "continuous"] == 0.0  # zero data, zero start


def test_nees_of_the_right_filter_is_the_state_dimension():
    model, x0, P0, X, Z = _model_data(q=1e-4, steps=100, runs=200)
    wrong = models.constant_velocity(DT, 1e-8, float(model.R[0, 0]))
    table, tests = cv.nees_table({"right": model, "wrong": wrong}, X, Z, x0, P0)
    assert table.loc["right", "time-averaged mean NEES (4 expected)"] == pytest.approx(4, abs=0.3)
    assert table.loc["right", "velocities only (2 expected)"] == pytest.approx(2, abs=0.2)
    assert table.loc["right", "consistent"] and not table.loc["wrong", "consistent"]
    assert tests["right"].dof == 4


def test_the_nis_falls_as_q_grows_and_is_inside_at_the_true_q():
    model, x0, P0, X, Z = _model_data(q=1e-4, steps=200, runs=50)
    factors = [0.01, 1.0, 100.0]
    sweep = cv.nis_sweep(
        lambda f: models.constant_velocity(DT, 1e-4 * f, float(model.R[0, 0])),
        factors,
        X,
        Z,
        Z[0],
        X[0][:, [1, 3]],
        x0,
        P0,
    )
    assert np.all(np.diff(sweep["NIS model data"]) < 0)
    table = cv.tuning_table(sweep)
    assert table["NIS model inside"].tolist() == [False, True, False]
    np.testing.assert_allclose(
        sweep["Qvv/R"], [f * 1e-4 * DT / float(model.R[0, 0]) for f in factors]
    )


def test_verdict_table_is_a_markdown_table_with_a_dash_for_no_counterpart():
    text = cv.verdict_table([("5.1", "a", "b", "c"), ("5.2", "d", "e", "f")], {"5.1": "real"})
    lines = text.splitlines()
    assert lines[1] == "|---|---|---|---|---|"
    assert lines[2:] == ["| 5.1 | a | b | c | real |", "| 5.2 | d | e | f | — |"]


def test_summary_table_rms_against_a_known_truth():
    chain = _chain(n=300)
    truth = pd.DataFrame(
        {
            "x_m": chain["result"].x[:, 0] - 1e-3,
            "y_m": chain["result"].x[:, 2],
            "vx_mps": chain["result"].x[:, 1],
            "vy_mps": chain["result"].x[:, 3] + 2e-3,
        }
    )
    table = cv.summary_table([{"name": "r", "truth": truth}], {"r": chain})["r"]
    assert table["X position: RMS(estimate − truth) [mm]"] == "1"
    assert table["Y velocity: RMS(estimate − truth) [mm/s]"] == "2"
    assert table["iterations"] == "300"


def test_the_thesis_figures_panels_and_the_nees_figure():
    chain = _chain(n=300)
    model, x0, P0, X, Z = _model_data(steps=50, runs=20)
    (signal,) = cvp.signal_panels(chain, "position", "X")
    assert [kw["label"] for _, _, kw in signal["lines"]] == [
        "Kalman estimate",
        "measurement (integrated acceleration)",
    ]
    np.testing.assert_array_equal(signal["lines"][1][1], chain["p"][:, 0])
    truth = pd.DataFrame({"vy_mps": chain["v"][:, 1]})
    panels = cvp.error_panels(chain, "velocity", "Y", truth)
    assert len(panels) == 2 and panels[0]["yscale"] == "log"
    sigma = 1e3 * chain["result"].std[:, 3]
    assert panels[0]["ylim"][0] == pytest.approx(1e-3 * sigma.max())  # three decades below max σ
    (gain,) = cvp.gain_panels(chain, "velocity", compare=model)
    steady = kalman.steady_state(chain["model"]).K[1, 0]
    assert gain["hlines"][0][0] == pytest.approx(steady)  # the DARE limit (kalman.steady_state)
    assert len(gain["lines"]) == 3 and len(gain["hlines"]) == 2
    _, tests = cv.nees_table({"right": model}, X, Z, x0, P0)
    fig = cvp.plot_nees(tests, 20, 1)
    assert len(fig.axes) == 1 and fig.axes[0].get_yscale() == "log"
