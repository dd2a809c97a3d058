"""Bursty arrival stamps (wireless packets) are recognised, not reported as gaps."""

import numpy as np
import pytest

from imulib import datasets
from imulib.sampling import burst_structure, describe_sampling


def _bursty(seed=0, n=3000):
    """Packets of 1-3 samples: 2-4 ms apart inside a packet, 9-16 ms between packets."""
    rng = np.random.default_rng(seed)
    dt = []
    while len(dt) < n:
        dt += list(rng.uniform(0.002, 0.004, rng.integers(0, 3)))
        dt.append(rng.uniform(0.009, 0.016))
    return np.concatenate([[0.0], np.cumsum(dt[:n])])


def test_bursty_stamps_get_rates_and_burst_structure_not_gaps():
    t = _bursty()
    s = describe_sampling(t)
    assert s.verdict == "bursty" and s.bursts is not None
    # closed form: packets of 1 + U{0,1,2} samples → 2 samples on average, short share 1/2
    assert s.bursts["mean_burst_samples"] == pytest.approx(2.0, rel=0.05)
    assert s.bursts["short_share"] == pytest.approx(0.5, abs=0.03)
    assert s.bursts["short_median_s"] == pytest.approx(0.003, rel=0.05)
    assert s.bursts["long_median_s"] == pytest.approx(0.0125, rel=0.05)
    # mean interval (3 + 12.5) / 2 ms: the rate is the mean rate, not 1 / a short interval
    assert s.nominal_rate_hz == pytest.approx(1 / 0.00775, rel=0.03)
    assert s.gaps == []
    assert "bursty" in s.summary() and "gap" not in s.summary()


def test_a_lost_packet_in_bursty_stamps_is_still_a_gap():
    t = _bursty(seed=1)
    t[1500:] += 0.1  # 100 ms without a packet
    s = describe_sampling(t)
    assert s.verdict == "bursty" and len(s.gaps) == 1 and s.gaps[0]["line"] == 1501


@pytest.mark.parametrize(
    "dt",
    [
        np.tile([0.006, 0.007, 0.007], 200),  # 150 Hz stamped by millis(): ratio 1.17
        np.r_[np.full(950, 0.01), np.full(50, 0.04)],  # regular with 5 % gaps
        np.random.default_rng(2).uniform(0.008, 0.012, 1000),  # jitter, one broad mode
    ],
)
def test_regular_jittery_or_gappy_stamps_are_not_bursty(dt):
    assert burst_structure(dt) is None
    assert describe_sampling(np.r_[0, np.cumsum(dt)]).verdict != "bursty"


def test_robot_records_are_bursty_at_their_mean_rate():
    # The robot's wireless stamps (data/README.md: nominal 100 Hz, real intervals 2-78 ms).
    df = datasets.load("robot-mpu9150-path1")
    s = df.attrs["sampling"]
    assert s.verdict == "bursty"
    assert s.nominal_rate_hz == pytest.approx(s.mean_rate_hz, rel=0.02)  # 108.7 Hz
    assert len(s.gaps) < 20  # 11: the longest intervals (up to 45 ms), not 429 "gaps"
