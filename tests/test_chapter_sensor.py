"""imulib.chapters.sensor and common: chapter 1 (the sensor and a first recording)."""

import matplotlib
import numpy as np
import pandas as pd
import pytest

from imulib import sensors
from imulib.chapters import sensor as ch1
from imulib.chapters.common import time_window
from imulib.units import STANDARD_GRAVITY_MPS2 as g0

matplotlib.use("Agg")


def _log(n=400, rate_hz=20.0, gyro=True):
    t = np.arange(n) / rate_hz
    a = np.zeros((n, 3))
    a[:, 2] = np.where(t < 10, g0, -g0)  # z up, then turned over
    a[t < 10, 0] = 0.01 * g0  # 10 mg on x while up
    data = {"t_s": t, "ax_mps2": a[:, 0], "ay_mps2": a[:, 1], "az_mps2": a[:, 2]}
    if gyro:
        data |= {
            "gx_rads": np.full(n, np.radians(1.0)),
            "gy_rads": np.zeros(n),
            "gz_rads": np.zeros(n),
        }
    return pd.DataFrame(data)


def test_time_window_is_half_open():
    log = _log()
    w = time_window(log, 1.0, 2.0)
    assert w["t_s"].iloc[0] == 1.0 and w["t_s"].iloc[-1] == pytest.approx(1.95) and len(w) == 20


def test_still_checks_read_one_g_and_the_mean_rate():
    checks = ch1.still_checks(_log(), {"up": (0.0, 10.0), "down": (10.0, 20.0)})
    # |a| = g·√(1 + 0.01²) while up: 1 + 5e-5 g.
    assert checks.loc["up", "|a| [g]"] == round(np.hypot(1, 0.01), 4)
    assert checks.loc["down", "|a| - 1 g [mg]"] == 0.0
    assert checks.loc["up", "mean a_x, a_y, a_z [g]"] == [0.01, 0.0, 1.0]
    assert checks.loc["down", "mean gyro [°/s]"] == [1.0, 0.0, 0.0]
    assert checks.loc["up", "samples"] == 200
    no_gyro = ch1.still_checks(_log(gyro=False), {"up": (0.0, 10.0)})
    assert no_gyro.loc["up", "mean gyro [°/s]"] == "no gyro"


def test_sensor_table_has_every_sensor_and_its_datasheet_values():
    table = ch1.sensor_table(sensors.SENSORS.values())
    assert list(table.index) == [s.name for s in sensors.SENSORS.values()]
    # LSM303D datasheet (DocID023312 Rev 3, Table 3): 0.061 mg/LSB at ±2 g, 150 µg/√Hz.
    row = table.loc["LSM303D-accel"]
    assert row["sensitivity per LSB"].startswith("0.061, ") and row["sensitivity per LSB"].endswith(
        " mg"
    )
    assert row["noise"] == "150 µg/√Hz" and row["default"] == "±2 g"


def test_recording_figure_has_the_panels_the_log_has():
    assert len(ch1.plot_recording(_log(gyro=False), [(0.0, 10.0)]).axes) == 1
    assert len(ch1.plot_recording(_log(), [(0.0, 10.0)]).axes) == 2
