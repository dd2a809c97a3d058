"""Helpers of the chapters that are not part of the library proper (tested like the library).

One module per chapter, in the manner of Labbe's *Kalman and Bayesian Filters in Python*
``*_internal.py`` files, so that a chapter's cells keep its equations, its parameters and one
call per figure:

* :mod:`~imulib.chapters.sensor` — chapter 1: the sensor table, the recording, its still checks;
* :mod:`~imulib.chapters.error_model` and :mod:`~imulib.chapters.error_model_plots` —
  chapter 2: the demonstrations' streams, the calibration tables, one figure per error type;
* :mod:`~imulib.chapters.kalman_cv` and :mod:`~imulib.chapters.kalman_cv_plots` — chapter 3:
  model 1's chain, its tuning, tables and Figs. 5.1–5.28;
* :mod:`~imulib.chapters.wiener` — chapter 4: the q scan, Figs. 5.29–5.32 and the growth,
  bias and consistency figures;
* :mod:`~imulib.chapters.allan` — chapter 5: Figs. 4.3–4.5, the stand-in's closed form, the
  tables;
* :mod:`~imulib.chapters.real_motion` and :mod:`~imulib.chapters.real_motion_plots` —
  chapter 6 and its appendix: the session (records, calibration, filter runs, keyed by board
  and path) and its figures;
* shared: :mod:`~imulib.chapters.verdicts` (the computed observations and the verdict table of
  chapters 3 and 4), :mod:`~imulib.chapters.robot` (the robot's pure translation, the real
  counterpart of the Kalman figures) and :mod:`~imulib.chapters.common` (a time window).
"""
