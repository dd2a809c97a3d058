"""The chapters as committed: kernel, parameters, stored outputs; and a headless Jupyter run."""

import json
import os
import socket
import subprocess
import sys
import time
import urllib.request
from pathlib import Path

import nbformat
import pytest

from imulib import layout
from imulib.tooling.notebooks import KERNEL_NAME, strip_run_metadata

ROOT = Path(__file__).resolve().parents[1]
CHAPTERS = layout.chapters()


def test_there_are_chapters():
    assert [p.name[:2] for p in CHAPTERS][:1] == ["01"]


@pytest.mark.parametrize("path", CHAPTERS, ids=lambda p: p.name)
def test_chapter_is_committed_executed_and_clean(path):
    nb = nbformat.read(path, as_version=4)
    assert nb.metadata.kernelspec.name == KERNEL_NAME
    assert "papermill" not in nb.metadata and "version" not in nb.metadata.language_info
    first = nb.cells[0]
    assert first.cell_type == "markdown" and "[Contents]" in first.source
    params = [c for c in nb.cells if "parameters" in c.metadata.get("tags", [])]
    assert len(params) == 1 and "figures_dir" in params[0].source
    code = [c for c in nb.cells if c.cell_type == "code"]
    assert [c.execution_count for c in code] == list(range(1, len(code) + 1))
    for cell in code:
        assert "execution" not in cell.metadata and "papermill" not in cell.metadata
        for out in cell.outputs:
            assert out.output_type != "error", cell.source[:60]
            # no stray warnings or logs in the stored outputs
            assert not (out.output_type == "stream" and out.name == "stderr"), cell.source[:60]
            text = json.dumps(out.get("data", {}).get("text/plain", "")) + out.get("text", "")
            assert " at 0x" not in text, "memory address in output"


def test_the_kernel_found_is_this_environments():
    from jupyter_client.kernelspec import KernelSpecManager

    spec = KernelSpecManager().get_kernel_spec(KERNEL_NAME)
    assert Path(spec.resource_dir).is_relative_to(sys.prefix)
    assert Path(spec.argv[0]).resolve() == Path(sys.executable).resolve()


def test_strip_removes_run_metadata():
    nb = nbformat.v4.new_notebook()
    nb.metadata["papermill"] = {"start_time": "x", "duration": 1.0}
    nb.metadata["language_info"] = {"name": "python", "version": "3.11.7"}
    cell = nbformat.v4.new_code_cell("1")
    cell.metadata.update(papermill={"duration": 0.1}, execution={"iopub.status.idle": "t"}, tags=[])
    nb.cells = [cell]
    cell.outputs = [
        nbformat.v4.new_output("stream", name="stdout", text="a\n"),
        nbformat.v4.new_output("stream", name="stdout", text="b\n"),
        nbformat.v4.new_output("stream", name="stderr", text="c\n"),
    ]
    strip_run_metadata(nb)
    assert nb.metadata == {"language_info": {"name": "python"}} and cell.metadata == {}
    assert [(o.name, o.text) for o in cell.outputs] == [("stdout", "a\nb\n"), ("stderr", "c\n")]


def _free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _api(port, token, route, method="GET", body=None):
    req = urllib.request.Request(
        f"http://127.0.0.1:{port}/api/{route}",
        method=method,
        data=None if body is None else json.dumps(body).encode(),
        headers={"Authorization": f"token {token}", "Content-Type": "application/json"},
    )
    with urllib.request.urlopen(req, timeout=10) as r:
        return json.loads(r.read() or b"null")


