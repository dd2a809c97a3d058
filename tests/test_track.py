"""imulib track on every robot-arm recording (in-process, see cli_run); the kalman verdict."""

import json

import numpy as np
import pandas as pd
import pytest
from cli_run import run_imulib as _run

import imulib
import imulib.attitude
from imulib import datasets
from imulib.navigation import TRACK_COLUMNS

ROBOT = [(b, n) for b, paths in datasets.ROBOT_FILES.items() for n in paths]


TILT_BAND_TOO_WIDE = {("MPU6050RM3100", 4), ("MPU6500RM3100", 4)}


@pytest.mark.parametrize(("board", "n"), ROBOT)
def test_track_every_file(board, n, tmp_path):
    file = datasets.path(f"robot-{board.lower()}-path{n}")
    out = tmp_path / "track.csv"
    lenient = ["--lenient"] if (board, n) == ("LSM9DS0", 4) else []
    r = _run(
        "track", file, "--format", "robot-mat", "--sensor", board, "--csv", out, "--json", *lenient
    )
    assert r.returncode == 0, r.stderr
    summary = json.loads(r.stdout)
    df = pd.read_csv(out)
    assert tuple(df.columns) == TRACK_COLUMNS and len(df) == summary["n"]
    np.testing.assert_allclose(np.linalg.norm(df[["qw", "qx", "qy", "qz"]], axis=1), 1, atol=1e-9)
    assert df[["x_m", "y_m", "z_m"]].iloc[0].abs().max() < 0.01  # relative to the first sample
    # Tilt against the robot (uncalibrated input, the command's defaults): RMS below 7 deg and
    # max below 25 deg on every file (measured 1.8-5.2 deg RMS; MPU6050RM3100 path 1 has a
    # ~21 deg excursion that every filter of chapter 6 shares: its sensor stream misses ~0.4 s
    # of a rotation). The 2-sigma share is inside the 70-99.5 % goal on 12 files; on the
    # two with the smallest errors the band is too wide (99.7 and 99.98 %): listed, so that
    # the known miss is reported and a fix shows up here.
    assert summary["tilt_rms_deg"] < 7 and summary["tilt_max_deg"] < 25
    if (board, n) in TILT_BAND_TOO_WIDE:
        assert summary["within_2sigma"]["tilt"] > 0.995
    else:
        assert 0.70 <= summary["within_2sigma"]["tilt"] <= 0.995
    assert len(summary["position_rms_m"]) == 3
    assert set(summary["within_2sigma"]) == {"tilt", "x", "y", "z"}
    if not summary["attitude_nis"]["fits"]:
        assert "the model does not fit this data" in r.stderr


def test_track_bad_sample_names_file_sample_field(tmp_path):
    file = datasets.path("robot-lsm9ds0-path4")
    r = _run(
        "track", file, "--format", "robot-mat", "--sensor", "LSM9DS0", "--csv", tmp_path / "o.csv"
    )
    assert r.returncode == 1
    assert str(file) in r.stderr and "367" in r.stderr and "ax_mps2" in r.stderr


def test_track_needs_sensor_for_robot_mat(tmp_path):
    file = datasets.path("robot-mpu9150-path1")
    r = _run("track", file, "--format", "robot-mat", "--csv", tmp_path / "o.csv")
    assert r.returncode == 1 and "--sensor" in r.stderr


def test_kalman_says_when_the_model_does_not_fit(tmp_path):
    # Wiener model with r far too small for the robot's accelerometer: mean NIS >> bounds.
    csv = tmp_path / "a.csv"
    df = imulib.read_log(datasets.path("robot-mpu9150-path1"), "robot-mat", sensor="MPU9150")
    df[["t_s", "ax_mps2"]].to_csv(csv, index=False)
    r = _run("kalman", csv, "--column", "ax_mps2", "--r", "1e-6", "--json")  # time from t_s
    assert r.returncode == 0, r.stderr
    summary = json.loads(r.stdout)
    assert summary["model_fits"] is False and len(summary["nis_bounds"]) == 2
    assert "the model does not fit this data" in r.stderr


def test_kalman_help_names_real_sensors():
    r = _run("kalman", "--help")
    assert "LSM303D-gyro" not in r.stdout and "L3GD20H-gyro" in r.stdout


def test_track_a_csv_without_truth(tmp_path):
    # Any log with the SI columns works; without truth columns the JSON has no error keys.
    df = datasets.load("minimu9v5-rotation")
    csv = tmp_path / "in.csv"
    df[["t_s", "ax_mps2", "ay_mps2", "az_mps2", "gx_rads", "gy_rads", "gz_rads"]].to_csv(
        csv, index=False
    )
    r = _run("track", csv, "--csv", tmp_path / "out.csv", "--json")
    assert r.returncode == 0, r.stderr
    summary = json.loads(r.stdout)
    assert summary["n"] == len(df) and "tilt_rms_deg" not in summary
    out = pd.read_csv(tmp_path / "out.csv")
    # The board is turned over by hand at 14-17 s: the estimated "up" axis ends reversed.
    R_end = imulib.attitude.quat_to_matrix(out[["qw", "qx", "qy", "qz"]].to_numpy()[-1])
    R_start = imulib.attitude.quat_to_matrix(out[["qw", "qx", "qy", "qz"]].to_numpy()[0])
    assert R_end[2] @ R_start[2] < -0.9


def test_track_missing_gyro_columns_is_an_error(tmp_path):
    csv = tmp_path / "in.csv"
    pd.DataFrame({"t_s": [0.0, 0.01], "ax_mps2": [0.0, 0.0]}).to_csv(csv, index=False)
    r = _run("track", csv, "--csv", tmp_path / "out.csv")
    assert r.returncode == 1 and "gx_rads" in r.stderr
