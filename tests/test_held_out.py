"""imulib.chapters.held_out: issue 23's leave-one-board-out scoring, the pieces chapter 6 shows."""

import numpy as np
import pytest

from imulib import attitude, datasets, scoring
from imulib.chapters import held_out

KEYS = [("MPU9150", 1), ("LSM9DS0", 3)]


@pytest.fixture(scope="module")
def records():
    return {(b, n): datasets.load(f"robot-{b.lower()}-path{n}") for b, n in KEYS}


def _inputs(records):
    def inputs(board, n):  # raw axes: the scoring does not care which inputs it is given
        d = records[board, n]
        return (d["t_s"].to_numpy(), d[["gx_rads", "gy_rads", "gz_rads"]].to_numpy(),
                d[["ax_mps2", "ay_mps2", "az_mps2"]].to_numpy())  # fmt: skip

    return inputs


def test_tilt_grid_is_each_settings_ekf_at_its_best_shift(records):
    grid = held_out.GRID[:2]
    scores = held_out.tilt_grid(records, _inputs(records), grid)
    for key, d in records.items():
        t, w, f = _inputs(records)(*key)
        for s in grid:
            q = attitude.attitude_ekf(t, w, f, **held_out.settings(*s)).q
            assert scores[key][s] == pytest.approx(scoring.best_shift(d, q)[1], rel=1e-12)


def test_table_and_goals_count_the_goals_from_their_definitions():
    # Two records: the EKF beats the best library on the first only (2.0 < 2.5; 3.0 > 2.0),
    # the smoother is under 0.8× the best on the first only (1.9 < 2.0; 1.9 > 1.6).
    chosen = {("A", 1): ((0.005, 5.0, 0.0), 2.0), ("B", 1): ((0.02, 1.25, 10.0), 3.0)}
    libraries = {("A", 1): dict.fromkeys(held_out.LIBRARIES, 2.5),
                 ("B", 1): dict.fromkeys(held_out.LIBRARIES, 2.0)}  # fmt: skip
    tab = held_out.table(chosen, libraries, {("A", 1): 1.9, ("B", 1): 1.9})
    assert tab.loc["A_path1", "EKF / best"] == pytest.approx(0.8)
    g = held_out.goals(tab)
    assert g["causal ≤ best library"] == 1 and g["smoothed ≤ 0.8 × best library"] == 1
    assert g["worst EKF − best library (deg)"] == pytest.approx(1.0)
    assert g["mean EKF (deg)"] == pytest.approx(np.mean([2.0, 3.0]))
    assert g["worst smoothed / best"] == pytest.approx(1.9 / 2.0)
