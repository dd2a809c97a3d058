"""Opening an input safely, and saying what it is when it is not text of a log format.

Every reader of :mod:`imulib` opens its file through :func:`open_input`: only a regular file
(or standard input, named ``-``) is read; a FIFO, a device such as ``/dev/zero``, a socket or a
directory is refused after :func:`os.stat`, before anything is read, and the file is opened
with ``O_NONBLOCK`` and checked again (:func:`os.fstat`), so that a file swapped for a FIFO in
between cannot block. :func:`line_chunks` splits text into lines of at most
:data:`MAX_LINE_BYTES`, reads lone-CR line endings (classic Mac OS) as line ends, and
:func:`binary_kind` names compressed, UTF-16/32 and other binary files by their magic bytes.
:func:`read_table` reads a CSV table with a header row under the same rules.
"""

from __future__ import annotations

import codecs
import csv
import io
import os
import re
import stat
import sys
import warnings

import numpy as np
import pandas as pd

from .errors import LogFormatError, quote

__all__ = ["STDIN", "MAX_LINE_BYTES", "open_input", "line_chunks", "binary_kind", "read_table"]

#: The name that means standard input.
STDIN = "-"

#: The longest line any reader accepts, bytes (a Pololu line is 51 bytes; the longest
#: format, an AHRS line with its analog block, under 200).
MAX_LINE_BYTES = 64 * 1024

_NOT_REGULAR = (
    (stat.S_ISFIFO, "a FIFO (named pipe)"),
    (stat.S_ISCHR, "a character device"),
    (stat.S_ISBLK, "a block device"),
    (stat.S_ISSOCK, "a socket"),
)


def _refuse_non_regular(path, mode) -> None:
    if stat.S_ISDIR(mode):
        raise IsADirectoryError(f"{path}: is a directory, not a log file")
    if not stat.S_ISREG(mode):
        kind = next((name for test, name in _NOT_REGULAR if test(mode)), "not a regular file")
        raise ValueError(
            f"{path}: is {kind}, not a regular file; only regular files are read "
            f"(to read a pipe, give {STDIN} and redirect it to standard input)"
        )


def open_input(path):
    """Open a regular file (or standard input for ``-``) for binary reading.

    Returns ``(file, size)``: ``size`` in bytes, None for standard input (which is not closed
    when the returned file is).

    Raises
    ------
    FileNotFoundError, IsADirectoryError
        No such file; a directory.
    ValueError
        A FIFO, device or socket (checked before opening, and again on the open file).
    """
    if os.fspath(path) == STDIN:
        return open(sys.stdin.buffer.fileno(), "rb", closefd=False), None
    try:
        mode = os.stat(path).st_mode
    except FileNotFoundError:
        raise FileNotFoundError(f"log file not found: {path}") from None
    _refuse_non_regular(path, mode)
    # O_NONBLOCK: opening a FIFO swapped in after the stat returns at once instead of waiting
    # for a writer; the fstat below then refuses it. (Regular files ignore the flag.)
    fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK | getattr(os, "O_CLOEXEC", 0))
    try:
        info = os.fstat(fd)
        _refuse_non_regular(path, info.st_mode)
        os.set_blocking(fd, True)
        return os.fdopen(fd, "rb"), info.st_size
    except BaseException:
        os.close(fd)
        raise


# (magic bytes, what the file is, what to do): checked at the start of every text input.
_MAGIC = (
    (codecs.BOM_UTF32_LE, "UTF-32 text (byte-order mark ff fe 00 00)", "iconv -f UTF-32 -t UTF-8"),
    (codecs.BOM_UTF32_BE, "UTF-32 text (byte-order mark 00 00 fe ff)", "iconv -f UTF-32 -t UTF-8"),
    (codecs.BOM_UTF16_LE, "UTF-16 text (byte-order mark ff fe)", "iconv -f UTF-16 -t UTF-8"),
    (codecs.BOM_UTF16_BE, "UTF-16 text (byte-order mark fe ff)", "iconv -f UTF-16 -t UTF-8"),
    (b"\x1f\x8b", "gzip-compressed (magic bytes 1f 8b)", "gunzip"),
    (b"BZh", "bzip2-compressed (magic bytes 'BZh')", "bunzip2"),
    (b"\xfd7zXZ\x00", "xz-compressed (magic bytes fd 37 7a 58 5a 00)", "unxz"),
    (b"\x28\xb5\x2f\xfd", "zstd-compressed (magic bytes 28 b5 2f fd)", "unzstd"),
    (b"PK\x03\x04", "a zip archive (magic bytes 'PK\\3\\4')", "unzip"),
    (b"\x89HDF\r\n\x1a\n", "an HDF5 file", None),
    (b"MATLAB ", "a MATLAB .mat file", None),
)


