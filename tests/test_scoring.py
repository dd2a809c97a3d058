"""Scoring by issue 23's rules: χ² bounds, the clock-shift search, leave-one-group-out."""

import numpy as np
import pytest
from scipy.stats import chi2

from imulib import attitude, datasets, scoring


@pytest.mark.parametrize("n", [1, 14, 42, 1000, 1001, 9000])
def test_chi2_mean_bounds_match_scipy_stats(n):
    # The bounds for 42 pairs are [0.62, 1.47]; above 1000 the Wilson-Hilferty cube.
    lo, hi = scoring.chi2_mean_bounds(n)
    assert lo == pytest.approx(chi2.ppf(0.025, n) / n, rel=1e-5)
    assert hi == pytest.approx(chi2.ppf(0.975, n) / n, rel=1e-5)
    lo3, hi3 = scoring.chi2_mean_bounds(n, dof=3)
    assert hi3 == pytest.approx(chi2.ppf(0.975, 3 * n) / (3 * n), rel=1e-5)
    if n == 42:
        assert (round(lo, 2), round(hi, 2)) == (0.62, 1.47)


def test_best_shift_finds_a_known_clock_shift():
    # An estimate that *is* the robot's tool attitude 60 ms late is scored best at +60 ms,
    # where its tilt error is (up to the slerp) zero.
    df = datasets.load("robot-mpu9150-path1")
    t = df["t_s"].to_numpy()
    truth = df[["truth_qw", "truth_qx", "truth_qy", "truth_qz"]].to_numpy()
    late = np.column_stack([np.interp(t - 0.06, t, c) for c in truth.T])
    late /= np.linalg.norm(late, axis=1, keepdims=True)
    shift, rms = scoring.best_shift(df, late)
    assert shift == pytest.approx(0.06, abs=1e-9) and rms < 0.05
    assert scoring.tilt_rms_at_shifts(df, late, [0.0])[0] > 10 * rms


def test_tilt_rms_at_shifts_is_the_per_shift_scipy_slerp():
    # The blocked, vectorised score against the plain recipe: SciPy's Slerp of the truth at each
    # shift, then up_error_deg; a filter's own estimate (not the truth) so that errors are real.
    from scipy.spatial.transform import Rotation, Slerp

    df = datasets.load("robot-lsm9ds0-path2")
    t = df["t_s"].to_numpy()
    est = attitude.attitude_ekf(
        t,
        df[["gx_rads", "gy_rads", "gz_rads"]].to_numpy(),
        df[["ax_mps2", "ay_mps2", "az_mps2"]].to_numpy(),
    ).q
    ok = scoring.truth_ok(df)
    q_true = df[["truth_qw", "truth_qx", "truth_qy", "truth_qz"]].to_numpy()[ok]
    slerp = Slerp(t[ok], Rotation.from_quat(q_true[:, [1, 2, 3, 0]]))
    shifts = scoring.SHIFT_GRID_S[::4]
    expected = [
        np.sqrt(np.mean(scoring.up_error_deg(
            est[ok], slerp(np.clip(t[ok] - s, t[ok][0], t[ok][-1])).as_quat()[:, [3, 0, 1, 2]]
        ) ** 2))
        for s in shifts
    ]  # fmt: skip
    np.testing.assert_allclose(scoring.tilt_rms_at_shifts(df, est, shifts), expected, rtol=1e-12)


def test_tilt_scorer_kept_or_not_scores_alike(monkeypatch):
    # The kept truth table and the one slerped again at each call (a long record) are the
    # same arithmetic: equal to the bit; best() is best_shift's (shift, rms).
    df = datasets.load("robot-mpu9150-path1")
    q = df[["truth_qw", "truth_qx", "truth_qy", "truth_qz"]].to_numpy()[::-1].copy()
    kept = scoring.TiltScorer(df)
    monkeypatch.setattr(scoring, "_KEEP_BYTES", 0)
    again = scoring.TiltScorer(df)
    assert kept._kept is not None and again._kept is None
    np.testing.assert_array_equal(kept.rms(q), again.rms(q))
    assert kept.best(q) == scoring.best_shift(df, q)


def test_up_error_ignores_heading():
    q = attitude.quat_exp([[0.1, -0.2, 0.3]])
    turned = attitude.quat_multiply(attitude.quat_exp([0.0, 0.0, 1.0]), q)  # about nav z
    assert scoring.up_error_deg(turned, q)[0] == pytest.approx(0.0, abs=1e-6)
    tilted = attitude.quat_multiply(attitude.quat_exp([0.01, 0.0, 0.0]), q)
    assert scoring.up_error_deg(tilted, q)[0] == pytest.approx(np.degrees(0.01), rel=1e-6)


