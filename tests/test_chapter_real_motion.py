"""imulib.chapters.real_motion: chapter 6's helpers (closed forms, synthetic records, the data)."""

from types import SimpleNamespace

import numpy as np
import pandas as pd
import pytest

from imulib import attitude, navigation
from imulib.chapters import real_motion as rm
from imulib.columns import ACCEL, GYRO
from imulib.reference_calibration import MountingChange
from imulib.units import STANDARD_GRAVITY_MPS2 as G

RNG = np.random.default_rng(2017)


def _rot(axis, angle_rad):
    return attitude.quat_exp(np.asarray(axis, float) * angle_rad)


def _static_record(tilt_deg=0.0, seconds=10.0, rate_hz=100.0):
    """A board at rest, tilted about x by ``tilt_deg``, on jittery stamps (no noise)."""
    n = int(seconds * rate_hz)
    t = np.cumsum(np.r_[0.0, RNG.uniform(0.5, 1.5, n - 1) / rate_hz])
    q = _rot([1, 0, 0], np.radians(tilt_deg))
    f = attitude.quat_to_matrix(q).T @ np.array([0, 0, G])  # specific force in sensor axes
    df = pd.DataFrame({"t_s": t, **{c: np.zeros(n) for c in GYRO}})
    df[list(ACCEL)] = np.tile(f, (n, 1))
    return df, q


def test_integrate_gyro_matches_the_closed_form_of_a_constant_rate():
    # Constant body rate ω for T: the orientation is Exp(ωT) (Solà 2017, eq. 103), on any steps.
    t = np.cumsum(np.r_[0.0, RNG.uniform(0.005, 0.015, 999)])
    w = np.tile([0.1, -0.2, 0.3], (t.size, 1))
    q = rm.integrate_gyro(t, w)
    expected = attitude.quat_exp(w[0] * (t[-1] - t[0]))
    assert q[-1] == pytest.approx(expected, abs=1e-10)  # (arccos near 1 would only resolve ~1e-5°)


def test_angles_between_rotations_and_directions():
    q90 = _rot([1, 0, 0], np.pi / 2)[None]
    assert rm.angle_between_deg(q90, q90) == pytest.approx([0.0], abs=1e-5)
    assert rm.angle_between_deg(q90, -q90) == pytest.approx(
        [0.0], abs=1e-5
    )  # q and −q: one rotation
    assert rm.angle_between_deg(q90, np.array([[1.0, 0, 0, 0]])) == pytest.approx([90.0])
    u = np.array([[1.0, 0, 0], [0, 1, 0]])
    assert rm.direction_angle_deg(u, u[::-1]) == pytest.approx([90.0, 90.0])


def test_up_error_sees_tilt_and_ignores_heading():
    ident = np.tile([1.0, 0, 0, 0], (3, 1))
    ok = np.ones(3, bool)
    # The third row of R(q) is navigation z in sensor axes: +90° about x puts "up" on sensor y.
    assert rm.up_vectors(_rot([1, 0, 0], np.pi / 2)[None])[0] == pytest.approx([0, 1, 0], abs=1e-12)
    tilted = np.tile(_rot([1, 0, 0], np.radians(5)), (3, 1))
    turned = np.tile(_rot([0, 0, 1], np.radians(40)), (3, 1))
    assert rm.up_error_deg(tilted, ident, ok) == pytest.approx([5, 5, 5])
    assert rm.up_error_deg(turned, ident, ok) == pytest.approx([0, 0, 0], abs=1e-5)
    assert rm.tilt_rms(tilted, ident, ok) == pytest.approx(5)


def test_rms_max_of_tilt_errors():
    e = np.radians([[3.0, 4.0], [0.0, 0.0]])  # angles 5° and 0°
    rms, worst = rm.rms_max(e)
    assert rms == pytest.approx(np.sqrt(12.5)) and worst == pytest.approx(5.0)


