"""Figure style and saving: one look for every chapter, reproducible files.

A figure is saved under ``figures/`` with the thesis figure number in its name
(``fig-5.13.png`` is "Şekil 5.13"), with a corner label saying how it was made:
``real`` (a public recording), ``simulated`` (the stand-in built from the thesis's
error model), ``simulated-ideal`` (an ideal sensor: white noise and the ADC only, the
thesis's synthetic data) or ``theory`` (a closed form, no data). A thesis figure is drawn
with :func:`thesis_figure`, which takes its caption from ``figures/FIGURES.csv``.
PNG metadata that would change from run to run or machine
to machine (the Matplotlib version string) is stripped, so ``make figures`` twice gives
the same bytes on one machine.

Across machines the *pixels* can differ in the last bits: NumPy chooses its SIMD kernels
(SSE, AVX2, AVX-512, NEON) by CPU at run time, and their sums differ in the last ulps, which
can move an antialiased edge by one grey level. So a figure is compared as an image, by the
RMS difference of its pixels (the convention of ``matplotlib.testing.compare`` and
pytest-mpl), and :func:`save_figure` keeps the file already there when the new rendering
equals it within :data:`RMS_TOLERANCE`: on a clean checkout ``make figures`` then leaves the
committed bytes in place on any CPU, and still rewrites a figure that really changed.

How a figure is saved is a :class:`FigureSettings` (where figures go by default, a log of
the saves, a nudge, rewrite), never an environment variable. A reader needs none of it; the
runner (:mod:`imulib.tooling.notebooks`) and the tests choose one with :func:`configure` or
:func:`use_settings` in their own process, and hand it to the kernel that runs a chapter
explicitly (``imulib.tooling.notebooks.kernel_arguments``: the kernel starts by calling
:func:`configure`). :func:`save_figure` also takes one as ``settings=``.
"""

from __future__ import annotations

import hashlib
import io
import json
import math
import textwrap
from contextlib import contextmanager
from dataclasses import asdict, dataclass, replace
from functools import lru_cache
from pathlib import Path

import matplotlib as mpl
import matplotlib.pyplot as plt
import numpy as np
from PIL import Image  # (Pillow: Matplotlib's own dependency)

from . import layout
from .figure_map import read_map
from .files import write_atomic

__all__ = [
    "STYLE",
    "use_style",
    "save_figure",
    "label_provenance",
    "PROVENANCE",
    "RMS_TOLERANCE",
    "image_rms",
    "thesis_caption",
    "thesis_title",
    "thesis_figure",
    "finish",
    "FigureSettings",
    "figure_settings",
    "configure",
    "use_settings",
]

#: Largest RMS pixel difference (0–255 grey levels, over every pixel and RGB channel) at which
#: two renderings of a figure count as the same figure. Measured on this compendium's figures:
#: NumPy's AVX-512 kernels against its AVX2 ones change ch02-bias-instability.png by RMS 0.005
#: (21 pixels, one grey level each); a changed tick-label digit is about 2, one line of a plot
#: moved by one pixel or drawn in another colour 4–14. 0.25 sits 50× above the first and 8×
#: below the smallest real change. (pytest-mpl's default, 2, is meant for different FreeType
#: builds; the pinned Matplotlib wheels bundle one FreeType, so we can be much stricter.)
RMS_TOLERANCE = 0.25

#: rcParams shared by every chapter. DejaVu Sans ships with Matplotlib, so text renders
#: the same on every machine; Turkish letters (ş, ğ, ı) are in it.
STYLE = {
    "figure.figsize": (7.0, 4.0),
    "figure.dpi": 100,
    "savefig.dpi": 110,
    "font.family": "DejaVu Sans",
    "font.size": 10,
    "axes.grid": True,
    "grid.alpha": 0.3,
    "axes.spines.top": False,
    "axes.spines.right": False,
    "legend.frameon": False,
    "lines.linewidth": 1.2,
    "svg.hashsalt": "imulib",
    "path.simplify": True,
}

#: Provenance labels and what they mean (Claerbout's ER/CR/NR, adapted).
PROVENANCE = {
    "real": "real public recording",
    "simulated": "simulated stand-in (thesis error model)",
    "simulated-ideal": "simulated ideal sensor (white noise and ADC only)",
    "demonstration+simulated": "demonstration model (exaggerated error) and simulated stand-in",
    "real+simulated": "real recording and simulated stand-in",
    "theory": "closed form, no data",
}


