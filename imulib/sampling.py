"""What a record's sampling is: nominal rate, jitter, gaps, wraps, and a verdict.

:func:`describe_sampling` is the one place that decides it. :func:`imulib.read_log` stores its
result in ``df.attrs["sampling"]`` (and the nominal rate in ``df.attrs["rate_hz"]``); every
command of :mod:`imulib.cli` prints its verdict and uses its numbers, so that no consumer
re-derives a rate of its own.

:func:`uniform_record` is the one place that decides what an analysis assuming uniform sampling
(the Allan variance) may use of a record that is not: refuse it, its longest segment without a
gap, or a linear resampling.

Definitions (intervals ``dt = diff(t_s)``):

* **gap**: an interval longer than :data:`GAP_FACTOR` nominal intervals (samples missing);
* **nominal interval**: ``1 / rate_hz`` when the rate is given, else the mean of the intervals
  that are not gaps. The mean, not the median: a 150 Hz sensor stamped by a 1 ms clock shows
  intervals of 6 and 7 ms, whose median (7 ms, 142.9 Hz) is not the rate;
* **jitter**: the largest ``|dt - nominal|`` over the intervals that are not gaps. Jitter no
  larger than the clock's resolution (1 ms for ``millis()``, 1 µs for ``micros()``) is the
  clock's rounding, not irregular sampling;
* **verdict**: ``"uniform"`` (no gaps, jitter within the resolution or
  :data:`JITTER_RTOL` of the interval), ``"jitter"`` (no gaps, larger jitter), ``"gaps"``
  (gaps, otherwise uniform) or ``"irregular"`` (gaps and jitter). A record without timestamps
  is uniform by assumption (``t = slot / rate``), which the verdict says, unless lines were
  dropped in lenient mode (gaps).
* **bursty**: stamps of arrival, not of sampling (a wireless link delivers samples in
  packets): the intervals fall into two groups, short ones inside a burst and long ones between
  bursts (:func:`burst_structure`). The nominal rate is then the mean rate, a gap an interval
  longer than :data:`GAP_FACTOR` times the long group's 90th percentile, and the verdict
  ``"bursty"`` reports the two interval groups and the burst length instead of calling every
  long interval a gap.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .bursts import burst_structure
from .intervals import Intervals

__all__ = [
    "Sampling",
    "describe_sampling",
    "burst_structure",
    "check_nominal_rate_hz",
    "check_rate_agreement",
    "GAP_FACTOR",
    "JITTER_RTOL",
    "RATE_RANGE_HZ",
    "resample_uniform",
    "uniform_record",
    "JUMP_FACTOR",
    "RESAMPLE_FACTOR",
]

#: An interval longer than this many nominal intervals is a gap.
GAP_FACTOR = 1.5

#: Jitter up to this fraction of the nominal interval still counts as uniform sampling.
JITTER_RTOL = 0.01

#: The sample rates a record may be given (Hz): one sample per 2.8 hours to 1 MHz. Outside
#: them a ``--rate`` is a typo or an overflow (1e-320 Hz made "jitter inf ms"), not a sensor.
RATE_RANGE_HZ = (1e-4, 1e6)

# Clock resolutions tried when none is given: the coarsest that every timestamp is a multiple of.
_RESOLUTIONS_S = (1e-3, 1e-4, 1e-5, 1e-6)


@dataclass(frozen=True)
class Sampling:
    """The sampling of one record (see the module docstring for the definitions).

    Attributes
    ----------
    n : int
        Number of samples.
    nominal_rate_hz : float
        The rate every analysis uses for a uniform record, Hz.
    mean_rate_hz : float
        ``(n - 1) / duration``, gaps included, Hz.
    rate_source : str
        ``"given"`` (``rate_hz``, no timestamps), ``"timestamps"`` (inferred) or
        ``"given, checked against the timestamps"``.
    timestamped : bool
        Whether the times come from the log (else ``t = slot / rate``).
    resolution_s : float
        Resolution of the timestamps (0 when unknown or not timestamped).
    jitter_s : float
        Largest deviation of a non-gap interval from the nominal one, s.
    jitter_rms_s : float
        RMS deviation of the non-gap intervals from the nominal one, s.
    min_dt_s, max_dt_s : float
        Shortest and longest interval, s.
    duration_s : float
        ``t[-1] - t[0]``, s.
    gaps : list of dict
        ``{"line", "t_s", "dt_s", "missing"}``: the line after the gap, its time, the interval
        and the number of samples missing (``round(dt / nominal) - 1``).
    wraps : list of int
        Lines at which a ``millis()``/``micros()`` counter wrapped (unwrapped by the reader).
    breaks : list of dict
        ``{"line", "t_s", "reason"}``: lenient mode's time breaks of unknown length (a clock
        that jumped back and carried on from there); they count as gaps in the verdict.
    verdict : str
        ``"uniform"``, ``"jitter"``, ``"gaps"``, ``"irregular"`` or ``"bursty"``.
    bursts : dict or None
        For a bursty record, :func:`burst_structure`'s description; None otherwise.
    """

    n: int
    nominal_rate_hz: float
    mean_rate_hz: float
    rate_source: str
    timestamped: bool
    resolution_s: float
    jitter_s: float
    jitter_rms_s: float
    min_dt_s: float
    max_dt_s: float
    duration_s: float
    gaps: list = field(default_factory=list)
    wraps: list = field(default_factory=list)
    breaks: list = field(default_factory=list)
    verdict: str = "uniform"
    bursts: dict | None = None

    @property
    def uniform(self) -> bool:
        """True when a method that needs uniform sampling may use ``nominal_rate_hz``."""
        return self.verdict == "uniform"

    @property
    def missing(self) -> int:
        """Samples missing in the gaps (estimated from the nominal interval)."""
        return int(sum(g["missing"] for g in self.gaps))

    def summary(self) -> str:
        """One line for a person: the verdict with its numbers."""
        rate = f"{self.nominal_rate_hz:.6g} Hz"
        if not self.timestamped:
            head = f"sampling: {self.verdict}, {self.n} samples at {rate} (given; no timestamps)"
        else:
            head = (
                f"sampling: {self.verdict}, {self.n} samples, nominal {rate} "
                f"({self.rate_source}), mean {self.mean_rate_hz:.6g} Hz, "
                f"jitter {self.jitter_s * 1e3:.3g} ms max / {self.jitter_rms_s * 1e3:.3g} ms rms"
            )
            if self.resolution_s:
                head += f" (clock resolution {self.resolution_s * 1e3:.3g} ms)"
        if self.bursts:
            b = self.bursts
            head = (
                f"sampling: bursty arrival stamps (a wireless link?), {self.n} samples, mean "
                f"{self.mean_rate_hz:.6g} Hz; intervals in two groups: "
                f"{100 * b['short_share']:.0f} % around {b['short_median_s'] * 1e3:.3g} ms "
                f"(inside bursts), the rest around {b['long_median_s'] * 1e3:.3g} ms; "
                f"{b['bursts']} bursts of {b['mean_burst_samples']:.2f} samples on average "
                f"({b['burst_rate_hz']:.4g} per s)"
            )
        if self.gaps:
            longest = max(g["dt_s"] for g in self.gaps)
            lines = ", ".join(str(g["line"]) for g in self.gaps[:5])
            more = ", ..." if len(self.gaps) > 5 else ""
            head += (
                f"; {len(self.gaps)} gap(s), {self.missing} sample(s) missing, longest "
                f"{longest:.6g} s (before line {lines}{more})"
            )
        if self.breaks:
            lines = ", ".join(str(b["line"]) for b in self.breaks[:5])
            head += f"; {len(self.breaks)} time break(s) of unknown length (line {lines})"
        if self.wraps:
            head += f"; counter wrapped at line {', '.join(map(str, self.wraps))}"
        return head

    def to_dict(self) -> dict:
        """Plain JSON-able values (for ``--json``)."""
        out = {k: getattr(self, k) for k in self.__dataclass_fields__}
        out["missing"] = self.missing
        return out


def describe_sampling(
    t_s,
    *,
    rate_hz: float | None = None,
    line=None,
    wraps=(),
    breaks=(),
    timestamped: bool = True,
    resolution_s: float | None = None,
) -> Sampling:
    """Describe the sampling of a record from its time column.

    Parameters
    ----------
    t_s : array_like, shape (N,)
        Sample times, s, non-decreasing.
    rate_hz : float, optional
        The nominal rate, when known (required for ``timestamped=False``). With timestamps it
        must agree with them: a nominal interval further than the jitter tolerance from the mean
        non-gap interval raises, since silently overriding real timestamps loses time.
    line : array_like of int, optional
        The source line of each sample (for the gap report); default ``1 … N``.
    wraps : sequence of int
        Lines where the reader unwrapped a counter (reported as given).
    breaks : sequence of dict
        Time breaks of unknown length found by the reader (reported as given).
    timestamped : bool
        False when ``t_s`` was made from sample slots (``slot / rate_hz``).
    resolution_s : float, optional
        The clock's resolution; inferred from the timestamps when omitted (1 ms … 1 µs).

    Returns
    -------
    Sampling

    Raises
    ------
    ValueError
        Fewer than one sample, times that decrease, no ``rate_hz`` for a record without
        timestamps or for a single timestamped sample, or a ``rate_hz`` the timestamps
        contradict.

    Examples
    --------
    >>> import numpy as np
    >>> t = np.r_[0, np.cumsum(np.tile([6, 7, 7], 100))] / 1e3  # 150 Hz stamped by millis()
    >>> s = describe_sampling(t)
    >>> s.verdict, s.nominal_rate_hz, s.resolution_s
    ('uniform', 150.0, 0.001)
    """
    t = np.asarray(t_s, dtype=np.float64)
    n = t.size

    def line_of(i: int) -> int:
        return int(line[i]) if line is not None else int(i) + 1

    # Memory: the intervals are visited a block at a time (Intervals), never held whole.
    intervals = Intervals.of_times(t)
    rate_hz = _check_times(t, intervals, rate_hz, timestamped, line_of)
    duration = float(t[-1] - t[0])
    if resolution_s is None:
        resolution_s = _resolution(t) if timestamped else 0.0

    # Gaps against the given interval, else against the median (robust to the gaps themselves)
    # of at most ~100,000 evenly spread intervals.
    detect = 1.0 / rate_hz if rate_hz is not None else float(np.median(intervals.spread(100_000)))
    if detect <= 0:  # faster than the clock: most intervals are 0 ticks
        detect = duration / (n - 1)
    gap_limit = GAP_FACTOR * max(detect, resolution_s)
    regular = _regular_intervals(intervals, gap_limit)
    measured = regular.mean_s if regular.n else detect
    if rate_hz is not None:
        nominal = 1.0 / rate_hz
        source = "given" if not timestamped else "given, checked against the timestamps"
    else:
        nominal, source = measured, "timestamps"
    tol = max(resolution_s, JITTER_RTOL * nominal)
    if timestamped and rate_hz is not None:
        check_rate_agreement(
            intervals, rate_hz, resolution_s, mean_regular_s=measured if regular.n else None
        )
    bursts = (
        burst_structure(intervals)
        if timestamped and rate_hz is None and intervals.size >= 20
        else None
    )
    if bursts is not None:  # arrival stamps: gaps against the between-burst intervals
        gap_limit = GAP_FACTOR * bursts["long_p90_s"]
        regular = _regular_intervals(intervals, gap_limit)
        nominal = measured = regular.mean_s
        source = "timestamps (mean rate of bursty stamps)"
    gaps = [
        {
            "line": line_of(i + 1),
            "t_s": float(t[i + 1]),
            "dt_s": float(t[i + 1] - t[i]),
            "missing": max(int(round((t[i + 1] - t[i]) / nominal)) - 1, 1),
        }
        for i in regular.gap_at
    ]
    min_dt, max_dt = (regular.min_s, regular.max_s) if intervals.size else (nominal, nominal)
    if regular.n:
        # float rounding of t, not jitter (t is non-decreasing: its largest |t| is at an end)
        rounding = 8 * np.finfo(float).eps * max(abs(t[0]), abs(t[-1]))
        jitter, jitter_rms = _jitter(intervals, nominal, gap_limit, rounding, regular.n)
    else:
        jitter = jitter_rms = 0.0
    if bursts is not None:
        verdict = "bursty"
    else:
        verdict = _VERDICTS[(bool(gaps or breaks), bool(timestamped and jitter > tol))]
    return Sampling(
        n=n,
        # 9 significant digits: the nominal rate, not the float noise of a mean of intervals
        nominal_rate_hz=float(f"{1.0 / nominal:.9g}") if rate_hz is None else float(rate_hz),
        mean_rate_hz=float((n - 1) / duration) if duration > 0 else float(1.0 / nominal),
        rate_source=source,
        timestamped=timestamped,
        resolution_s=float(resolution_s),
        jitter_s=jitter if timestamped else 0.0,
        jitter_rms_s=jitter_rms if timestamped else 0.0,
        min_dt_s=min_dt,
        max_dt_s=max_dt,
        duration_s=duration,
        gaps=gaps,
        wraps=[int(w) for w in wraps],
        breaks=list(breaks),
        verdict=verdict,
        bursts=bursts,
    )


#: The verdict of a record that is not bursty, by (gaps or breaks, jitter above tolerance).
_VERDICTS = {
    (False, False): "uniform",
    (False, True): "jitter",
    (True, False): "gaps",
    (True, True): "irregular",
}


def _check_times(t, intervals, rate_hz, timestamped, line_of):
    """Refuse what no sampling can be described from; returns the checked ``rate_hz``."""
    n = t.size
    if n == 0:
        raise ValueError("no samples")
    decrease = intervals.first_below(0.0)
    if decrease is not None:
        raise ValueError(f"times decrease at line {line_of(decrease + 1)}")
    if rate_hz is not None:
        rate_hz = check_nominal_rate_hz(rate_hz)
    if not timestamped and rate_hz is None:
        raise ValueError("a record without timestamps needs rate_hz")
    if n < 2 and rate_hz is None:
        raise ValueError("one timestamped sample has no rate; give rate_hz")
    if t[-1] == t[0] and rate_hz is None:
        raise ValueError(f"all {n} timestamps are equal ({t[0]:g} s): they give no rate")
    return rate_hz


@dataclass(frozen=True)
class _Regular:
    """The intervals that are not gaps (``dt <= limit``): count, mean, and the gaps' indices."""

    n: int
    mean_s: float
    min_s: float
    max_s: float
    gap_at: np.ndarray


