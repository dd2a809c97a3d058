"""The log formats :func:`imulib.logs.read_log` knows: the Pololu sketches' ``Serial`` lines and
column tables, as fields (name, SI name, kind, factor), and one line's parse by those rules.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass

import numpy as np

from ..columns import ROLE, si_column
from ..errors import quote
from ..sensors import INT16_MAX, INT16_MIN, sensor
from ..sensors import UNIT_TO_SI as _TO_SI
from ..units import RAD_PER_DEG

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
                    out = si_column(q, axis)
                    fields.append(_Field(name, out, "float", to_si=_TO_SI[unit]))
            else:
                fields.append(_Field(name, name, "float"))  # passed through unchanged
        if len(time_cols) > 1:
            raise ValueError(f"more than one time column: {time_cols}")
        return fields
    raise ValueError(f"unknown log format {fmt!r}; known: {', '.join(FORMATS)}")


def _counts_field(name, quantity, axis):
    return _Field(name, si_column(quantity, axis), "int16", role=ROLE[quantity])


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
