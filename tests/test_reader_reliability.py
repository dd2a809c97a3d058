"""Issue 25, the readers: every input class that gave a wrong value, a hang or a traceback.

Each test names the class of the issue it holds (3: float overflow, 4: CSV columns, 7:
non-regular files and long lines, 9: .mat files, 10: impossible time jumps, 11: line endings
and encodings). Expected values come from the text written (the fixtures are tiny) and from
IEEE 754 (float64 overflows above 1.7976931348623157e308).
"""

import gzip
import os
import socket
import subprocess
import sys

import h5py
import numpy as np
import pandas as pd
import pytest
from cli_run import run_imulib
from scipy.io import loadmat, savemat

import imulib.logs
from imulib import LogFormatError, datasets, read_log
from imulib.errors import QUOTE_CHARS
from imulib.inputs import MAX_LINE_BYTES, read_table
from imulib.robot_mat import QUATERNION_NORM_TOL
from imulib.sampling import resample_uniform

COLS = ["t_ms", "ax_mps2", "ay_mps2", "az_mps2"]


def write(tmp_path, data, name="log.txt"):
    p = tmp_path / name
    p.write_bytes(data if isinstance(data, bytes) else data.encode())
    return p


def good_lines(n, start=0):
    return "".join(f"{1000 + 10 * (start + i)} 0.5 0 9.8\n" for i in range(n))


# --- class 3: float overflow, and both parsers accept exactly the same text --------------------


def test_class3_overflow_is_an_error_naming_file_line_field(tmp_path):
    # The reproduction: "1500 0.5 0 1e999" read as az_mps2 was decoded as inf.
    p = write(tmp_path, good_lines(50) + "1500 0.5 0 1e999\n" + good_lines(50, 51))
    with pytest.raises(LogFormatError) as err:
        read_log(p, "columns", columns=COLS)
    assert (err.value.line, err.value.field) == (51, "az_mps2") and str(p) in str(err.value)
    assert "overflows float64" in err.value.reason
    # 1e308 is finite, but 1e308 g is not in m/s² (x 9.80665 > 1.8e308): the declared unit.
    q = write(tmp_path, "0.0 1e308\n0.1 1.0\n", "g.txt")
    with pytest.raises(LogFormatError, match="overflows float64 when converted to SI") as err:
        read_log(q, "columns", columns=["t_s", "az_g"])
    assert (err.value.line, err.value.field) == (1, "az_g")


# Lines that the fast (pandas) and the slow (line-by-line) parser must judge alike.
CANDIDATES = [
    "1500 0.5 0 9.8",
    "1500 0.5 0 1e999",
    "1500 0.5 0 -1e999",
    "1500 0.5 0 1.7976931348623157e308",  # the largest float64: accepted
    "1500 0.5 0 1.8e308",  # over it: overflow
    "1500 0.5 0 inf",
    "1500 0.5 0 nan",
    "1500 0.5 0 1_0",
    "1500 0.5 0 ٣",  # Arabic-Indic digit
    "1500 0.5 0 .5e-3",
    "1500 0.5 0",
    "1500 0.5 0 1 2",
    "1500 0.5 0 0x10",
    "1500 0.5 0 0x1p3",  # a C99 hex float
    "1500 0.5 0 True",
    "1500 0.5 0 NA",
    "1500 0.5 0 Infinity",
    "1500 0.5 0 1e",
    "1500 0.5 0 1.e5",
    "1500 0.5 0 -007",
    "1500 0.5 0 +5",
    "1500 0.5 0 18446744073709551617",  # over uint64
    "1500 0.5 0 2.4703282292062328e-324",  # rounds to the smallest subnormal
]


