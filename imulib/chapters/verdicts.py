"""Observations of the thesis as computed quantities with a threshold (chapters 3 and 4).

A verdict such as "the y position turns back near iteration 800" or "the q is consistent" is
decided here by a number and a threshold, so that the chapter can print the number, mark it on
its figure and assert it.

* :func:`turning_points` — local minima of a curve after which it rises by at least a threshold
  (a "turn"), with the rise and where it ends (chapter 3, Fig. 5.10).
* :func:`verdict_table` — the Markdown table of the thesis's observations, their verdicts and
  the numbers that decide them (chapters 3 and 4).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["Turn", "turning_points", "verdict_table"]


@dataclass(frozen=True)
class Turn:
    """A local minimum of a curve and the rise that follows it.

    Attributes
    ----------
    index : int
        Sample index of the minimum (0-based; the thesis's iteration is ``index + 1``).
    value : float
        The curve at the minimum.
    rise : float
        Largest value after the minimum, before the curve first falls below the minimum again
        (or the record ends), minus the minimum.
    peak_index : int
        Where that largest value is.
    falls_again : bool
        Whether the curve later falls below the minimum again (the turn is only local).
    """

    index: int
    value: float
    rise: float
    peak_index: int
    falls_again: bool


def turning_points(y, threshold: float) -> list[Turn]:
    """Local minima of ``y`` followed by a rise of at least ``threshold``.

    Parameters
    ----------
    y : array_like, shape (N,)
        The curve (e.g. an estimated position, m).
    threshold : float
        Smallest rise that counts as a turn, in the units of ``y`` (> 0).

    Returns
    -------
    list of Turn
        In order of ``index``; a minimum is kept only if it is the lowest point since the
        previous kept turn's peak, so a noisy descent yields one turn, not many.

    Raises
    ------
    ValueError
        A threshold that is not positive, or ``y`` that is not a finite 1-D array.
    """
    y = np.asarray(y, dtype=float)
    if y.ndim != 1 or y.size < 3 or not np.all(np.isfinite(y)):
        raise ValueError("y must be a finite 1-D array of at least 3 samples")
    if not threshold > 0:
        raise ValueError(f"threshold must be positive, got {threshold!r}")
    turns, start = [], 0
    while start < y.size - 1:
        # The running minimum from `start`; a turn is confirmed once y rises `threshold` above it.
        low = np.minimum.accumulate(y[start:])
        above = np.flatnonzero(y[start:] - low >= threshold)
        if above.size == 0:
            break
        confirm = start + int(above[0])
        i = start + int(np.argmin(y[start : confirm + 1]))
        below = np.flatnonzero(y[i + 1 :] < y[i])
        end = i + 1 + int(below[0]) if below.size else y.size
        j = i + int(np.argmax(y[i:end]))
        turns.append(Turn(i, float(y[i]), float(y[j] - y[i]), j, bool(below.size)))
        start = end if below.size else y.size
    return turns


def verdict_table(rows, counterpart):
    """The Markdown table of the thesis's observations and their verdicts.

    ``rows``: ``(figures, what the thesis reports, verdict, the deciding number)``;
    ``counterpart``: figures → the real counterpart (``—`` where there is none); a table of
    chapter 3 or 4, displayed as Markdown.
    """
    head = (
        "| thesis figures | what the thesis reports | verdict | the number that decides it "
        "| real counterpart |\n|---|---|---|---|---|\n"
    )
    return head + "\n".join(
        f"| {a} | {b} | {c} | {d} | {counterpart.get(a, '—')} |" for a, b, c, d in rows
    )
