"""Property: for random valid logs, `imulib decode` then `read_log` of the CSV gives the same
samples and timestamps, bit for bit (issue 14: "every column round-trips").

The logs are drawn from a seeded generator (no extra test dependency): every format, time
columns in ms, µs and s (with gaps, counter wraps and large uptimes), comments, blank lines,
CRLF endings and a missing final newline.
"""

import numpy as np
import pytest

from imulib import cli, read_log

CASES = 60


def _times(rng, unit, n):
    nominal = {"t_ms": rng.choice([5, 10, 20, 100]), "t_us": rng.choice([2500, 10_000])}.get(unit)
    if unit == "t_s":
        steps = rng.choice([0.01, 0.02, 0.125], size=n)
        steps[rng.random(n) < 0.03] *= 7  # gaps
        return np.round(rng.uniform(0, 1e7) + np.r_[0, np.cumsum(steps[1:])], 6), None
    steps = np.full(n, nominal, dtype=np.int64)
    steps[rng.random(n) < 0.03] *= rng.integers(2, 9)  # gaps
    start = int(rng.choice([0, rng.integers(0, 2**32), 2**32 - nominal * n // 2]))
    t = start + np.r_[0, np.cumsum(steps[1:])]
    crossing = np.flatnonzero(np.diff(t // 2**32))  # a wrap: one nominal step (no gap) there
    if crossing.size:
        steps[crossing[0] + 1] = nominal
        t = start + np.r_[0, np.cumsum(steps[1:])]
    return t % 2**32, nominal


def _make_log(rng):
    fmt = rng.choice(["pololu", "pololu-gyro", "pololu-ahrs", "columns", "columns", "columns"])
    n = int(rng.integers(2, 300))
    counts = rng.integers(-32768, 32768, size=(n, 6))
    counts[-1] = counts[0]  # the last line must not look cut short (it is complete)
    options, lines = {}, []
    if fmt == "pololu":
        options["rate_hz"] = float(rng.choice([10, 50, 7.3]))
        lines = ["A: %6d %6d %6d    M: %6d %6d %6d" % tuple(c) for c in counts]  # noqa: UP031
    elif fmt == "pololu-gyro":
        options["rate_hz"] = 50.0
        lines = ["G X: %d Y: %d Z: %d" % tuple(c[:3]) for c in counts]  # noqa: UP031
    elif fmt == "pololu-ahrs":
        options["rate_hz"] = 50.0
        angles = np.round(rng.uniform(-180, 180, size=(n, 3)), 2)
        angles[-1] = angles[0]
        lines = ["!ANG:%.2f,%.2f,%.2f" % tuple(a) for a in angles]  # noqa: UP031
    else:
        unit = str(rng.choice(["t_ms", "t_us", "t_s"]))
        t, _ = _times(rng, unit, n)
        phys = rng.normal(0, 3, size=n) * 10.0 ** rng.integers(-6, 3)
        phys[-1] = phys[0]
        options["columns"] = [unit, "ax_counts", "gz_counts", "mx_gauss"]
        stamp = [repr(float(v)) if unit == "t_s" else str(int(v)) for v in t]
        lines = [f"{stamp[i]} {counts[i, 0]} {counts[i, 1]} {float(phys[i])!r}" for i in range(n)]
    if rng.random() < 0.3:
        lines.insert(int(rng.integers(0, len(lines))), "# a comment")
    if rng.random() < 0.3:
        lines.insert(int(rng.integers(0, len(lines))), "")
    ending = "\r\n" if rng.random() < 0.3 else "\n"
    text = ending.join(lines) + (ending if rng.random() < 0.7 else "")
    return str(fmt), text, options


def _cli_options(fmt, options):
    out = ["--format", fmt]
    if "rate_hz" in options:
        out += ["--rate", repr(options["rate_hz"])]
    if "columns" in options:
        out += ["--columns", ",".join(options["columns"])]
    return out


@pytest.mark.parametrize("seed", range(CASES))
def test_decode_then_read_log_returns_the_same_samples(tmp_path, seed):
    rng = np.random.default_rng([14, seed])
    fmt, text, options = _make_log(rng)
    log = tmp_path / "in.log"
    log.write_bytes(text.encode())
    original = read_log(log, fmt, **options)
    csv = tmp_path / "out.csv"
    assert cli.main(["decode", str(log), *_cli_options(fmt, options), "-o", str(csv), "-q"]) == 0
    header = csv.read_text().splitlines()[0].split(",")
    assert header == list(original.columns)
    back = read_log(csv, "columns", columns=header, delimiter=",", skip_rows=1)
    assert list(back.columns) == header and len(back) == len(original)
    for name in header:  # exactly: no digits lost (t_s of a 46-day uptime keeps its µs)
        np.testing.assert_array_equal(back[name].to_numpy(), original[name].to_numpy(), name)
    a, b = original.attrs["sampling"], back.attrs["sampling"]
    assert (b.verdict, b.nominal_rate_hz, b.missing) == (a.verdict, a.nominal_rate_hz, a.missing)
