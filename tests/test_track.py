"""imulib track on every robot-arm recording (in-process, see cli_run); the kalman verdict."""

import json
import math

import numpy as np
import pandas as pd
import pytest
from cli_run import run_imulib as _run

import imulib
import imulib.attitude
from imulib import datasets
from imulib.tracking import TRACK_COLUMNS, TRACK_EXTRA_COLUMNS

ROBOT = [(b, n) for b, paths in datasets.ROBOT_FILES.items() for n in paths]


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
    # the contract's columns first and unchanged, then velocity, heading and the flags
    assert tuple(df.columns) == TRACK_COLUMNS + TRACK_EXTRA_COLUMNS and len(df) == summary["n"]
    np.testing.assert_allclose(np.linalg.norm(df[["qw", "qx", "qy", "qz"]], axis=1), 1, atol=1e-9)
    assert df[["x_m", "y_m", "z_m"]].iloc[0].abs().max() < 0.01  # relative to the first sample
    assert set(np.unique(df[["still", "zupt", "zupt_rejected"]])) <= {0, 1}
    assert ((df["zupt"] == 1) <= (df["still"] == 1)).all()  # a ZUPT only where it is still
    # Each number says its reference and clock; the headline is the file's own clock (no
    # calibration given), the best shift a diagnostic that can only be better. Uncalibrated
    # input, the command's defaults: file-clock RMS measured 2.6-6.3 deg on the 14 files.
    assert "no per-record fit" in summary["reference"]
    scores = summary["scores"]
    assert summary["tilt_rms_deg"] == scores["file_clock"]["tilt_rms_deg"] < 8
    assert scores["file_clock"]["truth_latency_s"] == 0.0
    assert scores["best_shift"]["tilt_rms_deg"] <= scores["file_clock"]["tilt_rms_deg"]
    assert -0.2 <= scores["best_shift"]["shift_s"] <= 0.2
    assert len(summary["position_rms_m"]) == 3 and len(summary["position_nees_end"]) == 3
    if not summary["attitude_nis"]["fits"]:
        assert "the model does not fit this data" in r.stderr


def _track(tmp_path, *options, file="robot-mpu6500rm3100-path1", board="MPU6500RM3100"):
    out = tmp_path / "o.csv"
    r = _run("track", datasets.path(file), "--format", "robot-mat", "--sensor", board,
             "--csv", out, "--json", "--force", *options)  # fmt: skip
    assert r.returncode == 0, r.stderr
    return json.loads(r.stdout), pd.read_csv(out)


def test_track_options_smooth_zupt_off_and_noise(tmp_path):
    causal, table = _track(tmp_path)
    smooth, table_s = _track(tmp_path, "--smooth")
    # the smoother's σ is at most the filter's, equal at the last sample (RTS)
    assert (table_s["tilt_std_deg"] <= table["tilt_std_deg"] + 1e-9).all()
    assert table_s["tilt_std_deg"].iloc[-1] == pytest.approx(table["tilt_std_deg"].iloc[-1])
    assert (
        smooth["scores"]["best_shift"]["tilt_rms_deg"]
        < causal["scores"]["best_shift"]["tilt_rms_deg"]
    )
    off, table_off = _track(tmp_path, "--zupt", "off")
    assert table_off["still"].sum() == 0 and off["still_share"] == 0.0
    assert table_off["zupt"].mean() < table["zupt"].mean()  # only the initial rest
    noisy, _ = _track(tmp_path, "--gyro-noise", "0.2")
    assert noisy["tilt_rms_deg"] != causal["tilt_rms_deg"]
    assert noisy["noise"] == {"gyro_noise": 0.2}


def test_track_noise_from_an_allan_json(tmp_path):
    allan = tmp_path / "allan.json"
    allan.write_text(json.dumps({"unit": "rad/s", "noise_terms": [
        {"symbol": "N", "value": 0.003}, {"symbol": "B", "value": 1e-4}]}))  # fmt: skip
    summary, _ = _track(tmp_path, "--noise-from", allan)
    assert summary["noise"] == {"gyro_noise": 0.003}
    allan.write_text(json.dumps({"unit": "rad/s", "noise_terms": [{"symbol": "N", "value": 0}]}))
    r = _run("track", datasets.path("robot-mpu9150-path1"), "--format", "robot-mat",
             "--sensor", "MPU9150", "--csv", tmp_path / "x.csv", "--noise-from", allan)  # fmt: skip
    assert r.returncode == 1 and "allan.json" in r.stderr and "no white noise" in r.stderr


