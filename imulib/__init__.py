"""imulib: the helper package of the MEMS accelerometer signal-analysis compendium.

One module per concern (the README's "How the code is organised" shows the layout):
:mod:`~imulib.units` (constants and unit aliases), :mod:`~imulib.sensors` (registry and
decoders), :mod:`~imulib.logs` (log readers), :mod:`~imulib.datasets` (the data registry and
its checksums), :mod:`~imulib.noise` and :mod:`~imulib.error_model` (the simulation),
:mod:`~imulib.standin` (the stand-in datasets), :mod:`~imulib.calibration`,
:mod:`~imulib.models`, :mod:`~imulib.kalman` and :mod:`~imulib.allan` (the chapters'
methods), :mod:`~imulib.plotting` (figure style and saving).
"""

__all__ = ["LogFormatError", "read_log", "__version__"]
__version__ = "0.1.0"


def __getattr__(name):
    # Lazy (PEP 562): ``import imulib`` loads nothing heavy. The project's Jupyter kernel,
    # ``python -m imulib.kernel``, imports this package before IPython starts; had it imported
    # pandas then, pandas would take the kernel for a terminal and truncate wide tables.
    if name in ("LogFormatError", "read_log"):
        from . import logs

        return getattr(logs, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
