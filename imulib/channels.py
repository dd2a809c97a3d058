"""What a record's channels say about the sensor: saturated (clipped) or dead.

:func:`channel_problems` is the one place that decides it; ``imulib decode``, ``allan`` and
``kalman`` print its findings as warnings (they change no sample):

* **saturated**: samples at the sensor's full scale, the int16 rails −32768 and +32767
  counts (an ADC at its rail reads its limit, whatever the true value beyond it). A log
  decoded from counts knows its sensors and full scales (``df.attrs["sensors"]``), so the
  rails are known exactly, in SI: ``-32768 · LSB`` and ``32767 · LSB``, and a sample within
  half an LSB of one counts. A table without that knowledge (a CSV) is checked for a *flat
  top*: a run of at least :data:`FLAT_RUN_S` (and :data:`FLAT_RUN_MIN` samples) at the
  column's own maximum or minimum, in a channel that takes at least
  :data:`FLAT_MIN_LEVELS` distinct values (noise a few LSB wide, whose extremes are rare,
  never holds one for a second);
* **dead**: a channel whose standard deviation is 0 (every sample the same value, all zeros
  included: an unconnected or unpowered axis; a real MEMS axis is never that quiet).

:class:`ChannelCheck` decides it a block of rows at a time, with running extremes, counts and
runs (``imulib decode`` streams a log through it; :func:`channel_problems` is it over a whole
table), so no temporary is longer than a block.
"""

from __future__ import annotations

import numpy as np

from .columns import ROLE as _ROLE  # which sensor a decoded column belongs to: ax_mps2 → accel
from .sensors import INT16_MAX, INT16_MIN, sensor

__all__ = ["channel_problems", "ChannelCheck", "FLAT_RUN_S", "FLAT_RUN_MIN", "FLAT_MIN_LEVELS"]

#: Shortest flat top at a CSV column's extreme reported as saturation, s (and samples).
FLAT_RUN_S = 1.0
FLAT_RUN_MIN = 10
#: Fewest distinct values a CSV column must take before a flat top is looked for.
FLAT_MIN_LEVELS = 8

_INT16 = (INT16_MIN, INT16_MAX)

#: Rows checked at a time by :func:`channel_problems` (its temporaries are this long).
BLOCK_ROWS = 1 << 16


class _Runs:
    """The runs of True of a mask seen a block at a time: the longest one's length and start
    (the first of the longest, as ``np.argmax`` would pick on the whole mask) and the count."""

    def __init__(self):
        self.count, self.longest, self.start = 0, 0, -1
        self.open, self.open_start = 0, -1  # the run still going at the end of the last block

    def copy(self):
        new = _Runs()
        new.__dict__.update(self.__dict__)
        return new

    def update(self, mask: np.ndarray, offset: int) -> None:
        """The next block of the mask; ``offset``: the index of its first value."""
        count = int(np.count_nonzero(mask))
        if count == 0:
            self._close()
            return
        self.count += count
        edges = np.diff(mask.view(np.int8), prepend=np.int8(0), append=np.int8(0))  # 1 B a value
        starts, stops = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)
        lengths, begins = stops - starts, starts + offset
        if starts[0] == 0 and self.open:  # the first run goes on from the last block
            lengths[0] += self.open
            begins[0] = self.open_start
        else:
            self._close()
        self.open, self.open_start = 0, -1
        if stops[-1] == mask.size:  # the last run goes on into the next block, perhaps
            self.open, self.open_start = int(lengths[-1]), int(begins[-1])
            lengths, begins = lengths[:-1], begins[:-1]
        if lengths.size:
            k = int(np.argmax(lengths))
            if lengths[k] > self.longest:
                self.longest, self.start = int(lengths[k]), int(begins[k])

    def _close(self):
        if self.open > self.longest:
            self.longest, self.start = self.open, self.open_start
        self.open, self.open_start = 0, -1

    def result(self) -> tuple[int, int]:
        """(length, start index) of the longest run; (0, -1) if none."""
        self._close()
        return self.longest, self.start