def test_leave_one_group_out_never_chooses_on_the_held_out_group():
    # Board A's records prefer setting "a", board B's "b" (by a lot), C is indifferent. A
    # record of A is scored with what B and C prefer (b), and so on: its own board never votes.
    scores = {
        ("A", 1): {"a": 1.0, "b": 3.0}, ("A", 2): {"a": 1.0, "b": 3.0},
        ("B", 1): {"a": 9.0, "b": 1.0}, ("C", 1): {"a": 2.0, "b": 2.0},
    }  # fmt: skip
    out = scoring.leave_one_group_out(scores, group=lambda r: r[0])
    assert out[("A", 1)] == ("b", 3.0) and out[("A", 2)] == ("b", 3.0)
    assert out[("B", 1)] == ("a", 9.0)  # A and C: mean a 4/3 < mean b 8/3
    assert out[("C", 1)][0] == "b"  # A, A, B: mean a 11/3 > mean b 7/3
    with pytest.raises(ValueError, match="outside the group"):
        scoring.leave_one_group_out({("A", 1): {"a": 1.0}}, group=lambda r: r[0])


def test_honesty_counts_pairs_and_outliers():
    h = scoring.honesty(np.ones(42))
    assert h["inside"] and h["above_outlier"] == 0 and h["n"] == 42
    # (41 + 12) / 42 = 1.262 lies inside [0.62, 1.47]: the mean passes, the outlier rule fails
    h = scoring.honesty(np.r_[np.ones(41), 12.0])
    assert h["inside"] and h["above_outlier"] == 1
    assert not scoring.honesty(np.full(42, 2.0))["inside"]


def test_attitude_error_removes_one_constant_heading_offset():
    rng = np.random.default_rng(8)
    q_true = attitude.quat_exp(rng.normal(scale=0.8, size=(200, 3)))
    offset = attitude.quat_exp([0.0, 0.0, 0.7])  # earth vs robot base, about z
    q_est = attitude.quat_multiply(offset, q_true)  # the same attitude in a turned frame
    err, psi = scoring.attitude_error_deg(q_est, q_true)
    assert psi == pytest.approx(-0.7, abs=1e-9) and err.max() < 1e-5
    # a 2° error about sensor x on top of it is seen in full
    q_bad = attitude.quat_multiply(q_est, attitude.quat_exp([np.deg2rad(2.0), 0.0, 0.0]))
    err, _ = scoring.attitude_error_deg(q_bad, q_true)
    assert np.median(err) == pytest.approx(2.0, abs=0.1)


def test_geometric_leave_one_group_out_is_not_decided_by_one_large_record():
    # Three records prefer "a" by 20 % (2.0 against 2.4); one large record prefers "b" by a
    # factor of 1.5 (6 against 9). The arithmetic mean follows the large record
    # ((3·2 + 9)/4 = 3.75 > (3·2.4 + 6)/4 = 3.3: "b"); the geometric mean weighs ratios:
    # 3·ln(2/2.4) + ln(9/6) = −0.547 + 0.405 < 0: "a" (a closed form).
    scores = {("B", 1): {"a": 9.0, "b": 6.0}} | {
        (g, 1): {"a": 2.0, "b": 2.4} for g in "CDE"
    }  # fmt: skip
    scores[("A", 1)] = {"a": 1.0, "b": 1.0}
    arithmetic = scoring.leave_one_group_out(scores, group=lambda r: r[0])
    geometric = scoring.leave_one_group_out(scores, group=lambda r: r[0], mean="geometric")
    assert arithmetic[("A", 1)][0] == "b" and geometric[("A", 1)][0] == "a"
    with pytest.raises(ValueError, match="geometric"):
        scoring.leave_one_group_out(scores, group=lambda r: r[0], mean="median")


def test_attitude_rms_removes_one_heading_offset_and_keeps_a_tilt():
    # The truth turned by a constant 30° about nav z scores 0 (the one heading offset is
    # removed); turned further by a constant 2° tilt in nav axes, it scores 2° (closed form:
    # the angle of a constant rotation).
    df = datasets.load("robot-mpu9150-path1")
    q_true = scoring.truth_in_nav_frame(df)[0]
    turned = attitude.quat_multiply(attitude.quat_exp([0.0, 0.0, np.radians(30.0)]), q_true)
    assert scoring.attitude_rms_deg(df, turned) == pytest.approx(0.0, abs=1e-5)
    tilted = attitude.quat_multiply(attitude.quat_exp([np.radians(2.0), 0.0, 0.0]), turned)
    assert scoring.attitude_rms_deg(df, tilted) == pytest.approx(2.0, abs=1e-3)
