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


def write(outputs: Outputs, path: Path, write) -> None:
    """``write(tmp)`` the content of ``path``; name ``path`` (not the temporary) on failure."""
    try:
        tmp = outputs.path(path)
    except OSError as e:
        raise CliError(f"{path}: cannot write there ({e.strerror or e})") from None
    try:
        write(tmp)
    except OSError as e:  # a full disk, say
        raise CliError(f"{path}: could not be written ({e.strerror or e})") from None


_CSV_ROWS = 20_000  # rows formatted at a time by write_table (a few MB of text)


def write_csv(outputs: Outputs, frame: pd.DataFrame, path: Path, **kwargs) -> None:
    """Write ``frame`` as one of ``outputs``; floats as their shortest exact repr (they read
    back bit for bit: no %.9g, which made 100 timestamps after 11.6 days of uptime 11)."""
    if kwargs == {"index": False} and all(d == np.float64 for d in frame.dtypes):
        write(outputs, path, lambda tmp: write_table(frame, tmp))
    else:
        write(outputs, path, lambda tmp: frame.to_csv(tmp, **kwargs))


def write_table(frame: pd.DataFrame, path: Path) -> None:
    """A float64 table as CSV, ``_CSV_ROWS`` rows at a time: the same text as
    ``to_csv(index=False)`` (repr of each float, "" for NaN) in bounded memory, and faster
    (25 s against 33 s for the bench's 2 million rows of 7 columns)."""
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
