"""Issue 27: the decoder's NumPy paths give the bytes and values of the plain ones.

The CSV writer (:func:`imulib.cli.outputs.write_table`, text assembled by NumPy) is compared
byte for byte with :func:`~imulib.cli.outputs.write_table_repr` (one ``repr`` per value, the
writer it replaced); the reader's token path (:mod:`imulib.logs.tokens`) with pandas' path and
with the line parser: the same values bit for bit, the same skipped lines, the same errors.
Expected text comes from Python's ``repr`` (the shortest string that reads back the double).
"""

from functools import partial

import numpy as np
import pandas as pd
import pytest
from cli_run import run_imulib

import imulib.logs
from imulib import LogFormatError, read_log
from imulib.cli.outputs import _CSV_ROWS, write_table, write_table_repr
from imulib.sensors import INT16_MAX, INT16_MIN, sensor

# One line of each text format, and its read_log arguments (as benchmarks/run.py writes them).
FORMATS = {
    "pololu": ("A: {a:6d} {b:6d} {c:6d}    M: {d:6d} {e:6d} {f:6d}", {"rate_hz": 100}),
    "pololu-legacy": ("A X: {a} Y: {b} Z: {c} M X: {d} Y: {e} Z: {f}", {"rate_hz": 100}),
    "pololu-gyro": ("G X: {a} Y: {b} Z: {c}", {"rate_hz": 100}),
    "pololu-ahrs": ("!ANG:{a:.2f},{b:.2f},{c:.2f}", {"rate_hz": 50}),
    "pololu-ahrs-analog": (
        "!ANG:{a:.2f},{b:.2f},{c:.2f},AN:{a},{b},{c},{d},{e},{f},{a:.3f},{b:.3f},{c:.3f}",
        {"rate_hz": 50},
    ),
    "columns": ("{t} {a} {b} {c}", {"columns": ["t_ms", "ax_counts", "ay_counts", "az_counts"]}),
    "columns-csv": (
        "{t},{a}.5,{b},{c}",
        {"columns": ["t_us", "ax_g", "ay_counts", "az_counts"], "delimiter": ","},
    ),
}


def _format(name):
    return name.replace("-analog", "").replace("-csv", "")


