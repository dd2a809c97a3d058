"""Read IMU logs (Arduino serial prints and column tables) into SI DataFrames.

:func:`read_log` is the one entry point. It knows the formats printed by Pololu's
Arduino example sketches for the MinIMU-9 boards (thesis §3.1) and whitespace/CSV
tables such as the real recording of chapter 1. Every format is decoded the same
way: raw counts → SI through :mod:`imulib.sensors`, a time column ``t_s``, and
columns named quantity + axis + unit (``ax_mps2``, ``gx_rads``, ``mx_T``).

Bad input is never skipped or changed silently. In strict mode (the default) the
first bad line raises :class:`LogFormatError` naming the file, the 1-based line and
the field. In lenient mode (``strict=False``) bad lines are skipped and listed in
``df.attrs["skipped"]``; a skipped line of a format without timestamps keeps its sample
slot, so nothing after it shifts. Timing irregularities that are not errors (gaps, jitter,
``millis()``/``micros()`` wraps) are always reported: :func:`imulib.sampling.describe_sampling`
describes the record in ``df.attrs["sampling"]``, and ``df.attrs["rate_hz"]`` is its nominal rate.

The file is read in chunks of :data:`CHUNK_BYTES`: a chunk of plain data lines is parsed by
NumPy over its bytes (:mod:`.tokens`) or by pandas' C reader, anything else line by line, with
the same rules every way (ASCII digits, integers in count fields, a comment only on a line of
its own), so memory is the output arrays plus a constant.

The pipeline from text to samples has one private module per stage: :mod:`.formats` (what a
line of each format holds, and one line's parse), :mod:`.scan` (the chunked reader),
:mod:`.tokens` (its NumPy path for plain chunks) and
:mod:`.timestamps` (wraps, out-of-sequence samples, time breaks); this module is the entry
point that puts them together.
"""

from __future__ import annotations

import itertools
import os

import numpy as np
import pandas as pd

from ..errors import LogFormatError
from ..inputs import STDIN, binary_kind, line_chunks, open_input
from ..sampling import describe_sampling
from .formats import FORMATS, _fields_for, _sensor_options
from .scan import CHUNK_BYTES, _count_lines, _Scan, _Store
from .timestamps import _RESOLUTION_S, MICROS_WRAP_US, MILLIS_WRAP_MS, _Timestamps

__all__ = [
    "LogFormatError",
    "read_log",
    "stream_log",
    "FORMATS",
    "MILLIS_WRAP_MS",
    "MICROS_WRAP_US",
]


