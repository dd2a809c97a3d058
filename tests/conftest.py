"""Shared test set-up: a headless Matplotlib backend, this environment's Jupyter kernel, and
the one execution of the chapters that ``make test`` checks.

``make test`` runs nbval on every chapter and ``tests/test_figure_regression.py`` in one pytest
session, chapters first (the other tests run beside it, in a session of their own). nbval
executes each chapter once; while it does, the chapters save their figures into
``build/test/figures/`` (seeded with a copy of the committed figures, so that
:func:`imulib.plotting.save_figure` decides, as on a user's machine, whether to keep each
committed file), log every save to ``build/test/figures.jsonl``, and nudge every plotted value
by a relative 1e-12 (some 4,500 ulps: the size of the rounding differences that another CPU's
SIMD kernels leave in a long computation), so that the floats differ from the committed run
on any machine. These are the :data:`NBVAL_SETTINGS`; nbval starts its kernels itself, so they
reach them in a kernel spec of the session's own (``build/test/jupyter/kernels/``, first on
Jupyter's data path), the project's kernel started with those settings
(:func:`imulib.tooling.notebooks.install_settings_kernel`), and nbval is told to use it.
``tests/test_figure_regression.py`` then checks that single execution's figures.
"""

import json
import os
import shutil
from pathlib import Path

import matplotlib

from imulib.plotting import FigureSettings
from imulib.tooling.notebooks import install_settings_kernel, prefer_own_kernel

ROOT = Path(__file__).resolve().parents[1]
#: Where the chapters executed by nbval in this session put their figures and their log.
TEST_RUN_DIR = ROOT / "build" / "test"
#: The relative perturbation of every plotted value during the test run (see above). Measured:
#: 1e-12 changes the bytes of 7 of the 66 figures (RMS ≤ 0.07 grey levels); 1e-9 already
#: re-simplifies the flat dotted gain curve of Fig. 5.28 (RMS 6.4), far beyond any CPU's bits.
FIGURE_NUDGE = 1e-12
#: How the chapters nbval executes save their figures (see above).
NBVAL_SETTINGS = FigureSettings(
    figures_dir=TEST_RUN_DIR / "figures", log=TEST_RUN_DIR / "figures.jsonl", nudge=FIGURE_NUDGE
)
#: The kernel spec nbval runs the chapters with: the project's, started with NBVAL_SETTINGS.
NBVAL_KERNEL = "imulib-figure-test"

# Headless plots in this process only: the kernels nbval starts must keep their inline backend
# (an exported MPLBACKEND would reach them, and change both their outputs and their figures).
matplotlib.use("Agg")
# nbval, papermill and the Jupyter-server test must run the chapters in this environment.
prefer_own_kernel()


def seed_with_committed_figures(figures_dir: Path) -> None:
    """Make ``figures_dir`` hold a copy of the committed PNGs, as a user's checkout does."""
    figures_dir.mkdir(parents=True, exist_ok=True)
    for png in (ROOT / "figures").glob("*.png"):
        shutil.copy2(png, figures_dir / png.name)


def pytest_configure(config):
    if not getattr(config.option, "nbval", False):
        return
    shutil.rmtree(TEST_RUN_DIR, ignore_errors=True)
    seed_with_committed_figures(NBVAL_SETTINGS.figures_dir)
    jupyter_dir = TEST_RUN_DIR / "jupyter"
    install_settings_kernel(NBVAL_SETTINGS, jupyter_dir, NBVAL_KERNEL)
    paths = [p for p in os.environ.get("JUPYTER_PATH", "").split(os.pathsep) if p]
    os.environ["JUPYTER_PATH"] = os.pathsep.join([str(jupyter_dir), *paths])
    if config.option.nbval_current_env:
        raise RuntimeError("--nbval-current-env: the chapters would not get the figure settings")
    config.option.nbval_kernel_name = NBVAL_KERNEL  # (make test names the project's, imulib)


def figure_saves(log: Path, figures_dir: Path) -> list[dict]:
    """The saves logged for ``figures_dir`` (other tests of the session log theirs too)."""
    events = [json.loads(line) for line in log.read_text(encoding="utf-8").splitlines()]
    return [e for e in events if e["dir"] == str(Path(figures_dir).resolve())]
