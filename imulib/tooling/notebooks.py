"""Run the chapters with papermill, the way ``make figures`` does.

Each chapter is executed with the project's kernel and ``notebooks/`` as working
directory. By default the executed notebook replaces the committed one, after the
run-dependent metadata (start/end times, durations, paths, the interpreter's patch
version) has been stripped, so that a rerun on a clean checkout leaves ``git status``
clean. The run stops at the first failing notebook with a message that names the
notebook and the cell; the failed copy is kept under ``build/executed/`` to inspect.

On another CPU the figures can differ from the committed ones in the last bits (see
:mod:`imulib.plotting`). :func:`imulib.plotting.save_figure` then keeps the committed PNG,
and :func:`run` does the same for the images embedded in the notebook: an image that
equals the committed one within :data:`imulib.plotting.RMS_TOLERANCE` keeps its committed
bytes. After the run, the command line lists every figure that really changed, with its RMS.
With ``--rewrite`` (``make figures REWRITE=1``) nothing is kept: an intended change smaller
than the tolerance then reaches the files too.

How figures are saved (:class:`imulib.plotting.FigureSettings`: the default folder, a log of the
saves, the nudge, rewrite) is handed to each chapter's kernel explicitly: the kernel is started
with ``--IPKernelApp.exec_lines`` calling :func:`imulib.plotting.configure` with the runner's
settings as JSON (:func:`kernel_arguments`), so no environment variable steers the kernels.

The kernels talk to the runner over IPC sockets, not TCP (so ipykernel has no reason to warn
about unencrypted TCP), and what a kernel process prints outside the notebook (shutdown
chatter) goes to a kernel log beside the scratch copy in a folder of the run's own under
``build/executed/``, shown only if the chapter fails.

Command line::

    python -m imulib.tooling.notebooks run notebooks/01-sensor.ipynb [...]
    python -m imulib.tooling.notebooks run notebooks/05-allan.ipynb --output-dir out/ -p seed 7
    python -m imulib.tooling.notebooks run --figures-dir=build/f --nudge=1e-12 notebooks/01-*.ipynb
"""

from __future__ import annotations

import argparse
import ast
import base64
import contextlib
import json
import os
import shutil
import sys
import tempfile
from concurrent.futures import ProcessPoolExecutor
from functools import cache
from pathlib import Path

from .. import layout, plotting
from ..plotting import RMS_TOLERANCE, FigureSettings, image_rms

# nbformat, jupyter_client and papermill (dev-only: the [dev] extra) are imported where they are
# used, so that importing this module (the layout tests, `imulib.tooling.chapter`'s checks of
# its values) needs the library's dependencies only.

__all__ = [
    "KERNEL_NAME",
    "NotebookFailed",
    "figure_log",
    "figure_report",
    "install_settings_kernel",
    "keep_committed_images",
    "kernel_arguments",
    "prefer_own_kernel",
    "run",
    "strip_run_metadata",
]

#: The Jupyter kernel the chapters name in their metadata (``make lab`` registers it).
KERNEL_NAME = "imulib"
BUILD_DIR = layout.BUILD_DIR / "executed"


class NotebookFailed(RuntimeError):
    """A chapter raised an exception; the message names the notebook and the cell."""


def prefer_own_kernel() -> None:
    """Make Jupyter look for kernels in this Python environment first.

    The ``imulib`` kernel is installed into the environment (``make env``); a kernel of the
    same name registered for the user (``make lab`` in another checkout) would otherwise win,
    and the chapters would run in someone else's environment.
    """
    own = os.path.join(sys.prefix, "share", "jupyter")
    paths = [p for p in os.environ.get("JUPYTER_PATH", "").split(os.pathsep) if p]
    if own not in paths:
        os.environ["JUPYTER_PATH"] = os.pathsep.join([own, *paths])


def strip_run_metadata(nb):
    """Remove what changes from run to run: papermill/nbclient timings and paths, and the
    split of a cell's printed text into stream messages.

    Returns the same notebook object, modified in place.
    """
    nb.metadata.pop("papermill", None)
    nb.metadata.get("language_info", {}).pop("version", None)
    for cell in nb.cells:
        for key in ("papermill", "execution", "ExecuteTime"):
            cell.metadata.pop(key, None)
        if cell.metadata.get("tags") == []:
            del cell.metadata["tags"]
        if cell.cell_type == "code":
            cell.outputs = _merge_streams(cell.outputs)
    return nb


