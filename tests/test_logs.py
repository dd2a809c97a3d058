"""imulib.read_log on fixtures written in the print formats of the Pololu Arduino examples.

The formats are those of the example sketches of Pololu's LSM303, L3G and MinIMU-9 AHRS
Arduino libraries (the boards of thesis §3.1): ``A: %6d %6d %6d    M: %6d %6d %6d`` and the
others listed in :func:`imulib.read_log`; the sensitivities are the ST datasheets'.
"""

import numpy as np
import pytest

import imulib
from imulib import LogFormatError, read_log
from imulib.sensors import sensor
from imulib.units import RAD_PER_DEG, STANDARD_GRAVITY_MPS2

ACC_LSB = sensor("LSM303D-accel").sensitivity_si(2)  # 0.061 mg/LSB
MAG_LSB = sensor("LSM303D-mag").sensitivity_si(4)  # 0.160 mgauss/LSB, in T
GYR_LSB = sensor("L3GD20H-gyro").sensitivity_si(245)  # 8.75 mdps/LSB, in rad/s


def write(tmp_path, text, name="log.txt"):
    p = tmp_path / name
    p.write_bytes(text.encode())
    return p


def pololu_line(a, m):
    # lsm303-arduino examples/Serial: snprintf "A: %6d %6d %6d    M: %6d %6d %6d"
    return "A: %6d %6d %6d    M: %6d %6d %6d\r\n" % (*a, *m)  # noqa: UP031 (the C format)


def test_pololu_format_decodes_counts_to_si(tmp_path):
    p = write(tmp_path, pololu_line((120, -340, 16393), (-200, 300, -400)) * 3)
    df = read_log(p, "pololu", rate_hz=10)
    assert list(df.columns) == ["t_s", "ax_mps2", "ay_mps2", "az_mps2", "mx_T", "my_T", "mz_T"]
    np.testing.assert_allclose(df["t_s"], [0.0, 0.1, 0.2])
    np.testing.assert_allclose(df["az_mps2"], 16393 * ACC_LSB)
    np.testing.assert_allclose(df["mx_T"], -200 * MAG_LSB)
    assert df.attrs["skipped"] == [] and df.attrs["line"].tolist() == [1, 2, 3]


def test_pololu_full_scale_override(tmp_path):
    p = write(tmp_path, pololu_line((1000, 0, 0), (0, 0, 0)))
    df = read_log(p, "pololu", rate_hz=10, accel_full_scale=16)
    assert df["ax_mps2"].iloc[0] == pytest.approx(1000 * 0.732e-3 * STANDARD_GRAVITY_MPS2)


def test_legacy_format(tmp_path):
    line = "A X: 12 Y: -3 Z: 16400 M X: 5 Y: 6 Z: -7\n"
    df = read_log(write(tmp_path, line * 2), "pololu-legacy", rate_hz=10)
    assert df["ax_mps2"].tolist() == pytest.approx([12 * ACC_LSB] * 2)
    assert df["mz_T"].iloc[1] == pytest.approx(-7 * MAG_LSB)


def test_gyro_format(tmp_path):
    df = read_log(write(tmp_path, "G X: 100 Y: -200 Z: 32767\n"), "pololu-gyro", rate_hz=50)
    assert df["gx_rads"].iloc[0] == pytest.approx(100 * 8.75e-3 * RAD_PER_DEG)
    assert df["gz_rads"].iloc[0] == pytest.approx(32767 * GYR_LSB)


def test_ahrs_format_with_and_without_analogs(tmp_path):
    df = read_log(write(tmp_path, "!ANG:1.50,-2.25,180.00\n" * 2), "pololu-ahrs", rate_hz=50)
    assert df["roll_rad"].iloc[0] == pytest.approx(1.5 * RAD_PER_DEG)
    assert df["yaw_rad"].iloc[0] == pytest.approx(np.pi)
    line = "!ANG:0.10,0.20,0.30,AN:10,-20,30,1024,0,-1024,0.50,-0.25,0.75\n"
    df = read_log(write(tmp_path, line), "pololu-ahrs", rate_hz=50)
    assert df["gy_rads"].iloc[0] == pytest.approx(-20 * GYR_LSB)
    # The AHRS sketch prints accelerometer values shifted right by 4 bits.
    assert df["ax_mps2"].iloc[0] == pytest.approx(1024 * 16 * ACC_LSB)
    assert df["mz_cal"].iloc[0] == 0.75