@pytest.mark.parametrize("line", CANDIDATES)
def test_class3_fast_and_slow_parsers_accept_the_same_lines(tmp_path, monkeypatch, line):
    """The same line, (a) in a chunk of its own good neighbours (the fast paths' chance),
    (b) with the fast paths switched off, (c) in a chunk with another bad line: the same
    values, the same skipped lines and reasons (README: "both accept exactly the same text")."""
    before, after = good_lines(49), good_lines(49, 51)

    def lenient(text, name):
        df = read_log(write(tmp_path, text, name), "columns", columns=COLS, strict=False)
        return df, [(s["line"], s["field"], s["reason"]) for s in df.attrs["skipped"]]

    fast, fast_skipped = lenient(before + line + "\n" + after, "a.txt")
    other_bad = before + line + "\n" + after + "2510 x 0 9.8\n"
    mixed, mixed_skipped = lenient(other_bad, "c.txt")
    with monkeypatch.context() as m:  # the token path (imulib.logs.tokens) and pandas' off
        m.setattr(imulib.logs._Scan, "_tokenized", lambda self, chunk, first: False)
        m.setattr(imulib.logs._Scan, "_fast", lambda self, chunk, first: False)
        slow, slow_skipped = lenient(before + line + "\n" + after, "b.txt")
    pd.testing.assert_frame_equal(fast, slow)
    assert fast_skipped == slow_skipped
    assert mixed_skipped[: len(fast_skipped)] == fast_skipped
    assert mixed_skipped[len(fast_skipped) :] == [(100, "ax_mps2", mixed_skipped[-1][2])]
    pd.testing.assert_frame_equal(mixed, fast)  # the extra bad line changes nothing else


def test_class3_fast_path_rounds_decimals_as_float_does(tmp_path):
    """The fast path converts decimals with pandas' parser: it must give float(text) bit for
    bit (IEEE 754 correct rounding), as the line parser does, on hard cases: 17-19 digit
    mantissas across the whole exponent range, halfway cases and subnormals."""
    rng = np.random.default_rng(25)
    mantissas, exponents = rng.integers(1, 10**18, 5000), rng.integers(-340, 290, 5000)
    texts = [f"{int(m)}e{int(e)}" for m, e in zip(mantissas, exponents, strict=True)]
    texts += [f"0.{int(d):018d}" for d in rng.integers(0, 10**18, 5000)]
    texts += ["9007199254740993", "2.2250738585072011e-308", "0.1", "1e23", "5e-324"]
    lines = "".join(f"{k}.0 {x}\n" for k, x in enumerate(texts))
    df = read_log(write(tmp_path, lines), "columns", columns=["t_s", "v"])
    assert df["v"].to_numpy().tolist() == [float(x) for x in texts]


def _robot_variables(board="MPU9150", n=1):
    names = ["MATLABtime", "SENSacc", "SENSgyro", "SENSmag", "ABBposition", "ABBquaternion"]
    mat = loadmat(datasets.path(f"robot-{board.lower()}-path{n}"), variable_names=names)
    return {k: np.array(v) for k, v in mat.items() if not k.startswith("__")}


@pytest.mark.parametrize(
    ("variable", "row", "value", "field"),
    [("SENSacc", 2, np.inf, "az_mps2"), ("ABBposition", 0, -np.inf, "truth_x_m"),
     ("SENSacc", 0, 1e308, "ax_mps2")],  # 1e308 g is finite, 1e308 g in m/s² is not
)  # fmt: skip
def test_class3_non_finite_robot_mat_values_fail_strict_mode(tmp_path, variable, row, value, field):
    mat = _robot_variables()
    mat[variable][row, 40] = value  # file column 41 (1-based) = sample 40 after the placeholder
    p = tmp_path / "inf.mat"
    savemat(p, mat)
    with pytest.raises(LogFormatError) as err:
        read_log(p, "robot-mat", sensor="MPU9150")
    assert (err.value.line, err.value.field) == (40, field)
    assert str(p) in str(err.value) and f"{variable}(:, 41)" in err.value.reason
    df = read_log(p, "robot-mat", sensor="MPU9150", strict=False)
    assert [(s["line"], s["field"]) for s in df.attrs["skipped"]] == [(40, field)]
    assert 40 not in df.attrs["line"] and np.isfinite(df.to_numpy()).all()


# --- class 4: CSV never shifts columns, and every CSV error names the file ----------------------


