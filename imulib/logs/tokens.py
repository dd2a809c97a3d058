"""A chunk of plain data lines tokenised and checked by NumPy over its bytes: the reader's
first path (:class:`Tokens`), which only ever *accepts*.

Every check of the line parser (:func:`.formats._parse_line`) is made on whole columns of
tokens at once: the field count of every line, the labels, ASCII digits, the int16 range of
counts, finite decimals. A chunk with anything this path is not sure of (a comment or blank
line, an exponent, more than 15 significant digits, a byte other than blanks, digits, signs,
points and the format's labels and separator) is refused as a whole, and the reader hands it
to its other paths, which name the bad line. So this path never changes what is accepted,
what a value is, or how an error reads; tests/test_reader_reliability.py feeds the same lines
to every path.

A decimal of at most 15 significant digits is ``m / 10**d`` with ``m`` and ``10**d`` exact
doubles, so one division rounds it correctly: the value ``float()`` gives (Clinger's fast
path).
"""

from __future__ import annotations

import numpy as np

from ..sensors import INT16_MAX, INT16_MIN
from .formats import _TEMPLATES

#: Significant digits of a decimal on this path (DBL_DIG: m < 2**53, one exact division).
MAX_DIGITS = 15

_BLANKS, _DIGITS, _NUMBER = b" \t", b"0123456789", b"0123456789+-."
_POW10 = 10.0 ** np.arange(MAX_DIGITS + 1)


# Byte classes: refused, the separators (blank or carriage return, line feed, the delimiter),
# then the bytes of tokens (":", which ends its token in the Pololu formats, and the others).
_REFUSED, _BLANK, _LF, _DELIMITER, _COLON, _TOKEN = range(6)


class Tokens:
    """The parser of one log's chunks, built from its fields (None where it cannot apply).

    ``delimiter`` None: fields separated by spaces and tabs (the Pololu lines, a whitespace
    table); else one delimiter byte between fields with blanks around it (the AHRS lines, a
    CSV table). ``colon``: a ":" ends its token ("A:123" is "A:" "123", as the line parser's
    ``replace(":", ": ")``), and a label ending in ":" needs no separator after it.
    """

    @classmethod
    def for_format(cls, fmt, fields, delimiter):
        if fmt in _TEMPLATES:
            return cls(fields, None, colon=True)
        if fmt == "pololu-ahrs":
            return cls(fields, ",", colon=True)
        if fmt == "columns" and (delimiter is None or _plain_delimiter(delimiter)):
            return cls(fields, delimiter, colon=False)
        return None

    def __init__(self, fields, delimiter, colon):
        self.fields = fields
        self.delimiter = None if delimiter is None else ord(delimiter)
        self.classes = np.full(256, _REFUSED, np.uint8)
        for f in fields:
            if f.kind == "label":
                self.classes[list(f.name.encode("ascii"))] = _TOKEN
        self.classes[list(_NUMBER)] = _TOKEN
        self.classes[list(_BLANKS + b"\r")] = _BLANK
        self.classes[10] = _LF
        if colon:
            self.classes[ord(":")] = _COLON
        if self.delimiter is not None:
            self.classes[self.delimiter] = _DELIMITER
        self.translation = self.classes.tobytes()  # bytes.translate: the classes at C speed
        # The label fields: their columns, lengths, and bytes (NUL past a label's end).
        self.labels = [j for j, f in enumerate(fields) if f.kind == "label"]
        names = [fields[j].name.encode("ascii") for j in self.labels]
        self.label_lengths = np.array([len(n) for n in names])
        width = max(self.label_lengths, default=0)
        self.label_bytes = np.array([list(n.ljust(width, b"\0")) for n in names], np.uint8)
        self.counts = [j for j, f in enumerate(fields) if f.kind == "int16"]
        self.decimals = [j for j, f in enumerate(fields) if f.kind in ("float", "time")]
        # Gaps between fields after a label ending in ":" need no separator ("A:123").
        self.glued = [colon and f.kind == "label" and f.name.endswith(":") for f in fields]

    def parse(self, data: bytes, lines: int):
        """One array per value field (in field order) of ``lines`` lines, each ending in a
        line feed; None if the chunk is refused."""
        b = np.frombuffer(data, np.uint8)
        tokens = self._tokens(b, np.frombuffer(data.translate(self.translation), np.uint8), lines)
        if tokens is None:
            return None
        starts, ends = tokens
        if self.labels and not self._labelled(b, starts, ends):
            return None
        numbers = {}  # field index: values; all the fields of one kind parsed together
        for columns, parse in ((self.counts, _integers), (self.decimals, _decimals)):
            if columns:
                v = parse(b, starts[:, columns].ravel(), ends[:, columns].ravel())
                if v is None:
                    return None
                v = v.reshape(lines, len(columns))
                numbers.update({j: v[:, i] for i, j in enumerate(columns)})
        return [numbers[j] for j in sorted(numbers)]

    def _tokens(self, b, cls, lines):
        """(starts, ends) of every token, (lines, fields) arrays; None unless every line has
        exactly the fields, separated as the format says. ``cls``: the class of every byte."""
        n_fields = len(self.fields)
        if (cls == _REFUSED).any():
            return None
        token = cls >= _COLON
        start, end = token.copy(), token.copy()
        start[1:] &= cls[:-1] <= _COLON  # after a separator or a ":"
        end[:-1] &= (cls[1:] <= _DELIMITER) | (cls[:-1] == _COLON)  # before one, or a ":"
        starts, ends = np.flatnonzero(start), np.flatnonzero(end) + 1
        newlines = np.flatnonzero(cls == _LF)
        if starts.size != lines * n_fields or ends.size != starts.size or newlines.size != lines:
            return None
        cr = np.flatnonzero(b == 13)  # a carriage return only just before a line feed
        if cr.size and not (b[np.minimum(cr + 1, b.size - 1)] == 10).all():
            return None
        starts, ends = starts.reshape(lines, n_fields), ends.reshape(lines, n_fields)
        line_start = np.concatenate([[-1], newlines[:-1]])
        if (starts[:, 0] <= line_start).any() or (ends[:, -1] > newlines).any():
            return None  # then each line holds exactly its fields (they are sorted)
        if self.delimiter is not None and not self._delimited(b, starts, ends, lines):
            return None
        return starts, ends

    def _labelled(self, b, starts, ends):
        """Every label field holds its label, all of them compared one byte position at a
        time."""
        starts, ends = starts[:, self.labels], ends[:, self.labels]
        if not (ends - starts == self.label_lengths).all():
            return False
        for i in range(self.label_bytes.shape[1]):
            inside = self.label_lengths > i
            if not (b[starts[:, inside] + i] == self.label_bytes[inside, i]).all():
                return False
        return True

    def _delimited(self, b, starts, ends, lines):
        """One delimiter in every gap between fields that needs one, none anywhere else."""
        gaps = [j for j in range(len(self.fields) - 1) if not self.glued[j]]
        marks = np.flatnonzero(b == self.delimiter)
        if marks.size != lines * len(gaps):
            return False
        marks = marks.reshape(lines, len(gaps))
        for g, j in enumerate(gaps):
            if (marks[:, g] < ends[:, j]).any() or (marks[:, g] >= starts[:, j + 1]).any():
                return False
        return True


