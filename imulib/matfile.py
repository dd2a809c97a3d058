"""The numeric matrices of a MATLAB v5 file, read without SciPy (for ``imulib track``'s start-up).

``scipy.io.loadmat`` reads any v5 file, but importing it costs 0.1-0.2 s (scipy.io.matlab
imports scipy.sparse, whose array-API layer loads numpy.f2py and numpy.testing): a sixth of
``imulib track``'s whole run on a 3,000-sample record. The robot recordings' variables are
plain real matrices, for which the format is short (MathWorks, *MAT-File Format*, the Level 5
specification, ch. 1): a 128-byte header ending in the endian indicator, then one data element
per variable, each a tag (type, byte count; a "small" element packs both into 4 bytes and its
data into the next 4) and its data padded to 8 bytes, or the same element zlib-compressed
(miCOMPRESSED). A variable (miMATRIX) holds the array flags (class and complex/logical bits),
the dimensions, the name and the real part, stored in a type that may be narrower than the
class (MATLAB writes a double matrix of small integers as uint8; loadmat returns the stored
type, as it does by default, mat_dtype=False) and in column-major order.

:func:`read_numeric` returns the requested variables only when each of them is such a plain
matrix and the file parses as a little-endian v5 file; otherwise None, and the caller uses
``scipy.io.loadmat``, which handles (and reports) everything else: cell arrays, structs,
text, sparse or complex matrices, big-endian files, a damaged file. tests/test_matfile.py
holds the two readers equal on every robot recording and on files scipy.io.savemat writes.
"""

from __future__ import annotations

import struct
import zlib

import numpy as np

__all__ = ["read_numeric"]

_MI_MATRIX, _MI_COMPRESSED = 14, 15
#: Data types of the stored numbers (the "mi" types); the classes of numeric arrays ("mx":
#: double, single, int8 … uint64).
_STORED = {1: "i1", 2: "u1", 3: "<i2", 4: "<u2", 5: "<i4", 6: "<u4", 7: "<f4", 9: "<f8",
           12: "<i8", 13: "<u8"}  # fmt: skip
_NUMERIC_CLASSES = range(6, 16)
_COMPLEX, _LOGICAL = 0x0800, 0x0200
#: How much of a compressed variable is inflated to read its name (a 2-D matrix's flags,
#: dimensions and a name of up to 63 characters take 112 bytes).
_HEAD_BYTES = 256


class _Unhandled(Exception):
    """Something only scipy.io.loadmat reads (or reports)."""


def _elements(buffer, start=0):
    """(type, data) of each data element from ``start`` (small and padded elements alike)."""
    pos = start
    while pos < len(buffer):
        kind, size = struct.unpack_from("<II", buffer, pos)
        if kind >> 16:  # small element: its byte count in the upper half, data in 4 bytes
            yield kind & 0xFFFF, buffer[pos + 4 : pos + 4 + (kind >> 16)]
            pos += 8
            continue
        if pos + 8 + size > len(buffer):
            raise _Unhandled("truncated element")
        yield kind, buffer[pos + 8 : pos + 8 + size]
        pos += 8 + size + (-size % 8 if kind != _MI_COMPRESSED else 0)


def _header(body):
    """(name, class, flags, dimensions element) of a miMATRIX element's body; the parts after
    them are not read (a compressed variable's head is enough to know whether to read it)."""
    parts = _elements(body)
    flags = struct.unpack_from("<I", next(parts)[1])[0]
    cls, dims = flags & 0xFF, None
    if cls != 17:  # an object (class 17) has its name first and no dimensions
        dims = next(parts)
    return next(parts)[1].decode("latin-1"), cls, flags, dims


def _array(body, name):
    """The real numeric matrix of a miMATRIX element's body, in its stored type."""
    _, cls, flags, dims = _header(body)
    if cls not in _NUMERIC_CLASSES or flags & (_COMPLEX | _LOGICAL) or dims[0] != 5:  # 5: miINT32
        raise _Unhandled(f"{name} is of class {cls}, flags {flags:#x}")
    kind, data = list(_elements(body))[3]  # after the flags, dimensions and name
    shape = tuple(np.frombuffer(dims[1], "<i4").tolist())
    if kind not in _STORED:
        raise _Unhandled(f"{name}: stored as type {kind}")
    values = np.frombuffer(data, _STORED[kind])
    if values.size != np.prod(shape, dtype=np.int64):
        raise _Unhandled(f"{name}: {len(data)} bytes for shape {shape}")
    return values.reshape(shape, order="F").copy(order="K")  # a writable copy of the bytes


def read_numeric(data: bytes, names) -> dict[str, np.ndarray] | None:
    """The variables ``names`` of a v5 file's bytes that it holds, as ``loadmat`` gives them.

    Returns None when the file is not a little-endian v5 file, cannot be parsed, or any
    requested variable is not a real numeric matrix (or appears twice): ``scipy.io.loadmat``
    then reads it. Variables not requested are skipped whatever they are.
    """
    names = set(names)
    if len(data) < 128 or data[124:128] != b"\x00\x01IM":  # version 0x0100, little-endian
        return None
    out = {}
    try:
        for kind, element in _elements(data, 128):
            if kind == _MI_COMPRESSED:  # its head first (tag, flags, dimensions, name)
                head = zlib.decompressobj().decompress(element, _HEAD_BYTES)
                kind, body = struct.unpack_from("<I", head)[0], head[8:]
            else:
                body = element
            if kind != _MI_MATRIX:
                raise _Unhandled(f"data element of type {kind}")
            name = _header(body)[0]
            if name not in names:
                continue  # skipped unread, whatever it holds
            if name in out:
                raise _Unhandled(f"{name} appears twice")
            if body is not element:
                kind, body = next(_elements(zlib.decompress(element)))
                if kind != _MI_MATRIX:
                    raise _Unhandled(f"{name}: data element of type {kind}")
            out[name] = _array(body, name)
    except (_Unhandled, struct.error, zlib.error, StopIteration, ValueError, IndexError):
        return None
    return out
