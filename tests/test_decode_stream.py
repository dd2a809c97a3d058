"""``imulib decode`` streamed (issue 27): a text log without timestamps is written and checked
a block at a time (imulib.logs.stream_log, imulib.channels.ChannelCheck), never held whole.
Its output file, messages, JSON and exit status must be those of decoding the whole record
in memory (read_log, then the checks and the writer on the whole table), which is the path
every other input takes; with chunks, blocks and writer blocks made a few lines long, every
boundary falls inside the runs, bad lines and gaps of these logs."""

import numpy as np
import pytest
from cli_run import run_imulib as imulib

import imulib.logs as logs
from imulib.cli import common, decode, outputs
from imulib.logs import scan

FORMATS = {  # a data line of each format and its --rate (the bench's _FORMAT_LINES)
    "pololu": ("A: {a:6d} {b:6d} {c:6d}    M: {d:6d} {e:6d} {f:6d}", 100),
    "pololu-legacy": ("A X: {a} Y: {b} Z: {c} M X: {d} Y: {e} Z: {f}", 100),
    "pololu-gyro": ("G X: {a} Y: {b} Z: {c}", 100),
    "pololu-ahrs": ("!ANG:{a:.2f},{b:.2f},{c:.2f}", 50),
}


def damaged_log(path, fmt, n=400, seed=0):
    """n lines with stuck stretches at the int16 rails and at a column's new extremes, a dead
    axis, bad lines (text, an extra field, an out-of-range count), a blank line and a
    comment, and a last line without its newline (cut short when ``seed`` is odd)."""
    rng = np.random.default_rng(seed)
    v = rng.integers(-40, 41, (n, 6))
    v[:, 1] = 7  # dead
    v[50:130, 0], v[200:260, 2] = 32767, -32768  # rails (AHRS: flat tops at new extremes)
    template = FORMATS[fmt][0]
    lines = [template.format(**dict(zip("abcdef", row, strict=True))) for row in v.tolist()]
    lines[100] = "garbage"
    lines[77] += " 1"
    lines[150] = lines[150].replace(",", ";", 1) if fmt == "pololu-ahrs" else "G X: 1 Y: 2"
    lines[240:240] = ["", "# a comment"]
    text = "\n".join(lines)
    path.write_text(text[:-2] if seed % 2 else text)
    return path


@pytest.fixture
def small_blocks(monkeypatch):
    """Chunks of about 6 lines, blocks of 16 rows, CSV written 5 rows at a time."""
    monkeypatch.setattr(logs, "CHUNK_BYTES", 150)
    monkeypatch.setattr(scan, "BLOCK_ROWS", 16)
    monkeypatch.setattr(outputs, "_CSV_ROWS", 5)


def both_ways(monkeypatch, tmp_path, log, *options):
    """(streamed, in memory): each run's status, stdout, stderr and output bytes."""
    runs = []
    for streamed in (True, False):
        out = tmp_path / f"out-{streamed}.csv"
        with monkeypatch.context() as m:
            if streamed:  # never read whole
                m.setattr(common, "read_log", None)
            else:
                m.setattr(decode, "streams", lambda path, args: False)
            proc = imulib("decode", log, *options, "-o", out, "--force")
        text = proc.stderr.replace(str(out), "OUT"), proc.stdout.replace(str(out), "OUT")
        assert not list(tmp_path.glob(".*.tmp"))  # a strict error after blocks were written
        runs.append((proc.returncode, *text, out.read_bytes() if out.exists() else None))
    return runs


@pytest.mark.parametrize("fmt", FORMATS)
@pytest.mark.parametrize("seed", [0, 1])
def test_streamed_decode_says_and_writes_what_the_whole_record_gives(
    tmp_path, monkeypatch, small_blocks, fmt, seed
):
    log = damaged_log(tmp_path / f"{fmt}.log", fmt, seed=seed)
    base = ("--format", fmt, "--rate", str(FORMATS[fmt][1]))
    for options in (base, (*base, "--lenient"), (*base, "--lenient", "--json")):
        streamed, whole = both_ways(monkeypatch, tmp_path, log, *options)
        assert streamed == whole
    status, err, _, _ = whole
    skipped = "78, 101, 151, 402" if seed else "78, 101, 151"  # (402: the last line, cut)
    assert status == 0 and f"bad line(s): {skipped}\n" in err, err
    if fmt != "pololu-ahrs":  # the int16 rails, a run across many blocks (less 78 and 101)
        assert "saturated: 78 of" in err and "the longest run 78 samples from line 51" in err
    dead = {"pololu-gyro": "gy_rads", "pololu-ahrs": "pitch_rad"}.get(fmt, "ay_mps2")
    assert f"warning: {dead} dead: all" in err
    assert err.count("saturated") == 2, err


def test_a_clean_log_streams_and_reads_back(tmp_path, small_blocks):
    log = tmp_path / "g.log"
    rng = np.random.default_rng(5)
    counts = rng.integers(-300, 300, (1000, 3))
    log.write_text("".join(f"G X: {a} Y: {b} Z: {c}\n" for a, b, c in counts.tolist()))
    out = tmp_path / "g.csv"
    proc = imulib("decode", log, "--format", "pololu-gyro", "--rate", 100, "-o", out, check=True)
    assert proc.returncode == 0
    df = logs.read_log(log, "pololu-gyro", rate_hz=100)
    back = logs.read_log(out, "columns", columns=list(df.columns), delimiter=",", skip_rows=1)
    for c in df.columns:  # bit for bit (repr), rows 5 at a time in blocks of 16
        assert np.array_equal(back[c].to_numpy(), df[c].to_numpy()), c


def test_what_does_not_stream_is_read_whole(tmp_path, monkeypatch):
    # timestamps (their checks need the whole record), no --rate, standard input, Parquet
    log = tmp_path / "c.log"
    log.write_text("".join(f"{10 * i} 1 2 {i % 7}\n" for i in range(50)))
    columns = ("--format", "columns", "--columns", "t_ms,ax_counts,ay_counts,az_counts")
    args = lambda *a: common.argparse.Namespace(  # noqa: E731
        format=a[0], rate=a[1], columns=a[2], lenient=False, sensor=None, accel=None, gyro=None,
        mag=None, accel_full_scale=None, gyro_full_scale=None, mag_full_scale=None,
    )  # fmt: skip
    assert not common.streams(log, args("columns", 100.0, columns[3]))
    assert not common.streams(log, args("pololu", None, None))
    assert not common.streams("-", args("pololu", 100.0, None))
    assert common.streams(log, args("columns", 100.0, "ax_counts,ay_counts,az_counts,_"))
    with pytest.raises(ValueError, match="timestamps"):
        logs.stream_log(log, "columns", None, rate_hz=100, columns=columns[3].split(","))
    with pytest.raises(ValueError, match="text log file"):  # no line count: no capacity
        logs.stream_log("-", "pololu", None, rate_hz=100)
    proc = imulib("decode", log, *columns, "-o", tmp_path / "c.csv", check=True)
    assert proc.returncode == 0 and "50 rows" in proc.stderr
