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
"""

from __future__ import annotations

import numpy as np

from .columns import ROLE as _ROLE  # which sensor a decoded column belongs to: ax_mps2 → accel
from .sensors import INT16_MAX, INT16_MIN, sensor

__all__ = ["channel_problems", "FLAT_RUN_S", "FLAT_RUN_MIN", "FLAT_MIN_LEVELS"]

#: Shortest flat top at a CSV column's extreme reported as saturation, s (and samples).
FLAT_RUN_S = 1.0
FLAT_RUN_MIN = 10
#: Fewest distinct values a CSV column must take before a flat top is looked for.
FLAT_MIN_LEVELS = 8

_INT16 = (INT16_MIN, INT16_MAX)


def _runs(mask: np.ndarray) -> tuple[int, int]:
    """Longest run of True in ``mask``: (length, start index); (0, -1) if none."""
    if not mask.any():
        return 0, -1
    edges = np.diff(mask.view(np.int8), prepend=np.int8(0), append=np.int8(0))  # 1 B a sample
    starts, stops = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)
    k = int(np.argmax(stops - starts))
    return int(stops[k] - starts[k]), int(starts[k])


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
    lines = np.asarray(line if line is not None else attrs.get("line", np.arange(len(df)) + 2))
    sensors = attrs.get("sensors") or {}
    problems = []
    for name in names:
        x = np.asarray(df[name], dtype=np.float64)  # (no copy of a float64 column)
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
            if np.unique(x[:: x.size // 100_000 + 1]).size < FLAT_MIN_LEVELS:  # (a sample)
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
