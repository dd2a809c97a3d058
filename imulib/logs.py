"""Read IMU logs (Arduino serial prints and column tables) into SI DataFrames.

:func:`read_log` is the one entry point. It knows the formats printed by Pololu's
Arduino example sketches for the MinIMU-9 boards (thesis §3.1) and whitespace/CSV
tables such as the real recording of chapter 1. Every format is decoded the same
way: raw counts → SI through :mod:`imulib.sensors`, a time column ``t_s``, and
columns named quantity + axis + unit (``ax_mps2``, ``gx_rads``, ``mx_T``).

Bad input is never skipped or changed silently. In strict mode (the default) the
first bad line raises :class:`LogFormatError` naming the file, the 1-based line and
the field. In lenient mode (``strict=False``) bad lines are skipped and listed in
``df.attrs["skipped"]``. Timing irregularities that are not errors (dropped samples,
a ``millis()`` wrap-around) are always reported in ``df.attrs["gaps"]`` and
``df.attrs["wraps"]``.
"""

from __future__ import annotations

import io
import os
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from .sensors import INT16_MAX, INT16_MIN, counts_to_si, sensor
from .units import RAD_PER_DEG, STANDARD_GRAVITY_MPS2, TESLA_PER_GAUSS

__all__ = ["LogFormatError", "read_log", "FORMATS", "MILLIS_WRAP_MS"]

#: Arduino ``millis()`` is an unsigned 32-bit counter: it wraps after 2³² ms ≈ 49.7 days.
MILLIS_WRAP_MS = 2**32

#: A sample interval longer than this many nominal intervals counts as a gap.
GAP_FACTOR = 1.5


class LogFormatError(ValueError):
    """A log line that does not match its format.

    Attributes
    ----------
    path : str
        The file.
    line : int
        1-based line number.
    field : str
        The field that is wrong (a column name, a label such as ``"M:"``, or ``"line"``
        for the line as a whole).
    reason : str
        What is wrong with it.
    """

    def __init__(self, path, line: int, field: str, reason: str):
        self.path, self.line, self.field, self.reason = str(path), int(line), str(field), reason
        super().__init__(f"{self.path}, line {self.line}, field {self.field!r}: {reason}")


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
FORMATS = ("pololu", "pololu-legacy", "pololu-gyro", "pololu-ahrs", "columns")

# Recognised column names of the "columns" format: quantity+axis + "_" + unit of the file.
_COLUMN_RE = re.compile(r"^(?P<q>[agm])(?P<axis>[xyz])_(?P<unit>counts|mps2|g|rads|dps|T|gauss)$")
# Divisors from the file's time unit to seconds (division keeps ms values exactly rounded).
_TIME_UNITS = {"t_ms": 1e3, "t_us": 1e6, "t_s": 1.0}
_SI_NAME = {"a": "mps2", "g": "rads", "m": "T"}
_TO_SI = {
    "mps2": 1.0,
    "g": STANDARD_GRAVITY_MPS2,
    "rads": 1.0,
    "dps": RAD_PER_DEG,
    "T": 1.0,
    "gauss": TESLA_PER_GAUSS,
}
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


def _parse_line(fields, tokens):
    """Parse one line's tokens; return values or raise (field, reason)."""
    values = []
    n_expected = len(fields)
    for i, f in enumerate(fields):
        if i >= len(tokens):
            raise _Bad(f.name, f"missing (expected {n_expected} fields, got {len(tokens)})")
        tok = tokens[i].strip()
        if f.kind == "label":
            if tok != f.name:
                raise _Bad(f.name, f"expected label {f.name!r}, found {tok!r}")
            continue
        if f.kind == "skip":
            continue
        if f.kind == "int16":
            try:
                v = int(tok)
            except ValueError:
                raise _Bad(f.name, f"not an integer: {tok!r}") from None
            if not INT16_MIN <= v <= INT16_MAX:
                raise _Bad(f.name, f"value {v} outside the int16 range of a sensor register")
        else:
            try:
                v = float(tok)
            except ValueError:
                raise _Bad(f.name, f"not a number: {tok!r}") from None
            if not np.isfinite(v):
                raise _Bad(f.name, f"not a finite number: {tok!r}")
        values.append(v)
    if len(tokens) > n_expected:
        raise _Bad("line", f"expected {n_expected} fields, got {len(tokens)}")
    return values


class _Bad(Exception):
    def __init__(self, field, reason):
        self.field, self.reason = field, reason