def _plain_delimiter(delimiter):
    return len(delimiter) == 1 and delimiter.isascii() and delimiter not in " \t\r\n:+-.0123456789"


def _signs(b, starts, ends):
    """(negative, digits-and-points length) of each token: a leading + or - is its sign."""
    first = b[starts]
    negative = first == ord("-")
    return negative, ends - starts - (negative | (first == ord("+")))


def _integers(b, starts, ends, width=6, bounds=(INT16_MIN, INT16_MAX)):
    """``[+-]?[0-9]+`` tokens of at most ``width`` digits within ``bounds`` (default: the
    int16 range of a sensor register), as int64; None for anything else. The digits are read
    from the end of the tokens, one position of all of them at a time."""
    negative, length = _signs(b, starts, ends)
    if (length < 1).any() or (length > width).any():
        return None
    value = np.zeros(starts.size, np.int64)
    for j in range(int(length.max())):
        inside = length > j
        digit = b[ends - 1 - j] - np.uint8(ord("0"))  # wraps below "0"; masked if outside
        if (inside & (digit > 9)).any():
            return None
        value += (digit * inside).astype(np.int64) * 10**j
    value = np.where(negative, -value, value)
    if bounds is not None and (value.min() < bounds[0] or value.max() > bounds[1]):
        return None
    return value


def _decimals(b, starts, ends):
    """``[+-]?`` digits with at most one point, 1 to 15 digits, as float64, each correctly
    rounded; None for anything else (exponents among them). Read from the end of the tokens,
    one position of all of them at a time; whole numbers (a millis() column) by the shorter
    loop of :func:`_integers` ("-0" is -0.0, as ``float()`` reads it)."""
    whole = _integers(b, starts, ends, width=MAX_DIGITS, bounds=None)
    if whole is not None:
        return np.where((whole == 0) & (b[starts] == ord("-")), -0.0, whole.astype(np.float64))
    negative, length = _signs(b, starts, ends)
    if (length < 1).any() or (length > MAX_DIGITS + 1).any():
        return None
    mantissa = np.zeros(starts.size, np.int64)
    digits = np.zeros(starts.size, np.int64)  # digits read so far (to the right)
    places = np.full(starts.size, -1)  # digits right of the point, once it is read
    for j in range(int(length.max())):
        inside = length > j
        c = b[ends - 1 - j]  # masked if outside
        point = inside & (c == ord("."))
        if (point & (places >= 0)).any():
            return None
        places[point] = digits[point]
        digit = c - np.uint8(ord("0"))
        is_digit = inside & (digit <= 9)
        if (inside & ~is_digit & ~point).any():
            return None
        mantissa += np.where(is_digit, digit * 10**digits, 0)
        digits += is_digit
    if (digits < 1).any() or (digits > MAX_DIGITS).any():
        return None
    value = mantissa / _POW10[np.maximum(places, 0)]
    return np.where(negative, -value, value)