def read_log(
    path,
    format: str,
    *,
    rate_hz: float | None = None,
    strict: bool = True,
    columns=None,
    delimiter: str | None = None,
    comment: str | None = "#",
    skip_rows: int = 0,
    ahrs_analog: bool | None = None,
    ahrs_accel_shift: int = 4,
    progress=None,
    **sensor_options,
) -> pd.DataFrame:
    """Read an IMU log into a DataFrame in SI units.

    Parameters
    ----------
    path : str or path-like
        The log file: a regular file, or ``"-"`` for standard input (a FIFO, a device or a
        socket is refused before anything is read).
    format : {"pololu", "pololu-legacy", "pololu-gyro", "pololu-ahrs", "columns"}
        ``"pololu"``: ``A: %6d %6d %6d    M: %6d %6d %6d`` (lsm303-arduino ``Serial``);
        ``"pololu-legacy"``: ``A X: .. Y: .. Z: .. M X: .. Y: .. Z: ..`` (its older version);
        ``"pololu-gyro"``: ``G X: .. Y: .. Z: ..`` (l3g-arduino ``Serial``);
        ``"pololu-ahrs"``: ``!ANG:roll,pitch,yaw`` in degrees, optionally followed by
        ``,AN:`` six raw values (gyro x y z, accel x y z) and three calibrated
        magnetometer values (MinIMU-9 AHRS sketch);
        ``"columns"``: a whitespace (or ``delimiter``-separated) table, one column name per
        file column in ``columns``;
        ``"robot-mat"``: a recording of the robot-arm data set (keyword ``sensor=``, the
        board), read by :func:`imulib.robot_mat.read_robot_mat`.
    rate_hz : float, optional
        Nominal sample rate, Hz. Required when the log has no timestamps (then
        ``t_s = slot / rate_hz``, where every non-blank, non-comment line is one slot, so a
        line skipped in lenient mode leaves a gap instead of shifting the rest). With
        timestamps it sets the nominal interval for gap detection and must agree with them
        (:func:`imulib.sampling.describe_sampling` raises otherwise).
    strict : bool
        True (default): the first bad line raises :class:`LogFormatError`. False: bad
        lines are skipped and reported in ``df.attrs["skipped"]`` as
        ``{"line": n, "field": name, "reason": text}``.
    columns : sequence of str, for ``format="columns"``
        Name of every column in the file, in order. Recognised names:
        ``ax_counts`` … (raw int16 counts, decoded with the sensor options),
        ``ax_mps2``/``ax_g``, ``gx_rads``/``gx_dps``, ``mx_T``/``mx_gauss`` (physical values,
        converted to SI), a time column ``t_ms``, ``t_us`` or ``t_s``, and ``_`` (ignore the
        column). Any other name is passed through as a float column unchanged.
    delimiter : str, optional
        Field separator for ``"columns"`` (default: any whitespace).
    comment : str or None
        Lines starting with this are not data (default ``"#"``). Blank lines are not data. A
        comment after data on the same line is an error (extra fields), not ignored.
    skip_rows : int
        Number of leading lines to ignore (a header).
    ahrs_analog : bool, optional
        Whether ``"pololu-ahrs"`` lines carry the ``,AN:`` block; detected from the first
        data line when omitted.
    ahrs_accel_shift : int
        The AHRS sketch right-shifts accelerometer readings by this many bits before
        printing them; they are shifted back to register counts.
    progress : callable, optional
        Called with the fraction of the file read (0 … 1) after every chunk of lines.
    **sensor_options
        ``accel``, ``gyro``, ``mag``: sensor names of :data:`imulib.sensors.SENSORS`
        (defaults ``"LSM303D-accel"``, ``"L3GD20H-gyro"``, ``"LSM303D-mag"``, as the
        Pololu libraries); ``accel_full_scale`` (g), ``gyro_full_scale`` (°/s),
        ``mag_full_scale`` (gauss): defaults ±2 g, ±245 °/s, ±4 gauss.

    Returns
    -------
    pandas.DataFrame
        ``t_s`` (s) then the SI columns the format has: ``ax_mps2 ay_mps2 az_mps2``,
        ``gx_rads gy_rads gz_rads``, ``mx_T my_T mz_T``, ``roll_rad pitch_rad yaw_rad``.
        ``df.attrs`` holds ``path``, ``format``, ``line`` (the 1-based source line of every
        row, an array), ``skipped``, ``sampling`` (a :class:`imulib.sampling.Sampling`: the
        nominal rate, jitter, gaps, wraps and a verdict), ``rate_hz`` (its nominal rate, the
        one value every consumer uses), ``gaps`` and ``wraps`` (the same lists as in
        ``sampling``) and ``sensors``.

    Raises
    ------
    LogFormatError
        Strict mode: a non-numeric field, a number that overflows float64 (also on conversion
        to SI), a wrong number of fields, a count outside int16, a truncated last line, a
        repeated or decreasing timestamp that is not a counter wrap, a forward jump no gap of
        the clock can make (over the counter's range or :data:`~imulib.sampling.JUMP_FACTOR`
        times the record's span). Always: a line over
        :data:`~imulib.inputs.MAX_LINE_BYTES`; a compressed, UTF-16 or other binary file.
    ValueError
        No ``rate_hz`` for a log without timestamps, or one that contradicts the timestamps;
        unknown format; no data lines; a FIFO, device or socket.

    Notes
    -----
    Timestamps ``t_ms`` and ``t_us`` come from Arduino's ``millis()`` and ``micros()``, unsigned
    32-bit counters that wrap after 2³² ms (49.7 days) and 2³² µs (71.6 min). A drop by the
    counter's width, landing within 1.5 nominal intervals of the expected next sample, is a
    wrap: unwrapped and listed in ``attrs["wraps"]``. Any other backward (or repeated)
    timestamp is an error in strict mode; in lenient mode a single out-of-sequence line (the
    next one continues from the line before it, also after a forward spike) is skipped, and a
    jump after which the clock carries on from the new value (a reset) becomes a time break of
    unknown length: the new segment is placed one nominal interval later and the break is
    reported in ``attrs["sampling"].breaks``. Repeated timestamps are data, not errors, when the
    samples come faster than the clock ticks (a 2 kHz log stamped by ``millis()``).

    Examples
    --------
    >>> import tempfile, pathlib
    >>> p = pathlib.Path(tempfile.mkdtemp()) / "a.log"
    >>> _ = p.write_text("A:    120   -340  16393    M:   -200    300   -400\\n")
    >>> df = read_log(p, "pololu", rate_hz=10)
    >>> round(float(df["az_mps2"].iloc[0]), 3), round(float(df["mz_T"].iloc[0]) * 1e6, 1)
    (9.806, -6.4)
    """
    if format not in FORMATS:
        raise ValueError(f"unknown log format {format!r}; known: {', '.join(FORMATS)}")
    if format == "robot-mat":  # MATLAB files of the robot-arm data set: imulib.robot_mat
        from ..robot_mat import read_robot_mat  # (robot_mat imports the package's helpers)

        return read_robot_mat(path, strict=strict, rate_hz=rate_hz, **sensor_options)
    sensors = _checked_options(rate_hz, sensor_options)
    path = os.fspath(path)
    scan, value_fields = _scan_file(
        path, format, columns, delimiter, comment, skip_rows, strict, progress, sensors,
        ahrs_analog, ahrs_accel_shift,
    )  # fmt: skip
    line_numbers, slots, arrays = scan.arrays()
    skipped = [{"line": n, "field": f, "reason": r} for n, f, r in scan.bad]
    if line_numbers.size == 0:
        raise ValueError(f"{path}: no data lines in format {format!r}")

    data, time_field, t_raw = {}, None, None
    for f, col in zip(value_fields, arrays, strict=True):
        if f.kind == "time":
            time_field, t_raw = f, col
        else:
            data[f.out] = col
    del arrays

    if time_field is not None:
        t_s, line_numbers, data, timing = _checked_times(
            path, time_field, t_raw, line_numbers, data, rate_hz, strict, skipped
        )
    elif rate_hz is None:
        raise ValueError(
            f"{path}: format {format!r} has no timestamps; give the nominal sample rate "
            "rate_hz= (e.g. 10 for the Pololu Serial examples' 100 ms delay)"
        )
    else:
        t_s, timing = slots, {"resolution_s": 0.0, "wraps": [], "breaks": []}
        t_s /= rate_hz  # in place: the slots become the times
    sampling = _sampling(path, t_s, rate_hz, line_numbers, time_field is not None, timing)
    df = pd.DataFrame({"t_s": t_s, **data}, copy=False)  # no second copy of a large log
    df.attrs.update(_attrs(path, format, line_numbers, skipped, sampling, sensors))
    return df