def test_headless_jupyter_server_lists_the_kernel_and_runs_the_compendium(tmp_path):
    from jupyter_client import BlockingKernelClient

    port, token = _free_port(), "imulib-test"
    env = {**os.environ, "JUPYTER_RUNTIME_DIR": str(tmp_path / "runtime")}
    server = subprocess.Popen(
        [sys.executable, "-m", "jupyter_server", "--no-browser", f"--port={port}",
         "--ip=127.0.0.1", "--allow-root", f"--IdentityProvider.token={token}",
         f"--ServerApp.root_dir={ROOT / 'notebooks'}"],
        env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
    )  # fmt: skip
    try:
        for _ in range(200):
            try:
                specs = _api(port, token, "kernelspecs")
                break
            except OSError:
                time.sleep(0.1)
        else:
            pytest.fail("jupyter server did not start")
        assert KERNEL_NAME in specs["kernelspecs"]
        kernel = _api(port, token, "kernels", "POST", {"name": KERNEL_NAME})
        assert kernel["name"] == KERNEL_NAME
        kc = BlockingKernelClient(
            connection_file=str(tmp_path / "runtime" / f"kernel-{kernel['id']}.json")
        )
        kc.load_connection_file()
        # A client without a kernel manager judges the kernel alive by its heartbeat, which
        # by default must answer within 1 s: on a loaded machine a kernel still starting up
        # misses that and the client reports "Kernel died before replying to kernel_info".
        # Give the heartbeat, and the start-up, generous time instead.
        kc.hb_channel.time_to_dead = 30.0
        kc.start_channels()
        kc.wait_for_ready(timeout=300)
        # The chapter's own set-up (imports, style, parameters), then one figure saved: the
        # kernel a JupyterLab user gets runs the compendium. The whole chapter is executed
        # once per `make test`, by nbval, not again here.
        nb = nbformat.read(CHAPTERS[0], as_version=4)
        code = [c for c in nb.cells if c.cell_type == "code"]
        n_params = next(i for i, c in enumerate(code) if "parameters" in c.metadata.get("tags", []))
        figures_dir = str(tmp_path / "figures")
        sources = [c.source for c in code[: n_params + 1]] + [
            f"figures_dir = {figures_dir!r}",
            "import matplotlib.pyplot as plt\nfrom imulib import plotting\n"
            "fig, ax = plt.subplots()\nax.plot([0, 1], [0, 1])\n"
            "plotting.save_figure(fig, 'ch01-smoke', figures_dir, provenance='theory')",
        ]
        for source in sources:
            reply = kc.execute_interactive(source, timeout=120, output_hook=lambda msg: None)
            assert reply["content"]["status"] == "ok", (source[:80], reply["content"])
        kc.stop_channels()
        assert [p.name for p in (tmp_path / "figures").glob("*.png")] == ["ch01-smoke.png"]
        _api(port, token, f"kernels/{kernel['id']}", "DELETE")
    finally:
        server.terminate()
        server.wait(timeout=20)


def test_a_chapter_runs_on_a_users_own_log(tmp_path):
    # What `make chapter NB=01 LOG=my.log FORMAT=pololu` does: papermill parameters, output and
    # figures in the user's folder, the compendium's own figures untouched.
    from imulib.tooling import figures, notebooks

    log = tmp_path / "my.log"
    rows = [(0, 0, 16393 + (i % 7) - 3) for i in range(300)]
    log.write_text(
        "".join(f"A: {a:6d} {b:6d} {c:6d}    M: {1:6d} {2:6d} {3:6d}\n" for a, b, c in rows)
    )
    out = tmp_path / "out"
    before = figures.check()
    notebooks.run(
        CHAPTERS[0],
        parameters={"log_path": str(log), "log_format": "pololu", "log_options": {"rate_hz": 10},
                    "still_before_s": [0.0, 15.0], "still_after_s": [15.0, 30.0],
                    "figures_dir": str(out / "figures")},
        output=out / CHAPTERS[0].name,
    )  # fmt: skip
    executed = nbformat.read(out / CHAPTERS[0].name, as_version=4)
    text = "".join(
        o.get("text", "") for c in executed.cells if c.cell_type == "code" for o in c.outputs
    )
    assert "300 samples over 29.90 s" in text
    assert [p.name for p in (out / "figures").glob("*.png")] == ["ch01-real-recording.png"]
    assert figures.check() == before


def test_runner_stops_at_the_first_failure_naming_notebook_and_cell(tmp_path):
    cells = [
        nbformat.v4.new_code_cell('figures_dir = "x"', metadata={"tags": ["parameters"]}),
        nbformat.v4.new_code_cell("1 / 0"),
    ]
    bad = nbformat.v4.new_notebook(cells=cells)
    good = nbformat.v4.new_notebook(cells=[nbformat.v4.new_code_cell("print(1)")])
    for name, nb in (("01-bad.ipynb", bad), ("02-good.ipynb", good)):
        nbformat.write(nb, tmp_path / name)
    proc = subprocess.run(
        [sys.executable, "-m", "imulib.tooling.notebooks", "run", str(tmp_path / "01-bad.ipynb"),
         str(tmp_path / "02-good.ipynb"), "--output-dir", str(tmp_path / "out")],
        capture_output=True, text=True,
    )  # fmt: skip
    assert proc.returncode == 1
    assert "01-bad.ipynb: cell 1" in proc.stderr and "ZeroDivisionError" in proc.stderr
    assert not (tmp_path / "out" / "02-good.ipynb").exists()
