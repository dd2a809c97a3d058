"""Small helpers that several chapters share (chapters 1 and 2)."""

from __future__ import annotations

__all__ = ["time_window"]


def time_window(df, lo_s, hi_s):
    """The rows of a log with ``lo_s ≤ t_s < hi_s`` (s): a still window, a segment."""
    return df[(df["t_s"] >= lo_s) & (df["t_s"] < hi_s)]
