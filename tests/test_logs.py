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
    # 60 ms where 20 ms were due: two samples missing, before line 4 (t = 100 ms).
    assert df.attrs["gaps"] == [
        {"line": 4, "t_s": pytest.approx(0.1), "dt_s": pytest.approx(0.06), "missing": 2}
    ]
    assert df.attrs["sampling"].verdict == "gaps" and df.attrs["rate_hz"] == 50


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


# --- issue 14: timestamps are data, strict means strict ---------------------------------------


def test_truncated_last_line_cut_inside_a_number(tmp_path):
    # Issue 14 defect 3: "-400" cut to "-4" parsed fine, even in strict mode.
    p = write(tmp_path, "A: 1 2 16384 M: 4 5 -400\nA: 1 2 16384 M: 4 5 -4")
    with pytest.raises(LogFormatError, match="truncated last line.*'-4'") as info:
        read_log(p, "pololu", rate_hz=10)
    assert (info.value.line, info.value.field) == (2, "mz")
    df = read_log(p, "pololu", rate_hz=10, strict=False)
    assert len(df) == 1 and [s["line"] for s in df.attrs["skipped"]] == [2]
    # "16384" cut to "16" in the last column of a columns log
    p = write(tmp_path, "0 1 16384\n10 1 16384\n20 1 16", "c.txt")
    with pytest.raises(LogFormatError, match="truncated last line") as info:
        read_log(p, "columns", columns=["t_ms", "ax_counts", "az_counts"])
    assert (info.value.line, info.value.field) == (3, "az_counts")
    # The same last line with its newline is a complete line: accepted.
    p = write(tmp_path, "0 1 16384\n10 1 16384\n20 1 16\n", "d.txt")
    assert len(read_log(p, "columns", columns=["t_ms", "ax_counts", "az_counts"])) == 3


@pytest.mark.parametrize(
    ("name", "text"),
    [
        ("bom", "\ufeff0 120 1\n10 121 1"),
        ("float in counts", "0 120.0 1\n10 121 1"),
        ("inline comment", "0 120 1 # note\n10 121 1"),
        ("arabic digits", "0 \u0661\u0662\u0660 1\n10 121 1"),
        ("full-width digits", "0 \uff11\uff12\uff10 1\n10 121 1"),
        ("underscore", "0 1_20 1\n10 121 1"),
    ],
)
def test_acceptance_does_not_depend_on_the_final_newline(tmp_path, name, text):
    # Issue 14 defect 8: accepted with a final newline, refused without (or the reverse).
    cols = ["t_ms", "ax_counts", "az_counts"]
    outcomes = []
    for ending in ("", "\n"):
        p = write(tmp_path, text + ending, f"{len(ending)}.txt")
        try:
            df = read_log(p, "columns", columns=cols)
            outcomes.append(("ok", df["ax_mps2"].tolist()))
        except LogFormatError as e:
            outcomes.append(("error", e.line, e.field))
    assert outcomes[0] == outcomes[1]
    # Only a BOM (an encoding mark before the first byte, not data) is accepted.
    assert (outcomes[0][0] == "ok") == (name == "bom")
    if name != "bom":  # the inline comment makes extra fields: the line as a whole is wrong
        assert outcomes[0][1:] == (1, "line" if name == "inline comment" else "ax_counts")


def test_column_names_with_spaces_are_refused(tmp_path):
    p = write(tmp_path, "0 1\n")
    with pytest.raises(ValueError, match="spaces"):
        read_log(p, "columns", columns=["t_ms", " ax_counts"])


def test_one_corrupt_timestamp_is_not_a_millis_wrap(tmp_path):
    # Issue 14 defect 4: 4,000,000,000 in a log at t ≈ 1 s shifted the rest by 49.7 days.
    p = columns_log(tmp_path, [1000, 1010, 1020, 4_000_000_000, 1040, 1050])
    with pytest.raises(LogFormatError, match="out of sequence") as info:
        read_log(p, "columns", columns=COLS)
    assert (info.value.line, info.value.field) == (4, "t_ms")
    df = read_log(p, "columns", columns=COLS, strict=False)
    assert df["t_s"].tolist() == [1.0, 1.01, 1.02, 1.04, 1.05]
    assert [s["line"] for s in df.attrs["skipped"]] == [4] and df.attrs["wraps"] == []
    assert df.attrs["gaps"][0]["line"] == 5  # the sample slot of line 4 is a reported gap


def test_micros_wraparound_is_unwrapped(tmp_path):
    # micros() wraps after 2³² µs = 71.6 min; 10 ms steps across the wrap.
    wrap = 2**32
    times = [(wrap - 30_000 + 10_000 * i) % wrap for i in range(8)]
    p = columns_log(tmp_path, times)
    df = read_log(p, "columns", columns=["t_us", *COLS[1:]])
    np.testing.assert_allclose(np.diff(df["t_s"]), 0.01, rtol=0, atol=1e-9)
    assert df.attrs["wraps"] == [4] and df.attrs["sampling"].verdict == "uniform"


def test_a_drop_that_is_not_a_wrap_is_an_error_or_a_reported_break(tmp_path):
    # The clock goes back (a reset) and carries on from there: neither a wrap nor one bad line.
    p = columns_log(tmp_path, [1000, 1010, 1020, 5, 15, 25])
    with pytest.raises(LogFormatError, match="not a counter wrap") as info:
        read_log(p, "columns", columns=COLS)
    assert info.value.line == 4
    df = read_log(p, "columns", columns=COLS, strict=False)
    assert len(df) == 6 and np.all(np.diff(df["t_s"]) > 0)
    sampling = df.attrs["sampling"]
    assert [b["line"] for b in sampling.breaks] == [4] and sampling.verdict == "gaps"
    assert "time break" in sampling.summary()