def test_track_writes_and_applies_a_calibration(tmp_path):
    cal = tmp_path / "cal.json"
    _track(tmp_path, "--write-calibration", cal)  # path 1 of the board
    written = json.loads(cal.read_text())
    assert written["format"] == "imulib-track-calibration-1"
    assert 0.05 < written["latency_s"] < 0.15  # the robot clock leads by 85-105 ms (data card)
    plain, _ = _track(tmp_path, file="robot-mpu6500rm3100-path3")
    applied, _ = _track(tmp_path, "--calibration", cal, file="robot-mpu6500rm3100-path3")
    assert applied["axes"] == "calibration (tool)"
    assert applied["clock"].startswith("truth at t - ")  # the calibration's latency
    assert applied["scores"]["calibration_clock"]["truth_latency_s"] == written["latency_s"]
    # path 3 scored with path 1's calibration: better than the raw file at its own clock
    assert applied["tilt_rms_deg"] < plain["tilt_rms_deg"]
    written["mounting"] = [[1, 0, 0], [0, 1, 0], [0, 0, 2]]
    cal.write_text(json.dumps(written))
    file = datasets.path("robot-mpu6500rm3100-path3")
    r = _run("track", file, "--format", "robot-mat", "--sensor", "MPU6500RM3100",
             "--csv", tmp_path / "x.csv", "--calibration", cal)  # fmt: skip
    assert r.returncode == 1 and "cal.json" in r.stderr and "mounting" in r.stderr


def test_track_mag_reports_its_calibration_and_gate(tmp_path):
    summary, table = _track(tmp_path, "--mag")
    mag = summary["mag"]
    assert mag["source"] == "this record (ellipsoid fit)" and mag["model"] == "ellipsoid"
    assert mag["fit_residual_rms"] < 0.02  # measured 0.96 % on this file
    assert 0 < mag["used_share"] <= 1 and table["mag_used"].mean() == pytest.approx(
        mag["used_share"]
    )
    # path 2 turns about one axis: no ellipsoid from the record itself, and the error says so
    r = _run("track", datasets.path("robot-mpu9150-path3").parent / "LSM9DS0_path2.mat",
             "--format", "robot-mat", "--sensor", "LSM9DS0", "--csv", tmp_path / "x.csv",
             "--mag")  # fmt: skip
    assert r.returncode == 1 and "--calibration" in r.stderr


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


