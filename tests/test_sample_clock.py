"""The sample clock behind arrival stamps (imulib.sample_clock), its truth, and track --clock."""

import json

import numpy as np
import pandas as pd
import pytest
from cli_run import run_imulib

import imulib
from imulib import datasets, quaternion, scoring, tracking, truth
from imulib.sample_clock import lower_line, sample_clock
from imulib.track_inputs import read_calibration

RATE_HZ = 100.0


def link(n=3000, *, stall=(0, 300), drain_hz=400.0, seed=0):
    """Stamps of a 100 Hz sensor behind a wireless link: steady delays 5-40 ms (uniform), and
    a stall: the samples ``stall`` are queued and delivered at ``drain_hz`` after it."""
    rng = np.random.default_rng(seed)
    true = 0.5 + np.arange(n) / RATE_HZ
    stamps = true + rng.uniform(0.005, 0.040, n)
    i0, i1 = stall
    if i1 > i0:
        stamps[i0:i1] = true[i1] + 0.02  # the queue is released just after sample i1 is taken
    for k in range(1, n):  # in order, at most drain_hz: the queue drains into the steady delays
        stamps[k] = max(stamps[k], stamps[k - 1] + 1 / drain_hz)
    return true, stamps


def test_lower_line_is_the_linear_programme_of_moon_et_al():
    # Independent solution: the LP max Σ(a + kT) s.t. a + kT ≤ t_k (Moon, Skelly & Towsley
    # 1999) by SciPy's HiGHS. Tolerance 1e-9 s: the bisection stops at the float's resolution.
    from scipy.optimize import linprog

    for seed in range(3):
        _, t = link(2000, stall=(100, 400), seed=seed)
        k = np.arange(t.size, dtype=float)
        lp = linprog(
            c=[-t.size, -k.sum()], A_ub=np.column_stack([np.ones_like(k), k]), b_ub=t,
            bounds=[(None, None)] * 2, method="highs",
        )  # fmt: skip
        a, T = lower_line(t)
        assert a == pytest.approx(lp.x[0], abs=1e-9) and T == pytest.approx(lp.x[1], rel=1e-12)
        assert np.min(t - (a + T * k)) >= -1e-12  # under every stamp


def test_lower_line_recovers_a_clock_that_some_samples_reach_without_delay():
    # Closed form: stamps = a + kT + d_k with d_k ≥ 0 and d_k = 0 on both sides of the mean
    # sample number; the true line then contains the lower hull's edge there.
    rng = np.random.default_rng(1)
    k = np.arange(1000)
    d = rng.uniform(0.0, 0.005, k.size)  # less than T: the stamps stay in order
    d[[100, 900]] = 0.0
    a, T = lower_line(2.0 + k / 86.0 + d)
    assert a == pytest.approx(2.0, abs=1e-12) and T == pytest.approx(1 / 86.0, rel=1e-12)


def test_sample_clock_moves_the_backlog_and_nothing_else():
    true, stamps = link()
    clock = sample_clock(stamps)
    assert clock.rate_hz == pytest.approx(RATE_HZ, rel=1e-4)
    # the queued samples (up to 3 s late) are moved; the steady ones keep their stamps exactly
    late = stamps - true
    assert clock.moved[late > 0.2].all() and not clock.moved[late <= 0.04].any()
    assert 300 <= clock.moved.sum() <= np.sum(late > 0.04)
    np.testing.assert_array_equal(clock.t_s[~clock.moved], stamps[~clock.moved])
    # every sample time is now within the steady delays of when it was taken (5-40 ms), or for
    # a moved one within the delay limit (< 0.1 s here) above the line; the line lies under
    # the steady stamps, 4.5-6.6 ms above the true times (measured; the smallest delay is 5 ms,
    # its rate 99.993 Hz), asserted within 10 ms. The stamps were up to 3 s late.
    line_error = clock.line_s - true
    assert late.max() > 2.5 and line_error.min() >= 0 and line_error.max() <= 0.01
    error = clock.t_s - true
    assert error.min() >= 0 and error.max() <= clock.delay_limit_s + 0.01
    assert clock.delay_limit_s < 0.1 and np.all(np.diff(clock.t_s) > 0)
    s = clock.summary()
    assert s["samples_moved"] == clock.moved.sum() and s["largest_move_s"] > 2.5


def test_a_record_on_its_own_clock_is_left_as_it_is():
    t = 0.01 * np.arange(5000) + np.random.default_rng(2).uniform(0, 1e-4, 5000)
    clock = sample_clock(t)
    assert not clock.moved.any()
    np.testing.assert_array_equal(clock.t_s, t)


def test_lost_samples_are_refused_with_where_they_start():
    # 30 samples (0.3 s) lost at sample 2000: every later stamp lies 0.3 s above the line,
    # far beyond the steady delays; the clock refuses rather than move 1000 samples.
    true, stamps = link(3000, stall=(0, 0))
    kept = np.r_[0:2000, 2030:3000]
    with pytest.raises(ValueError, match=r"from sample 20\d\d of 2970 to the end.*lost") as e:
        sample_clock(stamps[kept], source="link.mat")
    assert "link.mat" in str(e.value)


