"""The figure map, ``figures/FIGURES.csv``: thesis figure → caption, notebook, file, status.

One row per thesis figure (Şekil 2.1 … 5.32) with columns
``figure,title,notebook,file,status,counterpart`` (``counterpart``: the figure that runs the
same analysis on real public data, if any). :func:`read_map` is its one reader: the captions of
:mod:`imulib.plotting` and the README table, manifest and site of :mod:`imulib.tooling` all come
from it.
"""

from __future__ import annotations

import csv
from dataclasses import dataclass
from pathlib import Path

from .layout import FIGURE_MAP

__all__ = ["STATUSES", "COLUMNS", "DRAWN", "FigureEntry", "read_map"]

#: Allowed values of the ``status`` column and what each means in the README.
STATUSES = {
    "real": "reproduced on real public data",
    "simulated": "reproduced on the simulated stand-in",
    "simulated-ideal": "reproduced on an ideal sensor (white noise, ADC), not the stand-in",
    "demonstration+simulated": "a demonstration model (exaggerated error) beside the stand-in",
    "real+simulated": "reproduced on real data and on the stand-in",
    "theory": "closed form, no data",
    "diagram": "diagram or photograph: not reproduced",
    "not-yet": "chapter not written yet",
}
COLUMNS = ["figure", "title", "notebook", "file", "status", "counterpart"]
#: Statuses of a figure that the compendium draws (it must list a file).
DRAWN = (
    "real",
    "simulated",
    "simulated-ideal",
    "demonstration+simulated",
    "real+simulated",
    "theory",
)


@dataclass(frozen=True)
class FigureEntry:
    """One row of ``figures/FIGURES.csv``."""

    figure: str
    title: str
    notebook: str
    file: str
    status: str
    counterpart: str

    @property
    def counterparts(self) -> tuple[str, ...]:
        """The real-data counterpart files (the column may name several, space-separated)."""
        return tuple(self.counterpart.split())


def read_map(path: Path = FIGURE_MAP) -> list[FigureEntry]:
    """Read and validate the figure map.

    Raises
    ------
    ValueError
        Wrong header, unknown status, a duplicate figure number, or a reproduced figure
        without a file (naming the line).
    """
    with open(path, newline="", encoding="utf-8") as fh:
        reader = csv.DictReader(fh)
        if reader.fieldnames != COLUMNS:
            raise ValueError(f"{path}: header must be {','.join(COLUMNS)}, got {reader.fieldnames}")
        entries, seen = [], set()
        for line, row in enumerate(reader, start=2):
            entry = FigureEntry(**{k: row[k].strip() for k in COLUMNS})
            if entry.status not in STATUSES:
                raise ValueError(f"{path}, line {line}: unknown status {entry.status!r}")
            if entry.figure in seen:
                raise ValueError(f"{path}, line {line}: figure {entry.figure} listed twice")
            if entry.status in DRAWN and not entry.file:
                raise ValueError(f"{path}, line {line}: a reproduced figure needs a file")
            if entry.counterpart and entry.status not in DRAWN:
                raise ValueError(f"{path}, line {line}: a counterpart needs a drawn figure")
            seen.add(entry.figure)
            entries.append(entry)
    return entries