def test_columns_format_with_millis(tmp_path):
    text = "".join(f"{t} {a} {-a} 16384 7\n" for t, a in ((1000, 1), (1020, 2), (1040, 3)))
    cols = ["t_ms", "ax_counts", "ay_counts", "az_counts", "extra"]
    df = read_log(write(tmp_path, text), "columns", columns=cols)
    np.testing.assert_allclose(df["t_s"], [1.0, 1.02, 1.04])
    assert df["ay_mps2"].tolist() == pytest.approx([-ACC_LSB, -2 * ACC_LSB, -3 * ACC_LSB])
    assert df["extra"].tolist() == [7.0, 7.0, 7.0]  # passed through unchanged


def test_columns_physical_units_and_csv(tmp_path):
    text = "0.0,1.0,90.0,0.5\n0.1,-1.0,-90.0,0.25\n"
    df = read_log(
        write(tmp_path, text), "columns", columns=["t_s", "ax_g", "gz_dps", "mx_gauss"],
        delimiter=",",
    )  # fmt: skip
    assert df["ax_mps2"].tolist() == pytest.approx([9.80665, -9.80665])
    assert df["gz_rads"].tolist() == pytest.approx([np.pi / 2, -np.pi / 2])
    assert df["mx_T"].tolist() == pytest.approx([0.5e-4, 0.25e-4])


def test_missing_rate_is_an_error(tmp_path):
    p = write(tmp_path, pololu_line((0, 0, 0), (0, 0, 0)))
    with pytest.raises(ValueError, match="no timestamps; give the nominal sample rate"):
        read_log(p, "pololu")


def test_unknown_format_and_option(tmp_path):
    p = write(tmp_path, pololu_line((0, 0, 0), (0, 0, 0)))
    with pytest.raises(ValueError, match="unknown log format"):
        read_log(p, "csv", rate_hz=1)
    with pytest.raises(TypeError, match="unknown option"):
        read_log(p, "pololu", rate_hz=1, accelerometer="LSM303D-accel")
    with pytest.raises(ValueError, match="positive"):
        read_log(p, "pololu", rate_hz=0)


# --- bad input: strict raises with path/line/field, lenient skips and reports --------------

GOOD = pololu_line((1, 2, 3), (4, 5, 6))
BAD_CASES = {
    # name: (text, bad line, field, message fragment)
    "non-numeric": (GOOD + "A:      1   x2      3    M:      4      5      6\n" + GOOD, 2, "ay",
                    "not an integer"),
    "too few fields": (GOOD + GOOD + "A: 1 2 3 M: 4 5\n", 3, "mz", "missing"),
    "too many fields": ("A: 1 2 3 M: 4 5 6 7\n" + GOOD, 1, "line", "expected 8 fields, got 9"),
    "outside int16": (GOOD + "A: 1 2 40000 M: 4 5 6\n", 2, "az", "outside the int16 range"),
    "wrong label": (GOOD + "B: 1 2 3 M: 4 5 6\n", 2, "A:", "expected label"),
    "truncated last line": (GOOD + GOOD + "A: 1 2 3 M:", 3, "mx", "truncated last line"),
}  # fmt: skip


@pytest.mark.parametrize("case", list(BAD_CASES))
def test_strict_mode_names_file_line_and_field(tmp_path, case):
    text, line, field, fragment = BAD_CASES[case]
    p = write(tmp_path, text)
    with pytest.raises(LogFormatError) as info:
        read_log(p, "pololu", rate_hz=10)
    err = info.value
    assert isinstance(err, ValueError)
    assert (err.path, err.line, err.field) == (str(p), line, field)
    assert fragment in str(err) and f"line {line}" in str(err) and str(p) in str(err)


