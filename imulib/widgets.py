"""Knobs for the chapters: live sliders in JupyterLab, a fixed seeded figure everywhere else.

A chapter's interactive cell calls :func:`knobs` with a plotting function and the sliders it
takes. With ``interactive=True`` (set it in the chapter's parameters cell when you read the
chapter in JupyterLab) the function is re-run live as the sliders move, through ipywidgets,
in one panel. With ``interactive=False`` — the default, so that papermill, nbval,
``make figures`` and the site all show the same bytes — it is called once with the sliders'
default values, and below that figure a small grid shows what each knob does: the figure
again at a lower and a higher setting of one knob at a time (:attr:`Slider.grid`), so that a
reader of the static site sees the effect of the slider instead of a dead control.
"""

from __future__ import annotations

import base64
import html
import io
import math
from dataclasses import dataclass

import matplotlib.pyplot as plt

__all__ = ["Slider", "knob_panel", "knobs", "settings_grid"]

#: Resolution of the grid's figures, dots per inch: a 7-inch figure is 770 px wide, shown at
#: least 600 px wide (one row per knob, which scrolls sideways where the page is narrower), so
#: that an 8 pt title is ≥ 9 px and a 10 pt tick label ≥ 11 px tall on the screen.
GRID_DPI = 110


@dataclass(frozen=True)
class Slider:
    """One knob: a float slider, linear or logarithmic.

    Attributes
    ----------
    value : float
        Default (also the static figure's value).
    low, high : float
        Range; for ``log=True`` the range of the value itself (not of its exponent).
    log : bool
        Logarithmic slider (for q, r and other scale parameters).
    description : str
        Label shown next to the slider.
    grid : tuple of float
        Settings the static grid shows besides ``value``; default: halfway (on the slider's
        scale) between ``low`` and ``value`` and between ``value`` and ``high``.
    """

    value: float
    low: float
    high: float
    log: bool = False
    description: str = ""
    grid: tuple = ()

    def __post_init__(self):
        if not self.low <= self.value <= self.high:
            raise ValueError(f"slider value {self.value} outside [{self.low}, {self.high}]")
        if self.log and self.low <= 0:
            raise ValueError("a logarithmic slider needs a positive range")
        for v in self.grid:
            if not self.low <= v <= self.high:
                raise ValueError(f"grid setting {v} outside [{self.low}, {self.high}]")

    def settings(self) -> list[float]:
        """The values the static grid shows, in increasing order (``value`` included)."""
        if self.grid:
            return sorted({*self.grid, self.value})
        if self.log:
            mids = [math.sqrt(self.low * self.value), math.sqrt(self.value * self.high)]
        else:
            mids = [(self.low + self.value) / 2, (self.value + self.high) / 2]
        return sorted({float(f"{m:.2g}") for m in mids} | {self.value})

    def widget(self, name: str):
        """The ipywidgets control for this knob."""
        import ipywidgets  # lazy: dev-only (JupyterLab's sliders); imulib loads without it

        label = self.description or name
        if self.log:
            return ipywidgets.FloatLogSlider(
                value=self.value, min=math.log10(self.low), max=math.log10(self.high),
                step=0.05, description=label, continuous_update=False,
            )  # fmt: skip
        return ipywidgets.FloatSlider(
            value=self.value, min=self.low, max=self.high, step=(self.high - self.low) / 100,
            description=label, continuous_update=False,
        )  # fmt: skip


def _default(knob):
    return knob.value if isinstance(knob, Slider) else knob[0]


def knob_panel(function, **sliders):
    """The ipywidgets panel (sliders and output) that re-runs ``function`` live; not displayed."""
    import ipywidgets  # lazy: dev-only, as above

    controls = {k: (s.widget(k) if isinstance(s, Slider) else list(s)) for k, s in sliders.items()}
    return ipywidgets.interactive(function, **controls)


def _draw(function, values: dict) -> list[bytes]:
    """PNG bytes of every Matplotlib figure ``function(**values)`` opens (shown or not)."""
    before, show = set(plt.get_fignums()), plt.show
    plt.show = lambda *args, **kwargs: None  # the grid shows the figures, small
    try:
        function(**values)
    finally:
        plt.show = show
    pngs = []
    for number in sorted(set(plt.get_fignums()) - before):
        fig = plt.figure(number)
        buffer = io.BytesIO()
        fig.savefig(buffer, format="png", dpi=GRID_DPI, metadata={"Software": None})
        plt.close(fig)
        pngs.append(buffer.getvalue())
    return pngs


def _label(name: str, knob, value) -> str:
    label = knob.description or name if isinstance(knob, Slider) else name
    return f"{label} = {value:.3g}" if isinstance(value, float) else f"{label} = {value}"


def settings_grid(function, **sliders) -> str:
    """HTML of the static grid: ``function``'s figures with one knob moved at a time.

    Each row moves one knob over its :meth:`Slider.settings` (a list knob over its items)
    with the others at their defaults; the default setting is drawn once and reused.
    """
    defaults = {k: _default(s) for k, s in sliders.items()}
    cache: dict[tuple, list[bytes]] = {}
    rows = []
    for name, knob in sliders.items():
        values = knob.settings() if isinstance(knob, Slider) else list(knob)
        cells = []
        for value in values:
            setting = {**defaults, name: value}
            key = tuple(setting.items())
            if key not in cache:
                cache[key] = _draw(function, setting)
            caption = html.escape(
                _label(name, knob, value) + (" (default)" if value == defaults[name] else "")
            )
            for png in cache[key]:
                data = base64.b64encode(png).decode()
                cells.append(
                    f'<figure style="margin:0"><img src="data:image/png;base64,{data}" '
                    f'alt="{caption}" style="width:100%;height:auto">'
                    f'<figcaption style="font-size:80%">{caption}</figcaption></figure>'
                )
        rows.append(
            '<div class="imulib-knob-grid" style="display:grid;gap:4px;grid-auto-flow:column;'
            'grid-auto-columns:minmax(600px,1fr);overflow-x:auto">' + "".join(cells) + "</div>"
        )
    return (
        "<p><b>What the knobs do</b> (static copy; set <code>interactive = True</code> "
        "in JupyterLab for live sliders): one knob moved at a time.</p>" + "".join(rows)
    )


def knobs(function, *, interactive: bool = False, grid: bool = True, **sliders):
    """Call ``function(**values)`` with the defaults and show a settings grid, or live sliders.

    Parameters
    ----------
    function : callable
        Draws a figure from keyword arguments (one per slider) plus any fixed choices the
        caller binds with :func:`functools.partial`.
    interactive : bool
        True: display one ipywidgets panel that re-runs ``function`` on every change
        (JupyterLab). False: call it once with each :class:`Slider`'s ``value``.
    grid : bool
        Static mode only: also display :func:`settings_grid` (when IPython can display HTML).
    **sliders : Slider or list
        One per keyword of ``function``; a list becomes a drop-down of its items (the first is
        the default).

    Returns
    -------
    The function's return value (static), or None (interactive: the panel is displayed once,
    and not returned, so that a cell ending in ``knobs(...)`` shows one panel, not two).
    """
    from IPython.display import HTML, display  # lazy: dev-only (the kernel's display)

    if interactive:
        display(knob_panel(function, **sliders))
        return None
    result = function(**{k: _default(s) for k, s in sliders.items()})
    if grid:
        display(HTML(settings_grid(function, **sliders)))
    return result
