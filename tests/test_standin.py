"""Tests of imulib.standin: bit-identical generation, the log format, decoding, truth.

Sources of expected values: imulib.logs.read_log as the decoder (decoded = counts·LSB,
within ½ LSB of the simulated analogue output, the rounding of imulib.sensors.si_to_counts);
closed-form kinematics (velocity the derivative of position; central differences err by at
most Δt²/6·max|x‴|); sampling theory for noise statistics (5 standard errors).
"""

import math
from pathlib import Path

import numpy as np
import pytest

from imulib.error_model import white_noise_sigma
from imulib.logs import read_log
from imulib.standin import (
    LOG_COLUMNS,
    STANDINS,
    TRUTH_COLUMNS,
    generate_all,
)
from imulib.tooling.datacards import card as data_card
from imulib.units import STANDARD_GRAVITY_MPS2

G = STANDARD_GRAVITY_MPS2
SMALL = 400  # samples per stand-in in the fast tests
CARDS = Path(__file__).resolve().parents[1] / "data" / "standin"


def test_registry():
    assert set(STANDINS) == {
        "static-882472",
        "moving-2000",
        "moving-50000",
        "synthetic-rest",
        "synthetic-constant-accel",
    }
    sizes = {name: s.n_samples for name, s in STANDINS.items()}
    # The thesis's numbers: 882,472 static samples; 2,000 and 50,000 iterations.
    assert sizes["static-882472"] == 882_472
    assert sizes["moving-2000"] == 2_000 and sizes["moving-50000"] == 50_000
    assert len({s.seed for s in STANDINS.values()}) == len(STANDINS)
    for name, s in STANDINS.items():
        assert s.filename == f"standin/{name}.log"
        assert (s.truth_filename is None) == (s.kind == "static")
        opts = s.read_options
        assert opts["format"] == "columns" and tuple(opts["columns"]) == LOG_COLUMNS
        assert opts["accel_full_scale"] == 2 and opts["gyro_full_scale"] == 245