def _merge_streams(outputs):
    """Join consecutive stdout (or stderr) blocks: how the kernel flushes a cell's prints into
    messages depends on timing, so the same prints can arrive as one block or several."""
    merged = []
    for out in outputs:
        prev = merged[-1] if merged else None
        if (
            out.get("output_type") == "stream"
            and prev is not None
            and prev.get("output_type") == "stream"
            and prev.get("name") == out.get("name")
        ):
            prev["text"] = prev["text"] + out["text"]
        else:
            merged.append(out)
    return merged


@cache
def _quiet_kernel_manager():
    """The kernel manager class of :func:`run` (made on first use: jupyter_client is dev-only)."""
    from jupyter_client.manager import AsyncKernelManager

    class QuietKernelManager(AsyncKernelManager):
        """A kernel on IPC sockets in a private folder, its process output written to a log."""

        output_log: Path | None = None  # set on the class by :func:`run`, one per chapter

        def __init__(self, **kwargs):
            super().__init__(**kwargs)
            self._socket_dir = tempfile.mkdtemp(prefix="imulib-kernel-")  # short: sockets ≤ 107 B
            self.transport = "ipc"
            self.ip = os.path.join(self._socket_dir, "k")

        async def _async_launch_kernel(self, kernel_cmd, **kw):
            log = open(self.output_log or os.devnull, "ab")  # noqa: SIM115 (the kernel owns it)
            kw.setdefault("stdout", log)
            kw.setdefault("stderr", log)
            try:
                await super()._async_launch_kernel(kernel_cmd, **kw)
            finally:
                log.close()  # the child has its own copy of the descriptor

        async def _async_cleanup_resources(self, restart: bool = False) -> None:
            await super()._async_cleanup_resources(restart=restart)
            if not restart:
                shutil.rmtree(self._socket_dir, ignore_errors=True)

    return QuietKernelManager


def kernel_arguments(settings: FigureSettings) -> list[str]:
    """The kernel's command-line arguments that make it start with ``settings``.

    One ``--IPKernelApp.exec_lines`` line calls :func:`imulib.plotting.configure` with the
    settings as JSON, quoted as a Python string literal (``repr``): a folder name with quotes,
    spaces or newlines is data, never code. No shell sees the arguments (Jupyter starts the
    kernel with an argument list). The line runs before the first cell and again after a
    restart, and leaves no execution count and no output.
    """
    code = (
        "import imulib.plotting as _p; "
        f"_p.configure(_p.FigureSettings.from_json({settings.to_json()!r})); del _p"
    )
    return [f"--IPKernelApp.exec_lines={code}"]


def install_settings_kernel(
    settings: FigureSettings, jupyter_dir, name: str, base: str = KERNEL_NAME
) -> Path:
    """Write a kernel spec ``name`` into ``jupyter_dir/kernels/``: the kernel ``base`` started
    with ``settings`` (:func:`kernel_arguments` added to its command line); returns its folder.

    For a runner that starts kernels itself, as nbval does: with ``jupyter_dir`` first on
    Jupyter's data path (``JUPYTER_PATH``), kernel ``name`` saves figures as ``settings`` say.
    """
    from jupyter_client.kernelspec import KernelSpecManager

    spec = KernelSpecManager().get_kernel_spec(base).to_dict()
    spec["argv"] = [*spec["argv"], *kernel_arguments(settings)]
    spec["display_name"] = f"{spec['display_name']} (figure settings of its own)"
    folder = Path(jupyter_dir) / "kernels" / name
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "kernel.json").write_text(json.dumps(spec, indent=1) + "\n", encoding="utf-8")
    return folder


def keep_committed_images(executed, committed, tolerance: float = RMS_TOLERANCE) -> int:
    """Put the committed bytes back into every image that equals them within ``tolerance``.

    Cells are matched by position and source, outputs by position; an image whose cell
    changed, or whose pixels differ by more than ``tolerance`` (RMS, grey levels), keeps its
    new bytes.

    Returns
    -------
    int
        Number of images whose bytes differed and were restored.
    """
    restored = 0
    for new_cell, old_cell in zip(executed.cells, committed.cells, strict=False):
        if new_cell.cell_type != "code" or new_cell.source != old_cell.source:
            continue
        for new, old in zip(new_cell.outputs, old_cell.get("outputs", []), strict=False):
            a, b = new.get("data", {}).get("image/png"), old.get("data", {}).get("image/png")
            if a is None or b is None or a == b:
                continue
            if image_rms(base64.b64decode(b), base64.b64decode(a)) <= tolerance:
                new["data"]["image/png"] = b
                restored += 1
    return restored


