"""How imulib compiles the loops NumPy cannot vectorise: the one owner of numba's settings.

A recursion whose every step depends on the previous one (an EKF's per-sample update, a long
Allan sum over a streamed record) runs at Python's speed however it is written in NumPy:
each step is a handful of tiny array calls. Those loops are written once as plain Python
over scalars and small arrays and compiled by numba with :data:`njit`.

The settings, and why:

- ``cache=True``: the machine code is kept on disk, so only the first run on a machine pays
  the compilation (the attitude EKF's loop takes about 25 s of CPU; ``make figures`` and
  ``make test`` compile everything once beforehand, :mod:`imulib.tooling.warm`); later
  processes load it in a fraction of a second.
- ``fastmath=False``: no reassociation and no fused multiply-adds that the source does not
  spell, so a compiled loop computes what its docstring says, in that order (the tests
  compare each one with its NumPy counterpart to 1e-12).
- ``error_model="numpy"``: a division by zero gives inf/NaN as NumPy does, not an exception.
- ``nogil=True``: a compiled loop releases the GIL, so two threads can run two of them on
  two cores.

The cache is never stale. numba checks only the time stamp of the file that defines a
function, not of the functions compiled into it: after an edit of
:mod:`imulib.kalman._core_compiled` the cached attitude loop would still hold the old core.
So the cache lives in a folder named after a digest (:func:`source_digest`) of every module
that compiles code (those importing this one), of the imulib modules they import, and of the
numba and NumPy versions: any edit there gives a new folder, and a fresh compilation. The
folder is ``imulib/__pycache__/numba-<digest>`` (under ``NUMBA_CACHE_DIR`` when that is set, or
the user's cache folder when the package folder is read-only); ``make clean`` removes it.

Import this module only where a compiled loop runs: importing numba costs about 0.35 s,
which a command that does not need it should not pay.
"""

from __future__ import annotations

import functools
import hashlib
import os
import re
from pathlib import Path

import numba
import numpy as np

__all__ = ["njit", "prange", "source_digest", "CACHE_DIR"]

PACKAGE = Path(__file__).resolve().parent


#: ``from <dots or imulib.><module> import <names>`` (one line, or names in parentheses), at any
#: indent: the kernels of the Kalman and Allan modules import this module inside a function.
_FROM_IMPORT = re.compile(
    r"^[ \t]*from[ \t]+(\.+|imulib\b\.?)([\w.]*)[ \t]+import[ \t]+(\([^)]*\)|[^\n#]+)", re.M
)


def _imports(path: Path, package: Path = PACKAGE) -> tuple[bool, set[Path]]:
    """Whether the module at ``path`` imports this one, and the files of ``package`` it imports."""
    files, compiles = set(), False
    for dots, module, names in _FROM_IMPORT.findall(path.read_text("utf-8")):
        base = path.parents[len(dots) - 1] if dots.startswith(".") else package.parent
        parts = ([] if dots.startswith(".") else ["imulib"]) + [m for m in module.split(".") if m]
        target = base.joinpath(*parts)
        names = [n.split(" as ")[0].strip() for n in names.strip("()").split(",")]
        compiles |= target == package / "jit"  # from .jit import njit (a compiled loop)
        candidates = {target.with_suffix(".py"), target / "__init__.py"}
        candidates |= {target / f"{name}.py" for name in names if name}
        files |= {f for f in candidates if f.is_file()}
    return compiles, files


def source_digest(package: Path = PACKAGE) -> str:
    """SHA-256 (16 hex digits) of the compiled modules, the imulib modules they import, and the
    numba and NumPy versions: what the machine code in the cache depends on."""
    files: set[Path] = set()
    for path in package.rglob("*.py"):
        if "jit import" not in path.read_text("utf-8"):  # cheap: parse only the candidates
            continue
        compiles, imported = _imports(path, package)
        if compiles:
            files |= {path} | imported
    digest = hashlib.sha256(f"numba {numba.__version__} numpy {np.__version__}".encode())
    for path in sorted(files):
        digest.update(path.relative_to(package).as_posix().encode() + b"\0" + path.read_bytes())
    return digest.hexdigest()[:16]


def _cache_dir() -> Path:
    folder = f"numba-{source_digest()}"
    if os.environ.get("NUMBA_CACHE_DIR"):
        return Path(os.environ["NUMBA_CACHE_DIR"]) / folder
    if os.access(PACKAGE, os.W_OK):
        return PACKAGE / "__pycache__" / folder
    return Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache")) / "imulib" / folder


#: Where the compiled code of this source state is kept (module docstring).
CACHE_DIR = _cache_dir()
# numba reads it whenever a function is decorated (its user-provided cache locator)
numba.config.CACHE_DIR = str(CACHE_DIR)

#: numba.njit with imulib's settings (module docstring): ``@njit`` or ``@njit(parallel=True)``.
njit = functools.partial(numba.njit, cache=True, fastmath=False, error_model="numpy", nogil=True)

#: numba.prange: a loop whose iterations :data:`njit` (``parallel=True``) may share among cores.
prange = numba.prange
