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
pandas' C reader, anything else line by line, with the same rules either way (ASCII digits,
integers in count fields, a comment only on a line of its own), so memory is the output arrays
plus a constant.

(About 770 lines, over the project's ~500: the format descriptions, the chunked reader and the
timestamp checks are one pipeline from text to samples, and each part is private to it.)
"""

from __future__ import annotations

import codecs
import csv
import io
import itertools
import math
import os
import re
from dataclasses import dataclass

import numpy as np
import pandas as pd

from .errors import LogFormatError, quote
from .inputs import binary_kind, line_chunks, open_input
from .sampling import GAP_FACTOR, JUMP_FACTOR, describe_sampling
from .sensors import INT16_MAX, INT16_MIN, sensor
from .sensors import UNIT_TO_SI as _TO_SI
from .units import RAD_PER_DEG

__all__ = ["LogFormatError", "read_log", "FORMATS", "MILLIS_WRAP_MS", "MICROS_WRAP_US"]

#: Arduino ``millis()`` is an unsigned 32-bit counter: it wraps after 2³² ms ≈ 49.7 days.
MILLIS_WRAP_MS = 2**32

#: Arduino ``micros()`` is an unsigned 32-bit counter too: it wraps after 2³² µs ≈ 71.6 min.
MICROS_WRAP_US = 2**32


# --- format descriptions ---------------------------------------------------------------------

# Token templates of the Pololu sketches' Serial.print lines, after ":" is padded with a space.
# A lower-case name is a number field, anything else a literal label.
_TEMPLATES = {
    # lsm303-arduino examples/Serial (current): snprintf "A: %6d %6d %6d    M: %6d %6d %6d"
    "pololu": ("A:", "ax", "ay", "az", "M:", "mx", "my", "mz"),
    # lsm303-arduino examples/Serial (older): "A X: .. Y: .. Z: .. M X: .. Y: .. Z: .."
    "pololu-legacy": (
        "A", "X:", "ax", "Y:", "ay", "Z:", "az", "M", "X:", "mx", "Y:", "my", "Z:", "mz",
    ),
    # l3g-arduino examples/Serial: "G X: .. Y: .. Z: .."
    "pololu-gyro": ("G", "X:", "gx", "Y:", "gy", "Z:", "gz"),
}  # fmt: skip

#: Formats understood by :func:`read_log`.
FORMATS = ("pololu", "pololu-legacy", "pololu-gyro", "pololu-ahrs", "columns", "robot-mat")

# Recognised column names of the "columns" format: quantity+axis + "_" + unit of the file.
_COLUMN_RE = re.compile(r"^(?P<q>[agm])(?P<axis>[xyz])_(?P<unit>counts|mps2|g|rads|dps|T|gauss)$")
# Divisors from the file's time unit to seconds (division keeps ms values exactly rounded).
_TIME_UNITS = {"t_ms": 1e3, "t_us": 1e6, "t_s": 1.0}
_SI_NAME = {"a": "mps2", "g": "rads", "m": "T"}
_ROLE = {"a": "accel", "g": "gyro", "m": "mag"}

_DEFAULT_SENSORS = {
    "accel": "LSM303D-accel",
    "gyro": "L3GD20H-gyro",
    "mag": "LSM303D-mag",
}


@dataclass(frozen=True)
class _Field:
    name: str  # column in the file, e.g. "ax_counts", "t_ms", "roll_deg"
    out: str | None  # output column, e.g. "ax_mps2"; None for a label or an ignored column
    kind: str  # "int16" (raw counts), "float", "time", "label", "skip"
    role: str | None = None  # "accel", "gyro", "mag" for raw counts
    to_si: float = 1.0  # factor from the file's unit to SI for physical values


def _sensor_options(options):
    """Split **sensor_options into per-role (sensor name, full scale)."""
    known = {f"{r}{s}" for r in _DEFAULT_SENSORS for s in ("", "_full_scale")}
    unknown = set(options) - known
    if unknown:
        raise TypeError(
            f"unknown option(s) {sorted(unknown)}; sensor options are "
            "accel, accel_full_scale, gyro, gyro_full_scale, mag, mag_full_scale"
        )
    out = {}
    for role, default in _DEFAULT_SENSORS.items():
        spec = sensor(options.get(role, default))
        fs = options.get(f"{role}_full_scale", spec.default_full_scale)
        spec.sensitivity_si(fs)  # validates the full scale now, not at the first sample
        out[role] = (spec, fs)
    return out


def _fields_for(fmt, columns, ahrs_analog):
    if fmt in _TEMPLATES:
        fields = []
        for tok in _TEMPLATES[fmt]:
            if tok.islower():
                fields.append(_counts_field(tok, tok[0], tok[1]))
            else:
                fields.append(_Field(tok, None, "label"))
        return fields
    if fmt == "pololu-ahrs":
        fields = [_Field("!ANG:", None, "label")]
        angles = ("roll", "pitch", "yaw")
        fields += [_Field(f"{a}_deg", f"{a}_rad", "float", to_si=RAD_PER_DEG) for a in angles]
        if ahrs_analog:
            fields.append(_Field("AN:", None, "label"))
            fields += [_counts_field(f"g{a}", "g", a) for a in "xyz"]
            fields += [_counts_field(f"a{a}", "a", a) for a in "xyz"]
            # The sketch prints the magnetometer after its own calibration (unitless).
            fields += [_Field(f"m{a}_cal", f"m{a}_cal", "float") for a in "xyz"]
        return fields
    if fmt == "columns":
        if not columns:
            raise ValueError('format "columns" needs columns=[...] naming every column of the file')
        fields, seen, time_cols = [], set(), []
        for name in columns:
            if not isinstance(name, str) or not name or name != name.strip():
                raise ValueError(
                    f"column name {name!r}: names may not be empty or carry spaces "
                    '("t_ms, ax_counts" with a space after the comma?)'
                )
            if name in seen and name != "_":
                raise ValueError(f"column name {name!r} given twice")
            seen.add(name)
            if name == "_":
                fields.append(_Field(name, None, "skip"))
            elif name in _TIME_UNITS:
                time_cols.append(name)
                fields.append(_Field(name, "t_s", "time"))
            elif m := _COLUMN_RE.match(name):
                q, axis, unit = m["q"], m["axis"], m["unit"]
                if unit == "counts":
                    fields.append(_counts_field(name, q, axis))
                else:
                    out = f"{q}{axis}_{_SI_NAME[q]}"
                    fields.append(_Field(name, out, "float", to_si=_TO_SI[unit]))
            else:
                fields.append(_Field(name, name, "float"))  # passed through unchanged
        if len(time_cols) > 1:
            raise ValueError(f"more than one time column: {time_cols}")
        return fields
    raise ValueError(f"unknown log format {fmt!r}; known: {', '.join(FORMATS)}")


def _counts_field(name, quantity, axis):
    return _Field(name, f"{quantity}{axis}_{_SI_NAME[quantity]}", "int16", role=_ROLE[quantity])


def _tokens(fmt, text, delimiter):
    if fmt == "pololu-ahrs":
        return text.replace(":", ":,").split(",")
    if fmt == "columns":
        return text.split(delimiter) if delimiter else text.split()
    return text.replace(":", ": ").split()


# ASCII only: Python's int()/float() also take "1_20", Arabic-Indic and full-width digits.
_INT_RE = re.compile(r"[+-]?[0-9]+\Z")
_FLOAT_RE = re.compile(r"[+-]?(?:[0-9]+\.?[0-9]*|\.[0-9]+)(?:[eE][+-]?[0-9]+)?\Z")
_NON_FINITE = {"nan", "+nan", "-nan", "inf", "+inf", "-inf", "infinity", "+infinity", "-infinity"}


def _parse_line(fields, tokens):
    """Parse one line's tokens; return values (in the file's units) or raise (field, reason)."""
    values = []
    n_expected = len(fields)
    for i, f in enumerate(fields):
        if i >= len(tokens):
            raise _Bad(f.name, f"missing (expected {n_expected} fields, got {len(tokens)})")
        tok = tokens[i].strip()
        if f.kind == "label":
            if tok != f.name:
                raise _Bad(f.name, f"expected label {f.name!r}, found {quote(tok)}")
            continue
        if f.kind == "skip":
            continue
        if f.kind == "int16":
            if not _INT_RE.match(tok):
                raise _Bad(f.name, f"not an integer (ASCII digits): {quote(tok)}")
            v = int(tok)
            if not INT16_MIN <= v <= INT16_MAX:
                raise _Bad(f.name, f"value {v} outside the int16 range of a sensor register")
        else:
            if not _FLOAT_RE.match(tok):
                what = "a finite number" if tok.lower() in _NON_FINITE else "a number"
                raise _Bad(f.name, f"not {what} (ASCII digits): {quote(tok)}")
            v = float(tok)
            if not math.isfinite(v * f.to_si):
                raise _Bad(f.name, _overflow(tok, f))
        values.append(v)
    if len(tokens) > n_expected:
        raise _Bad("line", f"expected {n_expected} fields, got {len(tokens)}")
    return values


def _overflow(tok, f):
    if np.isfinite(float(tok)):
        return (f"value {quote(tok)} overflows float64 when converted to SI "
                f"(x {f.to_si:g}): not a physical value")  # fmt: skip
    return f"value {quote(tok)} overflows float64 (larger than 1.8e308): not a finite number"


class _Bad(Exception):
    def __init__(self, field, reason):
        self.field, self.reason = field, reason


# --- reading, one chunk of lines at a time -----------------------------------------------------

#: Bytes read per chunk: memory stays bounded by the output arrays, whatever the file size.
CHUNK_BYTES = 1 << 21

# A chunk that the fast path refuses is split until it has this many lines, then parsed by line.
_SLOW_LINES = 1000

# An unterminated last line is compared with this many lines before it (the cut check).
_CUT_REFERENCE_LINES = 200


class _Store:
    """Output columns preallocated for every line of the file, filled chunk by chunk.

    The capacity is the file's line count (a first pass counts them), so the arrays never
    grow; standard input, whose length is unknown, grows them by half when full. ``finish``
    shrinks them to the rows filled (in place).
    """

    def __init__(self, dtypes, capacity):
        self.arrays = [np.empty(capacity, dt) for dt in dtypes]
        self.n = 0

    def take(self, k):
        """The slice of the next k rows (grown if needed); the caller fills every array."""
        need = self.n + k
        if need > self.arrays[0].size:
            for a in self.arrays:
                a.resize(max(need, a.size + a.size // 2 + 1024), refcheck=False)
        rows, self.n = slice(self.n, need), need
        return rows

    def finish(self):
        for a in self.arrays:
            a.resize(self.n, refcheck=False)
        return self.arrays


def _count_lines(fh):
    """Upper bound of the number of lines of a seekable file (a pass of 1 MB reads)."""
    newlines = returns = 0
    while block := fh.read(1 << 20):
        newlines += block.count(b"\n")
        returns += block.count(b"\r")
    fh.seek(0)
    return (newlines or returns) + 1


class _Scan:
    """The values of every good line, in SI, written into preallocated output columns.

    ``scales[j]`` is the factor from value field j's file value to SI (None: kept as read, the
    time column). ``slots``: also keep every line's sample slot (for formats without time).
    """

    def __init__(self, path, fmt, fields, delimiter, comment, skip_rows, strict, progress,
                 scales, slots):  # fmt: skip
        self.path, self.fmt, self.fields = path, fmt, fields
        self.delimiter, self.comment, self.skip_rows = delimiter, comment, skip_rows
        self.comment_bytes = comment.encode("utf-8") if comment else None
        self.strict, self.progress = strict, progress
        self.value_fields = [f for f in fields if f.kind not in ("label", "skip")]
        self.scales, self.keep_slots = scales, slots
        self.bad = []
        self.slot = 0  # every non-blank, non-comment data line is one sample slot

    def run(self, chunks, capacity, tell=None, size=None):
        index = np.int32 if capacity < 2**31 else np.int64  # line numbers: memory
        dtypes = [np.float64] * len(self.value_fields) + [index]
        self.store = _Store(dtypes + [np.float64] * self.keep_slots, capacity)
        number = 0  # lines consumed so far
        recent = []  # the last lines before the current chunk (for the cut check)
        for chunk in chunks:
            if number == 0 and chunk[0].startswith(codecs.BOM_UTF8):
                chunk[0] = chunk[0][len(codecs.BOM_UTF8) :]  # an encoding mark, not data
            first = number + 1
            number += len(chunk)
            if first <= self.skip_rows:
                drop = min(self.skip_rows - first + 1, len(chunk))
                chunk, first = chunk[drop:], first + drop
            last_line = None
            if chunk and not chunk[-1].endswith(b"\n"):
                last_line = chunk.pop()
            if chunk:
                self._parse(chunk, first)
            if last_line is not None:
                self._last_line(last_line, first + len(chunk), recent + chunk)
            recent = (recent + chunk)[-_CUT_REFERENCE_LINES:]
            if self.progress is not None and size:
                self.progress(min(tell() / size, 1.0))
        return self

    def arrays(self):
        """(line numbers, slots or None, one SI array per value field)."""
        arrays = self.store.finish()
        k = len(self.value_fields)
        return arrays[k], (arrays[k + 1] if self.keep_slots else None), arrays[:k]

    def _parse(self, chunk, first):
        """Fast path if it can; else eighths of the chunk again, the line parser at the end
        (a log with a few bad lines is still parsed mostly by the fast path)."""
        if self._fast(chunk, first):
            return
        if len(chunk) <= _SLOW_LINES:
            self._slow(chunk, first)
            return
        step = -(-len(chunk) // 8)
        for k in range(0, len(chunk), step):
            self._parse(chunk[k : k + step], first + k)

    def _fast(self, chunk, first):
        """Parse a chunk of plain data lines with pandas' C reader; False if anything is odd.

        Only a chunk of ASCII lines without a comment character, every line a data line with
        the right fields and values the line parser would accept, takes this path; anything
        else goes to the line parser, which names the line. Both accept exactly the same text
        (tests/test_reader_reliability.py feeds the same lines to both).
        """
        data = b"".join(chunk)
        if not data.isascii() or (self.comment and self.comment_bytes in data):
            return False
        sep = self.delimiter or r"\s+"
        if self.fmt in _TEMPLATES:
            data, sep = data.replace(b":", b": "), r"\s+"
        elif self.fmt == "pololu-ahrs":
            data, sep = data.replace(b":", b":,"), ","
        # Numbers are parsed here exactly as by the line parser: integers by pandas (exact),
        # other numbers by its float parser, correctly rounded in pandas 3 (the value float()
        # gives; tests/test_reader_reliability.py checks hard cases). Anything that is not a
        # number, or not finite, is left to the line parser, which names it.
        try:
            frame = pd.read_csv(
                io.BytesIO(data), sep=sep, header=None, engine="c", na_filter=False,
                quoting=csv.QUOTE_NONE, skip_blank_lines=False,
                skipinitialspace=sep != r"\s+", low_memory=False,
            )  # fmt: skip
        except (ValueError, pd.errors.ParserError, pd.errors.EmptyDataError):
            return False
        if frame.shape != (len(chunk), len(self.fields)):
            return False
        values = []
        for j, f in enumerate(self.fields):
            col = frame[j]
            if f.kind == "skip":
                continue
            if f.kind == "label":
                if not pd.api.types.is_string_dtype(col.dtype) or not (col == f.name).all():
                    return False
            elif f.kind == "int16":
                if col.dtype.kind != "i" or col.min() < INT16_MIN or col.max() > INT16_MAX:
                    return False
                values.append(col.to_numpy())
            else:
                if col.dtype.kind not in "iuf":
                    return False
                v = col.to_numpy(np.float64)  # an int64 rounds to float64 as float(text) does
                # nan, inf, 1e999 (inf) and 1e308 g (inf in m/s²): the line parser names them.
                with np.errstate(over="ignore"):
                    if not np.isfinite(v * f.to_si if f.to_si != 1.0 else v).all():
                        return False
                values.append(v)
        n = len(chunk)
        self._append(values, np.arange(first, first + n), np.arange(self.slot, self.slot + n))
        self.slot += n
        return True

    def _slow(self, chunk, first):
        rows, lines, slots = [], [], []
        for number, raw in enumerate(chunk, start=first):
            tokens = self._data_tokens(raw, number)
            if tokens is None:
                continue
            slot, self.slot = self.slot, self.slot + 1
            try:
                rows.append(_parse_line(self.fields, tokens))
            except _Bad as e:
                self._bad(number, e.field, e.reason)
                continue
            lines.append(number)
            slots.append(slot)
        self._append_rows(rows, lines, slots)

    def _split(self, raw):
        """("skip" | "bad" | "data", tokens) of one raw line, without side effects.

        A comment line is not data whatever its bytes (a Latin-1 "°" in a comment is fine);
        a data line must be UTF-8.
        """
        if self.comment_bytes and raw.strip().startswith(self.comment_bytes):
            return "skip", None
        try:
            line = raw.decode("utf-8")
        except UnicodeDecodeError:
            stripped = raw.decode("utf-8", "replace").strip()
            return ("skip" if not stripped else "bad"), None
        stripped = line.strip()
        if not stripped or (self.comment and stripped.startswith(self.comment)):
            return "skip", None
        return "data", _tokens(self.fmt, stripped, self.delimiter)

    def _data_tokens(self, raw, number):
        """The tokens of a data line; None for a blank or comment line; bad text is reported."""
        kind, tokens = self._split(raw)
        if kind == "bad":
            self.slot += 1
            self._bad(number, "line", "bytes that are not UTF-8 text (serial noise?)")
        return tokens

    def _last_line(self, raw, number, before):
        """A final line without a newline: the same rules, and a check that it was not cut.

        A line cut short loses fields (reported as missing) or the end of its last number:
        ``-400`` becomes ``-4``. So the last field must be at least as long as in every one of
        the (up to 200) data lines before it; a single-line file cannot be checked.
        """
        tokens = self._data_tokens(raw, number)
        if tokens is None:
            return
        slot, self.slot = self.slot, self.slot + 1
        prefix = "truncated last line (no newline at end of file)"
        try:
            row = _parse_line(self.fields, tokens)
        except _Bad as e:
            self._bad(number, e.field, f"{prefix}: {e.reason}")
            return
        lengths = []
        for line in before:
            kind, other = self._split(line)
            if kind == "data" and len(other) == len(tokens):
                lengths.append(len(other[-1].strip()))
        cut = tokens[-1].strip()
        if lengths and len(cut) < min(lengths):
            self._bad(
                number, self.fields[-1].name,
                f"{prefix}: its last field is {quote(cut)}, {len(cut)} character(s), but at "
                f"least {min(lengths)} in each of the {len(lengths)} data lines before it: the "
                "line looks cut short",
            )  # fmt: skip
            return
        self._append_rows([row], [number], [slot])

    def _append_rows(self, rows, lines, slots):
        if not rows:
            return
        arr = np.array(rows, dtype=np.float64)
        self._append(list(arr.T), np.array(lines), np.array(slots))

    def _append(self, values, lines, slots):
        """Write one block of rows into the output columns, converted to SI."""
        rows = self.store.take(len(lines))
        out = self.store.arrays
        for j, (v, scale) in enumerate(zip(values, self.scales, strict=True)):
            out[j][rows] = v
            if scale is not None and scale != 1.0:
                out[j][rows] *= scale
        k = len(values)
        out[k][rows] = lines
        if self.keep_slots:
            out[k + 1][rows] = slots

    def _bad(self, number, field, reason):
        self.bad.append((number, field, reason))
        if self.strict:
            raise LogFormatError(self.path, number, field, reason)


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
        from .robot_mat import read_robot_mat

        return read_robot_mat(path, strict=strict, rate_hz=rate_hz, **sensor_options)
    if rate_hz is not None and not (np.isfinite(rate_hz) and rate_hz > 0):
        raise ValueError(f"rate_hz must be a positive number of Hz, got {rate_hz!r}")
    sensors = _sensor_options(sensor_options)
    path = os.fspath(path)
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
        scan.run((c for c in itertools.chain(head, chunks) if c), capacity, fh.tell, size)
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
        if not times.keep.all():  # memory: compacted in place, no second copy of the columns
            t_s, line_numbers = _compact(t_s, times.keep), _compact(line_numbers, times.keep)
            data = {k: _compact(v, times.keep) for k, v in data.items()}
        resolution = _RESOLUTION_S.get(time_field.name)
        wraps, breaks = times.wraps, times.breaks
    else:
        if rate_hz is None:
            raise ValueError(
                f"{path}: format {format!r} has no timestamps; give the nominal sample rate "
                "rate_hz= (e.g. 10 for the Pololu Serial examples' 100 ms delay)"
            )
        t_s, resolution, wraps, breaks = slots, 0.0, [], []
        t_s /= rate_hz  # in place: the slots become the times
    try:
        sampling = describe_sampling(
            t_s, rate_hz=rate_hz, line=line_numbers, wraps=wraps, breaks=breaks,
            timestamped=time_field is not None, resolution_s=resolution,
        )  # fmt: skip
    except ValueError as e:
        raise ValueError(f"{path}: {e}") from None

    df = pd.DataFrame({"t_s": t_s, **data}, copy=False)  # no second copy of a large log
    df.attrs.update(
        path=path,
        format=format,
        line=np.asarray(line_numbers),
        skipped=skipped,
        sampling=sampling,
        rate_hz=sampling.nominal_rate_hz,
        gaps=sampling.gaps,
        wraps=sampling.wraps,
        sensors={role: (spec.name, fs) for role, (spec, fs) in sensors.items()},
    )
    return df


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


def _compact(a, keep, block=1 << 20):
    """``a[keep]`` written over the front of ``a`` block by block (no full-size temporary)."""
    n = 0
    for s in range(0, a.size, block):
        part = a[s : s + block][keep[s : s + block]]
        a[n : n + part.size] = part
        n += part.size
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


# Counter widths (in the column's own unit) and clock resolutions (s) of the time columns.
_COUNTER_WIDTH = {"t_ms": MILLIS_WRAP_MS, "t_us": MICROS_WRAP_US}
_RESOLUTION_S = {"t_ms": 1e-3, "t_us": 1e-6}


class _Timestamps:
    """Unwrap counter overflows and sort out timestamps that are out of sequence."""

    def __init__(self, t_raw, name, line_numbers, rate_hz):
        self.name, self.lines = name, line_numbers
        self.per_second = _TIME_UNITS[name]
        self.width = _COUNTER_WIDTH.get(name)
        self.t = t = np.asarray(t_raw, dtype=np.float64)  # unwrapped and converted in place
        if rate_hz is not None:
            self.nominal = self.per_second / rate_hz
        else:  # the median of at most ~100,000 evenly spread steps (as describe_sampling's)
            k = t.size // 100_000 + 1
            sample = t[1:][::k] - t[:-1][::k]
            forward = sample[sample > 0]
            self.nominal = float(np.median(forward)) if forward.size else 1.0
        # Samples faster than the clock ticks repeat its value: that is data, not an error.
        self.repeats_ok = self.width is not None and self.nominal <= 1.0
        self.limit = GAP_FACTOR * max(self.nominal, 1.0 if self.width else 0.0)
        # A forward jump no gap of this clock can make: past the counter's range (the counter
        # would have wrapped), or JUMP_FACTOR times the span the record's samples cover.
        self.span = t.size * max(self.nominal, 1.0 if self.width else 0.0)
        self.jump = min(JUMP_FACTOR * self.span, self.width or np.inf)
        self.keep = np.ones(t.size, dtype=bool)
        self.wraps, self.bad, self.breaks = [], [], []

    def _steps_within(self, limit, block=1 << 18):
        """Bool mask of the steps that are ahead and at most ``limit`` (no array of steps)."""
        t = self.t
        mask = np.empty(max(t.size - 1, 0), dtype=bool)
        for s in range(0, mask.size, block):
            step = np.diff(t[s : s + block + 1])
            ok = step > 0
            if self.repeats_ok:
                ok |= step == 0
            ok &= step <= limit
            mask[s : s + block] = ok
        return mask

    def _ahead(self, step):
        return step > 0 or (step == 0 and self.repeats_ok)

    def check(self):
        t, n = self.t, self.t.size
        if self._steps_within(self.jump).all():
            t /= self.per_second
            self.t_s = t
            return self
        plain = self._steps_within(self.limit)  # an ordinary step: ahead, not a gap (or spike)
        look = np.flatnonzero(~plain) + 1  # the samples whose step needs a closer look
        out = t  # in place: sample i is written only after t[i] and t[i + 1] were read
        offset, last = 0.0, t[0]  # offset: added by the wraps and breaks so far
        i, kept = 1, True  # kept: sample i - 1 was accepted (last = t[i - 1] + offset)
        while i < n:
            if kept and plain[i - 1]:  # a run of ordinary steps, accepted as they are
                k = np.searchsorted(look, i)
                j = int(look[k]) if k < look.size else n
                out[i:j] = t[i:j] + offset
                last, i = out[j - 1], j
                continue
            v = t[i] + offset
            d = v - last
            nxt = t[i + 1] + offset if i + 1 < n else None
            kept = True
            if self._ahead(d):
                # A forward spike: the next line returns to the sequence before this one.
                if (
                    d > self.limit
                    and nxt is not None
                    and nxt < v
                    and self._ahead(nxt - last)
                    and (nxt - last <= 2 * self.limit)
                ):
                    kept = self._out_of_sequence(i, f"timestamp {_num(t[i])} jumps ahead by "
                                                    f"{d / self.per_second:.6g} s and the next "
                                                    f"line comes back to {_num(t[i + 1])}: out "
                                                    "of sequence")  # fmt: skip
                elif d > self.jump:
                    offset, last = self._break(out, i, v, last, offset, (
                        f"timestamp {_num(t[i])} jumps ahead by {d / self.per_second:.6g} s, "
                        f"{self._jump_reason(d)}: not a gap of this clock"))  # fmt: skip
                else:
                    out[i] = last = v
            elif (
                self.width is not None
                and d + self.width <= self.limit
                and (self._ahead(d + self.width))
            ):
                offset += self.width
                out[i] = last = v + self.width
                self.wraps.append(int(self.lines[i]))
            else:
                what = "repeated" if d == 0 else "decreasing"
                reason = f"{what} timestamp {_num(t[i])} after {_num(last - offset)}"
                if self.width is not None and d < 0:
                    reason += " (not a counter wrap, which drops by about 2^32)"
                if nxt is not None and self._ahead(nxt - last):
                    kept = self._out_of_sequence(i, reason)
                else:
                    # The clock carries on from the new value (a reset?).
                    offset, last = self._break(out, i, v, last, offset,
                                               f"{reason}, and the clock carries on from there "
                                               "(reset?)")  # fmt: skip
            i += 1
        out /= self.per_second
        self.t_s = out
        return self

    def _jump_reason(self, d):
        unit = self.name.removeprefix("t_")
        if self.width is not None and d > self.width:
            days = self.width / self.per_second / 86400
            return (f"more than the counter's range (2^32 {unit}, {days:.3g} days: the counter "
                    "would have wrapped)")  # fmt: skip
        return (f"more than {JUMP_FACTOR:g} times the {self.t.size} samples' span "
                f"({self.span / self.per_second:.6g} s)")  # fmt: skip

    def _break(self, out, i, v, last, offset, reason):
        """A time break of unknown length at sample i: the next segment is placed one nominal
        interval later (reported); returns the new (offset, last)."""
        placed = last + self.nominal
        out[i] = placed
        self.breaks.append({
            "line": int(self.lines[i]), "t_s": float(placed / self.per_second),
            "reason": f"{reason}: a time break of unknown length; the next segment is placed "
                      "one nominal interval later",
        })  # fmt: skip
        return offset + placed - v, placed

    def _out_of_sequence(self, i, reason):
        """Drop sample i (reported); returns False: it is not kept."""
        self.keep[i] = False
        self.bad.append((int(self.lines[i]), reason))
        return False


def _num(x):
    """A timestamp as it was written: integers without a decimal point."""
    x = float(x)
    return str(int(x)) if x.is_integer() and abs(x) < 2**63 else repr(x)