def stream_log(
    path,
    format: str,
    sink,
    *,
    rate_hz: float,
    strict: bool = True,
    columns=None,
    delimiter: str | None = None,
    comment: str | None = "#",
    skip_rows: int = 0,
    ahrs_analog: bool | None = None,
    ahrs_accel_shift: int = 4,
    progress=None,
    **sensor_options,
) -> dict:
    """:func:`read_log` of a log without timestamps, its rows handed on a block at a time
    instead of kept: ``imulib decode`` writes them as they come, so its memory is the time and
    line columns (12 bytes a row: what the sampling report needs) plus one block.

    The arguments, checks, errors and lenient accounting are :func:`read_log`'s (a strict
    error can come after blocks were handed on: the caller discards what it wrote).
    ``sink.begin(names, capacity, sensors)`` is called once the columns are known (``t_s``
    and the SI columns, an upper bound of the number of rows, ``attrs["sensors"]``), then
    ``sink.write(t_s, values)`` for every block of rows in order (``t_s`` and one array per
    SI column, of one length, reused after the call).

    Returns
    -------
    dict
        What :func:`read_log` puts in ``df.attrs`` (``line``: every row's source line).

    Raises
    ------
    ValueError
        Besides :func:`read_log`'s: a format (or ``columns``) with a time column, whose
        checks need the whole record (use :func:`read_log`).
    """
    if format not in FORMATS or format == "robot-mat" or os.fspath(path) == STDIN:
        raise ValueError(f"stream_log reads a text log file, not {path!r} as {format!r}")
    sensors = _checked_options(rate_hz, sensor_options)
    if rate_hz is None:
        raise ValueError(f"{path}: stream_log needs rate_hz= (a log without timestamps)")
    path = os.fspath(path)
    streamed = []  # the _Rows, once the fields and the line count are known

    def start(value_fields, capacity):
        if any(f.kind == "time" for f in value_fields):
            raise ValueError(f"{path}: a log with timestamps is checked whole: use read_log")
        sink.begin(["t_s", *(f.out for f in value_fields)], capacity, _sensor_names(sensors))
        streamed.append(_Rows(sink, rate_hz, capacity))
        return streamed[0]

    scan, _ = _scan_file(
        path, format, columns, delimiter, comment, skip_rows, strict, progress, sensors,
        ahrs_analog, ahrs_accel_shift, start,
    )  # fmt: skip
    line_numbers, t_s = streamed[0].finish()
    skipped = [{"line": n, "field": f, "reason": r} for n, f, r in scan.bad]
    if line_numbers.size == 0:
        raise ValueError(f"{path}: no data lines in format {format!r}")
    timing = {"resolution_s": 0.0, "wraps": [], "breaks": []}
    sampling = _sampling(path, t_s, rate_hz, line_numbers, False, timing)
    return _attrs(path, format, line_numbers, skipped, sampling, sensors)


