"""The outputs of the ``imulib`` sub-commands: every path checked before any work
(:func:`check_outputs`), all of a command's files written together or none (:func:`writing`,
by :mod:`imulib.files`), floats as their shortest exact repr, figures without dates, and the
``--json`` results on standard output (:func:`print_json`).
"""

from __future__ import annotations

import importlib.util
import json
import math
import os
import sys
from contextlib import contextmanager
from pathlib import Path

import numpy as np
import pandas as pd

from ..files import OutputExists, Outputs
from ..sampling import Sampling
from .common import CliError

FIGURE_FORMATS = (".png", ".pdf", ".svg")

# Metadata that would make two runs' bytes differ.
_NO_DATES = {".png": {"Software": None}, ".pdf": {"CreationDate": None}, ".svg": {"Date": None}}


def check_outputs(args, inputs, **outputs) -> dict:
    """Check every output path before any work: {option: Path or None}.

    Refused: an output that is one of the inputs, the same path twice, an existing file
    without ``--force``, a directory, a missing or unwritable parent directory, a suffix the
    option cannot write.
    """
    checked, seen = {}, {}
    inputs = [Path(p).resolve() for p in inputs]
    for option, (value, suffixes) in outputs.items():
        if value is None:
            checked[option] = None
            continue
        path = Path(value)
        resolved = path.resolve()
        flag = "-o" if option == "output" else f"--{option}"
        if resolved in inputs:
            raise CliError(f"{path}: is an input of this command; refusing to overwrite it")
        if resolved in seen:
            raise CliError(f"{path}: given for both {seen[resolved]} and {flag}")
        seen[resolved] = flag
        parent = resolved.parent
        if path.is_dir():
            raise CliError(f"{path}: is a directory; give a file name")
        if path.suffix.lower() not in suffixes:
            raise CliError(f"{path}: {flag} writes {', '.join(suffixes)} files")
        if not parent.is_dir():
            raise CliError(f"{path}: directory {parent} does not exist")
        if not os.access(parent, os.W_OK):
            raise CliError(f"{path}: cannot write in {parent} (permission denied)")
        if path.exists() and not args.force:
            raise CliError(f"{path}: exists; use --force to overwrite it")
        if path.suffix.lower() == ".parquet" and importlib.util.find_spec("pyarrow") is None:
            raise CliError(f"{path}: writing Parquet needs pyarrow, which is not installed "
                           "(pip install pyarrow, or write .csv)")  # fmt: skip
        checked[option] = path
    return checked


@contextmanager
def writing(args):
    """The outputs of one command (:class:`imulib.files.Outputs`): all written to temporary
    files, then moved into place together, never over a file that appeared meanwhile unless
    ``--force``; a failure or a signal leaves none of them."""
    try:
        with Outputs(overwrite=args.force) as outputs:
            yield outputs
    except OutputExists as e:
        raise CliError(f"{e.filename}: {e.strerror}") from None
    except OSError as e:  # the move itself failed (a directory made there meanwhile, say)
        target = e.filename2 or e.filename
        if target is None:
            raise
        raise CliError(f"{target}: could not be moved into place ({e.strerror or e})") from None


def temporary(outputs: Outputs, path: Path) -> Path:
    """The temporary file of output ``path`` (:meth:`imulib.files.Outputs.path`)."""
    try:
        return outputs.path(path)
    except OSError as e:
        raise CliError(f"{path}: cannot write there ({e.strerror or e})") from None


def write(outputs: Outputs, path: Path, write) -> None:
    """``write(tmp)`` the content of ``path``; name ``path`` (not the temporary) on failure."""
    tmp = temporary(outputs, path)
    try:
        write(tmp)
    except OSError as e:  # a full disk, say
        raise CliError(f"{path}: could not be written ({e.strerror or e})") from None


_CSV_ROWS = 1 << 14  # rows formatted at a time by write_table (about 2.5 MB of text)