def use_style() -> None:
    """Apply :data:`STYLE` to Matplotlib (call once at the top of a chapter)."""
    mpl.rcParams.update(STYLE)


def label_provenance(fig, provenance: str) -> None:
    """Write the provenance label in the figure's lower-right corner.

    Raises
    ------
    ValueError
        If ``provenance`` is not a key of :data:`PROVENANCE`.
    """
    if provenance not in PROVENANCE:
        raise ValueError(f"provenance must be one of {sorted(PROVENANCE)}, got {provenance!r}")
    fig.text(
        0.995, 0.005, PROVENANCE[provenance], ha="right", va="bottom", fontsize=7, color="0.45"
    )


def _load_rgb(png) -> np.ndarray:
    source = io.BytesIO(png) if isinstance(png, bytes) else png
    with Image.open(source) as im:
        return np.asarray(im.convert("RGB"), dtype=np.int16)


def image_rms(expected, actual) -> float:
    """RMS difference of two PNG images, in grey levels (0–255), over pixels and channels.

    The measure of ``matplotlib.testing.compare.calculate_rms`` (and pytest-mpl).

    Parameters
    ----------
    expected, actual : bytes or path-like
        PNG files or their bytes.

    Returns
    -------
    float
        0 for identical pixels; ``inf`` if the sizes differ.

    Examples
    --------
    >>> import matplotlib.pyplot as plt
    >>> fig, ax = plt.subplots(figsize=(1, 1), dpi=50)
    >>> png = io.BytesIO(); fig.savefig(png, format="png"); plt.close(fig)
    >>> image_rms(png.getvalue(), png.getvalue())
    0.0
    """
    a, b = _load_rgb(expected), _load_rgb(actual)
    if a.shape != b.shape:
        return float("inf")
    return float(np.sqrt(np.mean((a - b).astype(np.float64) ** 2)))


def _nudge(fig, relative: float, name: str) -> None:
    """Multiply every plotted y value by ``1 + relative·u``, u seeded uniform in [−1, 1]."""
    rng = np.random.default_rng(int.from_bytes(hashlib.sha256(name.encode()).digest()[:8]))
    for ax in fig.axes:
        for line in ax.lines:
            y = np.asarray(line.get_ydata(), dtype=float)
            line.set_ydata(y * (1 + relative * rng.uniform(-1, 1, y.shape)))
        for coll in ax.collections:  # fill_between bands, scatter markers' paths
            for path in coll.get_paths():
                v = path.vertices
                if v.flags.writeable:
                    v[:, 1] = v[:, 1] * (1 + relative * rng.uniform(-1, 1, len(v)))


@dataclass(frozen=True)
class FigureSettings:
    """How :func:`save_figure` saves a figure (the defaults are what a reader needs).

    Attributes
    ----------
    figures_dir : pathlib.Path or None
        Where a figure goes when the chapter's ``figures_dir`` is ``None``; ``None``: the
        compendium's ``figures/``.
    log : pathlib.Path or None
        A file to which every save appends one JSON line: the file's name, its folder, what
        happened (``new``, ``identical``, ``kept``, ``written``) and the RMS difference.
    nudge : float
        A relative size, e.g. ``1e-6``: before saving, every plotted y value is multiplied by
        ``1 + nudge·u``, ``u`` a seeded uniform draw in [−1, 1]. The tests use it to make the
        figures differ from the committed run below a pixel, as another CPU does, on any
        machine. 0: no nudge.
    rewrite : bool
        Write every figure that differs at all, within the tolerance too (``make figures
        REWRITE=1``, after an intended change smaller than :data:`RMS_TOLERANCE`; ``make
        manifest`` then records it).

    Examples
    --------
    >>> s = FigureSettings(nudge=1e-12)
    >>> FigureSettings.from_json(s.to_json()) == s
    True
    """

    figures_dir: Path | None = None
    log: Path | None = None
    nudge: float = 0.0
    rewrite: bool = False

    def __post_init__(self):
        for name in ("figures_dir", "log"):
            value = getattr(self, name)
            if value is not None:
                object.__setattr__(self, name, Path(value))
        nudge = float(self.nudge)
        if not (math.isfinite(nudge) and nudge >= 0):
            raise ValueError(f"nudge must be a finite number >= 0, got {self.nudge!r}")
        object.__setattr__(self, "nudge", nudge)
        object.__setattr__(self, "rewrite", bool(self.rewrite))

    def to_json(self) -> str:
        """The settings as one line of JSON (what crosses to a chapter's kernel)."""
        fields = asdict(self)
        for name in ("figures_dir", "log"):
            fields[name] = None if fields[name] is None else str(fields[name])
        return json.dumps(fields, sort_keys=True)

    @classmethod
    def from_json(cls, text: str) -> FigureSettings:
        """The settings :meth:`to_json` wrote."""
        return cls(**json.loads(text))