def test_robot_speed_of_a_straight_line_on_irregular_stamps():
    # np.gradient's second-order differences are exact on a linear path, whatever the steps.
    t = np.cumsum(np.r_[0.0, RNG.uniform(0.002, 0.078, 300)])
    p = np.outer(t, [0.09, -0.12, 0.0])  # 0.15 m/s, the robot's speed of the data card
    assert rm.robot_speed(t, p) == pytest.approx(np.full(t.size, 0.15))


def test_robot_angular_speed_of_a_constant_rotation_on_irregular_stamps():
    # A constant rate about a fixed axis turns by ω·Δt between any two samples, so the ratio is
    # exact (to the arccos of the angle, 1e-9 rad/s here) wherever the window fits.
    t = np.cumsum(np.r_[0.0, RNG.uniform(0.002, 0.02, 500)])
    q = attitude.quat_exp(np.outer(t, [0.0, 0.6, 0.8]) * 0.7)  # 0.7 rad/s
    assert rm.robot_angular_speed(t, q) == pytest.approx(np.full(t.size, 0.7), abs=1e-6)


def test_end_of_linear_segment_is_the_last_sample_before_a_2_degree_turn():
    angle = np.r_[np.zeros(50), np.radians(np.linspace(0.5, 10, 20))]
    q = np.array([_rot([0, 1, 0], a) for a in angle])
    df = pd.DataFrame(q, columns=["truth_qw", "truth_qx", "truth_qy", "truth_qz"])
    k = rm.end_of_linear_segment(df)
    assert np.degrees(angle[k]) <= 2 < np.degrees(angle[k + 1])


def test_band_shares_count_the_errors_inside_two_sigma():
    p_true = np.zeros((4, 3))
    pos = SimpleNamespace(
        position=np.array([[1.0, 0, 3], [-1.0, 0, 3], [3.0, 0, 3], [0.0, 0, 3]]),
        position_std=np.ones((4, 3)),
    )
    within, nees, rms = rm.band_shares(pos, p_true, np.ones(4, bool))
    assert within == pytest.approx([0.75, 1.0, 0.0])
    assert nees == pytest.approx([11 / 4, 0.0, 9.0]) and rms == pytest.approx(
        [np.sqrt(11 / 4), 0, 3]
    )


def _change(phi, se):
    return MountingChange(np.asarray(phi, float), np.asarray(se, float), 10)


def test_mounting_spread_is_the_method_of_moments_tau():
    # var φ = τ² + SE²: φ = ±2, SE = 1 on every axis → τ² = 4 − 1 = 3; scatter below SE → 0.
    moved = {("b", 1): _change([2, -2, 2], [1, 1, 1]), ("b", 2): _change([-2, 2, -2], [1, 1, 1])}
    assert rm.mounting_spread(moved) == pytest.approx(np.sqrt(3))
    assert rm.mounting_spread({("b", 1): _change([0.1, 0, 0], [1, 1, 1])}) == 0.0


def _session(records, moved=None, tau=None):
    return rm.RealMotion(
        records, {k: 0.0 for k in records}, {}, ekf=dict(gyro_noise=0.01, accel_noise=1.0),
        bias0_std=0.003, position=dict(vibration_ratio=2.0), moved=moved, tau=tau,
    )  # fmt: skip


def test_mounting_posterior_keeps_a_well_measured_change_and_drops_an_unmeasured_one():
    moved = {("b", 1): _change([0.05, 0.05, 0.05], [1e-6, 1.0, 1e3])}
    mean, sd = _session({("b", 1): None}, moved, tau=0.02).mounting_posterior("b", 1)
    assert mean[0] == pytest.approx(0.05, rel=1e-6) and sd[0] == pytest.approx(1e-6, rel=1e-6)
    # SE = 1 ≫ τ: shrunk by τ²/(τ² + SE²); its σ tends to the prior's τ
    assert mean[1] == pytest.approx(0.05 * 0.02**2 / (0.02**2 + 1)) and sd[2] == pytest.approx(
        0.02, rel=1e-6
    )


