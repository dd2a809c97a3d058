"""The robot recordings' pure translation as a real counterpart of the thesis's Kalman figures.

Path 2 of the robot recordings (data card ``data/README.md``, Rasteiro et al. 2015) begins with
about 14 s of pure translation at constant orientation: down and up along z by about 0.6 m, then
along y. The tool frame then coincides with the robot's base frame, so the accelerometer's y and z
axes measure the translation's accelerations (z plus gravity) and the robot's pose is the truth.
:func:`translation_segment` cuts that stretch and applies the chapters' one preprocessing (the
mean of a still lead-in removed: gravity and the bias together); :func:`nis_q` picks q by the NIS
on irregular timestamps.
"""

from __future__ import annotations

import numpy as np

from .. import datasets, kalman
from ..zupt import window_difference

__all__ = ["translation_segment", "nis_q"]


def translation_segment(
    name: str = "robot-lsm9ds0-path2",
    end_s: float = 14.0,
    lead_in_s: float = 0.5,
    half_window_s: float = 0.1,
) -> dict:
    """The translation at the start of a robot path 2, preprocessed as in chapters 3 and 4.

    Parameters
    ----------
    name : str
        A robot data set with a path 2 (:data:`imulib.datasets.DATASETS`).
    end_s : float
        End of the pure translation, s (the rotations start after about 14 s).
    lead_in_s : float
        The still start whose mean is removed (a parameter, not read off the truth).
    half_window_s : float
        The truth velocity is the position difference over ±``half_window_s`` (the robot's
        positions are interpolated to jittery sensor times: a difference of neighbours is noise).

    Returns
    -------
    dict
        ``t`` (s, from the record's timestamps), ``a`` (m/s², the y and z accelerations with the
        lead-in mean removed), ``lead`` (mask of the lead-in samples), ``sigma_lead`` (their
        scatter per axis), ``p_truth`` and ``v_truth`` (the robot's y and z position, m, relative
        to the start, and its velocity over ±``half_window_s``, m/s), ``q_dev``
        (largest departure of the truth quaternion's scalar part from 1 in the segment) and
        ``first_move_s`` (first time the truth is 1 mm from its start: a check of ``lead_in_s``).
    """
    log = datasets.load(name)
    t_all = log["t_s"].to_numpy()
    seg = t_all < end_s
    t = t_all[seg]
    a = log.loc[seg, ["ay_mps2", "az_mps2"]].to_numpy()
    lead = t < t[0] + lead_in_s
    if lead.sum() < 10:
        raise ValueError(f"{name}: fewer than 10 samples in the first {lead_in_s} s")
    p = log.loc[seg, ["truth_y_m", "truth_z_m"]].to_numpy()
    p = p - p[0]
    moved = np.linalg.norm(p, axis=1) > 1e-3
    step, behind, ahead = window_difference(t, p, half_window_s)
    return {
        "t": t,
        "a": a - a[lead].mean(axis=0),
        "lead": lead,
        "sigma_lead": a[lead].std(axis=0),
        "p_truth": p,
        "v_truth": step / (ahead - behind)[:, None],
        "q_dev": float(np.abs(log.loc[seg, "truth_qw"].to_numpy() - 1).max()),
        "first_move_s": float(t[np.argmax(moved)]) if moved.any() else float("inf"),
    }


def nis_q(make_model, z, *, x0, P0, dt_s, low: float = 1e-12, high: float = 1e3, steps: int = 50):
    """The q at which the time-averaged NIS equals the number of measured components.

    Bisection on log q (the NIS falls as q grows), with the record's own steps ``dt_s``.
    """
    m = None
    for _ in range(steps):
        mid = float(np.sqrt(low * high))
        res = kalman.run(make_model(mid), z, x0=x0, P0=P0, dt_s=dt_s)
        m = res.innovation.shape[1]
        low, high = (mid, high) if kalman.nis(res).mean > m else (low, mid)
    return float(np.sqrt(low * high))