_settings = FigureSettings()


def figure_settings() -> FigureSettings:
    """The settings :func:`save_figure` uses in this process when given none."""
    return _settings


def configure(settings: FigureSettings | None = None, /, **changes) -> FigureSettings:
    """Make ``settings`` (default: the current ones), with ``changes``, this process's
    settings; returns the previous ones.

    >>> previous = configure(nudge=1e-12)
    >>> figure_settings().nudge
    1e-12
    >>> _ = configure(previous)
    """
    global _settings
    previous = _settings
    _settings = replace(previous if settings is None else settings, **changes)
    return previous


@contextmanager
def use_settings(settings: FigureSettings | None = None, /, **changes):
    """:func:`configure` for the ``with`` block only; yields the settings in force.

    >>> with use_settings(rewrite=True) as s:
    ...     s.rewrite, figure_settings().rewrite
    (True, True)
    >>> figure_settings().rewrite
    False
    """
    previous = configure(settings, **changes)
    try:
        yield _settings
    finally:
        configure(previous)


def _log(log: Path | None, event: dict) -> None:
    if log is not None:
        with open(log, "a", encoding="utf-8") as fh:
            fh.write(json.dumps(event) + "\n")


def save_figure(
    fig,
    name: str,
    figures_dir=None,
    *,
    provenance: str | None = None,
    settings: FigureSettings | None = None,
) -> Path:
    """Save ``fig`` as ``<figures_dir>/<name>.png`` with reproducible bytes.

    If the file exists and the new rendering equals it within :data:`RMS_TOLERANCE`, the
    file is left as it is (see the module docstring: another CPU's last bits must not
    rewrite a committed figure); otherwise it is replaced.

    Parameters
    ----------
    fig : matplotlib.figure.Figure
    name : str
        File stem, by thesis figure number: ``"fig-5.13"``; extra figures ``"ch01-…"``.
    figures_dir : path-like, optional
        Output folder (created if needed). Default (``None``): the settings'
        ``figures_dir`` if set, else ``figures/`` of the compendium.
    provenance : str, optional
        A key of :data:`PROVENANCE`, written into the figure corner.
    settings : FigureSettings, optional
        How to save; default: this process's (:func:`figure_settings`).

    Returns
    -------
    pathlib.Path
        The figure's file.
    """
    settings = _settings if settings is None else settings
    if figures_dir is None:
        figures_dir = settings.figures_dir or layout.FIGURES_DIR
    out = Path(figures_dir)
    out.mkdir(parents=True, exist_ok=True)
    if provenance is not None:
        label_provenance(fig, provenance)
    if settings.nudge:
        _nudge(fig, settings.nudge, name)
    target = out / f"{name}.png"
    buffer = io.BytesIO()
    # No Software/creation-time chunks: the bytes depend only on the pixels.
    fig.savefig(buffer, format="png", metadata={"Software": None})
    png = buffer.getvalue()
    status, rms = "new", None
    if target.is_file():
        old = target.read_bytes()
        rms = 0.0 if old == png else image_rms(old, png)
        keep = rms <= RMS_TOLERANCE and not settings.rewrite
        status = "identical" if old == png else "kept" if keep else "written"
    if status in ("new", "written"):
        write_atomic(target, png)  # an interrupted run leaves the old file or the new
    _log(settings.log, {"file": target.name, "dir": str(out.resolve()), "status": status,
                        "rms": rms})  # fmt: skip
    return target


def close(fig) -> None:
    """Close a figure after it has been shown and saved (keeps notebook memory flat)."""
    plt.close(fig)


@lru_cache(maxsize=1)
def _captions() -> dict[str, str]:
    return {entry.figure: entry.title for entry in read_map()}


