"""The robot-arm recordings' decoder (imulib.read_log(..., "robot-mat")), on the copied files."""

import numpy as np
import pytest
from scipy.io import loadmat, savemat

import imulib
from imulib import LogFormatError, datasets
from imulib.robot_mat import AXES, SENSORS
from imulib.sensors import STANDARD_GRAVITY_MPS2

ROBOT = [(b, n) for b, paths in datasets.ROBOT_FILES.items() for n in paths]
COLUMNS = [
    "t_s",
    *(f"a{a}_mps2" for a in "xyz"),
    *(f"g{a}_rads" for a in "xyz"),
    *(f"m{a}_T" for a in "xyz"),
    *(f"truth_{a}_m" for a in "xyz"),
    *(f"truth_q{c}" for c in "wxyz"),
]


def _path(board, n):
    return datasets.path(f"robot-{board.lower()}-path{n}")


@pytest.mark.parametrize(("board", "n"), ROBOT)
def test_every_file_decodes_to_si_tool_axes(board, n):
    df = imulib.read_log(_path(board, n), "robot-mat", sensor=board, strict=False)
    assert list(df.columns) == COLUMNS
    assert np.isfinite(df.to_numpy()).all()
    assert (np.diff(df["t_s"]) > 0).all()
    # Each recording starts at rest with the tool z axis up (the robot's start pose): the
    # accelerometer reads +1 g on z within 5 % (typical MEMS zero-g offsets are < 60 mg).
    a0 = df[["ax_mps2", "ay_mps2", "az_mps2"]].to_numpy()[:20].mean(axis=0)
    assert a0[2] == pytest.approx(STANDARD_GRAVITY_MPS2, rel=0.05)
    assert np.hypot(a0[0], a0[1]) < 0.05 * STANDARD_GRAVITY_MPS2
    # Peak rates of the paths are 40-95 deg/s (the LSM9DS0 reads 12 % low, chapter 6).
    peak = np.abs(df[["gx_rads", "gy_rads", "gz_rads"]].to_numpy()).max()
    assert np.deg2rad(30) < peak < np.deg2rad(120)
    q = df[["truth_qw", "truth_qx", "truth_qy", "truth_qz"]].to_numpy()
    np.testing.assert_allclose(np.linalg.norm(q, axis=1), 1.0, atol=1e-12)
    assert len(df.attrs["truth_renormalised"]) < 50  # upstream lerp across q -> -q
    assert df.attrs["format"] == "robot-mat" and df.attrs["sensor"] == board
    lo, med, hi = df.attrs["intervals_s"]
    assert 0 < lo < med < hi and 0.008 < med < 0.013


def test_axis_mapping_and_units_against_the_raw_file():
    file = _path("LSM9DS0", 1)
    raw = loadmat(file, variable_names=["SENSacc", "SENSgyro", "SENSmag", "ABBquaternion"])
    df = imulib.read_log(file, "robot-mat", sensor="LSM9DS0")
    k = 100  # sample 100 is column 100 of the file (column 0 is the placeholder)
    acc, gyro, mag = raw["SENSacc"][:, k], raw["SENSgyro"][:, k], raw["SENSmag"][:, k]
    row = df.iloc[k - 1]
    # The data set's example script: x_tool = -y, y_tool = x, z_tool = z (mag: z_tool = -z).
    g = STANDARD_GRAVITY_MPS2
    np.testing.assert_allclose(
        row[["ax_mps2", "ay_mps2", "az_mps2"]], [-acc[1] * g, acc[0] * g, acc[2] * g]
    )
    np.testing.assert_allclose(row[["gx_rads", "gy_rads", "gz_rads"]], [-gyro[1], gyro[0], gyro[2]])
    np.testing.assert_allclose(
        row[["mx_T", "my_T", "mz_T"]], [-mag[1] * 1e-6, mag[0] * 1e-6, -mag[2] * 1e-6]
    )
    q = raw["ABBquaternion"][:, k]
    np.testing.assert_allclose(
        row[["truth_qw", "truth_qx", "truth_qy", "truth_qz"]], [q[0], -q[1], -q[2], -q[3]]
    )
    assert set(AXES) == set(SENSORS)


def test_deg_per_s_boards_are_converted_to_rad_per_s():
    file = _path("MPU9150", 1)
    raw = loadmat(file, variable_names=["SENSgyro"])["SENSgyro"]
    df = imulib.read_log(file, "robot-mat", sensor="MPU9150")
    np.testing.assert_allclose(df["gx_rads"].to_numpy(), np.deg2rad(raw[0, 1:]))


def test_dropped_packet_strict_names_sample_and_field():
    file = _path("LSM9DS0", 4)
    with pytest.raises(LogFormatError) as err:
        imulib.read_log(file, "robot-mat", sensor="LSM9DS0")
    # Column 367 of the file is NaN (its MATLABtime is 0): sample 367 after the placeholder.
    assert err.value.line == 367 and err.value.field == "ax_mps2"
    assert str(file) in str(err.value)
    df = imulib.read_log(file, "robot-mat", sensor="LSM9DS0", strict=False)
    assert [s["line"] for s in df.attrs["skipped"]] == [367]
    assert 367 not in df.attrs["line"] and len(df) == 2868


def test_nan_in_a_truth_column_and_backwards_time(tmp_path):
    names = ["MATLABtime", "SENSacc", "SENSgyro", "SENSmag", "ABBposition", "ABBquaternion"]
    mat = loadmat(_path("MPU9150", 1), variable_names=names)
    mat = {k: v for k, v in mat.items() if not k.startswith("__")}
    mat["ABBposition"] = mat["ABBposition"].copy()
    mat["ABBposition"][1, 10] = np.nan  # sample 10
    mat["MATLABtime"] = mat["MATLABtime"].copy()
    mat["MATLABtime"][0, 20] = mat["MATLABtime"][0, 18]  # sample 20 repeats an old time
    bad = tmp_path / "bad.mat"
    savemat(bad, mat)
    with pytest.raises(LogFormatError) as err:
        imulib.read_log(bad, "robot-mat", sensor="MPU9150")
    assert (err.value.line, err.value.field) == (10, "truth_y_m")
    df = imulib.read_log(bad, "robot-mat", sensor="MPU9150", strict=False)
    assert [(s["line"], s["field"]) for s in df.attrs["skipped"]] == [
        (10, "truth_y_m"),
        (20, "t_s"),
    ]


def test_path4_truth_position_is_interpolated_and_said():
    df = imulib.read_log(_path("MPU9150", 4), "robot-mat", sensor="MPU9150")
    assert df.attrs["truth_interpolated"] == ["ABBposition"]
    assert not df.attrs["placeholder_dropped"]
    # Programmed tool speed 150 mm/s: the interpolated track never exceeds 0.5 m/s, and the
    # position is on the sensor clock (no ~15 Hz staircase: most steps are not zero).
    step = np.linalg.norm(np.diff(df[["truth_x_m", "truth_y_m", "truth_z_m"]], axis=0), axis=1)
    speed = step / np.diff(df["t_s"])
    assert speed.max() < 0.5 and np.mean(step[speed > 0.01] > 0) > 0.9


def test_unknown_sensor_and_missing_variable(tmp_path):
    with pytest.raises(ValueError, match="LSM9DS0"):
        imulib.read_log(_path("MPU9150", 1), "robot-mat", sensor="BMI160")
    savemat(tmp_path / "x.mat", {"MATLABtime": np.zeros((1, 5))})
    with pytest.raises(LogFormatError, match="SENSacc"):
        imulib.read_log(tmp_path / "x.mat", "robot-mat", sensor="MPU9150")