def test_run_ekf_on_a_static_tilted_record_finds_the_tilt_and_is_made_once():
    df, q_true = _static_record(tilt_deg=10.0)
    chapter = _session({("b", 1): df})
    a = chapter.run_ekf("b", 1, calibrated=False)
    assert a is chapter.run_ekf("b", 1, calibrated=False)  # cached, keyed by (board, path)
    assert a is not chapter.run_ekf("b", 1, calibrated=False, accel_noise=0.5)
    ok = np.ones(len(df), bool)
    assert rm.up_error_deg(a.q, np.tile(q_true, (len(df), 1)), ok)[-1] < 0.05


@pytest.mark.parametrize("name", rm.LIBRARIES)
def test_each_library_holds_a_static_tilt(name):
    pytest.importorskip("ahrs")
    pytest.importorskip("imufusion")
    df, q_true = _static_record(tilt_deg=10.0)
    t, w, f = df["t_s"].to_numpy(), df[list(GYRO)].to_numpy(), df[list(ACCEL)].to_numpy()
    q = rm.run_library(name, t, w, f)
    # the libraries' conventions (Fusion NWU, the ahrs EKF NED) all give the same "up" here
    tail = slice(len(t) // 2, None)
    assert (
        rm.up_error_deg(q[tail], np.tile(q_true, (len(t) - len(t) // 2, 1)), slice(None)).max()
        < 0.5
    )


@pytest.mark.parametrize(
    ("name", "heading_deg"), [("Madgwick", 40), ("Mahony", 130), ("Fusion", 40)]
)
def test_each_marg_library_holds_the_fields_heading(name, heading_deg):
    # At rest, tilted 10° and turned 40° from magnetic north, in a constant field (63° dip).
    # Without the field a filter keeps heading 0; with it, a MARG filter must hold the field's
    # heading in its own frame (north on x for Madgwick and Fusion: ±40°; on y for Mahony:
    # 40° + 90°) and the tilt, over the last 10 s of a minute.
    pytest.importorskip("ahrs")
    pytest.importorskip("imufusion")
    df, q_tilt = _static_record(tilt_deg=10.0, seconds=60.0)
    q_true = attitude.quat_multiply(_rot([0, 0, 1], np.radians(40.0)), q_tilt)
    R_true = attitude.quat_to_matrix(q_true)
    t = df["t_s"].to_numpy()
    w = RNG.normal(scale=1e-4, size=(len(t), 3))  # ahrs skips a sample whose rate is exactly 0
    f = np.tile(R_true.T @ np.array([0.0, 0.0, G]), (len(t), 1))
    m = np.tile(R_true.T @ np.array([20.0, 0.0, -40.0]), (len(t), 1))  # µT; all normalise it
    q = rm.run_library(name, t, w, f, mag=m)
    tail = slice(len(t) - len(t) // 6, None)  # the last 10 s
    up = rm.up_error_deg(q[tail], np.tile(q_true, (len(t) // 6, 1)), slice(None))
    R = attitude.quat_to_matrix(q[tail])
    heading = np.degrees(np.arctan2(R[:, 1, 0], R[:, 0, 0]))
    assert up.max() < 0.5 and np.abs(np.abs(heading) - heading_deg).max() < 1.0


def test_summary_counts_files_and_names_the_largest_shortfall():
    side = pd.DataFrame(
        {"imulib RMS": [1.0, 2.0], **{f"{lib} RMS": [1.5, 1.8] for lib in rm.LIBRARIES}},
        index=["a_path1", "b_path1"],
    )
    side["best library RMS"] = 1.5, 1.8
    honesty = pd.DataFrame(
        {"tilt within ±2σ": [0.95, 1.0], "tilt NEES (expect 2)": [2.0, 0.5]}, index=side.index
    )
    text = rm.summary(side, honesty, (70.0, 99.5))
    assert "goal on 1 of 2 files (range 95.0–100.0 %)" in text
    assert "best library on 1 of 2 files; largest shortfall 0.20° (b_path1)" in text
    assert "imulib 1.50°, each file's best library 1.65°" in text


def test_the_cross_path_calibration_of_a_file_never_uses_that_file():
    # The chapter's rule: every file is corrected by its board's OTHER paths (no in-sample fit).
    records = {
        ("LSM9DS0", n): rm.datasets.load(f"robot-lsm9ds0-path{n}", strict=False)
        for n in (1, 2, 3, 4)
    }
    latency = {k: 0.095 for k in records}
    before = rm.cross_path_calibration(records, latency, window_s=0.1)
    spoilt = dict(records)
    spoilt["LSM9DS0", 1] = records["LSM9DS0", 1].copy()
    spoilt["LSM9DS0", 1][list(GYRO)] *= 1.5
    after = rm.cross_path_calibration(spoilt, latency, window_s=0.1)
    assert np.array_equal(after["LSM9DS0", 1].scale, before["LSM9DS0", 1].scale)
    for n in (2, 3, 4):  # the other files' fits contain path 1, and see its 50 % scale change
        assert np.abs(after["LSM9DS0", n].scale - before["LSM9DS0", n].scale).max() > 0.05


def test_the_monte_carlo_figure_counts_pairs_below_inside_and_above_the_goal():
    from imulib.chapters.real_motion_plots import plot_monte_carlo

    shares = np.array([0.5, 0.8, 0.9, 1.0])  # 1 too narrow, 2 inside 70–99.5 %, 1 padded
    simulated = np.tile(np.array([0.6, 0.97, 1.0])[None, None, :], (2, 5, 1))  # per run: 2, 2, 2
    fig = plot_monte_carlo(shares, simulated, (70.0, 99.5))
    bars = fig.axes[1].patches
    heights = [b.get_height() for b in bars]
    assert heights == [2.0, 2.0, 2.0, 1, 2, 1]  # the model's mean counts, then the robot's
    import matplotlib.pyplot as plt

    plt.close(fig)


def test_a_session_on_its_sample_clock_moves_each_backlog_and_measures_again():
    # The three MPU9150 paths (each one's cross-path calibration comes from the other two).
    records = {("MPU9150", n): rm.datasets.load(f"robot-mpu9150-path{n}") for n in (1, 3, 4)}
    latency = {k: 0.09 for k in records}
    session = rm.RealMotion(
        records, latency, rm.cross_path_calibration(records, latency, 0.1), ekf={},
        bias0_std=0.003, position={},
    )  # fmt: skip
    clocked = session.on_sample_clock(0.1)
    for key, d in records.items():
        clock = clocked.clocks[key]
        np.testing.assert_array_equal(clocked.records[key]["t_s"], clock.t_s)
        np.testing.assert_array_equal(clocked.records[key]["gx_rads"], d["gx_rads"])
        assert clock.moved.sum() > 200  # the backlog of each record's start (chapter 6: 249-377)
        # the latency is measured again on the new clock, on the cross-correlation's 5 ms grid
        assert clocked.latency[key] == pytest.approx(navigation.truth_latency(clocked.records[key]))
    assert session.records[key] is d and clocked.ekf is session.ekf  # the session is untouched


def test_the_sample_clock_figure_draws_every_record_and_the_three_rates():
    from imulib.chapters.real_motion_plots import plot_sample_clock
    from imulib.sample_clock import sample_clock

    t = 0.01 * np.arange(2000) + RNG.uniform(0.0, 0.004, 2000)  # in order: jitter < 10 ms
    t[:100] = t[100] + 0.0025 * np.arange(-100, 0)  # a backlog delivered at 400 Hz
    clocks = {("A", 1): sample_clock(t), ("A", 2): sample_clock(t + 1.0), ("B", 1): sample_clock(t)}
    rates = {k: (t - t[0], np.ones_like(t)) for k in ("stamps", "sample clock", "robot")}
    fig = plot_sample_clock(clocks, ("A", 1), rates)
    ax1, ax2 = fig.axes
    assert len(ax1.lines) == 2 * len(clocks) and len(ax2.lines) == 3
    assert [t.get_text() for t in ax1.get_legend().get_texts()] == ["A", "B"]  # one per board
    import matplotlib.pyplot as plt

    plt.close(fig)