def _runs(mask: np.ndarray) -> tuple[int, int]:
    """Longest run of True in ``mask``: (length, start index); (0, -1) if none."""
    runs = _Runs()
    runs.update(mask, 0)
    return runs.result()


class _Channel:
    """One channel's running state: its extremes and NaN-free count; the samples at its rails
    (a decoded count channel), or else the runs at its minimum, its maximum and either of them
    (the earlier samples' runs at either become those at the extreme that stays when the other
    moves) and the distinct values of the sample of it that the flat-top check looks at, for
    every stride the record's final length can give (kept until there are enough of them)."""

    def __init__(self, rails, capacity):
        self.rails, self.size, self.valid = rails, 0, 0
        self.lo = self.hi = np.nan
        self.at, self.at_lo, self.at_hi = _Runs(), _Runs(), _Runs()
        self.levels = {} if rails else {s: np.empty(0) for s in range(1, _stride(capacity) + 1)}

    def update(self, x: np.ndarray) -> None:
        offset, self.size = self.size, self.size + x.size
        self.valid += x.size - int(np.count_nonzero(np.isnan(x)))
        lo, hi = np.fmin(self.lo, np.fmin.reduce(x)), np.fmax(self.hi, np.fmax.reduce(x))
        if self.rails is not None:
            self.lo, self.hi = float(lo), float(hi)
            low, high, half = self.rails
            self.at.update((x <= low + half) | (x >= high - half), offset)
            return
        for s in [s for s in self.levels if s < _stride(self.size)]:
            del self.levels[s]  # a stride too short for a record this long
        for s, kept in self.levels.items():
            if kept.size < FLAT_MIN_LEVELS:
                self.levels[s] = np.unique(np.concatenate([kept, x[-offset % s :: s]]))
        if not lo >= self.lo:  # a new minimum: no earlier sample is at it
            self.at, self.at_lo = self.at_hi.copy(), _Runs()
        if not hi <= self.hi:
            self.at, self.at_hi = self.at_lo.copy(), _Runs()
        self.lo, self.hi = float(lo), float(hi)
        is_lo, is_hi = x == lo, x == hi
        self.at_lo.update(is_lo, offset)
        self.at_hi.update(is_hi, offset)
        self.at.update(is_lo | is_hi, offset)


def _stride(size):
    """The stride of the flat-top check's sample of a column of ``size`` values."""
    return size // 100_000 + 1


class ChannelCheck:
    """:func:`channel_problems` a block of rows at a time (``imulib decode`` streams a log
    through it; :func:`channel_problems` feeds it a table in blocks of :data:`BLOCK_ROWS`):
    the same sentences, with temporaries the length of one block.

    Parameters
    ----------
    names : sequence of str
        The channels, in the order of each block's columns.
    sensors : dict
        ``attrs["sensors"]`` of a decoded log (the rails of its count channels), or ``{}``.
    capacity : int
        An upper bound of the record's length: the flat-top check looks at every
        ``length // 100_000 + 1``-th value, so every stride up to this bound's is followed.
    """

    def __init__(self, names, sensors, capacity):
        self.names, self.capacity, self.rows = list(names), capacity, 0
        self.channels = [_Channel(_rails_si(n, sensors or {}), capacity) for n in self.names]

    def update(self, columns) -> None:
        """The next rows: one array per channel (in the order of ``names``), one length."""
        self.rows += len(columns[0]) if columns else 0
        if self.rows > self.capacity:
            raise ValueError(f"{self.rows} rows checked, more than the capacity {self.capacity}")
        for channel, x in zip(self.channels, columns, strict=True):
            channel.update(np.asarray(x, dtype=np.float64))

    def problems(self, rate_hz, lines) -> list[str]:
        """The sentences (see :func:`channel_problems`); ``lines``: every row's source line."""
        problems = []
        for name, c in zip(self.names, self.channels, strict=True):
            if c.valid == 0:
                continue
            if c.lo == c.hi:
                problems.append(
                    f"{name} dead: all {c.valid} samples are {c.lo:g} (standard deviation 0)"
                )
                continue
            if c.rails is not None:
                low, high, _ = c.rails
                what = f"at the sensor's full scale (the int16 rails, {low:.4g} and {high:.4g})"
                shortest = 1
            else:
                if c.levels[_stride(c.size)].size < FLAT_MIN_LEVELS:
                    continue
                what = f"flat at the column's extreme ({c.lo:g} or {c.hi:g}: a clipped signal?)"
                shortest = max(FLAT_RUN_MIN, int(np.ceil(FLAT_RUN_S * rate_hz)) if rate_hz else 0)
            run, start = c.at.result()
            if run >= shortest:
                problems.append(
                    f"{name} saturated: {c.at.count} of {c.size} samples {what}, the longest run "
                    f"{run} samples from line {int(lines[start])}"
                )
        return problems