def test_class4_rows_longer_than_the_header_are_an_error(tmp_path):
    # The reproduction: pandas took "0,49" as the index and analysed "9", "83".
    p = write(tmp_path, "ax_mps2,az_mps2\n" + "0,49,9,83\n" * 20, "x.csv")
    with pytest.raises(LogFormatError) as err:
        read_table(p)
    assert (err.value.line, err.value.field) == (2, "line") and "4 fields" in err.value.reason
    r = run_imulib("allan", p, "--rate", "100", "--column", "az_mps2")
    assert r.returncode == 1 and str(p) in r.stderr and "Traceback" not in r.stderr
    # One long row among good ones (pandas' "Error tokenizing data"): file and line named.
    q = write(tmp_path, "a,b\n1,2\n3,4\n5,6,7\n", "y.csv")
    with pytest.raises(LogFormatError) as err:
        read_table(q)
    assert (err.value.path, err.value.line) == (str(q), 4)
    # A trailing comma on every row (an empty last field) shifts nothing: the columns align.
    df = read_table(write(tmp_path, "a,b\n1,2,\n3,4,\n", "z.csv"))
    assert df.to_dict("list") == {"a": [1, 3], "b": [2, 4]}


def test_class4_csv_errors_name_the_file(tmp_path):
    empty = write(tmp_path, "", "empty.csv")
    with pytest.raises(ValueError, match="empty.csv: no columns"):
        read_table(empty)
    latin = write(tmp_path, b"a,b\n1,2\n3,\xb04\n", "latin.csv")
    with pytest.raises(LogFormatError) as err:
        read_table(latin)
    assert (err.value.path, err.value.line) == (str(latin), 3) and "UTF-8" in err.value.reason
    for p in (empty, latin):
        r = run_imulib("allan", p, "--rate", "100", "--column", "a")
        assert r.returncode == 1 and str(p) in r.stderr and "Traceback" not in r.stderr
    df = read_table(write(tmp_path, "t_s,a\n0,1\n0.01,2\n", "ok.csv"))
    assert list(df.columns) == ["t_s", "a"] and df["a"].tolist() == [1, 2]
    assert df.attrs["line"].tolist() == [2, 3]


# --- class 7: only regular files, bounded lines, cut quotations ---------------------------------


def _imulib_process(*args, timeout=60, **kwargs):
    return subprocess.run(
        [sys.executable, "-m", "imulib", *map(str, args)], capture_output=True, text=True,
        timeout=timeout, **kwargs,
    )  # fmt: skip


def test_class7_a_fifo_and_dev_zero_are_refused_without_hanging(tmp_path):
    fifo = tmp_path / "pipe.log"
    os.mkfifo(fifo)
    # No writer ever opens the FIFO: a blocking open would hang (the timeout fails the test).
    r = _imulib_process("decode", fifo, "--format", "pololu", "--rate", "10",
                        "-o", tmp_path / "o.csv")  # fmt: skip
    assert r.returncode == 1 and "FIFO" in r.stderr and "Traceback" not in r.stderr
    r = _imulib_process("decode", "/dev/zero", "--format", "pololu", "--rate", "10",
                        "-o", tmp_path / "z.csv")  # fmt: skip
    assert r.returncode == 1 and "character device" in r.stderr and "Traceback" not in r.stderr
    assert not (tmp_path / "o.csv").exists() and not (tmp_path / "z.csv").exists()


def test_class7_sockets_and_directories_are_refused(tmp_path):
    sock = socket.socket(socket.AF_UNIX)
    try:
        sock.bind(str(tmp_path / "s.log"))
        with pytest.raises(ValueError, match="is a socket, not a regular file"):
            read_log(tmp_path / "s.log", "pololu", rate_hz=10)
    finally:
        sock.close()
    with pytest.raises(IsADirectoryError):
        read_log(tmp_path, "pololu", rate_hz=10)


def test_class7_standard_input_is_read_with_a_dash(tmp_path):
    text = "A: 1 2 3 M: 4 5 6\n" * 5
    r = _imulib_process("decode", "-", "--format", "pololu", "--rate", "10",
                        "-o", tmp_path / "o.csv", input=text)  # fmt: skip
    assert r.returncode == 0, r.stderr
    assert len(pd.read_csv(tmp_path / "o.csv")) == 5


