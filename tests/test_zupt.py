"""The still detector on synthetic still and moving segments; its score against a truth."""

import numpy as np
import pytest

from imulib import datasets, zupt
from imulib.attitude import quat_exp, quat_to_matrix
from imulib.sensors import STANDARD_GRAVITY_MPS2 as G


def _segments(seed=0, dt=0.01, accel_sigma=0.02, gyro_sigma=0.002):
    """Rest, a turn, rest, a push (no rotation), rest, a slow vibration-free glide, rest.

    Returns t, gyro, accel, and the label of each sample: 0 still, 1 turning, 2 pushed,
    3 gliding at constant velocity (specific force of rest).
    """
    rng = np.random.default_rng(seed)
    spans = [(0, 1.5), (1, 1.0), (0, 1.0), (2, 1.0), (0, 1.0), (3, 1.0), (0, 1.0)]
    label = np.concatenate([np.full(int(round(d / dt)), k) for k, d in spans])
    n = label.size
    t = np.arange(n) * dt
    w = np.zeros((n, 3))
    w[label == 1] = [0.0, 0.3, 0.2]  # 20 deg/s
    tilt = quat_exp([0.1, -0.05, 0.0])
    f = np.tile(quat_to_matrix(tilt).T @ [0.0, 0.0, G], (n, 1))
    turn = np.flatnonzero(label == 1)
    angle = np.cumsum(np.full(turn.size, dt))[:, None] * w[turn]
    for j, k in enumerate(turn):  # gravity moves across the axes while turning
        f[k] = quat_to_matrix(quat_exp(angle[j])).T @ f[turn[0]]
    f[turn[-1] + 1 :] = f[turn[-1]]
    push = label == 2
    f[push, 0] += 0.5 * np.sin(np.pi * (t[push] - t[push][0]) / 1.0) * 2  # ±1 m/s² back and forth
    f += accel_sigma * rng.normal(size=f.shape)
    w += [0.003, -0.002, 0.001] + gyro_sigma * rng.normal(size=w.shape)  # with a gyro bias
    return t, w, f, label


def test_detector_finds_the_rests_and_none_of_the_turn_or_push():
    t, w, f, label = _segments()
    still = zupt.detect_still(t, w, f)
    away = np.ones_like(still)  # samples more than half a window from a segment boundary
    for b in np.flatnonzero(np.diff(label)) + 1:
        away[max(0, b - 15) : b + 15] = False
    # moving samples (turn, push) are never called still; rests away from their edges always
    assert not still[(label == 1) | (label == 2)].any()
    assert still[(label == 0) & away].mean() > 0.98
    # a glide at constant velocity has the specific force of rest: no inertial detector can
    # tell (Skog et al. 2010) — it is called still, and the filter's velocity gate must refuse it
    assert still[(label == 3) & away].mean() > 0.9


def test_the_statistic_is_about_one_at_rest_whatever_the_noise_level():
    # T is normalised by the initial rest's own noise: the same noise scaled by 0.3 … 5 gives
    # the same T at rest, about 1 (the σ's come from 150 values in 0.5 s: relative σ of a
    # variance sqrt(2/150) = 12 %, so 1 ± 0.3), and a turn stays far above it.
    rest = []
    for scale in (0.3, 1.0, 5.0):
        t, w, f, label = _segments(seed=1, accel_sigma=0.02 * scale, gyro_sigma=0.002 * scale)
        T = zupt.still_statistic(t, w, f)
        rest.append(np.median(T[label == 0]))
        assert np.median(T[label == 1]) > 100
    assert rest[0] == pytest.approx(1.0, abs=0.3)
    np.testing.assert_allclose(rest, rest[0], rtol=1e-4)


def test_threshold_and_minimum_length_trade_recall_for_precision():
    t, w, f, label = _segments(seed=2)
    strict = zupt.detect_still(t, w, f, threshold=1.2, min_still_s=0.5)
    loose = zupt.detect_still(t, w, f, threshold=3.0, min_still_s=0.1)
    assert strict.sum() < loose.sum()
    assert not (strict & ~loose).any()  # a stricter detector calls a subset still


def test_precision_recall_by_counting():
    still = np.array([1, 1, 1, 0, 0, 1, 0, 0], bool)
    speed = np.array([0.0, 0.01, 0.05, 0.0, 0.3, 0.0, 0.2, 0.0])
    # truly still (≤ 2 cm/s): samples 0, 1, 3, 5, 7; called: 0, 1, 2, 5 → hits 0, 1, 5
    r = zupt.still_precision_recall(still, speed)
    assert r["precision"] == 3 / 4 and r["recall"] == 3 / 5
    assert r["f1"] == pytest.approx(2 * 0.75 * 0.6 / 1.35)
    rate = np.array([0.0, 0.1, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0])  # sample 1 turns at 5.7 deg/s
    r = zupt.still_precision_recall(still, speed, rate=rate)
    assert r["precision"] == 2 / 4 and r["recall"] == 2 / 4
    assert np.isnan(zupt.still_precision_recall(np.zeros(3, bool), np.ones(3))["precision"])


def test_truth_speed_integrates_to_the_robots_own_displacement():
    # Path 2 starts with a straight move down z (data/README.md): the speed integrated over
    # 0.3-4.3 s equals the robot's z displacement (0.634 m, its truth column) within 1 cm,
    # and the initial rest is still in position and angle.
    df = datasets.load("robot-mpu6050rm3100-path2")
    speed, rate = zupt.truth_speed(df)
    t = df["t_s"].to_numpy()
    m = (t > 0.3) & (t < 4.3)
    drop = df["truth_z_m"].iloc[0] - df["truth_z_m"].iloc[np.searchsorted(t, 4.2)]
    assert np.trapezoid(speed[m], t[m]) == pytest.approx(drop, abs=0.01)
    assert speed[:20].max() < 0.005 and rate[:20].max() < np.deg2rad(0.5)


def test_window_difference_of_a_line_is_its_slope_also_at_the_ends():
    # Closed form: x = 2 t + 1 on jittered stamps; change / window length = 2 (to 1e-12)
    # everywhere, the windows cut at the record's ends.
    t = np.cumsum(np.random.default_rng(4).uniform(0.002, 0.012, 500))
    step, behind, ahead = zupt.window_difference(t, np.column_stack([2 * t + 1, -t]), 0.05)
    assert behind[0] == t[0] and ahead[-1] == t[-1]
    assert np.all(ahead - behind <= 0.1 + 1e-15)
    np.testing.assert_allclose(step / (ahead - behind)[:, None], [[2.0, -1.0]] * t.size, rtol=1e-12)