def test_on_sample_clock_takes_the_truth_at_the_sample_times():
    n = 200
    t = np.linspace(0, 2, n)
    q = quaternion.exp(np.column_stack([np.zeros(n), np.zeros(n), 0.5 * t]))  # 0.5 rad/s about z
    df = pd.DataFrame({"t_s": t, "truth_x_m": 3 * t, "truth_y_m": 0 * t, "truth_z_m": t**0})
    df[["truth_qw", "truth_qx", "truth_qy", "truth_qz"]] = q
    t_new = t - 0.05 * (t < 1)  # the first half taken 50 ms before its stamps
    out = truth.on_sample_clock(df, t_new)
    np.testing.assert_array_equal(out["t_s"], t_new)
    np.testing.assert_array_equal(out.attrs["stamps_s"], t)
    # linear motion and a constant rate: exact at the new times (held before the first stamp)
    np.testing.assert_allclose(out["truth_x_m"], 3 * np.clip(t_new, 0, None), atol=1e-12)
    yaw = quaternion.log(out[["truth_qw", "truth_qx", "truth_qy", "truth_qz"]].to_numpy())[:, 2]
    np.testing.assert_allclose(yaw, 0.5 * np.clip(t_new, 0, None), atol=1e-12)
    with pytest.raises(ValueError, match="199 sample times for a record of 200"):
        truth.on_sample_clock(df, t_new[1:])


@pytest.fixture(scope="module")
def mpu6050_path1():
    return imulib.read_log(
        datasets.path("robot-mpu6050rm3100-path1"), "robot-mat", sensor="MPU6050RM3100"
    )


def test_the_sample_clock_undoes_the_backlog_of_mpu6050rm3100_path1(mpu6050_path1):
    # The first rotation of this record falls in its link's backlog (368 samples stamped up to
    # 3.2 s late, at 2.5 ms intervals): on the stamps the filter integrates it over a fraction
    # of its time. Measured with track's defaults, each run at its own best clock shift against
    # the tool: 4.97° on the stamps, 3.21° on the sample clock. Asserted: at most 0.75 × .
    df = mpu6050_path1
    stamps, att_stamps, _, _ = tracking.track(df, clock="stamps")
    sample, att, _, info = tracking.track(df, clock="sample")
    np.testing.assert_array_equal(sample["t_s"], df["t_s"])  # t_s stays the file's stamps
    clock = sample_clock(df["t_s"].to_numpy())
    np.testing.assert_array_equal(sample["t_sample_s"], clock.t_s)
    assert info["sample_clock"]["samples_moved"] == clock.moved.sum() > 300
    on_stamps = scoring.best_shift(df, att_stamps.q)[1]
    on_clock = scoring.best_shift(truth.on_sample_clock(df, clock.t_s), att.q)[1]
    assert on_clock < 0.75 * on_stamps
    np.testing.assert_array_equal(stamps["t_sample_s"], stamps["t_s"])
    # the default, "auto", takes the sample clock here: the stamps are a link's (bursty)
    auto = tracking.track(df)[0]
    np.testing.assert_array_equal(auto["t_sample_s"], clock.t_s)
    with pytest.raises(ValueError, match="clock must be one of"):
        tracking.track(df, clock="arrival")


def test_auto_keeps_the_stamps_of_a_record_on_its_own_clock_and_says_why_not():
    from imulib.tracking import _sample_times

    t = 0.01 * np.arange(3000)
    times, info = _sample_times(t, "auto")
    assert times is t and info["used"] == "stamps" and "not a link's" in info["clock"]
    _, stamps = link(3000, stall=(0, 300))
    kept = np.r_[0:2000, 2030:3000]  # lost samples: auto falls back to the stamps, and says so
    times, info = _sample_times(stamps[kept], "auto")
    assert info["used"] == "stamps" and "constant-rate clock" in info["note"]
    np.testing.assert_array_equal(times, stamps[kept])


def test_track_clock_option_on_the_command_line(tmp_path):
    file = datasets.path("robot-mpu9150-path1")
    csv, cal = tmp_path / "track.csv", tmp_path / "cal.json"
    r = run_imulib(
        "track", file, "--format", "robot-mat", "--sensor", "MPU9150", "--csv", csv,
        "--clock", "sample", "--write-calibration", cal, "--json",
    )  # fmt: skip
    assert r.returncode == 0, r.stderr
    summary = json.loads(r.stdout)
    moved = summary["sample_clock"]["samples_moved"]
    assert f"sample clock: {moved} samples of a link's backlog moved back" in r.stderr
    assert summary["clock"] == "the sample clock (t_sample_s) (shift 0)"
    assert summary["sample_clock"]["samples_moved"] > 0
    out = pd.read_csv(csv)
    assert (out["t_sample_s"] <= out["t_s"]).all() and (out["t_sample_s"] < out["t_s"]).any()
    assert read_calibration(cal).clock == "sample"
    bad = json.loads(cal.read_text()) | {"clock": "gps"}
    cal.write_text(json.dumps(bad))
    with pytest.raises(ValueError, match="field 'clock' must be 'stamps' or 'sample'"):
        read_calibration(cal)
    r = run_imulib("track", file, "--format", "robot-mat", "--sensor", "MPU9150", "--csv", csv,
                   "--clock", "gps")  # fmt: skip
    assert r.returncode == 2 and "invalid choice: 'gps'" in r.stderr