def test_class7_line_length_is_bounded_and_quotes_are_cut(tmp_path):
    # A 10 MB line: refused as too long, naming its line, in a message of bounded length.
    p = write(tmp_path, "A: 1 2 3 M: 4 5 6\n" + "9" * 10_000_000 + "\n")
    with pytest.raises(LogFormatError) as err:
        read_log(p, "pololu", rate_hz=10, strict=False)  # not skippable: not a log line
    assert (err.value.line, err.value.field) == (2, "line")
    assert f"longer than {MAX_LINE_BYTES} bytes" in err.value.reason and len(str(err.value)) < 300
    # An error on an earlier line of the same chunk is the one reported (lines in order).
    q = write(tmp_path, "A: 1 x 3 M: 4 5 6\n" + "9" * 100_000 + "\n" + "9" * 70_000 + "\n", "e.txt")
    with pytest.raises(LogFormatError) as err:
        read_log(q, "pololu", rate_hz=10)
    assert (err.value.line, err.value.field) == (1, "ay")
    with pytest.raises(LogFormatError) as err:
        read_log(q, "pololu", rate_hz=10, strict=False)
    assert (err.value.line, err.value.field) == (2, "line")
    # A long field within the line limit is quoted cut to 80 characters plus "…".
    q = write(tmp_path, "A: 1 2 " + "x" * 30_000 + " M: 4 5 6\n", "q.txt")
    with pytest.raises(LogFormatError) as err:
        read_log(q, "pololu", rate_hz=10)
    assert "x" * QUOTE_CHARS + "'…" in err.value.reason and len(str(err.value)) < 300


# --- class 9: .mat files ------------------------------------------------------------------------


def test_class9_empty_and_unreadable_mat_are_one_line_errors(tmp_path):
    empty = write(tmp_path, b"", "empty.mat")
    with pytest.raises(LogFormatError, match="empty file"):
        read_log(empty, "robot-mat", sensor="MPU9150")
    r = run_imulib("decode", empty, "--format", "robot-mat", "--sensor", "MPU9150",
                   "-o", tmp_path / "o.csv")  # fmt: skip
    assert r.returncode == 1 and r.stderr.count("\n") == 1 and "Traceback" not in r.stderr


def _write_v73(path, variables):
    """A MATLAB v7.3 file as MATLAB writes it: a 512-byte header block, then HDF5 with each
    variable transposed (column-major) and its MATLAB_class attribute."""
    with h5py.File(path, "w", userblock_size=512) as f:
        for name, value in variables.items():
            if value.dtype == object:
                refs = [f.create_dataset(f"#refs#/{name}{k}", data=np.asarray(v, float))
                        for k, v in enumerate(value.ravel())]  # fmt: skip
                ds = f.create_dataset(name, data=[r.ref for r in refs], dtype=h5py.ref_dtype)
                ds.attrs["MATLAB_class"] = np.bytes_("cell")
            else:
                ds = f.create_dataset(name, data=value.T)
                ds.attrs["MATLAB_class"] = np.bytes_("double")
    with open(path, "r+b") as fh:
        fh.write(b"MATLAB 7.3 MAT-file, Platform: GLNXA64, Created on: test HDF5 schema 1.00 .")


def test_class9_v73_files_are_read_like_v5(tmp_path):
    mat = _robot_variables()
    v5, v73 = tmp_path / "v5.mat", tmp_path / "v73.mat"
    savemat(v5, mat)
    _write_v73(v73, mat)
    a = read_log(v5, "robot-mat", sensor="MPU9150")
    b = read_log(v73, "robot-mat", sensor="MPU9150")
    pd.testing.assert_frame_equal(a, b)


@pytest.mark.parametrize("version", ["v5", "v7.3"])
def test_class9_a_cell_array_is_named(tmp_path, version):
    mat = _robot_variables()
    cell = np.empty((1, 2), dtype=object)
    cell[0, 0], cell[0, 1] = np.zeros((3, 5)), np.ones((3, 5))
    mat["SENSacc"] = cell
    p = tmp_path / "cell.mat"
    savemat(p, mat) if version == "v5" else _write_v73(p, mat)
    with pytest.raises(LogFormatError) as err:
        read_log(p, "robot-mat", sensor="MPU9150")
    assert err.value.field == "SENSacc" and "cell array" in err.value.reason


