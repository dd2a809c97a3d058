"""imulib: the helper package of the MEMS accelerometer signal-analysis compendium.

One module per concern (the README's "How the code is organised" shows the layout):
:mod:`~imulib.units` (constants and unit aliases), :mod:`~imulib.sensors` (registry and
decoders), :mod:`~imulib.logs` (log readers), :mod:`~imulib.datasets` (the data registry and
its checksums), :mod:`~imulib.noise` and :mod:`~imulib.error_model` (the simulation),
:mod:`~imulib.standin` (the stand-in datasets), :mod:`~imulib.calibration`,
:mod:`~imulib.models`, :mod:`~imulib.kalman` and :mod:`~imulib.allan` (the chapters'
methods), :mod:`~imulib.plotting` (figure style and saving).
"""

from .logs import LogFormatError, read_log

__all__ = ["LogFormatError", "read_log", "__version__"]
__version__ = "0.1.0"
