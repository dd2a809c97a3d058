"""Helpers of the chapters that are not part of the library proper (tested like the library).

One module per chapter, in the manner of Labbe's *Kalman and Bayesian Filters in Python*
``*_internal.py`` files: :mod:`~imulib.chapters.verdicts` holds the computed observations that
the chapters' verdict tables rest on (a turning point); :mod:`~imulib.chapters.robot` cuts the
robot recordings' pure translation, the real counterpart of the Kalman figures;
:mod:`~imulib.chapters.real_motion` holds chapter 6's session (records, calibration, filter runs,
keyed by board and path) and :mod:`~imulib.chapters.real_motion_plots` its figures.
"""