@pytest.mark.parametrize(
    ("factor", "samples"),
    [(3.0, [100]), (0.5, "all"), (0.0, [100])],  # the issue's ×3, half length, zero
)
def test_class9_quaternions_off_unit_norm_are_errors_not_renormalised(tmp_path, factor, samples):
    mat = _robot_variables()  # MPU9150 path 1: every norm within 0.0012 of 1
    cols = slice(1, None) if samples == "all" else samples  # file columns (0 = placeholder)
    mat["ABBquaternion"][:, cols] *= factor
    p = tmp_path / "q.mat"
    savemat(p, mat)
    first = 1 if samples == "all" else samples[0]
    with pytest.raises(LogFormatError) as err:
        read_log(p, "robot-mat", sensor="MPU9150")
    assert (err.value.line, err.value.field) == (first, "truth_qw")
    assert f"ABBquaternion(:, {first + 1})" in err.value.reason and "NaN" not in err.value.reason
    if samples != "all":
        df = read_log(p, "robot-mat", sensor="MPU9150", strict=False)
        assert [(s["line"], s["field"]) for s in df.attrs["skipped"]] == [(first, "truth_qw")]
        q = df[["truth_qw", "truth_qx", "truth_qy", "truth_qz"]].to_numpy()
        np.testing.assert_allclose(np.linalg.norm(q, axis=1), 1.0, atol=1e-12)


def test_class9_small_renormalisation_and_sign_flips_are_reported(tmp_path):
    # MPU9150 path 1: norms within 0.0012 of 1 (the tolerance is 0.01), no sign flip.
    df = read_log(datasets.path("robot-mpu9150-path1"), "robot-mat", sensor="MPU9150")
    (note,) = df.attrs["notes"]
    assert "0 interpolated across q -> -q" in note and f"tolerance {QUATERNION_NORM_TOL:g}" in note
    deviation = float(note.split("within ")[1].split(" of 1")[0])
    assert 0 < deviation <= 0.0013
    # LSM9DS0 path 1: 18 samples on the data set's chord across q -> -q (norms down to 0).
    df = read_log(datasets.path("robot-lsm9ds0-path1"), "robot-mat", sensor="LSM9DS0")
    assert len(df.attrs["truth_renormalised"]) == 18 and "18 interpolated" in df.attrs["notes"][0]
    # ... and the command's summary says it.
    path = datasets.path("robot-lsm9ds0-path1")
    r = run_imulib("decode", path, "--format", "robot-mat", "--sensor", "LSM9DS0", "-o",
                   tmp_path / "o.csv")  # fmt: skip
    assert r.returncode == 0 and "truth quaternions normalised: 18 interpolated" in r.stderr


# --- class 10: jumps no gap of the clock can make -----------------------------------------------


def test_class10_a_jump_past_the_counter_range_is_an_error(tmp_path):
    # The issue's 10^15 ms jump: more than millis()'s 2^32 ms range.
    text = (
        good_lines(20)
        + f"{10**15} 0.5 0 9.8\n"
        + "".join(f"{10**15 + 10 * i} 0.5 0 9.8\n" for i in range(1, 20))
    )
    p = write(tmp_path, text)
    with pytest.raises(LogFormatError) as err:
        read_log(p, "columns", columns=COLS)
    assert (err.value.line, err.value.field) == (
        21,
        "t_ms",
    ) and "counter's range" in err.value.reason
    df = read_log(p, "columns", columns=COLS, strict=False)
    (brk,) = df.attrs["sampling"].breaks
    assert brk["line"] == 21 and np.all(np.diff(df["t_s"]) < 1)  # placed one interval later


def test_class10_a_jump_of_a_million_record_spans_is_an_error(tmp_path):
    # t_s has no counter: 40 samples at 100 Hz span 0.4 s; a 10^12 s jump is 2.5e12 of them.
    t = np.r_[np.arange(20) * 0.01, 1e12 + np.arange(20) * 0.01]
    p = write(tmp_path, "".join(f"{v!r} 1.0\n" for v in t.tolist()))
    with pytest.raises(LogFormatError, match="times the 40 samples' span") as err:
        read_log(p, "columns", columns=["t_s", "az_mps2"])
    assert err.value.line == 21
    # A 3-hour pause in the same record (2.7e4 spans) is a gap, not an error.
    t[20:] = 3 * 3600 + np.arange(20) * 0.01
    q = write(tmp_path, "".join(f"{v!r} 1.0\n" for v in t.tolist()), "gap.txt")
    assert len(read_log(q, "columns", columns=["t_s", "az_mps2"]).attrs["gaps"]) == 1


