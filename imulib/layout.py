"""The compendium's checkout layout, defined once: its root and the folders in it.

In a checkout (``make env`` installs the package editable) the package sits beside ``data/``,
``figures/``, ``notebooks/`` and ``build/``, and :data:`ROOT` is the package's parent folder. An
installed (non-editable) package lives in ``site-packages`` with no checkout beside it: the root
is then the nearest folder, from the working directory up, that holds ``figures/FIGURES.csv``
(the checkout a user works in, e.g. a chapter run from ``notebooks/``), else the working
directory itself. The environment variable ``IMULIB_DATA_DIR`` moves the data folder alone
(a copy of ``data/`` elsewhere); it is read here and nowhere else.
"""

from __future__ import annotations

import os
from pathlib import Path

__all__ = [
    "ROOT",
    "DATA_DIR",
    "FIGURES_DIR",
    "FIGURE_MAP",
    "NOTEBOOKS_DIR",
    "CHAPTER_GLOB",
    "chapters",
    "BUILD_DIR",
    "find_root",
]

#: What marks a checkout's root: its figure map.
MARKER = Path("figures") / "FIGURES.csv"


def find_root(package_dir: Path, cwd: Path) -> Path:
    """The checkout's root for the package folder ``package_dir`` and the working directory.

    The package's parent if it holds :data:`MARKER` (a checkout); else the nearest folder from
    ``cwd`` up that holds it (an installed package used in a checkout); else ``cwd``.

    >>> find_root(Path(__file__).resolve().parent, Path("/")) == ROOT
    True
    """
    for folder in (package_dir.parent, cwd, *cwd.parents):
        if (folder / MARKER).is_file():
            return folder
    return cwd


#: The compendium's checkout (see the module docstring).
ROOT = find_root(Path(__file__).resolve().parent, Path.cwd())
#: The data files and their checksum manifest (``IMULIB_DATA_DIR`` if set).
DATA_DIR = Path(os.environ.get("IMULIB_DATA_DIR") or ROOT / "data")
#: The committed figures, their manifest and the figure map.
FIGURES_DIR = ROOT / "figures"
#: The figure map: thesis figure → caption, notebook, file, status (:mod:`imulib.figure_map`).
FIGURE_MAP = FIGURES_DIR / "FIGURES.csv"
#: The chapters.
NOTEBOOKS_DIR = ROOT / "notebooks"
#: Everything generated that is not committed (executed copies, test runs, the book).
BUILD_DIR = ROOT / "build"

#: The chapters' file names: two digits, an appendix's letter if it is one, a dash and a name
#: (``01-sensor.ipynb``, ``06a-real-motion-investigations.ipynb``). The Makefile's
#: ``NOTEBOOKS`` lists the same files (a test checks it).
CHAPTER_GLOB = "[0-9][0-9]*-*.ipynb"


def chapters(notebooks_dir: Path = NOTEBOOKS_DIR) -> list[Path]:
    """The chapters and appendices, in reading order (``06`` before ``06a``)."""
    return sorted(Path(notebooks_dir).glob(CHAPTER_GLOB))
