"""imulib.chapters.verdicts: the computed observations behind the chapters' verdict tables."""

import numpy as np
import pytest

from imulib import models
from imulib.chapters.verdicts import consistency_scan, turning_points


def test_a_v_shape_turns_once_at_its_vertex():
    # |k - 300| / 1000 m: the minimum is at index 300, and the rise to the end is 0.699 m.
    k = np.arange(1000)
    turns = turning_points(np.abs(k - 300) / 1000.0, threshold=0.01)
    assert len(turns) == 1
    t = turns[0]
    assert t.index == 300 and t.peak_index == 999 and not t.falls_again
    assert t.rise == pytest.approx(0.699, abs=1e-12)


def test_a_local_dip_is_a_turn_that_falls_again_and_a_small_one_is_not():
    # Down to -1 at 200, up by 0.009 to 250, then down to -3: with a 5 mm threshold one local turn
    # (rise 9 mm, falls again); with a 10 mm threshold none.
    y = np.concatenate(
        [np.linspace(0, -1, 201), np.linspace(-1, -0.991, 51)[1:], np.linspace(-0.991, -3, 500)[1:]]
    )
    (turn,) = turning_points(y, threshold=0.005)
    assert turn.index == 200 and turn.peak_index == 250 and turn.falls_again
    assert turn.rise == pytest.approx(0.009, abs=1e-12)
    assert turning_points(y, threshold=0.010) == []


def test_a_monotone_descent_never_turns_and_bad_input_is_refused():
    assert turning_points(-np.arange(100.0), threshold=1e-9) == []
    with pytest.raises(ValueError, match="positive"):
        turning_points(np.arange(5.0), threshold=0)
    with pytest.raises(ValueError, match="finite"):
        turning_points(np.array([0.0, np.nan, 1.0]), threshold=1)


def _cv_record(q, r, steps, rng):
    # Measurements drawn from model 1 itself (velocity a random walk observed in white noise).
    m = models.constant_velocity(0.02, q, r, axes=1)
    x, z = np.zeros(2), np.empty((steps, 1))
    L = np.linalg.cholesky(m.Q)
    for k in range(steps):
        x = m.F @ x + L @ rng.standard_normal(2)
        z[k] = m.H @ x + np.sqrt(r) * rng.standard_normal(1)
    return z


def test_the_true_q_passes_both_tests_and_an_integrated_walk_fails_whiteness():
    rng = np.random.default_rng(7)
    q, r = 1e-3, 1e-6
    z = _cv_record(q, r, 4000, rng)
    make = lambda qq: models.constant_velocity(0.02, qq, r, axes=1)  # noqa: E731
    x0, P0 = np.zeros(2), np.diag([0.0, 1e-6])
    (row,) = consistency_scan(make, z, [q], x0=x0, P0=P0)
    assert row["nis_ok"] and row["white"] and row["both"]  # the model's own data: consistent
    # A far too small q: the innovations are large and correlated (NIS far above its bounds).
    (low,) = consistency_scan(make, z, [q / 1e3], x0=x0, P0=P0)
    assert not low["nis_ok"] and not low["white"] and low["rho1"][0] > 0.5
