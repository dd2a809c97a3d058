"""The project's Jupyter kernel, "Python (imulib)": IPython without the Python patch version.

A kernel tells the front end which language it runs (``language_info``), and JupyterLab
writes that into a notebook's metadata when it opens it; autosave then rewrites the file. The
executed chapters are committed without ``language_info.version`` (``"3.11.7"`` on one machine,
``"3.11.9"`` on the next), so a reader who only opened a chapter would find ``git status``
dirty. This kernel is IPython's own with that one field left out of what it reports: opening
and saving a chapter unchanged writes the same bytes on every Python 3.11.x. (A git clean
filter was tried and rejected: git's status compares the file's size with the index before it
would run a filter, so the tree still showed as modified.)

``make env`` registers it in the venv (papermill, nbval and ``make lab`` use it) and
``make lab`` for the user too::

    python -m imulib.kernel install --sys-prefix | --user
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from ipykernel.ipkernel import IPythonKernel

__all__ = ["NAME", "DISPLAY_NAME", "Kernel", "install"]

NAME = "imulib"
DISPLAY_NAME = "Python (imulib)"


class Kernel(IPythonKernel):
    """IPython's kernel, reporting its language without the interpreter's patch version."""

    language_info = {k: v for k, v in IPythonKernel.language_info.items() if k != "version"}


def install(*, user: bool = False, prefix: str | None = None) -> Path:
    """Register the kernel spec :data:`NAME` to launch this module; returns its folder."""
    from ipykernel.kernelspec import install as install_ipython  # lazy: the install command's

    where = Path(install_ipython(user=user, prefix=prefix, kernel_name=NAME,
                                 display_name=DISPLAY_NAME))  # fmt: skip
    spec_file = where / "kernel.json"
    spec = json.loads(spec_file.read_text(encoding="utf-8"))
    launcher = spec["argv"].index("ipykernel_launcher")
    spec["argv"][launcher] = "imulib.kernel"
    spec_file.write_text(json.dumps(spec, indent=1) + "\n", encoding="utf-8")
    return where


def _main(argv=None) -> int:
    if argv is None:
        argv = sys.argv[1:]
    if argv[:1] == ["install"]:
        parser = argparse.ArgumentParser(prog="python -m imulib.kernel install")
        where = parser.add_mutually_exclusive_group(required=True)
        where.add_argument("--user", action="store_true")
        where.add_argument("--sys-prefix", action="store_true")
        args = parser.parse_args(argv[1:])
        path = install(user=args.user, prefix=sys.prefix if args.sys_prefix else None)
        print(f"installed kernel {NAME!r} in {path}")
        return 0
    from ipykernel.kernelapp import IPKernelApp  # lazy: the kernel's own start only

    IPKernelApp.launch_instance(argv=argv, kernel_class=Kernel)
    return 0


if __name__ == "__main__":
    sys.exit(_main())