def run(
    notebook,
    *,
    parameters: dict | None = None,
    output=None,
    kernel_name: str = KERNEL_NAME,
    settings: FigureSettings | None = None,
) -> Path:
    """Execute one chapter with papermill and write the stripped result.

    Parameters
    ----------
    notebook : path-like
        The chapter, e.g. ``notebooks/01-sensor.ipynb``.
    parameters : dict, optional
        Values for the chapter's ``parameters`` cell (papermill injects them after it).
    output : path-like, optional
        Where the executed notebook goes; default: over ``notebook`` itself.
    kernel_name : str
        Jupyter kernel to run it with.
    settings : FigureSettings, optional
        How the chapter's figures are saved, handed to its kernel (:func:`kernel_arguments`);
        default: this process's (:func:`imulib.plotting.figure_settings`). With ``rewrite``,
        the embedded images are not kept either.

    Raises
    ------
    NotebookFailed
        If a cell raises; the message names the notebook, the cell index (0-based, as
        papermill counts) and the error.
    """
    import nbformat
    import papermill
    from papermill.exceptions import PapermillExecutionError

    settings = plotting.figure_settings() if settings is None else settings
    prefer_own_kernel()
    notebook = Path(notebook).resolve()
    output = notebook if output is None else Path(output).resolve()
    BUILD_DIR.mkdir(parents=True, exist_ok=True)
    # A folder of this run's own: two runs of the same chapter at once (two checkouts' tests,
    # `make chapter` beside `make figures`) never share a scratch copy or a kernel log.
    run_dir = Path(tempfile.mkdtemp(prefix=f"{notebook.stem}.", dir=BUILD_DIR))
    scratch = run_dir / notebook.name
    kernel_log = scratch.with_suffix(".kernel.log")
    manager = _quiet_kernel_manager()
    manager.output_log = kernel_log
    try:
        papermill.execute_notebook(
            str(notebook),
            str(scratch),
            parameters=parameters or {},
            kernel_name=kernel_name,
            kernel_manager_class=manager,
            extra_arguments=kernel_arguments(settings),
            cwd=str(notebook.parent),
            progress_bar=False,
            log_output=False,
            request_save_on_cell_execute=False,
        )
    except PapermillExecutionError as e:
        raise NotebookFailed(
            f"{notebook.name}: cell {e.cell_index} (execution count {e.exec_count}) "
            f"raised {e.ename}: {e.evalue}\n  failed copy: {scratch}{_tail(kernel_log)}"
        ) from None
    except Exception as e:  # the kernel died or did not start: its own output says why
        raise NotebookFailed(f"{notebook.name}: {type(e).__name__}: {e}{_tail(kernel_log)}") from e
    nb = strip_run_metadata(nbformat.read(scratch, as_version=4))
    if output.is_file() and not settings.rewrite:
        keep_committed_images(nb, nbformat.read(output, as_version=4))
    output.parent.mkdir(parents=True, exist_ok=True)
    nbformat.write(nb, output)
    shutil.rmtree(run_dir)  # kept only when the chapter failed, to inspect
    return output


@contextlib.contextmanager
def figure_log():
    """A fresh figure log of this block's own, made this process's settings' ``log``
    (:func:`imulib.plotting.use_settings`); yields its path and removes it afterwards.

    :func:`run` hands the settings to every kernel it starts inside, so the log collects the
    saves of all the chapters run here, and of nothing another runner runs at the same time.
    """
    BUILD_DIR.mkdir(parents=True, exist_ok=True)
    fd, name = tempfile.mkstemp(prefix="figures.", suffix=".jsonl", dir=BUILD_DIR)
    os.close(fd)
    try:
        with plotting.use_settings(log=Path(name)):
            yield Path(name)
    finally:
        Path(name).unlink(missing_ok=True)


def _tail(log: Path, lines: int = 20) -> str:
    if not log.is_file() or not log.stat().st_size:
        return ""
    text = log.read_text(errors="replace").splitlines()[-lines:]
    return f"\n  kernel output ({log}):\n    " + "\n    ".join(text)