@pytest.mark.parametrize("case", list(BAD_CASES))
def test_lenient_mode_skips_and_reports(tmp_path, case):
    text, line, field, fragment = BAD_CASES[case]
    df = read_log(write(tmp_path, text), "pololu", rate_hz=10, strict=False)
    n_lines = text.count("\n") + (0 if text.endswith("\n") else 1)
    assert len(df) == n_lines - 1
    assert [s["line"] for s in df.attrs["skipped"]] == [line]
    assert df.attrs["skipped"][0]["field"] == field
    assert fragment in df.attrs["skipped"][0]["reason"]
    assert line not in df.attrs["line"].tolist()


def columns_log(tmp_path, times):
    text = "".join(f"{t} 1 2 3\n" for t in times)
    return write(tmp_path, text)


COLS = ["t_ms", "ax_counts", "ay_counts", "az_counts"]


@pytest.mark.parametrize(
    ("times", "line", "what"),
    [([0, 20, 20, 40], 3, "repeated"), ([0, 20, 40, 30, 60], 4, "decreasing")],
)
def test_repeated_or_decreasing_timestamps(tmp_path, times, line, what):
    p = columns_log(tmp_path, times)
    with pytest.raises(LogFormatError) as info:
        read_log(p, "columns", columns=COLS)
    assert (info.value.line, info.value.field) == (line, "t_ms")
    assert what in str(info.value)
    df = read_log(p, "columns", columns=COLS, strict=False)
    assert [s["line"] for s in df.attrs["skipped"]] == [line]
    assert len(df) == len(times) - 1 and np.all(np.diff(df["t_s"]) > 0)


def test_gaps_are_reported_not_dropped(tmp_path):
    p = columns_log(tmp_path, [0, 20, 40, 100, 120, 140])
    df = read_log(p, "columns", columns=COLS, rate_hz=50)
    assert len(df) == 6
    assert df.attrs["gaps"] == [{"line": 4, "dt_s": pytest.approx(0.06)}]


def test_millis_wraparound_is_unwrapped_and_reported(tmp_path):
    wrap = 2**32
    p = columns_log(tmp_path, [wrap - 40, wrap - 20, 0, 20])
    df = read_log(p, "columns", columns=COLS, rate_hz=50)
    # float64 spacing near 4.3e6 s is 9.3e-10 s: the unwrapped intervals are exact to that.
    np.testing.assert_allclose(np.diff(df["t_s"]), 0.02, rtol=0, atol=2e-9)
    assert df.attrs["wraps"] == [3] and df.attrs["gaps"] == []


def test_blank_and_comment_lines_are_not_data(tmp_path):
    p = write(tmp_path, "# header\n\n" + GOOD + "\n" + GOOD)
    df = read_log(p, "pololu", rate_hz=10)
    assert df.attrs["line"].tolist() == [3, 5]


def test_lenient_mode_reports_every_skipped_line(tmp_path):
    text = "garbage\n" + GOOD + "A: 1\n" + GOOD + "A: 1 2 3 M: 4 5 six\n"
    df = read_log(write(tmp_path, text), "pololu", rate_hz=10, strict=False)
    assert len(df) == 2
    assert [s["line"] for s in df.attrs["skipped"]] == [1, 3, 5]


def test_fast_and_line_parsers_agree(tmp_path):
    # The columns reader takes a whole-file fast path; a comment line forces the line parser.
    rng = np.random.default_rng(0)
    rows = rng.integers(-32768, 32768, size=(500, 3))
    body = "".join(f"{20 * i} {a} {b} {c}\n" for i, (a, b, c) in enumerate(rows))
    fast = read_log(write(tmp_path, body, "fast.txt"), "columns", columns=COLS)
    slow = read_log(write(tmp_path, "# x\n" + body, "slow.txt"), "columns", columns=COLS)
    np.testing.assert_array_equal(fast.to_numpy(), slow.to_numpy())
    np.testing.assert_array_equal(fast.attrs["line"] + 1, slow.attrs["line"])


def test_missing_file(tmp_path):
    with pytest.raises(FileNotFoundError, match="nope.log"):
        read_log(tmp_path / "nope.log", "pololu", rate_hz=1)


def test_public_names():
    assert imulib.read_log is read_log and issubclass(imulib.LogFormatError, ValueError)