def write_csv(outputs: Outputs, frame: pd.DataFrame, path: Path, **kwargs) -> None:
    """Write ``frame`` as one of ``outputs``; floats as their shortest exact repr (they read
    back bit for bit: no %.9g, which made 100 timestamps after 11.6 days of uptime 11)."""
    plain = all(d == np.float64 or isinstance(d, np.dtype) and d.kind in "iu" for d in frame.dtypes)
    if kwargs == {"index": False} and plain:  # NumPy integers, not pandas' nullable ones
        write(outputs, path, lambda tmp: write_table(frame, tmp))
    else:
        write(outputs, path, lambda tmp: frame.to_csv(tmp, **kwargs))


def write_table(frame: pd.DataFrame, path: Path) -> None:
    """A table of float64 and integer columns as CSV (:class:`TableWriter`): the same bytes as
    ``to_csv(index=False)`` (repr of each float, "" for NaN, str of each integer) in bounded
    memory."""
    with TableWriter(path, frame.columns) as table:
        table.write([frame[c].to_numpy() for c in frame.columns])


class TableWriter:
    """A table of float64 and integer columns written as CSV a block of rows at a time,
    ``_CSV_ROWS`` rows formatted at once: the same bytes as ``to_csv(index=False)`` of the whole
    table (repr of each float, "" for NaN, str of each integer), in bounded memory (``imulib
    decode`` streams a log through it).

    The text is assembled by NumPy, not by a Python call per value: each column of a block of
    rows becomes a matrix of characters, one row per value, padded with NUL bytes
    (:func:`_column_text`); the matrices are laid side by side with the separators, and the
    non-NUL bytes in row order are the CSV text. :func:`write_table_repr` (one ``repr`` per
    value, the previous writer) is the reference the tests compare it with byte for byte.
    With ``target`` (the output, when ``path`` is its temporary file) a failed write is a
    :class:`CliError` naming it; without, the ``OSError`` is the caller's (:func:`write`).
    """

    def __init__(self, path: Path, names, target: Path | None = None):
        self.target, self.counts = target, [_Counts() for _ in names]
        self.fh = self._failed(open, path, "wb")
        self._failed(self.fh.write, (",".join(map(str, names)) + "\n").encode("utf-8"))

    def write(self, columns) -> None:
        """The next rows: one float64 or integer array per column, all of one length."""
        for start in range(0, len(columns[0]) if columns else 0, _CSV_ROWS):
            blocks = [
                _column_text(col[start : start + _CSV_ROWS], c)
                for col, c in zip(columns, self.counts, strict=True)
            ]
            self._failed(self.fh.write, _joined(blocks))

    def close(self) -> None:
        self._failed(self.fh.close)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def _failed(self, io, *args):
        try:
            return io(*args)
        except OSError as e:  # a full disk, say
            if self.target is None:
                raise
            raise CliError(f"{self.target}: could not be written ({e.strerror or e})") from None


def write_table_repr(frame: pd.DataFrame, path: Path) -> None:
    """:func:`write_table` by one ``repr`` per value: the reference of its text."""
    columns = [frame[c].to_numpy() for c in frame.columns]
    with open(path, "w", encoding="utf-8", newline="") as fh:
        fh.write(",".join(map(str, frame.columns)) + "\n")
        for start in range(0, len(frame), _CSV_ROWS):
            text = [_reprs(col[start : start + _CSV_ROWS]) for col in columns]
            fh.write("\n".join(map(",".join, zip(*text, strict=True))))
            fh.write("\n")


def _reprs(values: np.ndarray) -> list:
    text = list(map(repr, values.tolist()))
    for i in np.flatnonzero(np.isnan(values)):
        text[i] = ""
    return text


def _joined(blocks) -> bytes:
    """The CSV bytes of a block of rows from each column's NUL-padded character matrix."""
    rows = blocks[0].shape[0]
    chars = np.empty((rows, sum(b.shape[1] + 1 for b in blocks)), np.uint8)
    at = 0
    for j, block in enumerate(blocks):
        chars[:, at : at + block.shape[1]] = block
        at += block.shape[1]
        chars[:, at] = ord("\n") if j == len(blocks) - 1 else ord(",")
        at += 1
    return chars[chars != 0].tobytes()


