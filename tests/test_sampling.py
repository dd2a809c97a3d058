"""imulib.sampling.describe_sampling: the one owner of "what is this record's sampling"."""

import numpy as np
import pytest

from imulib.sampling import GAP_FACTOR, describe_sampling, uniform_record


def test_uniform_record_from_timestamps():
    t = np.arange(1000) * 0.01
    s = describe_sampling(t)
    assert s.verdict == "uniform" and s.uniform and s.gaps == []
    assert s.nominal_rate_hz == 100.0 and s.rate_source == "timestamps"
    assert s.resolution_s == 1e-3 and s.jitter_s == 0.0


def test_millis_rounding_is_not_jitter_and_the_rate_is_the_mean():
    # 150 Hz stamped by millis(): intervals of 6, 7, 7 ms. The median (7 ms → 142.857 Hz) is
    # not the rate; the mean of 20/3 ms is (issue 14: real Pololu log, 142.857 vs 149.6 Hz).
    t = np.r_[0, np.cumsum(np.tile([6, 7, 7], 300))] / 1e3  # 900 intervals, 6 s
    s = describe_sampling(t)
    assert s.nominal_rate_hz == pytest.approx(150.0, rel=1e-9)
    assert s.verdict == "uniform"  # |dt - 20/3 ms| ≤ 0.67 ms < the 1 ms clock resolution
    assert s.jitter_s == pytest.approx(2 / 3 * 1e-3, rel=1e-9)


def test_gaps_counted_with_missing_samples():
    t = np.r_[np.arange(10), np.arange(14, 20)] * 0.02
    s = describe_sampling(t, line=np.arange(101, 117))
    # 100 ms where 20 ms were due: samples 10-13 missing, before the 11th sample (line 111).
    assert s.verdict == "gaps" and s.missing == 4
    assert s.gaps == [{"line": 111, "t_s": 0.28, "dt_s": pytest.approx(0.1), "missing": 4}]
    assert "1 gap(s), 4 sample(s) missing" in s.summary()


def test_jitter_beyond_the_resolution():
    rng = np.random.default_rng(1)
    t = np.cumsum(rng.integers(8, 13, 500)) / 1e3  # 8-12 ms: ±2 ms around 10 ms
    s = describe_sampling(t)
    assert s.verdict == "jitter" and not s.uniform
    assert 1e-3 < s.jitter_s <= 2.2e-3
    # the threshold of a gap is GAP_FACTOR median intervals: 15 ms here, none reached
    assert s.max_dt_s < GAP_FACTOR * 0.010


def test_given_rate_must_agree_with_the_timestamps():
    t = np.arange(100) * 0.01
    assert describe_sampling(t, rate_hz=100).rate_source.startswith("given")
    with pytest.raises(ValueError, match="contradicts the timestamps.*100 Hz"):
        describe_sampling(t, rate_hz=50)


def test_without_timestamps_the_rate_is_given_and_a_dropped_slot_is_a_gap():
    slots = np.r_[0:5, 6:10]
    s = describe_sampling(slots / 10.0, rate_hz=10, timestamped=False)
    assert s.verdict == "gaps" and s.missing == 1 and not s.timestamped
    with pytest.raises(ValueError, match="needs rate_hz"):
        describe_sampling(slots / 10.0, timestamped=False)


def test_bad_times():
    with pytest.raises(ValueError, match="decrease at line 3"):
        describe_sampling([0.0, 1.0, 0.5])
    with pytest.raises(ValueError, match="all 3 timestamps are equal"):
        describe_sampling([2.0, 2.0, 2.0])
    with pytest.raises(ValueError, match="no samples"):
        describe_sampling([])
    with pytest.raises(ValueError, match="positive"):
        describe_sampling([0.0, 1.0], rate_hz=0)


def test_real_minimu9_log_rate_is_its_mean_not_its_median():
    # Issue 14 defect 1: the real Pololu MinIMU-9 v5 recording (chapter 1) was analysed at
    # 1/median(dt) = 142.857 Hz (7 ms); its 3653 samples span 24.4 s, a mean of 149.6 Hz.
    from imulib import datasets

    df = datasets.load("minimu9v5-rotation")
    s = df.attrs["sampling"]
    t = df["t_s"].to_numpy()
    assert 1 / np.median(np.diff(t)) == pytest.approx(142.857, rel=1e-5)
    assert s.nominal_rate_hz == pytest.approx(s.mean_rate_hz, rel=1e-3)
    assert s.nominal_rate_hz == pytest.approx(149.6, abs=0.05) == df.attrs["rate_hz"]
    assert s.verdict == "jitter" and s.jitter_s > s.resolution_s  # 3.7 ms against a 1 ms clock


def test_uniform_record_refuses_keeps_the_longest_segment_or_resamples():
    # 10 Hz with one gap of 0.5 s (4 samples missing) after sample 29; 70 samples after it.
    t = np.r_[np.arange(30), 34 + np.arange(70)] / 10
    x = np.arange(t.size, dtype=float)
    sampling = describe_sampling(t)
    with pytest.raises(ValueError, match="rec: the Allan variance needs uniform sampling.*"
                       "--irregular longest-segment"):  # fmt: skip
        uniform_record(t, x, sampling, source="rec", option="--irregular")
    with pytest.raises(ValueError, match="how='resample'"):
        uniform_record(t, x, sampling)
    seg, rate, decision = uniform_record(t, x, sampling, "longest-segment")
    np.testing.assert_array_equal(seg, x[30:])  # the 70 samples after the gap, not the 30
    assert rate == pytest.approx(10.0) and "samples 30-99 of 100" in decision
    res, rate, decision = uniform_record(t, x, sampling, "resample")
    # 0.0 … 10.3 s at 10 Hz is 104 samples; x is linear in t on each side, interpolated across
    assert res.size == 104 and rate == pytest.approx(10.0) and "4 of them fill gaps" in decision
    np.testing.assert_allclose(res[[0, 29, 31, 103]], [0.0, 29.0, 29.4, 99.0])
    head = x[:10]
    assert uniform_record(None, head, describe_sampling(t[:10]))[0] is head  # uniform: as it is