def test_class10_robot_mat_jumps(tmp_path):
    mat = _robot_variables()  # MPU9150 path 1: 3352 samples, ~10 ms apart
    mat["MATLABtime"][0, 101] += 1e12  # sample 101 alone: out of sequence
    p = tmp_path / "spike.mat"
    savemat(p, mat)
    with pytest.raises(LogFormatError, match="not a gap of this clock") as err:
        read_log(p, "robot-mat", sensor="MPU9150")
    assert (err.value.line, err.value.field) == (101, "t_s")
    df = read_log(p, "robot-mat", sensor="MPU9150", strict=False)
    assert [s["line"] for s in df.attrs["skipped"]] == [101] and len(df) == 3351
    mat = _robot_variables()
    mat["MATLABtime"][0, 101:] += 1e12  # from sample 101 on: the clock carries on from there
    savemat(p, mat)
    df = read_log(p, "robot-mat", sensor="MPU9150", strict=False)
    assert df.attrs["skipped"] == [] and len(df) == 3352
    (gap,) = [g for g in df.attrs["gaps"] if g["line"] == 101]  # reported with its length
    assert gap["dt_s"] == pytest.approx(1e12, rel=1e-6)


def test_class10_resampling_is_bounded_before_allocating(tmp_path):
    # 10^12 s at 100 Hz would be 10^14 samples (728 TiB): refused, at once.
    with pytest.raises(ValueError, match="over 10 times the record's own"):
        resample_uniform(np.array([0.0, 0.01, 1e12]), np.zeros(3), 100.0)
    x = resample_uniform(np.array([0.0, 0.01, 0.03]), np.array([0.0, 1.0, 3.0]), 100.0)
    np.testing.assert_allclose(x, [0.0, 1.0, 2.0, 3.0])  # linear: 2.0 fills the gap at 0.02 s
    t = np.r_[np.arange(100) * 0.01, 1e9 + np.arange(100) * 0.01]
    csv = write(tmp_path, "t_s,a\n" + "".join(f"{v!r},0.5\n" for v in t.tolist()), "jump.csv")
    r = run_imulib("allan", csv, "--column", "a", "--irregular", "resample")
    assert r.returncode == 1 and "Traceback" not in r.stderr and "GiB" in r.stderr


# --- class 11 (parser parts): line endings and encodings ----------------------------------------


def test_class11_lone_cr_line_endings_are_read(tmp_path):
    lines = [f"A: {i} 2 3 M: 4 5 6" for i in range(1200)]
    cr = read_log(write(tmp_path, "\r".join(lines) + "\r", "cr.txt"), "pololu", rate_hz=10)
    lf = read_log(write(tmp_path, "\n".join(lines) + "\n", "lf.txt"), "pololu", rate_hz=10)
    pd.testing.assert_frame_equal(cr, lf)
    assert cr.attrs["line"].tolist() == lf.attrs["line"].tolist()


@pytest.mark.parametrize(
    ("data", "says"),
    [
        (gzip.compress(b"A: 1 2 3 M: 4 5 6\n" * 10), "gzip-compressed (magic bytes 1f 8b)"),
        (("A: 1 2 3 M: 4 5 6\n" * 10).encode("utf-16"), "UTF-16 text (byte-order mark ff fe)"),
        (("A: 1 2 3 M: 4 5 6\n" * 10).encode("utf-16-le"), "UTF-16LE text without a byte-order"),
    ],
)
def test_class11_gzip_and_utf16_are_named(tmp_path, data, says):
    p = write(tmp_path, data)
    for strict in (True, False):
        with pytest.raises(LogFormatError) as err:
            read_log(p, "pololu", rate_hz=10, strict=strict)
        assert says in err.value.reason and "serial noise" not in err.value.reason


def test_class11_latin1_in_a_comment_is_not_data(tmp_path):
    text = b"# Temperatur 23 \xb0C (Latin-1)\nA: 1 2 3 M: 4 5 6\nA: 1 2 3 M: 4 5 6\n"
    df = read_log(write(tmp_path, text), "pololu", rate_hz=10)  # strict mode
    assert df.attrs["line"].tolist() == [2, 3]
    with pytest.raises(LogFormatError) as err:  # non-UTF-8 in a data line is still an error
        read_log(write(tmp_path, text + b"A: 1 2 \xb03 M: 4 5 6\n", "d.txt"), "pololu", rate_hz=10)
    assert (err.value.line, err.value.field) == (4, "line")
