"""Acceleration to velocity and position: the trapezoid rule, on the record's own timestamps.

The one integrator of the compendium. Chapter 3 teaches it (and shows this source);
chapter 2 uses it for the drift of a biased accelerometer at rest, chapter 4 for the Wiener
model's "measured" velocity and position.
"""

from __future__ import annotations

import numpy as np

__all__ = ["trapezoid"]


def trapezoid(t_s, a):
    """Integrate acceleration twice by the trapezoid rule, from rest at the origin.

    ``v_k = v_{k-1} + (a_{k-1} + a_k)(t_k − t_{k-1})/2`` and the same for ``p`` from ``v``,
    with ``v_0 = p_0 = 0``: the thesis's velocity and position "converted from the
    acceleration" (§5, the measurement of model 1).

    Parameters
    ----------
    t_s : (N,) array_like
        Sample times, s, increasing; they need not be evenly spaced.
    a : (N,) or (N, k) array_like
        Acceleration, m/s² (one column per axis).

    Returns
    -------
    v, p : ndarray
        Velocity [m/s] and position [m], the shape of ``a``.

    Raises
    ------
    ValueError
        If the lengths differ or the times do not increase.

    Examples
    --------
    >>> v, p = trapezoid([0.0, 1.0, 2.0], [1.0, 1.0, 1.0])
    >>> v.tolist(), p.tolist()
    ([0.0, 1.0, 2.0], [0.0, 0.5, 2.0])
    """
    t_s = np.asarray(t_s, dtype=float)
    a = np.asarray(a, dtype=float)
    if a.shape[0] != t_s.shape[0]:
        raise ValueError(f"t_s has {t_s.shape[0]} samples, a has {a.shape[0]}")
    step = np.diff(t_s)
    if np.any(step <= 0):
        raise ValueError(f"t_s must increase; first bad step at index {int(np.argmax(step <= 0))}")
    step = step.reshape((-1,) + (1,) * (a.ndim - 1))
    v = np.zeros_like(a)
    v[1:] = np.cumsum((a[1:] + a[:-1]) / 2 * step, axis=0)
    p = np.zeros_like(a)
    p[1:] = np.cumsum((v[1:] + v[:-1]) / 2 * step, axis=0)
    return v, p