def _read_rows(path, fmt, fields, delimiter, comment, skip_rows):
    """Parse the file line by line: (line numbers, rows, skipped-with-reasons)."""
    raw = Path(path).read_bytes()
    text = raw.decode("utf-8", errors="replace")
    lines = text.split("\n")
    ends_with_newline = text.endswith("\n")
    if ends_with_newline:
        lines.pop()
    line_numbers, rows, bad = [], [], []
    for number, line in enumerate(lines, start=1):
        if number <= skip_rows:
            continue
        stripped = line.strip()
        if not stripped or (comment and stripped.startswith(comment)):
            continue
        try:
            if "\ufffd" in line:
                raise _Bad("line", "bytes that are not UTF-8 text (serial noise?)")
            rows.append(_parse_line(fields, _tokens(fmt, stripped, delimiter)))
            line_numbers.append(number)
        except _Bad as e:
            reason = e.reason
            if number == len(lines) and not ends_with_newline:
                reason = f"truncated last line (no newline at end of file): {reason}"
            bad.append((number, e.field, reason))
    return np.asarray(line_numbers), rows, bad


def _fast_columns(path, fields, delimiter, comment, skip_rows):
    """Whole-file parse with pandas' C reader; None if anything looks irregular.

    Only a file whose every line after ``skip_rows`` is a data line, ending in a newline, takes
    this path: then row i is line ``skip_rows + 1 + i``, which the timestamp checks report.
    Anything else (comments, blank lines, a possibly truncated last line, a bad field) goes to
    the line parser, which names the line.
    """
    raw = Path(path).read_bytes()
    if not raw.endswith(b"\n"):
        return None
    try:
        frame = pd.read_csv(
            io.BytesIO(raw),
            sep=delimiter if delimiter else r"\s+",
            header=None,
            comment=comment,
            skiprows=skip_rows,
            engine="c",
            dtype=np.float64,
            skip_blank_lines=True,
        )
    except (ValueError, pd.errors.ParserError):
        return None
    arr = frame.to_numpy()
    if arr.shape[1] != len(fields) or not np.isfinite(arr).all():
        return None
    for j, f in enumerate(fields):
        col = arr[:, j]
        if f.kind == "int16" and (
            (col != np.rint(col)).any() or col.min() < INT16_MIN or col.max() > INT16_MAX
        ):
            return None
    if raw.count(b"\n") != arr.shape[0] + skip_rows:
        return None
    return np.arange(skip_rows + 1, skip_rows + 1 + arr.shape[0]), arr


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
    **sensor_options,
) -> pd.DataFrame:
    """Read an IMU log into a DataFrame in SI units.

    Parameters
    ----------
    path : str or path-like
        The log file.
    format : {"pololu", "pololu-legacy", "pololu-gyro", "pololu-ahrs", "columns"}
        ``"pololu"``: ``A: %6d %6d %6d    M: %6d %6d %6d`` (lsm303-arduino ``Serial``);
        ``"pololu-legacy"``: ``A X: .. Y: .. Z: .. M X: .. Y: .. Z: ..`` (its older version);
        ``"pololu-gyro"``: ``G X: .. Y: .. Z: ..`` (l3g-arduino ``Serial``);
        ``"pololu-ahrs"``: ``!ANG:roll,pitch,yaw`` in degrees, optionally followed by
        ``,AN:`` six raw values (gyro x y z, accel x y z) and three calibrated
        magnetometer values (MinIMU-9 AHRS sketch);
        ``"columns"``: a whitespace (or ``delimiter``-separated) table, one column name per
        file column in ``columns``.
    rate_hz : float, optional
        Nominal sample rate, Hz. Required when the log has no timestamps (then
        ``t_s = i / rate_hz``); with timestamps it sets the nominal interval for gap detection.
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
        Lines starting with this are not data (default ``"#"``). Blank lines are not data.
    skip_rows : int
        Number of leading lines to ignore (a header).
    ahrs_analog : bool, optional
        Whether ``"pololu-ahrs"`` lines carry the ``,AN:`` block; detected from the first
        data line when omitted.
    ahrs_accel_shift : int
        The AHRS sketch right-shifts accelerometer readings by this many bits before
        printing them; they are shifted back to register counts.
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
        row, an array), ``skipped``, ``gaps`` (``{"line", "dt_s"}`` for intervals longer
        than 1.5 nominal ones), ``wraps`` (lines where ``millis()`` wrapped and was unwrapped),
        ``rate_hz`` and ``sensors``.

    Raises
    ------
    LogFormatError
        Strict mode: a non-numeric field, a wrong number of fields, a count outside int16,
        a truncated last line, a repeated or decreasing timestamp.
    ValueError
        No ``rate_hz`` for a log without timestamps; unknown format; no data lines.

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
    if rate_hz is not None and not (np.isfinite(rate_hz) and rate_hz > 0):
        raise ValueError(f"rate_hz must be a positive number of Hz, got {rate_hz!r}")
    sensors = _sensor_options(sensor_options)
    path = os.fspath(path)
    if not os.path.exists(path):
        raise FileNotFoundError(f"log file not found: {path}")
    if format == "pololu-ahrs" and ahrs_analog is None:
        ahrs_analog = _first_data_line(path, comment, skip_rows).find("AN:") >= 0
    fields = _fields_for(format, columns, ahrs_analog)
    value_fields = [f for f in fields if f.kind not in ("label", "skip")]

    parsed = None
    if format == "columns":
        parsed = _fast_columns(path, fields, delimiter, comment, skip_rows)
        if parsed is not None:
            keep = [j for j, f in enumerate(fields) if f.kind != "skip"]
            parsed = (parsed[0], parsed[1][:, keep], [])
    if parsed is None:
        line_numbers, rows, bad = _read_rows(path, format, fields, delimiter, comment, skip_rows)
        if bad and strict:
            number, field, reason = bad[0]
            raise LogFormatError(path, number, field, reason)
        arr = np.array(rows, dtype=np.float64).reshape(len(rows), len(value_fields))
        parsed = (line_numbers, arr, bad)
    line_numbers, arr, bad = parsed
    skipped = [{"line": n, "field": f, "reason": r} for n, f, r in bad]

    if arr.shape[0] == 0:
        raise ValueError(f"{path}: no data lines in format {format!r}")

    data, time_field = {}, None
    for j, f in enumerate(value_fields):
        col = arr[:, j]
        if f.kind == "time":
            time_field = f
        elif f.role is not None:
            spec, fs = sensors[f.role]
            if format == "pololu-ahrs" and f.role == "accel":
                col = col * 2**ahrs_accel_shift
            data[f.out] = counts_to_si(col, spec, fs)
        else:
            data[f.out] = col * f.to_si

    wraps, gaps = [], []
    if time_field is not None:
        t_raw = arr[:, value_fields.index(time_field)]
        t_s, wraps, order_bad = _unwrap_and_check(t_raw, time_field.name, line_numbers)
        if order_bad:
            if strict:
                number, reason = order_bad[0]
                raise LogFormatError(path, number, time_field.name, reason)
            drop = {n for n, _ in order_bad}
            keep = np.array([n not in drop for n in line_numbers])
            skipped += [{"line": n, "field": time_field.name, "reason": r} for n, r in order_bad]
            skipped.sort(key=lambda s: s["line"])
            t_s, line_numbers = t_s[keep], line_numbers[keep]
            data = {k: v[keep] for k, v in data.items()}
        gaps = _gaps(t_s, line_numbers, rate_hz)
    else:
        if rate_hz is None:
            raise ValueError(
                f"{path}: format {format!r} has no timestamps; give the nominal sample rate "
                "rate_hz= (e.g. 10 for the Pololu Serial examples' 100 ms delay)"
            )
        t_s = np.arange(arr.shape[0]) / rate_hz

    df = pd.DataFrame({"t_s": t_s, **data})
    df.attrs.update(
        path=path,
        format=format,
        line=np.asarray(line_numbers),
        skipped=skipped,
        gaps=gaps,
        wraps=wraps,
        rate_hz=rate_hz,
        sensors={role: (spec.name, fs) for role, (spec, fs) in sensors.items()},
    )
    return df


def _first_data_line(path, comment, skip_rows):
    with open(path, encoding="utf-8", errors="replace") as fh:
        for number, line in enumerate(fh, start=1):
            s = line.strip()
            if number > skip_rows and s and not (comment and s.startswith(comment)):
                return s
    return ""


def _unwrap_and_check(t_raw, name, line_numbers):
    """Convert to seconds, unwrap millis() overflow, list non-increasing timestamps."""
    per_second = _TIME_UNITS[name]
    t = t_raw.astype(np.float64).copy()
    wraps = []
    d = np.diff(t)
    if name == "t_ms":
        # A wrap shows as a drop of nearly 2³² ms; anything else that goes back is an error.
        wrap_at = np.flatnonzero(d < -MILLIS_WRAP_MS / 2)
        for i in wrap_at:
            t[i + 1 :] += MILLIS_WRAP_MS
            wraps.append(int(line_numbers[i + 1]))
        d = np.diff(t)
    bad = []
    if (d <= 0).any():
        # Compare each timestamp with the last *accepted* one, so that one bad line does not
        # condemn its successor.
        last = t[0]
        for i in range(1, t.size):
            if t[i] <= last:
                what = "repeated" if t[i] == last else "decreasing"
                shown = last % MILLIS_WRAP_MS if name == "t_ms" else last
                bad.append((int(line_numbers[i]), f"{what} timestamp {t_raw[i]:g} after {shown:g}"))
            else:
                last = t[i]
    return t / per_second, wraps, bad


def _gaps(t_s, line_numbers, rate_hz):
    if t_s.size < 3:
        return []
    dt = np.diff(t_s)
    nominal = 1.0 / rate_hz if rate_hz else float(np.median(dt))
    idx = np.flatnonzero(dt > GAP_FACTOR * nominal)
    return [{"line": int(line_numbers[i + 1]), "dt_s": float(dt[i])} for i in idx]