def binary_kind(head: bytes) -> str | None:
    """What a file starting with ``head`` is, if it is not plain (UTF-8/ASCII) text; else None.

    Recognised: UTF-16/UTF-32 by their byte-order mark, or UTF-16 without one (every second
    byte of the first 64 NUL, the others not), gzip, bzip2, xz, zstd, zip, HDF5, MATLAB.
    """
    for magic, kind, tool in _MAGIC:
        if head.startswith(magic) and (magic != b"BZh" or head[3:4].isdigit()):
            if tool is not None:
                return f"{kind}, not text: convert it first ({tool})"
            if magic == b"MATLAB ":
                return f"{kind}, not text: read it with format 'robot-mat'"
            return f"{kind}, not text"
    probe = head[:64]
    if len(probe) >= 8:
        probe = probe[: len(probe) // 2 * 2]
        even, odd = probe[0::2], probe[1::2]
        for nul, other, order in ((odd, even, "LE"), (even, odd, "BE")):
            if nul.count(0) == len(nul) and other.count(0) == 0:
                return (
                    f"UTF-16{order} text without a byte-order mark (every second byte is NUL), "
                    f"not UTF-8: convert it first (iconv -f UTF-16{order} -t UTF-8)"
                )
    return None


def line_chunks(fh, path, chunk_bytes: int, max_line: int = MAX_LINE_BYTES):
    """Yield lists of the lines of ``fh`` (bytes), about ``chunk_bytes`` at a time.

    Every line ends in ``b"\\n"`` except possibly the very last of the file. A file whose first
    block has carriage returns and no line feed has lone-CR line endings: each CR is a line
    end. A line longer than ``max_line`` bytes raises :class:`LogFormatError` naming it,
    before more than ``max_line + chunk_bytes`` bytes of it are held.
    """
    tail, number, lone_cr = b"", 0, None
    while True:
        block = fh.read(chunk_bytes) or b""
        if lone_cr is None and block:
            lone_cr = b"\n" not in block and b"\r" in block
        if lone_cr:
            block = block.replace(b"\r", b"\n")
        if not block:
            if tail:
                yield [tail]
            return
        lines = io.BytesIO(tail + block).readlines()
        tail = lines.pop() if not lines[-1].endswith(b"\n") else b""
        if max(map(len, lines), default=0) > max_line:  # the lines before it are read first
            k = next(k for k, line in enumerate(lines) if len(line) > max_line)
            if k:
                yield lines[:k]
            _too_long(path, number + k + 1, max_line)
        if len(tail) > max_line:
            if lines:
                yield lines
            _too_long(path, number + len(lines) + 1, max_line)
        number += len(lines)
        if lines:
            yield lines


def _too_long(path, number, max_line):
    raise LogFormatError(
        path, number, "line",
        f"longer than {max_line} bytes, the limit of a log line (not a text log, or a "
        "missing line end?)",
    )  # fmt: skip


# --- CSV tables -------------------------------------------------------------------------------

_TOKENIZE_RE = re.compile(r"Expected (\d+) fields in line (\d+), saw (\d+)")


def read_table(path):
    """Read a CSV table with a header row; every error names the file (and line).

    The columns are exactly the header's: a row with more fields than the header is an error
    naming its line (pandas would otherwise take the extra leading fields as the row index
    and shift every column, or drop the extra ones). ``df.attrs["line"]`` holds each row's
    1-based line number (the header is line 1).

    Raises
    ------
    LogFormatError
        A row with more fields than the header, bytes that are not UTF-8, a binary file.
    ValueError
        No columns (an empty file); a FIFO or device (:func:`open_input`).
    """
    fh, size = open_input(path)
    with fh:
        source = io.BytesIO(fh.read()) if size is None else fh  # stdin: read once, re-readable
        if kind := binary_kind(source.read(64)):
            raise LogFormatError(path, 1, "file", kind)
        source.seek(0)
        try:
            with warnings.catch_warnings(record=True) as caught:
                warnings.simplefilter("always", pd.errors.ParserWarning)
                df = pd.read_csv(source, index_col=False, encoding="utf-8", engine="c")
        except pd.errors.EmptyDataError:
            raise ValueError(f"{path}: no columns (an empty file, or only blank lines)") from None
        except pd.errors.ParserError as e:
            if m := _TOKENIZE_RE.search(str(e)):
                expected, line, saw = m.groups()
                _too_many_fields(path, int(line), int(saw), int(expected))
            raise ValueError(
                f"{path}: not a readable CSV table ({quote(str(e).strip())})"
            ) from None
        except UnicodeDecodeError:
            _not_utf8(path, source)
        if any(issubclass(w.category, pd.errors.ParserWarning) for w in caught):
            _find_long_row(path, source, len(df.columns))  # every row longer than the header
    df.attrs.update(skipped=[], line=np.arange(2, len(df) + 2), path=os.fspath(path))
    return df


def _too_many_fields(path, line, saw, expected):
    raise LogFormatError(
        path, line, "line",
        f"{saw} fields, but the header has {expected}: each row needs exactly one field per "
        "column name (extra fields would shift the columns)",
    )  # fmt: skip


def _find_long_row(path, source, expected):
    source.seek(0)
    reader = csv.reader(io.TextIOWrapper(source, encoding="utf-8", newline=""))
    for row in reader:
        if len(row) > expected:
            _too_many_fields(path, reader.line_num, len(row), expected)
    raise ValueError(f"{path}: rows with more fields than the header")  # pandas saw one


def _not_utf8(path, source):
    source.seek(0)
    for number, raw in enumerate(source, start=1):
        try:
            raw.decode("utf-8")
        except UnicodeDecodeError as e:
            raise LogFormatError(
                path, number, "line",
                f"bytes that are not UTF-8 at byte {e.start + 1}: {quote(raw[e.start :][:20])}",
            ) from None  # fmt: skip
    raise ValueError(f"{path}: bytes that are not UTF-8 text")
