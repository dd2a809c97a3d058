"""imulib.chapters.robot: the pure translation of the robot's path 2 (data card: data/README.md)."""

import numpy as np

from imulib import kalman, models
from imulib.chapters.robot import nis_q, translation_segment


def test_path2_starts_with_a_pure_translation_of_about_60_cm():
    seg = translation_segment()
    # Data card: "path 2: ~14 s of pure translation (down/up along z by ~0.6 m, then along y)".
    assert seg["q_dev"] < 1e-3  # constant orientation (scalar part of the truth quaternion)
    assert 0.5 < np.ptp(seg["p_truth"][:, 1]) < 1.0 and np.ptp(seg["p_truth"][:, 0]) > 0.3
    # The lead-in is still: the truth leaves its start only after it; gravity is removed with it.
    assert seg["first_move_s"] > seg["t"][seg["lead"]][-1]
    assert abs(seg["a"][seg["lead"]].mean(axis=0)).max() < 1e-12
    assert np.all(np.diff(seg["t"]) > 0)


def test_nis_q_makes_the_time_averaged_nis_equal_the_measured_components():
    seg = translation_segment()
    dt = np.diff(seg["t"], prepend=seg["t"][0] - np.median(np.diff(seg["t"])))
    r = (seg["sigma_lead"] * np.median(dt)) ** 2
    make = lambda q: models.constant_velocity(float(np.median(dt)), q, np.diag(r))  # noqa: E731
    z = np.cumsum(seg["a"] * dt[:, None], axis=0)
    x0, P0 = np.zeros(4), np.diag([0.0, 1e-6, 0.0, 1e-6])
    q = nis_q(make, z, x0=x0, P0=P0, dt_s=dt)
    assert abs(kalman.nis(kalman.run(make(q), z, x0=x0, P0=P0, dt_s=dt)).mean - 2) < 1e-3


def test_the_truth_velocity_integrates_back_to_the_truth_position():
    # The windowed difference is a smoothed derivative: integrated, it returns the path to within
    # a few cm over 14 s (the robot moves at 150 mm/s, data card).
    seg = translation_segment()
    back = np.concatenate(
        [[0.0], np.cumsum(np.diff(seg["t"]) * (seg["v_truth"][1:, 1] + seg["v_truth"][:-1, 1]) / 2)]
    )
    assert np.abs(back - seg["p_truth"][:, 1]).max() < 0.03
    assert np.abs(seg["v_truth"]).max() < 0.4  # below 2 × 150 mm/s (diagonal moves)