def _rails_si(name: str, sensors: dict):
    """The SI values of the int16 rails of column ``name`` and half an LSB, or None."""
    role = _ROLE.get(name[:1])
    if role is None or role not in sensors or name[1:2] not in ("x", "y", "z"):
        return None
    spec_name, full_scale = sensors[role]
    try:
        lsb = sensor(spec_name).sensitivity_si(full_scale)
    except (KeyError, ValueError, TypeError):  # not a registry sensor (robot-mat boards)
        return None
    return _INT16[0] * lsb, _INT16[1] * lsb, lsb / 2


def channel_problems(df, columns=None, *, rate_hz=None, line=None) -> list[str]:
    """Saturated and dead channels of a record, one sentence each (empty list: none).

    Parameters
    ----------
    df : pandas.DataFrame
        A record as :func:`imulib.read_log` returns it (or a CSV table of SI columns).
    columns : sequence of str, optional
        Channels to check; default every column but ``t_s``.
    rate_hz : float, optional
        Nominal rate (for the flat-top length of a CSV column); default
        ``df.attrs["rate_hz"]``.
    line : array_like of int, optional
        Source line of each row, for the messages; default ``df.attrs["line"]`` or
        ``2, 3, …`` (a CSV's first data line).

    Returns
    -------
    list of str

    Examples
    --------
    >>> import pandas as pd
    >>> from imulib.sensors import sensor
    >>> lsb = sensor("LSM303D-accel").sensitivity_si(2)
    >>> df = pd.DataFrame({"t_s": [0.0, 0.1, 0.2, 0.3], "ax_mps2": [0.1, 32767 * lsb,
    ...                    32767 * lsb, 0.2], "ay_mps2": [0.0] * 4})
    >>> df.attrs["sensors"] = {"accel": ("LSM303D-accel", 2)}
    >>> saturated, dead = channel_problems(df, rate_hz=10)
    >>> saturated.split(" (")[0]
    "ax_mps2 saturated: 2 of 4 samples at the sensor's full scale"
    >>> dead
    'ay_mps2 dead: all 4 samples are 0 (standard deviation 0)'
    """
    attrs = df.attrs
    names = [c for c in df.columns if c != "t_s"] if columns is None else list(columns)
    rate = rate_hz if rate_hz is not None else attrs.get("rate_hz")
    if line is None:  # (not attrs.get("line", default): that default is 8 bytes a row)
        line = attrs["line"] if "line" in attrs else np.arange(len(df)) + 2
    lines = np.asarray(line)
    check = ChannelCheck(names, attrs.get("sensors"), len(df))
    values = [np.asarray(df[name], dtype=np.float64) for name in names]  # (no copy of float64)
    for start in range(0, len(df), BLOCK_ROWS):
        check.update([x[start : start + BLOCK_ROWS] for x in values])
    return check.problems(rate, lines)
