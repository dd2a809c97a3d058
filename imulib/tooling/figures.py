"""The figure map (thesis figure → notebook → file → status) and the figure checksums.

``figures/FIGURES.csv`` is the machine-readable map, read by :func:`imulib.figure_map.read_map`
(re-exported here with :class:`~imulib.figure_map.FigureEntry` and the statuses). The README's
table is generated from it (``python -m imulib.tooling.figures readme``), and the tests
check that the two agree.

``figures/MANIFEST.sha256`` holds the SHA-256 of every committed PNG: on a clean
checkout, ``figures/`` must match it byte for byte (:func:`check`). nbval does not compare
images, so the figure regression compares regenerated figures with the committed ones *as
images* (:func:`compare`): equal within :data:`imulib.plotting.RMS_TOLERANCE` passes, a figure
that really changed fails with its name and RMS. After an intended change of a figure,
refresh the manifest with ``make manifest`` and commit both.

Command line::

    python -m imulib.tooling.figures readme       # the README's figure table from FIGURES.csv
    python -m imulib.tooling.figures manifest     # figures/MANIFEST.sha256 from figures/*.png
    python -m imulib.tooling.figures manifest fig-5.9.png ...  # those entries only
    python -m imulib.tooling.figures check        # figures/*.png against the manifest (bytes)
    python -m imulib.tooling.figures compare DIR  # DIR/*.png against figures/ (RMS, tolerance)
"""

from __future__ import annotations

import sys
from pathlib import Path

from .. import layout
from ..checksums import read_manifest, sha256_of
from ..figure_map import COLUMNS, DRAWN, STATUSES, FigureEntry, read_map
from ..plotting import RMS_TOLERANCE, image_rms

__all__ = [
    "FIGURES_DIR",
    "STATUSES",
    "COLUMNS",
    "DRAWN",
    "FigureEntry",
    "read_map",
    "readme_table",
    "check",
    "compare",
]

FIGURES_DIR = layout.FIGURES_DIR
MAP_FILE = layout.FIGURE_MAP
MANIFEST = FIGURES_DIR / "MANIFEST.sha256"
README = layout.ROOT / "README.md"
BEGIN, END = "<!-- figure-map:begin -->", "<!-- figure-map:end -->"


def readme_table(entries: list[FigureEntry]) -> str:
    """The figure map as a Markdown table (the README's copy)."""
    lines = [
        "| Şekil | title | notebook | file | status | real-data counterpart |",
        "|---|---|---|---|---|---|",
    ]
    for e in entries:
        nb = f"[{e.notebook}](notebooks/{e.notebook})" if e.notebook else ""
        file = f"[{e.file}](figures/{e.file})" if e.file else "—"
        other = ", ".join(f"[{c}](figures/{c})" for c in e.counterparts) or "—"
        lines.append(f"| {e.figure} | {e.title} | {nb} | {file} | {STATUSES[e.status]} | {other} |")
    return "\n".join(lines)


def readme_block(entries: list[FigureEntry]) -> str:
    """The generated README block, markers included."""
    return f"{BEGIN}\n{readme_table(entries)}\n{END}"


def write_readme(readme: Path = README) -> None:
    """Replace the block between the figure-map markers in the README."""
    text = readme.read_text(encoding="utf-8")
    start, end = text.index(BEGIN), text.index(END) + len(END)
    readme.write_text(text[:start] + readme_block(read_map()) + text[end:], encoding="utf-8")


def write_manifest(figures_dir: Path = FIGURES_DIR, names=None) -> None:
    """Record the SHA-256 of every PNG in ``figures_dir`` (or of the PNGs ``names`` only).

    With ``names`` the other entries of the manifest are kept as they are, so that a change of
    some figures records those and nothing else (a name that is not a PNG there is an error).
    """
    if names is None:
        entries = {p.name: sha256_of(p) for p in figures_dir.glob("*.png")}
    else:
        entries = read_manifest(figures_dir / "MANIFEST.sha256")
        for name in names:
            path = figures_dir / Path(name).name
            if path.suffix != ".png" or not path.is_file():
                raise ValueError(f"{name}: not a PNG in {figures_dir}")
            entries[path.name] = sha256_of(path)
    lines = [f"{entries[n]}  {n}" for n in sorted(entries)]
    (figures_dir / "MANIFEST.sha256").write_text("\n".join(lines) + "\n")


def check(figures_dir: Path = FIGURES_DIR, manifest: Path = MANIFEST) -> list[str]:
    """Differences between the PNGs in ``figures_dir`` and the manifest (empty: all equal)."""
    expected = read_manifest(manifest)
    actual = {p.name: sha256_of(p) for p in figures_dir.glob("*.png")}
    problems = [f"missing  {n}" for n in sorted(set(expected) - set(actual))]
    problems += [f"new      {n}" for n in sorted(set(actual) - set(expected))]
    problems += [
        f"changed  {n}" for n in sorted(set(actual) & set(expected)) if actual[n] != expected[n]
    ]
    return problems


def compare(
    actual_dir: Path, expected_dir: Path = FIGURES_DIR, *, tolerance: float = RMS_TOLERANCE
) -> list[str]:
    """Figures of ``actual_dir`` that differ *as images* from those of ``expected_dir``.

    Parameters
    ----------
    actual_dir : path-like
        Regenerated figures.
    expected_dir : path-like
        The reference (default: the committed ``figures/``).
    tolerance : float
        Largest RMS pixel difference, grey levels 0–255, that still counts as equal.

    Returns
    -------
    list of str
        One line per problem (empty: every figure equal within ``tolerance``):
        ``missing NAME``, ``new NAME``, or ``changed NAME: RMS r > tolerance``.
    """
    actual = {p.name: p for p in Path(actual_dir).glob("*.png")}
    expected = {p.name: p for p in Path(expected_dir).glob("*.png")}
    problems = [f"missing  {n}" for n in sorted(set(expected) - set(actual))]
    problems += [f"new      {n}" for n in sorted(set(actual) - set(expected))]
    for name in sorted(set(actual) & set(expected)):
        a, b = expected[name].read_bytes(), actual[name].read_bytes()
        rms = 0.0 if a == b else image_rms(a, b)
        if rms > tolerance:
            size = " (image size changed)" if rms == float("inf") else ""
            problems.append(f"changed  {name}: RMS {rms:.3f} > {tolerance}{size}")
    return problems


def _main(argv=None) -> int:
    argv = argv or sys.argv[1:] or ["check"]
    command = argv[0]
    if command == "readme":
        write_readme()
    elif command == "manifest":
        write_manifest(names=argv[1:] or None)
    elif command == "check":
        problems = check()
        for p in problems:
            print(p)
        if problems:
            print("figures differ from figures/MANIFEST.sha256; if intended: make manifest")
            return 1
        print(f"figures: {len(list(FIGURES_DIR.glob('*.png')))} files match the manifest")
    elif command == "compare" and len(argv) == 2:
        problems = compare(Path(argv[1]))
        for p in problems:
            print(p)
        if problems:
            return 1
        print(f"figures: every figure of {argv[1]} equals figures/ within RMS {RMS_TOLERANCE}")
    else:
        print(__doc__)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(_main())
