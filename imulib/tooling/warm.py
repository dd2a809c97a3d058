"""Compile every compiled loop of imulib once, before the chapters and the tests use them.

numba compiles a loop the first time it is called (the attitude EKF's takes about 25 s of
CPU) and keeps the machine code in its cache (:mod:`imulib.jit`). Without this step, every
process that starts on a cold cache compiles the same loops again: the two pytest sessions
of ``make test`` and the chapters of ``make figures`` side by side would each pay it. So
``make figures`` and ``make test`` run ``python -m imulib.tooling.warm`` first: each group of
:data:`GROUPS` runs once, on a small input, in a process of its own (the two heaviest
compilations on the two cores). With the cache warm it only loads the code (about 2 s). It
removes the cache folders of earlier source states (:mod:`imulib.jit`) beside the current one.

:func:`dispatchers` lists every compiled function of imulib, and the tests check that
running :data:`GROUPS` leaves none of them uncompiled, so a new compiled loop cannot be
forgotten here.

Run: ``python -m imulib.tooling.warm`` (``--jobs N``, default 2).
"""

from __future__ import annotations

import argparse
import importlib
import pkgutil
import shutil
import sys
import time
from concurrent.futures import ProcessPoolExecutor

import numpy as np


def _attitude() -> None:
    """The attitude EKF (9 and 18 states, accelerometer gate, magnetometer with its gate,
    kept priors) and its smoother, on 50 samples of a still, level sensor."""
    from imulib import attitude, smoothing

    t = np.arange(50) * 0.01
    gyro, accel = np.zeros((50, 3)), np.tile([0.0, 0.0, 9.81], (50, 1))
    mag = np.tile([20e-6, 0.0, -40e-6], (50, 1))
    for states in ({}, {"accel_scale_std": 0.01}):
        att = attitude.attitude_ekf(
            t, gyro, accel, mag, keep_prior=True, accel_gate_deg=10.0,
            mag_reference=(44.7e-6, 1.1), **states,
        )  # fmt: skip
        smoothing.smooth_attitude(att)


def _position() -> None:
    """The Wiener position filter with its ZUPTs and kept priors, and its smoother."""
    from imulib import navigation

    t = np.arange(200) * 0.01
    still = np.arange(200) < 100
    pos = navigation.wiener_position(t, np.zeros((200, 3)), still=still, keep_prior=True)
    navigation.smooth_position(pos)


def _kalman() -> None:
    """The constant-gain fast path of :func:`imulib.kalman.run`: the thesis's constant-velocity
    and Wiener models (velocity and acceleration measured), one and two axes, single and
    batched runs (the compiled tail is built per axis size)."""
    from imulib import kalman, models

    rng = np.random.default_rng(0)
    for build, measure in (
        (models.constant_velocity, "velocity"),
        (models.constant_acceleration, "acceleration"),
    ):
        for axes in (1, 2, 3):
            model = build(0.02, 1e-3, 1e-4, axes=axes, measure=measure)
            n, m = model.F.shape[0], model.H.shape[0]
            z = rng.normal(0.0, 1e-2, (400, m))
            kalman.run(model, z, x0=np.zeros(n), P0=np.eye(n))
            kalman.run_many(model, np.stack([z, z]), x0=np.zeros(n), P0=np.eye(n))


def _allan() -> None:
    """The Allan deviation's compiled loops (records of 2**16 samples or more) and the
    streamed pass over integer counts."""
    from imulib import allan

    rng = np.random.default_rng(0)
    allan.adev(rng.normal(size=2**16 + 1), 100.0, "octave")
    for dtype in (np.int16, np.uint8, np.int32):
        allan.adev_stream(rng.integers(0, 100, 5000).astype(dtype), 100.0, allow_counts=True)


#: Groups of calls that together compile every loop (:func:`dispatchers`), one process each.
GROUPS = {"attitude": (_attitude,), "position": (_position, _kalman, _allan)}


def _run_group(name: str) -> tuple[str, float]:
    start = time.perf_counter()
    for call in GROUPS[name]:
        call()
    return name, time.perf_counter() - start


def dispatchers() -> dict[str, object]:
    """Every compiled function defined in imulib: ``module.name`` → numba dispatcher.

    Imports the modules that import :mod:`imulib.jit` (only they can define one).
    """
    from numba.core.registry import CPUDispatcher

    from imulib import jit

    found = {}
    for info in pkgutil.walk_packages([str(jit.PACKAGE)], "imulib."):
        path = jit.PACKAGE.parent.joinpath(*info.name.split("."))
        path = path / "__init__.py" if info.ispkg else path.with_suffix(".py")
        if "jit import" not in path.read_text("utf-8") or not jit._imports(path)[0]:
            continue
        module = importlib.import_module(info.name)
        for attr, value in vars(module).items():
            if isinstance(value, CPUDispatcher):
                found[f"{info.name}.{attr}"] = value
    return found


def _stale_cache_dirs(cache_dir):
    """The cache folders of earlier source states beside ``cache_dir`` (imulib.jit)."""
    return [p for p in cache_dir.parent.glob("numba-*") if p.is_dir() and p != cache_dir]


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="python -m imulib.tooling.warm", description=__doc__)
    parser.add_argument("--jobs", type=int, default=2, help="processes side by side (default 2)")
    args = parser.parse_args(argv)
    from imulib import jit

    start = time.perf_counter()
    for stale in _stale_cache_dirs(jit.CACHE_DIR):
        shutil.rmtree(stale, ignore_errors=True)
    with ProcessPoolExecutor(max_workers=max(1, args.jobs)) as pool:
        for name, seconds in pool.map(_run_group, GROUPS):
            print(f"compiled loops ready: {name} ({seconds:.1f} s)", file=sys.stderr)
    print(
        f"numba cache {jit.CACHE_DIR} ready in {time.perf_counter() - start:.1f} s",
        file=sys.stderr,
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