def log_text(name, lines, seed=0, full_range=False):
    template = FORMATS[name][0]
    rng = np.random.default_rng(seed)
    v = np.rint([0, 0, 16393, 2000, -1500, 3000] + rng.normal(0, 300.0, (lines, 6)))
    if full_range:  # every register value's extremes too
        v[: lines // 2] = rng.integers(INT16_MIN, INT16_MAX + 1, (lines // 2, 6))
        v[:4] = [[INT16_MIN] * 6, [INT16_MAX] * 6, [0] * 6, [-1, 1, -1, 1, -1, 1]]
    return "".join(
        template.format(t=10_000_000 + 10 * k, a=a, b=b, c=c, d=d, e=e, f=f) + "\n"
        for k, (a, b, c, d, e, f) in enumerate(v.astype(int).tolist())
    )


def plain_read(monkeypatch, *args, **kwargs):
    """read_log by the paths that came before the token path (pandas, then the line parser)."""
    with monkeypatch.context() as m:
        m.setattr(imulib.logs._Scan, "_tokenized", lambda self, chunk, first: False)
        return read_log(*args, **kwargs)


def line_parser_read(monkeypatch, *args, **kwargs):
    with monkeypatch.context() as m:
        m.setattr(imulib.logs._Scan, "_tokenized", lambda self, chunk, first: False)
        m.setattr(imulib.logs._Scan, "_fast", lambda self, chunk, first: False)
        return read_log(*args, **kwargs)


def assert_same_read(a, b):
    assert list(a.columns) == list(b.columns)
    for c in a.columns:  # bit for bit (-0.0 and 0.0 apart)
        assert a[c].to_numpy().view(np.int64).tolist() == b[c].to_numpy().view(np.int64).tolist()
    assert a.attrs["line"].tolist() == b.attrs["line"].tolist()
    assert a.attrs["skipped"] == b.attrs["skipped"]


def _frame_of_every_kind(n):
    rng = np.random.default_rng(27)
    lsb = sensor("LSM303D-accel").sensitivity_si(2)
    frame = {
        "t_s": np.arange(n) / 100,  # slots / rate
        "t_ms": (10_000_000 + 10 * np.arange(n)) / 1e3,  # millis() / 1e3
        "t_us": (4_000_000_000 + 2500 * np.arange(n)) / 1e6,  # micros() / 1e6, 1e-4 … 4e3
        "counts": rng.integers(INT16_MIN, INT16_MAX + 1, n) * lsb,
        "near_g": np.rint(16393 + rng.normal(0, 17, n)) * lsb,  # no count near 0
        "negative_zero": np.where(np.arange(n) == n - 7, -0.0, rng.integers(-9, 9, n) * lsb),
        "growing": np.arange(n) * lsb,  # a range that grows block after block
        "normal": rng.normal(size=n),  # all distinct: one repr each
        "zeros": np.where(rng.random(n) < 0.5, -0.0, 0.0),
        "gaps": np.where(rng.random(n) < 0.1, np.nan, rng.integers(0, 5, n) * 0.1),
        "centi": np.round(rng.normal(0, 100, n), 2),
        "big": rng.integers(-(10**14), 10**14, n) / 1e3,  # 15 significant digits
        "tiny": -np.arange(n) / 1e5,  # 1e-05: repr has an exponent
        "extremes": rng.choice([np.inf, -np.inf, 5e-324, 1.7976931348623157e308, 1e16, 1e-4], n),
    }
    return pd.DataFrame(frame)


def test_write_table_is_repr_byte_for_byte(tmp_path):
    frame = _frame_of_every_kind(_CSV_ROWS + 4321)  # two blocks of rows
    write_table(frame, tmp_path / "a.csv")
    write_table_repr(frame, tmp_path / "b.csv")
    assert (tmp_path / "a.csv").read_bytes() == (tmp_path / "b.csv").read_bytes()
    back = pd.read_csv(tmp_path / "a.csv")  # and it reads back bit for bit
    assert np.array_equal(back.to_numpy(), frame.to_numpy(), equal_nan=True)


def test_write_table_writes_integer_columns_as_pandas_does(tmp_path):
    # imulib track's 0/1 flags (int8) beside its floats: str of each integer, as to_csv
    rng = np.random.default_rng(23)
    n = _CSV_ROWS + 99
    frame = _frame_of_every_kind(n)[["t_s", "normal", "gaps"]]
    frame["flag"] = (rng.random(n) < 0.3).astype(np.int8)
    frame["count"] = rng.integers(-(2**40), 2**40, n)
    frame["small"] = rng.integers(0, 300, n).astype(np.uint16)
    write_table(frame, tmp_path / "a.csv")
    write_table_repr(frame, tmp_path / "b.csv")
    frame.to_csv(tmp_path / "c.csv", index=False)
    assert (tmp_path / "a.csv").read_bytes() == (tmp_path / "b.csv").read_bytes()
    assert (tmp_path / "a.csv").read_bytes() == (tmp_path / "c.csv").read_bytes()


@pytest.mark.parametrize("places", range(10))
def test_decimals_are_written_as_repr(tmp_path, places):
    # k / 10**d, |k| < 1e15: the decimal itself is the shortest repr (15 digits survive a
    # round trip through float64), around every boundary of repr's positional notation.
    rng = np.random.default_rng(places)
    edges = [0, 1, -1, 10**15 - 1, 10**places, 10**places - 1, 10**places + 1]
    k = np.concatenate(
        [rng.integers(1 - 10**15, 10**15, 3000), rng.integers(-999, 999, 3000), edges]
    )
    frame = pd.DataFrame({"v": k / 10.0**places, "w": np.abs(k) / 10.0**places + 1e-4})
    write_table(frame, tmp_path / "a.csv")
    text = (tmp_path / "a.csv").read_text().splitlines()[1:]
    assert text == [f"{v!r},{w!r}" for v, w in zip(frame["v"], frame["w"], strict=True)]


# The decode command's options for each format (a CLI has no --delimiter: columns-csv is read
# by read_log only).
CLI_OPTIONS = {
    "pololu": ["--rate", "100"],
    "pololu-legacy": ["--rate", "100"],
    "pololu-gyro": ["--rate", "100"],
    "pololu-ahrs": ["--rate", "50"],
    "pololu-ahrs-analog": ["--rate", "50"],
    "columns": ["--columns", "t_ms,ax_counts,ay_counts,az_counts"],
}


@pytest.mark.parametrize("name", list(CLI_OPTIONS))
def test_decode_of_every_format_is_the_plain_paths_text(tmp_path, monkeypatch, name):
    """imulib decode's CSV is the text the previous reader and writer give: read_log by
    pandas and the line parser, written with one repr per value."""
    fmt, kwargs = _format(name), FORMATS[name][1]
    log = tmp_path / "x.log"
    log.write_text(log_text(name, 3000, full_range=True))
    res = run_imulib("decode", log, "--format", fmt, *CLI_OPTIONS[name], "-q", "-o",
                     tmp_path / "x.csv")  # fmt: skip
    assert res.returncode == 0, res.stderr
    plain = plain_read(monkeypatch, log, fmt, **kwargs)
    write_table_repr(plain, tmp_path / "plain.csv")
    assert (tmp_path / "x.csv").read_bytes() == (tmp_path / "plain.csv").read_bytes()


@pytest.mark.parametrize("name", list(FORMATS))
def test_every_path_reads_every_format_alike(tmp_path, monkeypatch, name):
    fmt, kwargs = _format(name), FORMATS[name][1]
    log = tmp_path / "x.log"
    log.write_text(log_text(name, 2000, seed=1, full_range=True))
    ours = read_log(log, fmt, **kwargs)
    assert_same_read(ours, plain_read(monkeypatch, log, fmt, **kwargs))
    assert_same_read(ours, line_parser_read(monkeypatch, log, fmt, **kwargs))


# Lines the token path may take or refuse: either way every path gives the same values,
# skipped lines and reasons (each in a chunk of good neighbours, which the token path takes).
EDGE_LINES = {
    "pololu": [
        "A:      1      2      3    M:      4      5      6",
        "A:1 2 3 M:4 5 6",  # ":" ends a label's token
        "A:\t+1\t-0\t007    M: 4 5 6\r",  # tabs, signs, leading zeros, CR LF
        "  A: -32768 32767 0 M: 4 5 6   ",
        "A: 1 2 32768 M: 4 5 6",  # outside int16
        "A: 1 2 0000003 M: 4 5 6",  # seven bytes
        "A: 1 2 3 M: 4 5",
        "A: 1 2 3 M: 4 5 6 7",
        "A: 1 2 3.0 M: 4 5 6",
        "A: 1 2 3 M: 4 5 6 # note",
        "A: 1 2 3M: 4 5 6",
        "A: 1 2 3 M:: 4 5 6",
        "A 1 2 3 M: 4 5 6",
        "",
        "# a comment",
        "A: 1 2 3 M: 4 5 6\x0c",
        "A: 1 2 3 M: 4 5 6\rA: 1 2 3 M: 4 5 6",
        "A: ١ 2 3 M: 4 5 6",
        "a: 1 2 3 M: 4 5 6",
        "M: 1 2 3 A: 4 5 6",  # labels of the format, in the wrong places
        "A: 1 2 3 A: 4 5 6",
        "A: 1 2 3 MA: 4 5 6",
    ],
    "pololu-ahrs": [
        "!ANG:1.5,-2.25,3",
        "!ANG: 1.5 , -2.25 ,3 ",
        "!ANG:.5,-0.0,5.",
        "!ANG:-0,0,-5",  # whole numbers: -0 is -0.0, as float("-0")
        "!ANG:123456789012345,0.00000000000001,-99999.9999999999",  # 15 digits
        "!ANG:1234567890123456,0,0",  # 16 digits: pandas or the line parser
        "!ANG:1e3,0,0",
        "!ANG:1,2",
        "!ANG:1,2,3,",
        "!ANG:,1,2,3",
        "!ANG:1 2,3",
        "!ANG:1,,3",
        "!ANG:nan,0,0",
        "!ANG:.,0,0",
        "!ANG:-,0,0",
        "!ANG:1..2,0,0",
    ],
    "columns": [
        "1000 5 -6 7",
        "1000.5 +5 -0 007",
        "1000 5 6",
        "1000 5 6 7 8",
        "1e3 5 6 7",
        "1000 5 6 70000",
        "1000, 5, 6, 7",
    ],
}
_EDGE_NEIGHBOURS = {
    "pololu": "A: 1 2 3 M: 4 5 6\n",
    "pololu-ahrs": "!ANG:0.25,0.5,1.0\n",
    "columns": "1000 1 2 3\n",
}
_EDGE_ARGS = {
    "pololu": {"rate_hz": 10},
    "pololu-ahrs": {"rate_hz": 50},
    "columns": {"columns": ["t_s", "ax_counts", "ay_counts", "az_counts"], "rate_hz": None},
}


@pytest.mark.parametrize(("fmt", "line"), [(f, x) for f, xs in EDGE_LINES.items() for x in xs])
def test_edge_lines_are_read_alike_by_every_path(tmp_path, monkeypatch, fmt, line):
    neighbour = _EDGE_NEIGHBOURS[fmt]
    if fmt == "columns":  # times must rise: t_s from the line number
        text = "".join(neighbour.replace("1000", f"{k}.0") for k in range(49))
        text += line.replace("1000", "49") + "\n" + "".join(
            neighbour.replace("1000", f"{k}.0") for k in range(50, 99))  # fmt: skip
    else:
        text = neighbour * 49 + line + "\n" + neighbour * 49
    log = tmp_path / "edge.log"
    log.write_bytes(text.encode())
    kwargs = {k: v for k, v in _EDGE_ARGS[fmt].items() if v is not None}

    readers = (read_log, partial(plain_read, monkeypatch), partial(line_parser_read, monkeypatch))
    for strict in (True, False):
        ours, *others = [_outcome(r, log, fmt, strict, kwargs) for r in readers]
        for theirs in others:
            if isinstance(ours, tuple) or isinstance(theirs, tuple):
                assert ours == theirs  # the same error: line, field, reason
            else:
                assert_same_read(ours, theirs)


def _outcome(reader, log, fmt, strict, kwargs):
    try:
        return reader(log, fmt, strict=strict, **kwargs)
    except LogFormatError as e:
        return (e.line, e.field, e.reason)


def test_whole_numbers_in_float_columns_are_read_as_float_does(tmp_path, monkeypatch):
    # A millis() column and whole values in m/s² take the token path's integer loop; "-0" is
    # -0.0 (float("-0")), "+7" is 7.0, 15 digits are exact.
    values = ["-0", "0", "+7", "-12", "999999999999999", "-999999999999999"] * 20
    lines = "".join(f"{1000 + 10 * k} {v} {v}\n" for k, v in enumerate(values))
    log = tmp_path / "w.log"
    log.write_text(lines)
    args = ("columns",)
    kwargs = {"columns": ["t_ms", "ax_mps2", "v"]}
    ours = read_log(log, *args, **kwargs)
    assert_same_read(ours, line_parser_read(monkeypatch, log, *args, **kwargs))
    want = np.array([float(v) for v in values])
    assert ours["v"].to_numpy().view(np.int64).tolist() == want.view(np.int64).tolist()


def test_token_path_rounds_decimals_as_float_does(tmp_path):
    """Decimals of up to 15 significant digits are m / 10**d, one correctly rounded division:
    float(text) bit for bit, on random mantissas at every number of places."""
    rng = np.random.default_rng(2715)
    texts = []
    for digits in range(1, 16):
        for m in rng.integers(0, 10**digits, 300).tolist():
            s = f"{m:0{digits}d}"
            cut = int(rng.integers(0, digits + 1))  # ".5" and "5." too
            texts.append(("-" if m % 3 == 0 else "") + s[:cut] + "." + s[cut:])
    log = tmp_path / "d.log"
    log.write_text("".join(f"{k}.0 {x}\n" for k, x in enumerate(texts)))
    got = read_log(log, "columns", columns=["t_s", "v"])["v"].to_numpy()
    want = np.array([float(x) for x in texts])
    assert got.view(np.int64).tolist() == want.view(np.int64).tolist()
