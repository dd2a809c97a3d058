"""The package's layout: the build tooling sits above the science, never below it."""

import subprocess
import sys


def test_the_science_never_imports_the_tooling():
    # Importing every module outside imulib.tooling (the CLI, the kernel and the chapters'
    # widgets included) must not load imulib.tooling: data flows from the science to the
    # runner, the figure map and the site, not back.
    code = (
        "import importlib, pkgutil, sys, imulib\n"
        "for m in pkgutil.walk_packages(imulib.__path__, 'imulib.'):\n"
        "    if not m.name.startswith('imulib.tooling') and not m.name.endswith('__main__'):\n"
        "        importlib.import_module(m.name)\n"
        # walk_packages imports the (empty) package itself to list it; its modules must not load
        "print(sorted(k for k in sys.modules if k.startswith('imulib.tooling.')))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"