def thesis_caption(number: str) -> str:
    """The caption of thesis figure ``number`` ("5.13"), as ``figures/FIGURES.csv`` gives it.

    Raises
    ------
    KeyError
        If the map has no such figure.
    """
    try:
        return _captions()[str(number)]
    except KeyError:
        raise KeyError(f"figure {number} is not in figures/FIGURES.csv") from None


def thesis_title(number: str, detail: str | None = None, width: int = 78) -> str:
    """``"Fig. <number> — <caption>"``, wrapped to ``width`` characters, plus ``detail``."""
    text = textwrap.fill(f"Fig. {number} — {thesis_caption(number)}", width)
    return text if detail is None else f"{text}\n{detail}"


def finish(fig, name: str, figures_dir=None, provenance: str | None = None, show: bool = True):
    """Lay out, save (:func:`save_figure`), show inline and close ``fig``; returns the path."""
    fig.tight_layout()
    path = save_figure(fig, name, figures_dir, provenance=provenance)
    if show:
        plt.show()
    close(fig)
    return path


def _thinned(n: int) -> slice:
    # Every sample up to 10,000, else every 5th…: a 700-pixel line looks the same, and draws faster.
    return slice(None, None, max(1, n // 10_000))


def thesis_figure(
    number: str,
    panels,
    *,
    provenance: str,
    figures_dir=None,
    detail: str | None = None,
    xlabel: str = "iteration",
    xscale: str = "linear",
    size=(7.0, None),
    show: bool = True,
):
    """Draw, save and show thesis figure ``number`` from a list of panels.

    Parameters
    ----------
    number : str
        Thesis figure number, e.g. ``"5.13"``; the file is ``fig-<number>.png`` and the
        title is the caption in ``figures/FIGURES.csv`` (:func:`thesis_title`).
    panels : list of dict
        One dict per stacked panel (shared x axis), with keys ``lines`` — a list of
        ``(x, y, kwargs)`` passed to ``Axes.plot`` (long series are thinned for drawing
        only) — and optionally ``band`` — ``(x, low, high, kwargs)`` for ``fill_between``
        —, ``hlines`` — ``(y, kwargs)`` for ``axhline`` —, ``vlines``, ``ylabel``,
        ``yscale``, ``ylim`` and ``legend`` (kwargs of ``Axes.legend``).
    provenance : str
        A key of :data:`PROVENANCE` (the corner stamp).
    figures_dir : path-like, optional
        As in :func:`save_figure`.
    detail : str, optional
        A line under the caption (data set, tuning).
    xlabel, xscale : str
        Label and scale of the shared x axis.
    size : (float, float or None)
        Figure size in inches; height None: 2.3 + 2.1 per panel.
    show : bool
        Show the figure inline before closing it.

    Returns
    -------
    pathlib.Path
        The file written.
    """
    width, height = size
    height = 2.3 + 2.1 * len(panels) if height is None else height
    if len(panels) == 1 and size[1] is None:
        height = 4.0 + (0.3 if detail else 0.0)
    fig, axes = plt.subplots(len(panels), 1, figsize=(width, height), sharex=True, squeeze=False)
    for ax, panel in zip(axes[:, 0], panels, strict=True):
        if "band" in panel:
            x, low, high, kwargs = panel["band"]
            sel = _thinned(len(x))
            ax.fill_between(x[sel], low[sel], high[sel], **{"lw": 0, **kwargs})
        for x, y, kwargs in panel.get("lines", ()):
            sel = _thinned(len(x))
            ax.plot(x[sel], y[sel], **kwargs)
        for y, kwargs in panel.get("hlines", ()):
            ax.axhline(y, **kwargs)
        for x, kwargs in panel.get("vlines", ()):
            ax.axvline(x, **kwargs)
        ax.set_yscale(panel.get("yscale", "linear"))
        if "ylim" in panel:
            ax.set_ylim(*panel["ylim"])
        ax.set_xscale(xscale)
        ax.set_ylabel(panel.get("ylabel", ""))
        ax.legend(**{"fontsize": 8, **panel.get("legend", {})})
    axes[-1, 0].set_xlabel(xlabel)
    axes[0, 0].set_title(thesis_title(number, detail), fontsize=9.5)
    return finish(fig, f"fig-{number}", figures_dir, provenance, show)