class _Rows:
    """The blocks of a streamed scan: every row's line and time kept (``whole``), the rows
    handed to the sink with their times, ``slot / rate_hz`` as :func:`read_log` makes them."""

    def __init__(self, sink, rate_hz, capacity):
        self.sink, self.rate_hz, self.capacity, self.whole = sink, rate_hz, capacity, None

    def __call__(self, arrays):
        *values, lines, slots = arrays
        if self.whole is None:  # the scan's dtype of line numbers
            self.whole = _Store([lines.dtype, np.float64], self.capacity)
        rows = self.whole.take(len(lines))
        line, t_s = self.whole.arrays[0][rows], self.whole.arrays[1][rows]
        line[:] = lines
        t_s[:] = slots
        t_s /= self.rate_hz
        self.sink.write(t_s, values)

    def finish(self):
        """(line numbers, times) of every row."""
        if self.whole is None:
            return np.empty(0, np.int32), np.empty(0)
        return self.whole.finish()


def _checked_options(rate_hz, sensor_options):
    """The sensors of the options (:func:`.formats._sensor_options`); a bad rate refused."""
    if rate_hz is not None and not (np.isfinite(rate_hz) and rate_hz > 0):
        raise ValueError(f"rate_hz must be a positive number of Hz, got {rate_hz!r}")
    return _sensor_options(sensor_options)


def _sensor_names(sensors):
    return {role: (spec.name, fs) for role, (spec, fs) in sensors.items()}


def _sampling(path, t_s, rate_hz, line_numbers, timestamped, timing):
    try:
        return describe_sampling(
            t_s, rate_hz=rate_hz, line=line_numbers, timestamped=timestamped, **timing
        )
    except ValueError as e:
        raise ValueError(f"{path}: {e}") from None


def _attrs(path, format, line_numbers, skipped, sampling, sensors):
    """The ``attrs`` of a record read by :func:`read_log` or :func:`stream_log`."""
    return dict(
        path=path,
        format=format,
        line=np.asarray(line_numbers),
        skipped=skipped,
        sampling=sampling,
        rate_hz=sampling.nominal_rate_hz,
        gaps=sampling.gaps,
        wraps=sampling.wraps,
        sensors=_sensor_names(sensors),
    )