def _column_text(values: np.ndarray, counts: _Counts) -> np.ndarray:
    """``repr`` of each value ("" for NaN) as the rows of a NUL-padded uint8 matrix.

    A decimal with at most 15 significant digits, parsed or computed as ``k / 10**d``, is the
    double nearest to it, and no shorter decimal rounds to that double (15 digits survive the
    round trip), so its repr is that decimal, written from the integer ``k``
    (:func:`_decimal_text`): times, parsed decimals. Counts times a sensitivity are looked up
    in the column's table of ``repr(k * sensitivity)`` (:class:`_Counts`). Other values that
    take few distinct values in a block of rows: each distinct bit pattern is formatted once
    (so -0.0 and 0.0 stay apart). Anything else: one repr per value.
    """
    if values.dtype.kind in "iu":  # flags, counts: str of each distinct integer
        distinct, index = np.unique(values, return_inverse=True)
        return _table(list(map(str, distinct.tolist())))[index]
    places = _decimal_places(values)
    if places is not None:
        return _decimal_text(values, places)
    text = counts.text(values)
    if text is not None:
        return text
    distinct, index = np.unique(values.view(np.int64), return_inverse=True)
    if distinct.size <= values.size // 4:
        return _table(_reprs(distinct.view(np.float64)))[index]
    return _table(_reprs(values))


_DECIMAL_PLACES = 9  # decimal places tried by _decimal_places (µs times in s have 6)


def _decimal_places(values):
    """The fewest places d with every value exactly ``k / 10**d``, ``|k| < 1e15`` and repr
    positional (``|value| >= 1e-4`` or zero); None if there is none. Tried on the first
    values, then checked on all, bit for bit (``-0.0`` is ``-0 / 1``; NaN fails)."""
    head = values[:16, None]  # every number of places at once on these
    passes = np.flatnonzero(_exact_decimals(head, 10.0 ** np.arange(_DECIMAL_PLACES + 1)))
    if passes.size == 0:
        return None
    d = int(passes[0])
    if not _exact_decimals(values, 10.0**d):
        return None
    if d > 4 and ((values != 0) & (np.abs(values) < 1e-4)).any():
        return None  # 1e-05: repr switches to an exponent
    return d


def _exact_decimals(values, scale):
    """Whether all values are ``k / scale`` bit for bit with ``|k| < 1e15`` (along axis 0)."""
    with np.errstate(invalid="ignore", over="ignore"):
        k = np.rint(values * scale)
        exact = (k / scale).view(np.int64) == values.view(np.int64)
        return ((np.abs(k) < 1e15) & exact).all(axis=0)


class _Counts:
    """The text of a column of whole multiples ``k * s`` of one sensitivity ``s`` (|k| within
    twice the int16 range), from a table of ``repr(k * s)`` kept across blocks of rows.

    ``s`` is found from the block (its smallest step, refined to ``v / k`` of a few values)
    and kept only if every value is ``k * s`` bit for bit, so the table's text is each
    value's own repr; a block for which none holds returns None (the caller's other ways).
    """

    LIMIT = 1 << 16

    def __init__(self):
        self.scale, self.low, self.chars = None, 0, np.zeros((0, 1), np.uint8)

    def text(self, values):
        for scale in self._candidates(values):
            with np.errstate(invalid="ignore", over="ignore", divide="ignore"):
                k = np.rint(values / scale)
                exact = (np.abs(k) <= self.LIMIT) & (
                    (k * scale).view(np.int64) == values.view(np.int64)
                )
            if exact.all() and not (np.signbit(values) & (values == 0)).any():  # -0.0
                k = k.astype(np.int64)
                self._cover(scale, int(k.min()), int(k.max()))
                return self.chars[k - self.low]
        return None

    def _candidates(self, values):
        if self.scale is not None:
            yield self.scale
        with np.errstate(invalid="ignore", over="ignore", divide="ignore"):
            steps = np.abs(np.diff(values[:1024]))
            steps = steps[(steps > 0) & np.isfinite(steps)]
            if steps.size == 0:
                return
            step = steps.min()
            k = np.rint(values[:64] / step)
            guesses = values[:64][k != 0] / k[k != 0]
        yield from dict.fromkeys([step, *guesses[:8].tolist()])  # each once, in order

    def _cover(self, scale, low, high):
        """The table over at least ``low … high`` for this scale."""
        if scale == self.scale and self.low <= low and high < self.low + len(self.chars):
            return
        if scale == self.scale:  # grow the range
            low, high = min(low, self.low), max(high, self.low + len(self.chars) - 1)
        self.scale, self.low = scale, low
        self.chars = _table(_reprs(np.arange(low, high + 1) * scale))


