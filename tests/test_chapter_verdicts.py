"""imulib.chapters.verdicts: the computed observations behind the chapters' verdict tables."""

import numpy as np
import pytest

from imulib.chapters.verdicts import turning_points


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