def _modules_after_track(tmp_path, names, *options, file="robot-mpu9150-path1"):
    """Which of ``names`` a fresh ``imulib track`` process on ``file`` has imported."""
    import subprocess
    import sys

    code = (
        "import sys\n"
        "from imulib import cli\n"
        "try:\n"
        "    cli.main(sys.argv[1:])\n"
        "finally:\n"
        f"    print(*[n in sys.modules for n in {tuple(names)!r}])\n"
    )
    argv = ["track", str(datasets.path(file)), "--format", "robot-mat", "--sensor",
            file.split("-")[1].upper(), "--csv", str(tmp_path / "o.csv"), "--force",
            "--quiet", *options]  # fmt: skip
    r = subprocess.run([sys.executable, "-c", code, *argv], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    return dict(zip(names, (w == "True" for w in r.stdout.split()), strict=True))


def test_track_imports_only_what_its_run_uses(tmp_path):
    # a plain run (no --calibration/--noise-from/--write-calibration, no --json) loads neither
    # track_inputs (SciPy's linalg.polar and rotations) nor SciPy's rotations for the
    # best-shift diagnostic, nor SciPy's linalg (imulib.kalman's Riccati and Schur code); and
    # on a record shorter than the crossover (3,352 samples) not numba: the Python loops run.
    # A fresh process: issue 23's "don't import what a run does not need".
    from imulib.tracking import COMPILED_MIN_SAMPLES

    assert COMPILED_MIN_SAMPLES["causal"] > 3352
    names = ("imulib.track_inputs", "scipy.spatial", "scipy.linalg", "numba")
    assert _modules_after_track(tmp_path, names) == dict.fromkeys(names, False)


def test_track_runs_compiled_from_the_crossover_on(tmp_path):
    # the 5,861-sample MPU9150 path 3 is past both crossovers: numba runs, causal and smoothed
    from imulib.tracking import COMPILED_MIN_SAMPLES

    assert max(COMPILED_MIN_SAMPLES.values()) < 5861
    for options in ((), ("--smooth",)):
        loaded = _modules_after_track(tmp_path, ("numba",), *options, file="robot-mpu9150-path3")
        assert loaded == {"numba": True}


@pytest.mark.parametrize("smooth", [False, True])
def test_track_chooses_its_engine_by_the_record_length(monkeypatch, smooth):
    # compiled=None: the Python reference loops below COMPILED_MIN_SAMPLES, compiled from it on;
    # every loop of a run on the same engine (numba's fixed cost is paid once for all)
    from imulib import tracking

    engines = {}
    for name in ("attitude_ekf", "smooth_attitude", "wiener_position", "smooth_position"):
        real = getattr(tracking, name)

        def spy(*args, _real=real, _name=name, **kwargs):
            engines[_name] = kwargs["compiled"]
            return _real(*args, **kwargs)

        monkeypatch.setattr(tracking, name, spy)
    df = imulib.read_log(datasets.path("robot-mpu9150-path4"), "robot-mat", sensor="MPU9150")
    n, key = len(df), "smooth" if smooth else "causal"  # 2,534 samples
    for threshold, compiled in ((n + 1, False), (n, True)):
        monkeypatch.setitem(tracking.COMPILED_MIN_SAMPLES, key, threshold)
        assert tracking.compiled_for(n, smooth) is compiled
        engines.clear()
        tracking.track(df, smooth=smooth)
        loops = 4 if smooth else 2
        assert len(engines) == loops and set(engines.values()) == {compiled}


@pytest.mark.parametrize("smooth", [False, True])
def test_both_engines_write_the_same_track_csv(tmp_path, smooth):
    # The Python loops and the compiled ones agree to rounding (2.0e-13 of a column's largest
    # value measured, z_m; the flags exactly), so the CSV does not depend on the engine the
    # record length chose beyond the last digits. Tolerance: 1e-12 of each column's largest |x|.
    from imulib import tracking

    df = imulib.read_log(datasets.path("robot-mpu9150-path1"), "robot-mat", sensor="MPU9150")
    python = tracking.track(df, smooth=smooth, compiled=False)[0]
    compiled = tracking.track(df, smooth=smooth, compiled=True)[0]
    assert list(python.columns) == list(compiled.columns)
    for c in python.columns:
        a, b = python[c].to_numpy(), compiled[c].to_numpy()
        if c in TRACK_EXTRA_COLUMNS[8:]:  # the 0/1 flags and the sample times: exactly
            assert np.array_equal(a, b), c
        else:
            np.testing.assert_allclose(a, b, rtol=0, atol=1e-12 * np.abs(b).max(), err_msg=c)


def test_track_command_without_the_best_shift_keeps_its_headline():
    # best_shift=False (imulib track without --json) leaves out only the diagnostic
    from imulib import tracking

    df = imulib.read_log(datasets.path("robot-mpu9150-path1"), "robot-mat", sensor="MPU9150")
    full, table, _ = tracking.track_command(df)
    lean, lean_table, _ = tracking.track_command(df, best_shift=False)
    assert "best_shift" in full["scores"] and "best_shift" not in lean["scores"]
    assert lean["tilt_rms_deg"] == full["tilt_rms_deg"]
    pd.testing.assert_frame_equal(lean_table, table)


def test_track_mag_heading_std_is_an_option_and_weighs_the_magnetometer(tmp_path):
    # The default (300° a sample, chosen by the leave-one-board-out scoring) weighs the field
    # far less than 5° does: the heading σ at the end is larger, and 5° narrows it (the
    # filter's own covariance, so the order is a property of the Kalman update, not of data).
    default, table = _track(tmp_path, "--mag")
    tight, tight_table = _track(tmp_path, "--mag", "--mag-heading-std", "5")
    assert tight["noise"]["mag_heading_std"] == pytest.approx(math.radians(5.0))
    assert tight_table["heading_std_deg"].iloc[-1] < table["heading_std_deg"].iloc[-1]