@pytest.mark.parametrize("name", sorted(STANDINS))
def test_generation_is_bit_identical_and_a_prefix_of_the_full_run(name, tmp_path):
    s = STANDINS[name]
    a = s.generate(tmp_path / "a", n_samples=SMALL)
    b = s.generate(tmp_path / "b", n_samples=SMALL)
    assert [p.relative_to(tmp_path / "a") for p in a] == [p.relative_to(tmp_path / "b") for p in b]
    for pa, pb in zip(a, b, strict=True):
        assert pa.read_bytes() == pb.read_bytes()
    # A shorter run is the beginning of a longer one, line for line.
    c = s.generate(tmp_path / "c", n_samples=SMALL // 2)
    lines = a[0].read_bytes().splitlines(keepends=True)
    assert c[0].read_bytes() == b"".join(lines[: SMALL // 2])


def test_full_moving_2000_run_is_bit_identical(tmp_path):
    s = STANDINS["moving-2000"]
    a, b = s.generate(tmp_path / "a"), s.generate(tmp_path / "b")
    assert len(a) == 2
    for pa, pb in zip(a, b, strict=True):
        assert pa.read_bytes() == pb.read_bytes()
    assert a[0].read_bytes().count(b"\n") == 2000


def test_log_format_is_integers_with_millis_timestamps(tmp_path):
    s = STANDINS["static-882472"]
    (log,) = s.generate(tmp_path, n_samples=SMALL)
    text = log.read_text("ascii")
    assert text.endswith("\n") and not text.startswith(("#", "t"))  # no header
    rows = np.array([[int(v) for v in line.split(" ")] for line in text.splitlines()])
    assert rows.shape == (SMALL, 7)
    np.testing.assert_array_equal(rows[:, 0], np.arange(SMALL) * 10)  # 100 Hz: 10 ms apart
    assert rows[:, 1:].min() >= -32768 and rows[:, 1:].max() <= 32767


@pytest.mark.parametrize("name", ["static-882472", "moving-2000", "synthetic-constant-accel"])
def test_read_log_gives_back_the_simulated_signal_within_half_an_lsb(name, tmp_path):
    s = STANDINS[name]
    s.generate(tmp_path, n_samples=SMALL)
    opts = s.read_options
    df = read_log(tmp_path / s.filename, opts.pop("format"), **opts)
    sig = s.simulate(n_samples=SMALL)
    np.testing.assert_allclose(df["t_s"], np.arange(SMALL) / s.rate_hz, rtol=0, atol=1e-12)
    for rec, cols in ((sig.accel, ["ax_mps2", "ay_mps2", "az_mps2"]),
                      (sig.gyro, ["gx_rads", "gy_rads", "gz_rads"])):  # fmt: skip
        assert not rec.saturated.any()
        err = np.abs(df[cols].to_numpy() - rec.output_si)
        assert err.max() <= rec.lsb_si / 2 * (1 + 1e-9)
        assert err.max() > rec.lsb_si / 4  # really quantised, not the analogue values
    assert df.attrs["gaps"] == [] and df.attrs["skipped"] == []


def test_truth_file_round_trips_and_drives_the_accelerometer(tmp_path):
    s = STANDINS["moving-2000"]
    s.generate(tmp_path)
    truth = s.read_truth(tmp_path)
    assert tuple(truth.columns) == TRUTH_COLUMNS
    assert (tmp_path / s.truth_filename).read_text().splitlines()[0] == ",".join(TRUTH_COLUMNS)
    sig = s.simulate()
    # '%.9e' keeps ten significant digits: relative error ≤ 5e-10.
    np.testing.assert_allclose(truth.to_numpy(), sig.truth.to_numpy(), rtol=5e-10, atol=1e-300)
    # The accelerometer's true input is [a_x, a_y, +g] (board flat, z up).
    np.testing.assert_array_equal(sig.accel.true_si[:, 0], sig.truth["ax_mps2"])
    np.testing.assert_array_equal(sig.accel.true_si[:, 1], sig.truth["ay_mps2"])
    np.testing.assert_array_equal(sig.accel.true_si[:, 2], G)
    np.testing.assert_array_equal(sig.gyro.true_si, 0.0)


@pytest.mark.parametrize("name", ["moving-2000", "moving-50000", "synthetic-constant-accel"])
def test_truth_kinematics_are_consistent(name):
    tr = STANDINS[name].simulate().truth
    dt = tr["t_s"].iloc[1]
    for ax in "xy":
        x, v, a = (tr[c].to_numpy() for c in (f"{ax}_m", f"v{ax}_mps", f"a{ax}_mps2"))
        # Central differences err by at most Δt²/6·max|third derivative| (Taylor remainder);
        # the maxima of |a'| and |a''| are estimated by finite differences, which fall short
        # of the true maxima by O((2πΔt/D)²) < 2 % for pushes of D ≥ 1 s: 5 % slack.
        jerk = 1.05 * np.abs(np.diff(a)).max() / dt
        snap = 1.05 * np.abs(np.diff(a, 2)).max() / dt**2
        assert np.abs((x[2:] - x[:-2]) / (2 * dt) - v[1:-1]).max() <= dt**2 / 6 * jerk + 1e-12
        assert np.abs((v[2:] - v[:-2]) / (2 * dt) - a[1:-1]).max() <= dt**2 / 6 * snap + 1e-12
        assert x[0] == 0 and v[0] == 0


def test_moving_runs_stay_on_a_table_at_a_slow_pace():
    for name, slowest in (("moving-2000", 0.005), ("moving-50000", 0.0004)):
        s = STANDINS[name]
        tr = s.simulate().truth
        still = tr["t_s"] < s.still_s
        assert s.still_s >= 5.0 and np.all(tr.loc[still, ["vx_mps", "vy_mps"]] == 0)  # lead-in
        for ax in "xy":
            assert np.abs(tr[f"{ax}_m"]).max() < 1.0  # m: a table
            assert slowest < np.abs(tr[f"v{ax}_mps"]).max() <= 0.03 + 1e-12  # mm/s–cm/s pace
            # Gentle pushes: at most a 6 cm/s change over 1 s, peak 2·Δv/D = 0.12 m/s².
            assert np.abs(tr[f"a{ax}_mps2"]).max() <= 0.12 + 1e-12
            assert tr[f"v{ax}_mps"].iloc[-1] == pytest.approx(0.0, abs=1e-12)  # ends at rest
    # moving-2000 follows the thesis's Figs 5.9–5.10: x decreasing, y reversing near 800.
    tr = STANDINS["moving-2000"].simulate().truth
    assert tr["x_m"].iloc[-1] < -0.5
    assert 700 < int(np.argmin(tr["y_m"])) < 900
    # moving-50000 can test the thesis's "linear position over 50,000 iterations" (Fig. 5.19):
    # between the two pushes the true position is a straight line in time, to rounding.
    tr = STANDINS["moving-50000"].simulate().truth
    mid = (tr["t_s"] > 12.0) & (tr["t_s"] < 986.0)
    for ax in "xy":
        t, pos = tr.loc[mid, "t_s"].to_numpy(), tr.loc[mid, f"{ax}_m"].to_numpy()
        assert np.abs(pos - np.polyval(np.polyfit(t, pos, 1), t)).max() < 1e-9


def test_synthetic_sets_are_white_noise_around_the_truth():
    n = 2000
    for name, mean in (("synthetic-rest", (0.0, 0.0)), ("synthetic-constant-accel", (0.02, -0.01))):
        s = STANDINS[name]
        sig = s.simulate()
        sigma = white_noise_sigma(s.accel_model.noise_density_mps2_per_rthz[0], s.rate_hz)
        xy = sig.accel.decoded_si[:, :2]
        assert np.all(np.abs(xy.mean(axis=0) - mean) < 5 * sigma / math.sqrt(n))
        # Quantisation adds LSB²/12 to the variance: negligible next to σ² (σ ≈ 17 LSB).
        std = np.sqrt(xy.var(axis=0) - sig.accel.lsb_si**2 / 12)
        assert np.all(np.abs(std / sigma - 1) < 5 / math.sqrt(2 * n))
        np.testing.assert_array_equal(sig.accel.bias_si, 0.0)  # ideal sensor otherwise


def test_static_record_reads_one_g_up_with_the_preset_errors():
    s = STANDINS["static-882472"]
    n = 20_000
    sig = s.simulate(n_samples=n)
    m = s.accel_model
    mis = np.asarray(m.misalignment_rad)
    expected = (np.eye(3) + np.diag(m.scale_factor) + mis) @ [0, 0, G] + m.bias_mps2
    sigma = white_noise_sigma(m.noise_density_mps2_per_rthz[0], s.rate_hz)
    # Bias and scale instabilities (GM, T_c = 100 and 300 s) hardly average out in 200 s:
    # allow their σ (20 µg, 20 ppm · g) on top of the white-noise standard error.
    slack = 5 * sigma / math.sqrt(n) + 5 * (m.bias_instability_mps2[0] + G * 20e-6)
    assert np.all(np.abs(sig.accel.decoded_si.mean(axis=0) - expected) < slack)


def test_generate_all_writes_every_file(tmp_path):
    # Shrink the runs so that this stays fast; the code path is the same.
    paths = generate_all(tmp_path, n_samples=50)
    expected = {s.filename for s in STANDINS.values()}
    expected |= {s.truth_filename for s in STANDINS.values() if s.truth_filename}
    assert {p.relative_to(tmp_path).as_posix() for p in paths} == expected


def test_cards_say_simulated_and_carry_the_parameters():
    for name, s in STANDINS.items():
        card = data_card(s)
        assert "Simulated — not the thesis's recording" in card
        assert f"default_rng({s.seed})" in card and f"{s.rate_hz:g} Hz" in card
        assert f"{s.n_samples:,}" in card
        assert "150" in card and "µg/√Hz" in card  # LSM303D noise density
        assert "0.011" in card and "°/s/√Hz" in card  # L3GD20H noise density
        assert f"numpy {np.__version__}" in card
        path = CARDS / f"{name}.md"
        assert path.exists(), (
            f"data card {path} missing: run python -m imulib.tooling.datacards data"
        )
        assert (
            path.read_text(encoding="utf-8").split("## Provenance")[0]
            == card.split("## Provenance")[0]
        )


def test_bad_n_samples_raises(tmp_path):
    with pytest.raises(ValueError, match="n_samples"):
        STANDINS["moving-2000"].simulate(n_samples=0)
    with pytest.raises(ValueError, match="n_samples"):
        STANDINS["moving-2000"].generate(tmp_path, n_samples=2001)
