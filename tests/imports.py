"""What importing the package loads, seen from a fresh interpreter (for the layout tests)."""

import functools
import json
import subprocess
import sys


@functools.cache
def _snapshots(skip_prefix: str) -> tuple[tuple[str, ...], tuple[str, ...]]:
    """One fresh interpreter: ``sys.modules`` after importing every module of imulib except
    those under ``skip_prefix``, and again after importing those too."""
    code = (
        "import importlib, json, pkgutil, sys, imulib\n"
        f"skip = {skip_prefix!r}\n"
        "names = [m.name for m in pkgutil.walk_packages(imulib.__path__, 'imulib.')\n"
        "         if not m.name.endswith('__main__')]\n"
        "for name in names:\n"
        "    if not name.startswith(skip):\n"
        "        importlib.import_module(name)\n"
        "first = sorted(sys.modules)\n"
        "for name in names:\n"
        "    importlib.import_module(name)\n"
        "print(json.dumps([first, sorted(sys.modules)]))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    first, every = json.loads(out.stdout)
    return tuple(first), tuple(every)


def modules_loaded_by_importing_imulib(skip_prefix: str | None = None) -> list[str]:
    """Names in ``sys.modules`` after a fresh interpreter imports every module of imulib.

    ``__main__`` modules are not imported, nor those whose name starts with ``skip_prefix``
    (``pkgutil.walk_packages`` still imports a skipped *package* itself to list it). The
    layout tests share one interpreter: it imports the modules outside ``imulib.tooling``
    first, notes what is loaded, then the rest.
    """
    first, every = _snapshots("imulib.tooling")
    if skip_prefix is None:
        return list(every)
    if skip_prefix == "imulib.tooling":
        return list(first)
    return list(_snapshots(skip_prefix)[0])