def _regular_intervals(intervals: Intervals, limit: float) -> _Regular:
    n, total, low, high, gap_at = 0, 0.0, np.inf, -np.inf, []
    for s, d in intervals.blocks():
        regular = d <= limit
        n += int(regular.sum())
        total += float(d.sum(where=regular))
        low, high = min(low, float(d.min())), max(high, float(d.max()))
        gap_at.append(s + np.flatnonzero(~regular))
    gap_at = np.concatenate(gap_at) if gap_at else np.zeros(0, dtype=np.intp)
    return _Regular(n, total / n if n else float("nan"), low, high, gap_at)


def _jitter(intervals: Intervals, nominal: float, limit: float, rounding: float, n: int):
    """Largest and RMS ``|dt - nominal|`` over the ``n`` intervals within ``limit``; a
    deviation within ``rounding`` (of the times themselves) counts as none."""
    largest, squares = 0.0, 0.0
    for _, d in intervals.blocks():
        regular = d <= limit
        dev = np.abs(d - nominal)
        dev[dev <= rounding] = 0.0
        largest = max(largest, float(dev.max(where=regular, initial=0.0)))
        squares += float(np.square(dev, out=dev).sum(where=regular))
    return largest, float(np.sqrt(squares / n))


def _resolution(t: np.ndarray) -> float:
    """The coarsest of 1 ms … 1 µs that every timestamp is a whole multiple of (0 if none)."""
    sample = t[:: max(1, t.size // 10_000)]
    for res in _RESOLUTIONS_S:
        ticks = sample / res
        # float64 rounding of ms/µs values divided down to seconds: a few ulps of the tick count
        slack = 1e-6 + 8 * np.finfo(float).eps * np.abs(ticks)
        if (np.abs(ticks - np.rint(ticks)) <= slack).all():
            return res
    return 0.0


def check_nominal_rate_hz(rate_hz) -> float:
    """A nominal sample rate as a float: finite, positive and within :data:`RATE_RANGE_HZ`.

    Raises
    ------
    ValueError
        For NaN, ±inf, zero, a negative rate or one outside the range (1e-320 Hz, say, whose
        interval overflows to inf).

    Examples
    --------
    >>> check_nominal_rate_hz(100)
    100.0
    >>> check_nominal_rate_hz(1e-320)
    Traceback (most recent call last):
    ...
    ValueError: rate 1e-320 Hz is outside 0.0001 Hz ... 1e+06 Hz (...)
    """
    try:
        rate = float(rate_hz)
    except (TypeError, ValueError):
        raise ValueError(f"rate must be a number of Hz, got {rate_hz!r}") from None
    if not (np.isfinite(rate) and rate > 0):
        raise ValueError(f"rate must be a finite positive number of Hz, got {rate_hz!r}")
    low, high = RATE_RANGE_HZ
    if not low <= rate <= high:
        raise ValueError(
            f"rate {rate!r} Hz is outside {low:g} Hz ... {high:g} Hz (one sample per 2.8 hours "
            "to 1 MHz)"
        )
    return rate


def check_rate_agreement(dt_s, rate_hz: float, resolution_s: float = 0.0, *, mean_regular_s=None):
    """Refuse a given nominal rate that the timestamps contradict.

    Two tests, each with the tolerance ``max(resolution_s, JITTER_RTOL / rate_hz)`` (the
    clock's rounding, or 1 % of the interval):

    * the **median** interval must be within it of ``1 / rate_hz``. The median, because a rate
      far from the timestamps makes every interval look like a gap (or none), and then the
      mean over the non-gap intervals has nothing left to compare: a 100 Hz log given
      ``--rate 1000`` counted 999 gaps and passed. A median within the tolerance means that at
      least half the intervals are regular at the given rate;
    * the **mean** of the non-gap intervals (``mean_regular_s``, when there are any) must be
      within it too (a rate slightly off, whose median still rounds to the same clock tick).

    Parameters
    ----------
    dt_s : array_like or Intervals
        The intervals of the timestamps, s.
    rate_hz : float
        The rate given (``rate_hz=``, ``--rate``), Hz.
    resolution_s : float
        The clock's resolution, s (0 if unknown).
    mean_regular_s : float, optional
        Mean of the intervals that are not gaps at the given rate, s.

    Raises
    ------
    ValueError
        When either test fails, with both numbers.

    Examples
    --------
    >>> import numpy as np
    >>> dt = np.full(999, 0.01)  # 100 Hz
    >>> check_rate_agreement(dt, 100.0, 1e-3)
    >>> check_rate_agreement(dt, 1000.0, 1e-3)
    Traceback (most recent call last):
    ...
    ValueError: the nominal rate 1000 Hz ... median interval is 10 ms, i.e. 100 Hz (999 of 999 ...
    """
    intervals = dt_s if isinstance(dt_s, Intervals) else Intervals.of_differences(dt_s)
    if intervals.size == 0:
        return
    nominal = 1.0 / rate_hz
    tol = max(resolution_s, JITTER_RTOL * nominal)
    median = float(np.median(intervals.spread(100_000)))  # (a spread sample, no copy)
    for what, value in (("median interval", median), ("mean interval (gaps excluded)",
                                                        mean_regular_s)):  # fmt: skip
        if value is None or abs(value - nominal) <= tol:
            continue
        gaps = intervals.count_above(GAP_FACTOR * max(nominal, resolution_s))
        shown = f"{1 / value:.6g} Hz" if value > 0 else "faster than the clock"
        raise ValueError(
            f"the nominal rate {rate_hz:g} Hz (rate_hz, --rate) contradicts the timestamps: "
            f"their {what} is {value * 1e3:.6g} ms, i.e. {shown} ({gaps} of {intervals.size} "
            f"intervals would be gaps at {rate_hz:g} Hz); the timestamps are the data, so "
            "leave rate_hz out (or fix it)"
        )


#: A forward jump longer than this many times the span the record's samples cover (N nominal
#: intervals) cannot be a gap of that recording: the reader refuses it in strict mode.
JUMP_FACTOR = 1e6

#: :func:`resample_uniform` refuses a grid of more than this many times the record's samples.
RESAMPLE_FACTOR = 10


def resample_uniform(t, x, rate_hz: float, *, max_factor: float = RESAMPLE_FACTOR):
    """``x`` linearly interpolated onto a uniform grid at ``rate_hz`` from ``t[0]`` to ``t[-1]``.

    The grid's size is checked before anything is allocated: more than ``max_factor`` times
    the record's own samples (gaps longer than the data, or a rate far above the samples')
    raises instead of asking for terabytes.

    Returns
    -------
    numpy.ndarray
        The resampled values (the grid is ``t[0] + k / rate_hz``).

    Raises
    ------
    ValueError
        A grid over ``max_factor × len(t)`` samples.
    """
    t = np.asarray(t, dtype=np.float64)
    count = float(np.floor((t[-1] - t[0]) * rate_hz + 1e-9)) + 1  # a float: never overflows
    if not count <= max_factor * t.size:
        raise ValueError(
            f"resampling {t.size} samples over {t[-1] - t[0]:.6g} s at {rate_hz:.9g} Hz needs a "
            f"grid of {count:.4g} samples ({count * 8 / 2**30:.4g} GiB), over {max_factor:g} "
            "times the record's own: its gaps are longer than its data; analyse the longest "
            "segment instead"
        )
    grid = t[0] + np.arange(int(count)) / rate_hz
    return np.interp(grid, t, x)


def uniform_record(t, x, sampling: Sampling, how: str = "refuse", *, source=None, option=None):
    """The samples an analysis that assumes uniform sampling may use, their rate, and a sentence.

    The Allan variance assumes uniform sampling (NIST SP 1065 §5.2). A uniform record is used as
    it is; otherwise ``how`` decides: ``"refuse"`` raises, ``"longest-segment"`` keeps the
    longest stretch without a gap (itself uniform, or it raises), ``"resample"`` interpolates
    linearly onto a grid at the nominal rate (:func:`resample_uniform`; it smooths the shortest τ).

    Parameters
    ----------
    t, x : numpy.ndarray, shape (N,)
        Sample times (s; may be None for a uniform record) and the samples.
    sampling : Sampling
        The record's sampling (:func:`describe_sampling`).
    how : {"refuse", "longest-segment", "resample"}
    source, option : str, optional
        The record's name, to start an error message with; how the caller spells ``how`` in
        the remedy a message names (the command line's ``--irregular``; default ``how='…'``).

    Returns
    -------
    (x, rate_hz, decision) : (numpy.ndarray, float, str)
        The samples to analyse, their rate (Hz), and what was done (a sentence).

    Raises
    ------
    ValueError
        Not uniform with ``how="refuse"``, nor its longest segment, or a grid too large.
    """
    rate = sampling.nominal_rate_hz
    if sampling.uniform:
        return x, rate, f"uniform sampling: analysed at {rate:.9g} Hz"
    where = f"{source}: " if source is not None else ""

    def use(choice):
        return f"{option} {choice}" if option else f"how={choice!r}"

    if how == "refuse":
        raise ValueError(
            f"{where}the Allan variance needs uniform sampling, and this record is not: "
            f"{sampling.summary().removeprefix('sampling: ')}. Use {use('longest-segment')} "
            f"(the longest stretch without a gap) or {use('resample')} (linear "
            f"interpolation onto a {rate:.6g} Hz grid, which smooths the shortest τ)"
        )
    if how == "resample":
        resampled = resample_uniform(t, x, rate)  # refuses a grid > 10x the samples
        decision = (
            f"resampled by linear interpolation onto a uniform {rate:.9g} Hz grid "
            f"({resampled.size} samples from {t.size}; {sampling.missing} of them fill gaps); "
            "interpolation averages neighbours, so σ at the shortest τ is biased low"
        )
        return resampled, rate, decision
    if how != "longest-segment":
        raise ValueError(f"how must be refuse, longest-segment or resample, got {how!r}")
    cuts = np.flatnonzero(np.diff(t) > GAP_FACTOR / rate) + 1
    starts, stops = np.r_[0, cuts], np.r_[cuts, t.size]
    k = int(np.argmax(stops - starts))
    lo, hi = int(starts[k]), int(stops[k])
    seg = describe_sampling(t[lo:hi], resolution_s=sampling.resolution_s or None)
    if not seg.uniform:
        raise ValueError(
            f"{where}even the longest segment without a gap (samples {lo}-{hi - 1}) is not "
            f"uniform: {seg.summary().removeprefix('sampling: ')}; use {use('resample')}"
        )
    decision = (
        f"analysed the longest segment without a gap: samples {lo}-{hi - 1} of {t.size} "
        f"({hi - lo} samples, t = {t[lo]:.6g}-{t[hi - 1]:.6g} s) at {seg.nominal_rate_hz:.9g} "
        f"Hz; {len(starts)} segment(s) in all"
    )
    return x[lo:hi], seg.nominal_rate_hz, decision
