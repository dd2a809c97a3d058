"""The error types of the readers, in a module of their own (no reader imports another).

:class:`LogFormatError` is raised by :func:`imulib.read_log`,
:func:`imulib.robot_mat.read_robot_mat` and :func:`imulib.inputs.read_table`; it is
re-exported by :mod:`imulib.logs` and :mod:`imulib`, where it was defined before.
"""

from __future__ import annotations

__all__ = ["LogFormatError", "quote", "QUOTE_CHARS"]

#: Quoted input text in a message is cut to this many characters (then "…").
QUOTE_CHARS = 80


def quote(text) -> str:
    """``repr`` of a piece of input, cut to :data:`QUOTE_CHARS` characters plus "…"."""
    if len(text) <= QUOTE_CHARS:
        return repr(text)
    return f"{text[:QUOTE_CHARS]!r}… ({len(text)} characters)"


class LogFormatError(ValueError):
    """A log line that does not match its format.

    Attributes
    ----------
    path : str
        The file.
    line : int
        1-based line number (0 for the file as a whole; the sample number for a ``.mat`` file).
    field : str
        The field that is wrong (a column name, a label such as ``"M:"``, or ``"line"``
        for the line as a whole).
    reason : str
        What is wrong with it.
    """

    def __init__(self, path, line: int, field: str, reason: str):
        self.path, self.line, self.field, self.reason = str(path), int(line), str(field), reason
        super().__init__(f"{self.path}, line {self.line}, field {self.field!r}: {reason}")