def _scan_file(path, format, columns, delimiter, comment, skip_rows, strict, progress, sensors,
               ahrs_analog, ahrs_accel_shift, start=None):  # fmt: skip
    """Open the input, refuse a binary file, and scan every line: the scan and the value fields
    (in the order of the scan's arrays). ``start(value_fields, capacity)``, if given, returns
    the sink of a streamed scan (:func:`stream_log`)."""
    fh, size = open_input(path)  # a regular file (or stdin for "-"), never a FIFO or device
    with fh:
        capacity = _count_lines(fh) if size is not None else 1 << 16
        chunks = line_chunks(fh, path, CHUNK_BYTES)
        first = next(chunks, [])
        if kind := binary_kind(first[0] if first else b""):
            raise LogFormatError(path, 1, "file", kind)
        head = [first]
        if format == "pololu-ahrs" and ahrs_analog is None:
            while not (line := _first_data_line(head, comment, skip_rows)) and head[-1]:
                head.append(next(chunks, []))
            ahrs_analog = line.find("AN:") >= 0
        fields = _fields_for(format, columns, ahrs_analog)
        value_fields = [f for f in fields if f.kind not in ("label", "skip")]
        scales = [_scale(f, format, sensors, ahrs_accel_shift) for f in value_fields]
        has_time = any(f.kind == "time" for f in fields)
        scan = _Scan(path, format, fields, delimiter, comment, skip_rows, strict, progress,
                     scales, slots=not has_time)  # fmt: skip
        sink = None if start is None else start(value_fields, capacity)
        scan.run((c for c in itertools.chain(head, chunks) if c), capacity, fh.tell, size, sink)
    return scan, value_fields


def _checked_times(path, time_field, t_raw, line_numbers, data, rate_hz, strict, skipped):
    """The time column unwrapped and checked (:class:`.timestamps._Timestamps`): strict mode
    raises at the first bad timestamp; lenient mode drops out-of-sequence samples from every
    column (added to ``skipped``). Returns the times, line numbers, columns and the timing
    arguments of :func:`~imulib.sampling.describe_sampling`."""
    times = _Timestamps(t_raw, time_field.name, line_numbers, rate_hz).check()
    if times.bad:
        if strict:
            number, reason = times.bad[0]
            raise LogFormatError(path, number, time_field.name, reason)
        skipped += [{"line": n, "field": time_field.name, "reason": r} for n, r in times.bad]
        skipped.sort(key=lambda s: s["line"])
    if times.breaks and strict:
        raise LogFormatError(path, times.breaks[0]["line"], time_field.name,
                             times.breaks[0]["reason"])  # fmt: skip
    t_s = times.t_s
    if times.dropped:  # memory: compacted in place, no second copy of the columns
        t_s, line_numbers = _drop(t_s, times.dropped), _drop(line_numbers, times.dropped)
        data = {k: _drop(v, times.dropped) for k, v in data.items()}
    timing = {"resolution_s": _RESOLUTION_S.get(time_field.name), "wraps": times.wraps,
              "breaks": times.breaks}  # fmt: skip
    return t_s, line_numbers, data, timing


def _scale(field, fmt, sensors, ahrs_accel_shift):
    """Factor from a value field's file value to SI; None for the time column (kept raw)."""
    if field.kind == "time":
        return None
    if field.role is None:
        return field.to_si
    spec, fs = sensors[field.role]
    # = counts_to_si(counts, spec, fs); the AHRS sketch prints accel counts >> shift, and a
    # power of two times the sensitivity rounds exactly as the shifted-back counts would.
    shift = 2**ahrs_accel_shift if fmt == "pololu-ahrs" and field.role == "accel" else 1
    return spec.sensitivity_si(fs) * shift


def _drop(a, dropped, block=1 << 20):
    """``a`` without the samples at the sorted indices ``dropped``, moved over its own front
    block by block (no full-size temporary, no mask of the record's length)."""
    n, start = 0, 0
    for end in [*dropped, a.size]:
        for s in range(start, end, block):
            e = min(s + block, end)
            a[n : n + e - s] = a[s:e]
            n += e - s
        start = end + 1
    return a[:n]


def _first_data_line(chunks, comment, skip_rows):
    number = 0
    for chunk in chunks:
        for raw in chunk:
            number += 1
            s = raw.decode("utf-8", errors="replace").strip()
            if number > skip_rows and s and not (comment and s.startswith(comment)):
                return s
    return ""
