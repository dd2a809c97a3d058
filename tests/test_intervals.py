"""Block-wise intervals (imulib.intervals) give exactly what ``numpy.diff`` of the whole record
gives, so that describing and reading a long record needs no array of its length (issue 25,
class 12: "output arrays plus a constant"; the memory itself is measured by ``make bench``,
``read-log-overhead-*``)."""

import dataclasses

import numpy as np
import pytest

from imulib import logs, sampling
from imulib.intervals import Intervals


def _times(n, seed=0):
    rng = np.random.default_rng(seed)
    dt = rng.uniform(0.009, 0.011, n - 1)
    if n > 1:
        dt[rng.integers(0, n - 1, 3)] = 0.05  # (up to) three gaps
    return np.r_[0.0, np.cumsum(dt)] + 1234.5


@pytest.mark.parametrize("n", [1, 2, 3, 7, 8, 9, 100])
@pytest.mark.parametrize("make", ["of_times", "of_differences"])
def test_blocks_spread_counts_and_total_equal_numpy_diff_at_every_block_boundary(n, make):
    t = _times(n)
    dt = np.diff(t)
    iv = getattr(Intervals, make)(t if make == "of_times" else dt)
    assert iv.size == dt.size
    for block in (1, 3, 8, 1000):
        got = [(s, d.copy()) for s, d in iv.blocks(block)]
        assert [s for s, _ in got] == list(range(0, dt.size, block))
        joined = np.concatenate([d for _, d in got]) if got else np.zeros(0)
        assert np.array_equal(joined, dt)  # bit for bit: the same subtraction
    for count in (1, 2, 5, 10**6):
        assert np.array_equal(iv.spread(count), dt[:: dt.size // count + 1])
    assert iv.count_above(0.02) == np.count_nonzero(dt > 0.02)
    assert iv.total() == pytest.approx(dt.sum(), rel=1e-14)


def test_first_below_finds_the_first_decrease_across_blocks(monkeypatch):
    t = np.arange(20.0)
    t[13] = 11.5  # steps 12 → 13 (-0.5) and 13 → 14 (+2.5)
    monkeypatch.setattr(Intervals.blocks, "__defaults__", (4,))
    iv = Intervals.of_times(t)
    assert iv.first_below(0.0) == 12 and Intervals.of_times(np.arange(5.0)).first_below(0) is None
    with pytest.raises(ValueError, match="times decrease at line 14"):
        sampling.describe_sampling(t)


@pytest.mark.parametrize("kind", ["jitter-and-gaps", "bursty", "given-rate"])
def test_describe_sampling_does_not_depend_on_the_block_size(monkeypatch, kind):
    """The block size is an implementation detail: with blocks of 7 intervals the description
    equals the default one (gaps, counts and lines exactly; the sums' rounding to 1e-12)."""
    if kind == "bursty":  # packets of three samples, 2 ms inside, 12 ms between (bursts.py)
        t = np.r_[0.0, np.cumsum(np.tile([0.002, 0.002, 0.012], 400))]
    else:
        t = _times(5000, seed=4)
    kwargs = {"rate_hz": 100.0} if kind == "given-rate" else {}
    default = sampling.describe_sampling(t, **kwargs)
    monkeypatch.setattr(Intervals.blocks, "__defaults__", (7,))
    small = sampling.describe_sampling(t, **kwargs)
    for f in dataclasses.fields(default):
        a, b = getattr(default, f.name), getattr(small, f.name)
        if isinstance(a, float):
            assert b == pytest.approx(a, rel=1e-12, abs=1e-15), f.name
        elif isinstance(a, dict):
            assert b.keys() == a.keys()
            assert all(b[k] == pytest.approx(a[k], rel=1e-12) for k in a), f.name
        else:
            assert a == b, f.name
    assert default.verdict == {"jitter-and-gaps": "irregular", "bursty": "bursty",
                               "given-rate": "irregular"}[kind]  # fmt: skip
    if kind != "bursty":
        assert len(default.gaps) == 3


@pytest.mark.parametrize("dropped", [[], [0], [5], [0, 1, 2], [3, 9, 10, 19], [19]])
def test_drop_removes_exactly_the_listed_samples_across_blocks(dropped):
    """The reader drops out-of-sequence samples by index, moving each column over its own
    front (no mask of the record's length): the same as boolean indexing."""
    a = np.arange(20.0) * 1.5
    keep = np.ones(a.size, bool)
    keep[dropped] = False
    expected = a[keep].copy()
    assert np.array_equal(logs._drop(a.copy(), dropped, block=3), expected)
    assert np.array_equal(logs._drop(a.copy(), dropped), expected)