def figure_report(log: Path) -> list[str]:
    """Summarise a figure log (:attr:`FigureSettings.log`): one line per figure that really
    changed or is new, and a count of those kept within the tolerance."""
    if not log.is_file():
        return []
    events = [json.loads(line) for line in log.read_text(encoding="utf-8").splitlines()]
    lines = [
        f"changed  {e['file']}: RMS {e['rms']:.3f} "
        + (f"> {RMS_TOLERANCE}" if e["rms"] > RMS_TOLERANCE else f"<= {RMS_TOLERANCE}, rewritten")
        + " (grey levels)"
        for e in events
        if e["status"] == "written"
    ]
    lines += [f"new      {e['file']}" for e in events if e["status"] == "new"]
    kept = [e for e in events if e["status"] == "kept"]
    if kept:
        worst = max(kept, key=lambda e: e["rms"])
        lines.append(
            f"kept     {len(kept)} figure(s) whose pixels differ from the file there by at "
            f"most RMS {worst['rms']:.4f} ({worst['file']}) <= {RMS_TOLERANCE}: another CPU's "
            "last bits, not a change"
        )
    return lines


def _parse_value(text: str):
    try:
        return ast.literal_eval(text)
    except (ValueError, SyntaxError):
        return text


def _run_one(nb: Path, parameters: dict, output_dir: Path | None, settings: FigureSettings) -> str:
    out = None if output_dir is None else output_dir / nb.name
    written = run(nb, parameters=parameters, output=out, settings=settings)
    return str(written.relative_to(Path.cwd()) if written.is_relative_to(Path.cwd()) else written)


def _main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="python -m imulib.tooling.notebooks")
    sub = parser.add_subparsers(dest="command", required=True)
    p_run = sub.add_parser("run", help="execute chapters")
    p_run.add_argument("notebooks", nargs="+", type=Path)
    p_run.add_argument("--output-dir", type=Path, help="write executed copies here instead")
    p_run.add_argument(
        "-p", "--parameter", nargs=2, action="append", default=[], metavar=("NAME", "VALUE")
    )
    p_run.add_argument(
        "-j", "--jobs", type=int, default=1,
        help="chapters run at once (they are independent: each reads data/ and writes its own "
        "figures); after a failure no further chapter is started",
    )  # fmt: skip
    p_run.add_argument(
        "--figures-dir", type=Path, help="where figures go when a chapter's figures_dir is None"
    )
    p_run.add_argument(
        "--nudge", type=float, default=0.0,
        help="relative perturbation of every plotted value (the tests': another CPU's last bits)",
    )  # fmt: skip
    p_run.add_argument(
        "--rewrite", default="", metavar="ANY",
        help="non-empty: write every figure that differs at all (make figures REWRITE=1)",
    )  # fmt: skip
    args = parser.parse_args(argv)
    parameters = {name: _parse_value(value) for name, value in args.parameter}
    try:
        settings = FigureSettings(args.figures_dir, nudge=args.nudge, rewrite=bool(args.rewrite))
    except ValueError as e:
        parser.error(str(e))
    with plotting.use_settings(settings), figure_log() as log:
        status = _run_all(args, parameters, plotting.figure_settings())
        for line in figure_report(log):
            print(line)
    return status


def _run_all(args, parameters, settings: FigureSettings) -> int:
    if args.jobs <= 1:  # one after the other, stopping at the first failure
        for nb in args.notebooks:
            try:
                print(f"wrote    {_run_one(nb, parameters, args.output_dir, settings)}", flush=True)
            except NotebookFailed as e:
                print(f"FAILED   {e}", file=sys.stderr)
                return 1
        return 0
    with ProcessPoolExecutor(max_workers=args.jobs) as pool:
        futures = [
            pool.submit(_run_one, nb, parameters, args.output_dir, settings)
            for nb in args.notebooks
        ]
        failed = False
        for nb, future in zip(args.notebooks, futures, strict=True):  # report in chapter order
            if future.cancelled():
                print(f"skipped  {nb} (an earlier chapter failed)", file=sys.stderr)
            elif isinstance(future.exception(), NotebookFailed):
                print(f"FAILED   {future.exception()}", file=sys.stderr)
                failed = True
                for later in futures:  # start no further chapter
                    later.cancel()
            else:
                print(f"wrote    {future.result()}", flush=True)  # re-raises anything else
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(_main())
