"""``make chapter``: one chapter on the user's own log, every value taken as data.

The Makefile passes ``NB``, ``LOG``, ``FORMAT``, ``OPTIONS`` and ``OUT`` here as they were
typed, through the environment and quoted arguments (``"--log=$$LOG"``), never pasted into a
shell command; this module checks them all before a kernel starts and reports every bad one
at once, quoting it (``repr``: a newline shows as ``\\n``), with exit status 2:

* ``NB``: a chapter number, ``01`` … ``06a`` (one of ``notebooks/NN-*.ipynb``, ``NNa-*.ipynb``);
* ``LOG``: an existing file (relative to the directory ``make`` runs in; spaces and any other
  character are part of the name); empty: the chapter's own data;
* ``FORMAT``: one of :data:`imulib.logs.FORMATS`, required with ``LOG``;
* ``OPTIONS``: a Python dict literal of :func:`imulib.read_log` options (read with
  :func:`ast.literal_eval`, which evaluates no code), only with ``LOG``;
* ``OUT``: the folder for the executed chapter and its ``figures/``.

Command line (what ``make chapter`` runs)::

    python -m imulib.tooling.chapter --nb=01 --log=my.log --format=pololu \\
        "--options={'rate_hz': 10}" --out=out
"""

from __future__ import annotations

import argparse
import ast
import os
import sys
from pathlib import Path

from .. import layout
from ..logs import FORMATS
from . import notebooks

__all__ = ["chapter_parameters"]

USAGE = "make chapter NB=01 LOG=my.log FORMAT=pololu [OPTIONS=\"{'rate_hz': 10}\"] [OUT=out]"


class ChapterUsageError(ValueError):
    """Every problem with the values given, one per line."""


def chapter_parameters(nb: str, log: str, fmt: str, options: str, out: str):
    """The notebook and papermill parameters for these values, as typed.

    Returns
    -------
    (pathlib.Path, dict, pathlib.Path)
        The chapter, its parameters, the executed copy's path.

    Raises
    ------
    ChapterUsageError
        Naming every variable that is wrong, with its value quoted.
    """
    problems = []
    chapters = layout.chapters()
    numbers = [c.name.split("-")[0] for c in chapters]
    notebook = chapters[numbers.index(nb)] if nb in numbers else None
    if notebook is None:
        problems.append(f"NB={nb!r}: not a chapter; one of {', '.join(numbers)}")
    parameters = {}
    if log:
        path = Path(os.path.abspath(log))  # as make's $(abspath), without splitting at spaces
        if not path.is_file():
            problems.append(f"LOG={log!r}: no such file ({path})")
        if fmt not in FORMATS:
            problems.append(f"FORMAT={fmt!r}: one of {', '.join(FORMATS)} (with LOG)")
        try:
            value = ast.literal_eval(options or "{}")
        except (ValueError, SyntaxError, TypeError, MemoryError, RecursionError):
            value = None
        if not (isinstance(value, dict) and all(isinstance(k, str) for k in value)):
            problems.append(
                f"OPTIONS={options!r}: a dict of read_log options, e.g. \"{{'rate_hz': 10}}\""
            )
        parameters = {"log_path": str(path), "log_format": fmt, "log_options": value}
    elif fmt or options not in ("", "{}"):
        problems.append(
            f"FORMAT={fmt!r} and OPTIONS={options!r} describe a LOG, and none was given"
        )
    if not out:
        problems.append("OUT='': give a folder for the executed chapter")
    if problems:
        raise ChapterUsageError("\n".join(problems))
    out_dir = Path(os.path.abspath(out))
    parameters["figures_dir"] = str(out_dir / "figures")
    return notebook, parameters, out_dir / notebook.name


def _main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="python -m imulib.tooling.chapter", usage=USAGE)
    for name in ("nb", "log", "format", "options", "out"):
        parser.add_argument(f"--{name}", default="")
    args = parser.parse_args(argv)
    try:
        notebook, parameters, output = chapter_parameters(
            args.nb, args.log, args.format, args.options, args.out
        )
    except ChapterUsageError as e:
        for line in str(e).splitlines():
            print(f"make chapter: {line}", file=sys.stderr)
        print(f"usage: {USAGE}", file=sys.stderr)
        return 2
    with notebooks.figure_log() as log:
        try:
            written = notebooks.run(notebook, parameters=parameters, output=output)
        except notebooks.NotebookFailed as e:
            print(f"FAILED   {e}", file=sys.stderr)
            return 1
        print(f"wrote    {written}")
        for line in notebooks.figure_report(log):
            print(line)
    return 0


if __name__ == "__main__":
    sys.exit(_main())