# The four characters of every number 0 … 9999, zero-padded ("0042").
_FOUR_DIGITS = np.frombuffer("".join(f"{i:04d}" for i in range(10_000)).encode(), np.uint8)
_FOUR_DIGITS = _FOUR_DIGITS.reshape(10_000, 4)


def _decimal_text(values, places):
    """The text of values that are all ``k / 10**places`` (:func:`_decimal_places`): sign,
    integer digits, a point, the fraction without trailing zeros but at least one digit
    ("0.5", "16393.0", "10000.01"), as repr writes them; NUL-padded rows."""
    k = np.abs(np.rint(values * 10.0**places)).astype(np.int64)
    groups = -(-max(len(str(int(k.max(initial=0)))), places + 1) // 4)  # of 4 digits
    digits = np.empty((len(k), 4 * groups), np.uint8)
    for g in range(groups):  # from the last group of four digits
        group = (k // 10 ** (4 * g)) % 10_000
        digits[:, 4 * (groups - 1 - g) : 4 * (groups - g)] = _FOUR_DIGITS[group]
    whole, frac = digits[:, : digits.shape[1] - places], digits[:, digits.shape[1] - places :]
    if places == 0:
        frac = np.full((len(k), 1), ord("0"), np.uint8)  # "16393.0"
    lead = np.logical_or.accumulate(whole != ord("0"), axis=1)
    lead[:, -1] = True  # "0.5"
    trail = np.logical_or.accumulate(frac[:, ::-1] != ord("0"), axis=1)[:, ::-1]
    trail[:, 0] = True  # "3.0"
    sign = np.where(np.signbit(values), ord("-"), 0).astype(np.uint8)[:, None]
    point = np.full((len(k), 1), ord("."), np.uint8)
    return np.concatenate([sign, whole * lead, point, frac * trail], axis=1)


def _table(text: list) -> np.ndarray:
    """A list of ASCII strings as the rows of a NUL-padded uint8 matrix."""
    width = max(1, max(map(len, text), default=1))
    chars = np.frombuffer(np.array(text, dtype=f"S{width}").tobytes(), np.uint8)
    return chars.reshape(len(text), width)


def _json_safe(value):
    if isinstance(value, Sampling):
        return _json_safe(value.to_dict())
    if isinstance(value, dict):
        return {k: _json_safe(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_json_safe(v) for v in value]
    if isinstance(value, np.ndarray):
        return _json_safe(value.tolist())
    if isinstance(value, np.generic):
        return _json_safe(value.item())
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def print_json(obj) -> None:
    json.dump(_json_safe(obj), sys.stdout, allow_nan=False)
    sys.stdout.write("\n")


def pyplot():
    """pyplot on the file-only Agg backend, in the compendium's style (imported on demand:
    decode and --json runs need no Matplotlib)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from ..plotting import use_style

    use_style()
    return plt


def save_figure(outputs: Outputs, fig, path: Path):
    from ..plotting import close

    suffix = path.suffix.lower()
    try:
        write(outputs, path, lambda tmp: fig.savefig(tmp, format=suffix[1:],
                                                     metadata=_NO_DATES[suffix]))  # fmt: skip
    finally:
        close(fig)


def figure_title(text: str) -> str:
    """A file name as a figure title: its ``$`` are not Matplotlib mathtext."""
    return text.replace("$", r"\$")
