"""Reading a log one chunk of lines at a time into preallocated output columns: plain chunks by
the token path (:mod:`.tokens`) or pandas' C reader, anything else line by line, with the same
rules every way.
"""

from __future__ import annotations

import codecs
import csv
import io

import numpy as np
import pandas as pd

from ..errors import LogFormatError, quote
from ..sensors import INT16_MAX, INT16_MIN
from .formats import _TEMPLATES, _Bad, _parse_line, _tokens
from .tokens import Tokens

#: Bytes read per chunk: memory stays bounded by the output arrays, whatever the file size, and
#: the token path's arrays of a chunk stay in the CPU's cache (2 MB chunks read 500,000
#: pololu-legacy lines in 1.2 s, 256 kB chunks in 0.7 s).
CHUNK_BYTES = 1 << 18

#: Rows of a block handed on by a streamed scan (``_Scan.run(..., sink=)``).
BLOCK_ROWS = 1 << 16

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


class _BlockStore(_Store):
    """Output columns of one block of rows, handed to ``sink(arrays)`` when the next chunk's
    rows would not fit and at the end (the arrays are reused: the sink uses them at once)."""

    def __init__(self, dtypes, rows, sink):
        super().__init__(dtypes, rows)
        self.sink = sink

    def take(self, k):
        if self.n and self.n + k > self.arrays[0].size:
            self.finish()
        return super().take(k)

    def finish(self):
        if self.n:
            self.sink([a[: self.n] for a in self.arrays])
            self.n = 0
        return []


def _count_lines(fh):
    """Upper bound of the number of lines of a seekable file (a pass of 1 MB reads)."""
    newlines = 0
    while block := fh.read(1 << 20):
        newlines += block.count(b"\n")
    fh.seek(0)
    if newlines == 0:  # lone-CR line ends, perhaps (imulib.inputs.line_chunks)
        while block := fh.read(1 << 20):
            newlines += block.count(b"\r")
        fh.seek(0)
    return newlines + 1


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
        self.tokens = Tokens.for_format(fmt, fields, delimiter)  # the NumPy path, if any
        self.bad = []
        self.slot = 0  # every non-blank, non-comment data line is one sample slot

    def run(self, chunks, capacity, tell=None, size=None, sink=None):
        """Scan every chunk into the output columns, or with ``sink``, into blocks of
        :data:`BLOCK_ROWS` rows handed to ``sink([values…, lines, slots])`` as they fill."""
        index = np.int32 if capacity < 2**31 else np.int64  # line numbers: memory
        dtypes = [np.float64] * len(self.value_fields) + [index]
        dtypes += [np.float64] * self.keep_slots
        self.store = (
            _Store(dtypes, capacity) if sink is None else _BlockStore(dtypes, BLOCK_ROWS, sink)
        )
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
        if sink is not None:
            self.store.finish()
        return self

    def arrays(self):
        """(line numbers, slots or None, one SI array per value field)."""
        arrays = self.store.finish()
        k = len(self.value_fields)
        return arrays[k], (arrays[k + 1] if self.keep_slots else None), arrays[:k]

    def _parse(self, chunk, first):
        """A fast path if one takes the chunk (:class:`.tokens.Tokens`, then pandas); else
        eighths of the chunk again, the line parser at the end (a log with a few bad lines is
        still parsed mostly by the fast paths)."""
        if self._tokenized(chunk, first) or self._fast(chunk, first):
            return
        if len(chunk) <= _SLOW_LINES:
            self._slow(chunk, first)
            return
        step = -(-len(chunk) // 8)
        for k in range(0, len(chunk), step):
            self._parse(chunk[k : k + step], first + k)

    def _tokenized(self, chunk, first):
        """Parse a chunk of plain data lines by :class:`.tokens.Tokens`; False if it refuses."""
        if self.tokens is None:
            return False
        data = b"".join(chunk)
        if self.comment and self.comment_bytes in data:
            return False
        values = self.tokens.parse(data, len(chunk))
        if values is None:
            return False
        self._append_lines(values, first, len(chunk))
        return True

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
        self._append_lines(values, first, len(chunk))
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

    def _append_lines(self, values, first, n):
        """Append the values of n consecutive data lines from line ``first`` (a fast path's)."""
        self._append(values, np.arange(first, first + n), np.arange(self.slot, self.slot + n))
        self.slot += n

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
