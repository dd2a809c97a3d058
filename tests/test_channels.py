"""imulib.channels.ChannelCheck, the block-at-a-time form of channel_problems (issue 27: the
decode command streams a log), against the whole-array check it replaced, kept here as the
reference: the same sentences on every record, whatever the block length."""

import numpy as np
import pandas as pd
import pytest

from imulib import channels
from imulib.channels import FLAT_MIN_LEVELS, FLAT_RUN_MIN, FLAT_RUN_S, _rails_si, channel_problems
from imulib.sensors import sensor


def _runs(mask):
    if not mask.any():
        return 0, -1
    edges = np.diff(mask.view(np.int8), prepend=np.int8(0), append=np.int8(0))
    starts, stops = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)
    k = int(np.argmax(stops - starts))
    return int(stops[k] - starts[k]), int(starts[k])


def whole_array_problems(df, rate):
    """channel_problems as it was before issue 27 (main at c313e40): whole columns at once."""
    lines = np.asarray(df.attrs.get("line", np.arange(len(df)) + 2))
    sensors = df.attrs.get("sensors") or {}
    problems = []
    for name in [c for c in df.columns if c != "t_s"]:
        x = np.asarray(df[name], dtype=np.float64)
        if x.size == 0 or np.isnan(x).all():
            continue
        lo, hi = float(np.nanmin(x)), float(np.nanmax(x))
        if lo == hi:
            n = int(np.count_nonzero(~np.isnan(x)))
            problems.append(f"{name} dead: all {n} samples are {lo:g} (standard deviation 0)")
            continue
        rails = _rails_si(name, sensors)
        if rails is not None:
            low, high, half = rails
            at = (x <= low + half) | (x >= high - half)
            what = f"at the sensor's full scale (the int16 rails, {low:.4g} and {high:.4g})"
            shortest = 1
        else:
            if np.unique(x[:: x.size // 100_000 + 1]).size < FLAT_MIN_LEVELS:
                continue
            at = (x == lo) | (x == hi)
            what = f"flat at the column's extreme ({lo:g} or {hi:g}: a clipped signal?)"
            shortest = max(FLAT_RUN_MIN, int(np.ceil(FLAT_RUN_S * rate)) if rate else 0)
        run, start = _runs(at)
        if run >= shortest:
            count = int(np.count_nonzero(at))
            problems.append(
                f"{name} saturated: {count} of {x.size} samples {what}, the longest run {run} "
                f"samples from line {int(lines[start])}"
            )
    return problems


def random_record(rng, n):
    """Counts of an accelerometer (rails known) and the same as a CSV column (flat tops),
    with stuck stretches at the rails and at new extremes placed anywhere, NaN, dead axes."""
    lsb = sensor("LSM303D-accel").sensitivity_si(2)
    cols = {}
    for name in ("ax_mps2", "ay_mps2", "az_mps2", "p", "q", "r"):
        levels = int(rng.choice([3, 9, 40, 30000]))
        x = rng.integers(-levels, levels + 1, n).astype(float)
        for _ in range(rng.integers(0, 6)):  # stuck runs, some at the rails, some longer
            a = int(rng.integers(0, n))
            b = min(n, a + int(rng.integers(1, 3 * FLAT_RUN_MIN + 200)))
            x[a:b] = rng.choice([32767, -32768, x.max() + rng.integers(0, 3), x.min()])
        if rng.random() < 0.15:
            x[:] = rng.choice([0.0, 5.0])  # dead
        if rng.random() < 0.2:
            x[rng.integers(0, n, 3)] = np.nan
        if rng.random() < 0.05:
            x[:] = np.nan
        cols[name] = x * lsb if name.endswith("mps2") else x
    df = pd.DataFrame(cols)
    df.attrs.update(sensors={"accel": ("LSM303D-accel", 2)}, line=np.arange(n) * 3 + 7)
    return df


@pytest.mark.parametrize("block", [1, 7, 64, 1000, 1 << 16])
def test_block_check_says_what_the_whole_array_check_said(monkeypatch, block):
    rng = np.random.default_rng(block)
    monkeypatch.setattr(channels, "BLOCK_ROWS", block)
    found = 0
    for _ in range(60 if block > 1 else 8):
        n = int(rng.choice([1, 2, 50, 1500, 5000]))
        df = random_record(rng, n)
        expected = whole_array_problems(df, 100.0)
        assert channel_problems(df, rate_hz=100.0) == expected
        found += len(expected)
    assert found > 0  # the records do have problems to find


def test_the_flat_top_sample_follows_the_final_length():
    # 250,000 values: the check samples every 3rd (250_000 // 100_000 + 1). A column with 8
    # levels except at the multiples of 3, which take 5, is "few levels" there (strides 1 and
    # 2 would see 8); with 9 levels at them, its flat top (200 samples at the maximum) is
    # found. Fed in blocks, with a capacity above the length (as the decode stream's line
    # count), the stride is the final length's.
    n = 250_000
    for levels, found in ((5, 0), (9, 1)):
        x = (np.arange(n) % 8).astype(float)
        x[::3] = np.arange(x[::3].size) % levels
        x[1000:1200] = x.max()
        expected = whole_array_problems(pd.DataFrame({"c": x}), 100.0)
        assert len(expected) == found, expected
        check = channels.ChannelCheck(["c"], {}, capacity=n + 99_999)
        for start in range(0, n, 4096):
            check.update([x[start : start + 4096]])
        assert check.problems(100.0, np.arange(n) + 2) == expected
    # (x[999] is 0, the minimum: the run at either extreme starts there, line 1001)
    assert expected[0].endswith(
        "(0 or 8: a clipped signal?), the longest run 201 samples from line 1001"
    )


def test_more_rows_than_the_capacity_are_refused():
    # the stride of the flat-top sample must be one the check followed
    check = channels.ChannelCheck(["c"], {}, capacity=10)
    check.update([np.arange(10.0)])
    with pytest.raises(ValueError, match="capacity"):
        check.update([np.arange(1.0)])
