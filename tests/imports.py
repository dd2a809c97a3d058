"""What importing the package loads, seen from a fresh interpreter (for the layout tests)."""

import subprocess
import sys


def modules_loaded_by_importing_imulib(skip_prefix: str | None = None) -> list[str]:
    """Names in ``sys.modules`` after a fresh interpreter imports every module of imulib.

    ``__main__`` modules are not imported, nor those whose name starts with ``skip_prefix``
    (``pkgutil.walk_packages`` still imports a skipped *package* itself to list it).
    """
    code = (
        "import importlib, pkgutil, sys, imulib\n"
        f"skip = {skip_prefix!r}\n"
        "for m in pkgutil.walk_packages(imulib.__path__, 'imulib.'):\n"
        "    if not (skip and m.name.startswith(skip)) and not m.name.endswith('__main__'):\n"
        "        importlib.import_module(m.name)\n"
        "print('\\n'.join(sorted(sys.modules)))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    return out.stdout.split()