def test_wrap_must_land_near_the_next_expected_sample(tmp_path):
    # A drop of 2³² - 5000 ms is no wrap at 10 ms steps: it would hide a 5 s jump.
    wrap = 2**32
    p = columns_log(tmp_path, [wrap - 30, wrap - 20, wrap - 10, 5000, 5010, 5020])
    with pytest.raises(LogFormatError, match="not a counter wrap"):
        read_log(p, "columns", columns=COLS)


def test_lenient_mode_keeps_the_sample_slots_of_dropped_lines(tmp_path):
    # Issue 14 defect 5: 100 lines at 10 Hz, every other one bad. The last row is line 99,
    # slot 98, at 9.8 s (it was at 4.9 s), and each dropped line is a reported gap.
    lines = [GOOD if i % 2 == 0 else "A: x\n" for i in range(100)]
    df = read_log(write(tmp_path, "".join(lines)), "pololu", rate_hz=10, strict=False)
    assert len(df) == 50 and df["t_s"].iloc[-1] == pytest.approx(9.8)
    np.testing.assert_allclose(df["t_s"], (df.attrs["line"] - 1) / 10)
    assert df.attrs["sampling"].missing == 49 and len(df.attrs["skipped"]) == 50


def test_fast_millis_log_repeats_timestamps_without_losing_samples(tmp_path):
    # Issue 14 defect 5: 2 kHz stamped by millis() repeats each value; no sample is a duplicate.
    p = columns_log(tmp_path, [i // 2 for i in range(200)])
    for strict in (True, False):
        df = read_log(p, "columns", columns=COLS, strict=strict)
        assert len(df) == 200 and df.attrs["skipped"] == []
        assert df.attrs["rate_hz"] == pytest.approx(2000, rel=0.01)


def test_rate_that_contradicts_the_timestamps_is_refused(tmp_path):
    p = columns_log(tmp_path, [0, 10, 20, 30])
    with pytest.raises(ValueError, match="contradicts the timestamps"):
        read_log(p, "columns", columns=COLS, rate_hz=50)
    assert read_log(p, "columns", columns=COLS, rate_hz=100).attrs["rate_hz"] == 100


def test_nominal_rate_is_recorded_once_in_attrs(tmp_path):
    # 150 Hz stamped by millis(): the rate is the mean interval's, not the median's.
    times = np.r_[0, np.cumsum(np.tile([6, 7, 7], 50))]
    df = read_log(columns_log(tmp_path, times), "columns", columns=COLS)
    assert df.attrs["rate_hz"] == df.attrs["sampling"].nominal_rate_hz == pytest.approx(150)


def test_chunked_reading_agrees_across_chunk_boundaries(tmp_path, monkeypatch):
    # Small chunks: the fast path, a bad line (slow path) and the cut check span chunks.
    from imulib import logs

    monkeypatch.setattr(logs, "CHUNK_BYTES", 256)
    text = GOOD * 40 + "A: 1 2 x M: 4 5 6\n" + GOOD * 40
    p = write(tmp_path, text)
    seen = []
    df = read_log(p, "pololu", rate_hz=10, strict=False, progress=seen.append)
    assert len(df) == 80 and [s["line"] for s in df.attrs["skipped"]] == [41]
    assert seen == sorted(seen) and seen[-1] == 1.0 and len(seen) > 5
    assert df.attrs["line"].tolist() == [*range(1, 41), *range(42, 82)]
    np.testing.assert_allclose(df["t_s"], (df.attrs["line"] - 1) / 10)


@pytest.mark.parametrize(
    ("fmt", "line", "options"),
    [
        ("pololu", GOOD, {"rate_hz": 10}),
        ("pololu-ahrs", "!ANG:0.10,0.20,0.30,AN:10,-20,30,1024,0,-1024,0.50,-0.25,0.75\n",
         {"rate_hz": 50}),
        ("columns", "10 1 2 3\n", {"columns": ["t_s", *COLS[1:]]}),
    ],
)  # fmt: skip
def test_clean_chunks_take_the_fast_path(tmp_path, monkeypatch, fmt, line, options):
    # The bench's 2-million-line log must not fall back to the line parser.
    from imulib import logs

    def no_slow_path(self, chunk, first):
        raise AssertionError(f"line parser used for lines {first}-{first + len(chunk) - 1}")

    monkeypatch.setattr(logs._Scan, "_slow", no_slow_path)
    text = line * 3 if fmt != "columns" else "".join(f"{i} 1 2 3\n" for i in range(3))
    df = read_log(write(tmp_path, text), fmt, **options)
    assert len(df) == 3


def test_directory_is_not_a_log(tmp_path):
    with pytest.raises(IsADirectoryError, match="is a directory"):
        read_log(tmp_path, "pololu", rate_hz=1)


def test_a_refused_chunk_is_split_and_the_rest_stays_on_the_fast_path(tmp_path, monkeypatch):
    from imulib import logs

    monkeypatch.setattr(logs.scan, "_SLOW_LINES", 4)
    slow_lines = []
    slow = logs._Scan._slow
    monkeypatch.setattr(
        logs._Scan, "_slow", lambda self, chunk, first: slow_lines.append(len(chunk)) or slow(
            self, chunk, first)
    )  # fmt: skip
    lines = [GOOD] * 200
    for i in (17, 18, 150):
        lines[i] = "A: 1 2 3 M: 4 5\n"
    df = read_log(write(tmp_path, "".join(lines)), "pololu", rate_hz=10, strict=False)
    assert [s["line"] for s in df.attrs["skipped"]] == [18, 19, 151]
    np.testing.assert_allclose(df["t_s"], (df.attrs["line"] - 1) / 10)  # slots kept
    assert sum(slow_lines) <= 3 * 4  # only the small pieces around the bad lines
