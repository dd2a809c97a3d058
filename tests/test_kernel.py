"""The project's kernel: opening and saving a chapter in JupyterLab leaves its bytes unchanged."""

import json
import subprocess
import sys

import nbformat
import pytest
from jupyter_client import KernelManager
from jupyter_client.kernelspec import KernelSpecManager

from imulib import kernel
from imulib.tooling.publish import chapters


def test_language_info_is_ipythons_without_the_patch_version():
    from ipykernel.ipkernel import IPythonKernel

    assert "version" not in kernel.Kernel.language_info
    assert {**kernel.Kernel.language_info, "version": sys.version.split()[0]} == (
        IPythonKernel.language_info
    )


@pytest.fixture(scope="module")
def language_info(tmp_path_factory):
    """What a running "Python (imulib)" kernel tells JupyterLab (kernel_info_reply)."""
    prefix = tmp_path_factory.mktemp("prefix")
    spec_dir = kernel.install(prefix=str(prefix))
    argv = json.loads((spec_dir / "kernel.json").read_text())["argv"]
    assert argv[argv.index("-m") + 1] == "imulib.kernel"
    specs = KernelSpecManager(kernel_dirs=[str(spec_dir.parent)])
    manager = KernelManager(kernel_name=kernel.NAME, kernel_spec_manager=specs)
    manager.start_kernel()
    client = manager.client()
    client.start_channels()
    try:
        client.wait_for_ready(timeout=60)
        client.kernel_info()
        reply = client.get_shell_msg(timeout=30)
        while reply["msg_type"] != "kernel_info_reply":
            reply = client.get_shell_msg(timeout=30)
    finally:
        client.stop_channels()
        manager.shutdown_kernel(now=True)
    return reply["content"]["language_info"]


@pytest.mark.parametrize("chapter", chapters(), ids=lambda p: p.stem)
def test_opening_and_saving_a_chapter_writes_the_same_bytes(language_info, chapter):
    # JupyterLab copies the kernel's language_info into the notebook's metadata on opening it,
    # and the server writes the notebook with nbformat (what autosave does); on any
    # Python 3.11.x that must reproduce the committed file exactly, so git status stays clean.
    committed = chapter.read_text(encoding="utf-8")
    nb = nbformat.reads(committed, as_version=nbformat.NO_CONVERT)
    nb.metadata.language_info = language_info
    saved = nbformat.writes(nb, version=nbformat.NO_CONVERT) + "\n"
    assert saved == committed


def test_the_kernel_starts_without_pandas():
    # pandas decides at import whether it runs in a terminal (and then truncates wide tables
    # to the terminal's width) by looking for IPython's shell: the kernel module must not
    # import it before IPython starts (imulib/__init__.py is lazy for this reason).
    code = "import sys, imulib.kernel; assert 'pandas' not in sys.modules, 'pandas imported'"
    subprocess.run([sys.executable, "-c", code], check=True)
