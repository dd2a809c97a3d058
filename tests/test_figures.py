"""The figure map, and how figures are saved, compared and kept (the check of the chapters' own
execution is tests/test_figure_regression.py)."""

import re
import shutil
import subprocess
import sys
from pathlib import Path

import matplotlib.pyplot as plt
import nbformat
import numpy as np
import pytest
from conftest import figure_saves

from imulib import plotting
from imulib.tooling import figures

ROOT = Path(__file__).resolve().parents[1]

# The thesis's list of figures ("ŞEKİLLER LİSTESİ", Pınar 2017, p. v): 2.1–2.4, 3.1–3.3,
# 4.1–4.5 and 5.1–5.32, 44 in all.
THESIS_FIGURES = (
    [f"2.{i}" for i in range(1, 5)]
    + [f"3.{i}" for i in range(1, 4)]
    + [f"4.{i}" for i in range(1, 6)]
    + [f"5.{i}" for i in range(1, 33)]
)


def test_map_lists_every_thesis_figure_once():
    entries = figures.read_map()
    assert [e.figure for e in entries] == THESIS_FIGURES


def test_every_listed_file_exists_and_notebook_is_named():
    for e in figures.read_map():
        if e.file:
            assert (figures.FIGURES_DIR / e.file).is_file(), e
        if e.status in figures.DRAWN:
            assert (ROOT / "notebooks" / e.notebook).is_file(), e
        for counterpart in e.counterparts:
            assert (figures.FIGURES_DIR / counterpart).is_file(), e
            assert counterpart != e.file, e
        if e.status == "not-yet":
            assert not e.file, f"{e.figure}: a figure that is not made yet must not list a file"


def test_readme_table_is_generated_from_the_csv():
    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    assert figures.readme_block(figures.read_map()) in readme
    rows = re.findall(r"^\| (\d\.\d+) \|", readme, re.M)
    assert rows == THESIS_FIGURES


def test_bad_status_is_named(tmp_path):
    bad = tmp_path / "FIGURES.csv"
    bad.write_text("figure,title,notebook,file,status,counterpart\n2.1,x,01-sensor.ipynb,,maybe,\n")
    with pytest.raises(ValueError, match="line 2: unknown status 'maybe'"):
        figures.read_map(bad)


def test_closed_form_figures_are_theory_and_real_counterparts_are_named(tmp_path):
    by_number = {e.figure: e for e in figures.read_map()}
    # Figs 4.2 (Gaussian density) and 4.4 (Allan slopes) are closed forms: no data behind them.
    assert by_number["4.2"].status == by_number["4.4"].status == "theory"
    # The thesis's Allan curve (4.5) has a real recording analysed the same way.
    assert by_number["4.5"].counterpart == "ch05-galaxy-s5.png"
    bad = figures.MAP_FILE.read_text(encoding="utf-8").replace(
        "01-sensor.ipynb,,diagram,\n", "01-sensor.ipynb,,diagram,fig-3.3.png\n", 1
    )
    path = tmp_path / "FIGURES.csv"
    path.write_text(bad, encoding="utf-8")
    with pytest.raises(ValueError, match="line 2: a counterpart needs a drawn figure"):
        figures.read_map(path)


def test_committed_figures_match_the_manifest():
    assert figures.check() == []


def _recolour(png: Path, out: Path, rgb_from, rgb_to) -> int:
    from PIL import Image

    pixels = np.asarray(Image.open(png).convert("RGB")).copy()
    mask = np.abs(pixels.astype(int) - rgb_from).sum(axis=2) < 60
    pixels[mask] = rgb_to
    Image.fromarray(pixels).save(out)
    return int(mask.sum())


def test_a_changed_line_colour_fails_naming_the_figure_and_its_rms(tmp_path):
    # Matplotlib's first colour (C0, #1f77b4) redrawn as C3 (#d62728) in one committed figure:
    # the first (by name) that draws C0 on at least 100 pixels.
    shutil.copytree(figures.FIGURES_DIR, tmp_path, dirs_exist_ok=True)
    for png in sorted(figures.FIGURES_DIR.glob("*.png")):
        if _recolour(png, tmp_path / png.name, (31, 119, 180), (214, 39, 40)) >= 100:
            break
        shutil.copy2(png, tmp_path / png.name)  # unchanged after all
    else:
        pytest.fail("no committed figure draws in C0")
    problems = figures.compare(tmp_path)
    assert len(problems) == 1
    name, rms = re.fullmatch(r"changed  (\S+): RMS ([\d.]+) > 0.25", problems[0]).groups()
    assert name == png.name and float(rms) > 4 * plotting.RMS_TOLERANCE


def _line_figure(offset_px: float = 0.0, colour: str = "C0"):
    fig, ax = plt.subplots(figsize=(4, 3), dpi=100)
    x = np.linspace(0, 1, 200)
    ax.set_xlim(0, 1)
    ax.set_ylim(-1.5, 1.5)
    fig.canvas.draw()
    per_px = 3.0 / ax.get_window_extent().height  # data units per pixel on the y axis
    ax.plot(x, np.sin(6 * x) + offset_px * per_px, color=colour)
    return fig


@pytest.mark.parametrize(
    ("change", "kwargs"),
    [("a line moved by one pixel", {"offset_px": 1.0}), ("a changed colour", {"colour": "C1"})],
)
def test_save_figure_rewrites_a_figure_that_really_changed(tmp_path, change, kwargs):
    log = tmp_path / "log.jsonl"
    settings = plotting.FigureSettings(log=log)
    first = plotting.save_figure(_line_figure(), "fig-x", tmp_path, settings=settings)
    committed = first.read_bytes()
    plotting.save_figure(_line_figure(), "fig-x", tmp_path, settings=settings)  # the same bytes
    # A single smooth line needs a larger nudge than a chapter figure to move any pixel.
    with plotting.use_settings(settings, nudge=1e-5):  # below a pixel: kept
        plotting.save_figure(_line_figure(), "fig-x", tmp_path)
    assert first.read_bytes() == committed
    plotting.save_figure(_line_figure(**kwargs), "fig-x", tmp_path, settings=settings)
    assert first.read_bytes() != committed, change
    statuses = [(e["status"], e["rms"]) for e in figure_saves(log, tmp_path)]
    assert [s for s, _ in statuses] == ["new", "identical", "kept", "written"]
    assert statuses[2][1] <= plotting.RMS_TOLERANCE < statuses[3][1]
    plt.close("all")


def test_image_rms_is_matplotlibs_measure(tmp_path):
    # matplotlib.testing.compare.calculate_rms is the reference implementation of the measure.
    from matplotlib.testing.compare import calculate_rms
    from PIL import Image

    a, b = tmp_path / "a.png", tmp_path / "b.png"
    plotting.save_figure(_line_figure(), "a", tmp_path)
    plotting.save_figure(_line_figure(offset_px=0.5, colour="C2"), "b", tmp_path)
    arrays = [np.asarray(Image.open(p).convert("RGB")).astype(float) for p in (a, b)]
    assert plotting.image_rms(a, b) == pytest.approx(calculate_rms(*arrays), rel=1e-12)
    assert plotting.image_rms(a, a) == 0.0
    plt.close("all")


def test_runner_keeps_committed_bytes_and_reports_real_changes(tmp_path):
    """`imulib.tooling.notebooks run` on a small chapter: a rerun with nudged floats leaves the
    figure file *and* the image embedded in the notebook byte-identical; a real change (another
    colour) rewrites both and is reported with its RMS."""
    source = (
        "import matplotlib.pyplot as plt, numpy as np\n"
        "from imulib import plotting\n"
        "fig, ax = plt.subplots(figsize=(4, 3), dpi=100)\n"
        "x = np.linspace(0, 1, 200)\n"
        "ax.plot(x, np.sin(6 * x), color=colour)\n"
        # (assigned, not displayed: the copies below live in folders of their own)
        "saved = plotting.save_figure(fig, 'fig-x', figures_dir)"
    )
    cells = [
        nbformat.v4.new_code_cell(
            "colour = 'C0'\nfigures_dir = None", metadata={"tags": ["parameters"]}
        ),
        nbformat.v4.new_code_cell("%matplotlib inline"),
        nbformat.v4.new_code_cell(source),
    ]
    nb_path = tmp_path / "01-toy.ipynb"
    nb = nbformat.v4.new_notebook(cells=cells)
    nb.metadata["kernelspec"] = {"name": "imulib", "display_name": "Python (imulib)"}
    nbformat.write(nb, nb_path)

    def start(where, *extra):
        cmd = [sys.executable, "-m", "imulib.tooling.notebooks", "run",
               f"--figures-dir={where / 'figures'}", str(where / nb_path.name), *extra]  # fmt: skip
        return subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                                cwd=where)  # fmt: skip

    def finish(proc):
        stdout, stderr = proc.communicate()
        assert proc.returncode == 0, stderr
        return stdout, stderr

    finish(start(tmp_path))
    committed = (tmp_path / "figures" / "fig-x.png").read_bytes(), nb_path.read_bytes()
    # The rerun with nudged floats and the real change each start from the committed state,
    # in a copy of their own, side by side (each runner starts its own kernel).
    copies = {}
    for name in ("nudged", "changed"):
        copies[name] = tmp_path / name
        copies[name].mkdir()
        shutil.copy(nb_path, copies[name])
        shutil.copytree(tmp_path / "figures", copies[name] / "figures")
    runs = {
        "nudged": start(copies["nudged"], "--nudge=1e-5"),
        "changed": start(copies["changed"], "-p", "colour", "C3"),
    }
    (nudged, nudged_err), (changed, _) = finish(runs["nudged"]), finish(runs["changed"])

    def state(name):
        return (copies[name] / "figures" / "fig-x.png").read_bytes(), (
            copies[name] / nb_path.name
        ).read_bytes()

    assert state("nudged") == committed
    assert "kept     1 figure(s)" in nudged and nudged_err == ""
    assert re.search(r"changed  fig-x\.png: RMS [\d.]+ > 0\.25", changed), changed
    assert state("changed")[0] != committed[0] and state("changed")[1] != committed[1]


def test_rewrite_writes_a_change_within_the_tolerance(tmp_path):
    # After an intended change smaller than the tolerance, `make figures REWRITE=1` must let it
    # reach the file (otherwise the committed figure would silently stay the old rendering).
    settings = plotting.FigureSettings(log=tmp_path / "log.jsonl")
    first = plotting.save_figure(_line_figure(), "fig-x", tmp_path, settings=settings)
    committed = first.read_bytes()
    settings = plotting.FigureSettings(log=settings.log, nudge=1e-5)
    plotting.save_figure(_line_figure(), "fig-x", tmp_path, settings=settings)
    assert first.read_bytes() == committed  # kept
    rewrite = plotting.FigureSettings(log=settings.log, nudge=1e-5, rewrite=True)
    plotting.save_figure(_line_figure(), "fig-x", tmp_path, settings=rewrite)
    assert first.read_bytes() != committed
    statuses = [e["status"] for e in figure_saves(tmp_path / "log.jsonl", tmp_path)]
    assert statuses == ["new", "kept", "written"]
    plt.close("all")


def test_manifest_of_named_figures_updates_those_entries_only(tmp_path):
    # `python -m imulib.tooling.figures manifest NAME...`: a changed figure is recorded, the
    # entry of an unchanged one (here deliberately stale) is kept, an unknown name is refused.
    for name in ("fig-a.png", "fig-b.png"):
        (tmp_path / name).write_bytes(name.encode())
    figures.write_manifest(tmp_path)
    before = (tmp_path / "MANIFEST.sha256").read_text()
    (tmp_path / "fig-a.png").write_bytes(b"changed")
    (tmp_path / "fig-b.png").write_bytes(b"changed too, not recorded")
    figures.write_manifest(tmp_path, names=["fig-a.png"])
    after = (tmp_path / "MANIFEST.sha256").read_text()
    assert after.splitlines()[1] == before.splitlines()[1]  # fig-b kept
    assert after.splitlines()[0] != before.splitlines()[0]  # fig-a recorded
    assert figures.check(tmp_path, tmp_path / "MANIFEST.sha256") == ["changed  fig-b.png"]
    with pytest.raises(ValueError, match="not a PNG"):
        figures.write_manifest(tmp_path, names=["fig-c.png"])


def test_every_drawn_status_is_a_corner_stamp_and_literal_stamps_agree():
    # The registry's status of a drawn figure is one of the stamps the figure can carry, and where
    # a chapter saves a thesis figure with a literal provenance, the registry says the same.
    import json

    from imulib import plotting

    by_file = {e.file: e for e in figures.read_map() if e.file}
    for e in by_file.values():
        assert e.status in plotting.PROVENANCE, e
    pattern = re.compile(r'save_figure\(fig, "(fig-[\d.]+)", figures_dir, provenance="([^"]+)"\)')
    for path in sorted((ROOT / "notebooks").glob("0[1-5]-*.ipynb")):
        source = "".join("".join(c["source"]) for c in json.loads(path.read_text())["cells"])
        for name, provenance in pattern.findall(source):
            assert by_file[f"{name}.png"].status == provenance, (path.name, name)


def test_two_runs_of_one_chapter_at_once_share_no_scratch_copy_or_figure_log(tmp_path, monkeypatch):
    """Two runners of the same chapter at once (two checkouts' tests, ``make chapter`` beside
    ``make figures``) each get a scratch folder and a figure log of their own; sharing them made
    one runner delete the other's executed copy (CI, stop 29: FileNotFoundError on
    ``build/executed/01-toy.ipynb``)."""
    import papermill

    from imulib.tooling import notebooks

    nb_path = tmp_path / "01-toy.ipynb"
    nbformat.write(nbformat.v4.new_notebook(cells=[nbformat.v4.new_code_cell("1")]), nb_path)
    scratches, handed = [], []

    def fake_execute(source, scratch, **kwargs):  # what papermill writes, without a kernel
        scratches.append(Path(scratch))
        handed.append(kwargs["extra_arguments"])  # what the kernel would start with
        shutil.copy(source, scratch)

    monkeypatch.setattr(papermill, "execute_notebook", fake_execute)
    with notebooks.figure_log() as first_log:
        notebooks.run(nb_path, output=tmp_path / "a.ipynb")
        with notebooks.figure_log() as second_log:
            notebooks.run(nb_path, output=tmp_path / "b.ipynb")
            assert plotting.figure_settings().log == second_log and first_log.exists()
        assert plotting.figure_settings().log == first_log
    assert plotting.figure_settings() == plotting.FigureSettings()
    assert first_log != second_log and not first_log.exists() and not second_log.exists()
    # Each kernel was handed its own runner's log (as JSON in a Python string literal).
    for log, arguments in zip((first_log, second_log), handed, strict=True):
        assert arguments == notebooks.kernel_arguments(plotting.FigureSettings(log=log))
    assert len(set(scratches)) == 2 and scratches[0].parent != scratches[1].parent
    assert all(s.name == nb_path.name and not s.parent.exists() for s in scratches)


def test_a_kernel_started_with_the_settings_saves_as_they_say(tmp_path):
    # The settings cross to a chapter's kernel on its command line (nbval's kernel spec here,
    # papermill's extra arguments in the runner test above), a folder name with quotes, a
    # backslash and a newline included: it arrives as data, whole.
    from jupyter_client.kernelspec import KernelSpecManager
    from jupyter_client.manager import KernelManager

    from imulib.tooling import notebooks

    odd = tmp_path / 'it\'s "odd" \\ folder\nwith a newline'
    settings = plotting.FigureSettings(figures_dir=odd, log=odd / "log.jsonl", nudge=1e-12)
    folder = notebooks.install_settings_kernel(settings, tmp_path / "jupyter", "imulib-t")
    specs = KernelSpecManager(kernel_dirs=[str(folder.parent)])
    km = KernelManager(kernel_name="imulib-t", kernel_spec_manager=specs)
    km.start_kernel()
    kc = km.client()
    kc.start_channels()
    try:
        kc.wait_for_ready(timeout=60)
        outputs = []
        code = "from imulib import plotting; print(plotting.figure_settings().to_json())"
        reply = kc.execute_interactive(code, output_hook=outputs.append, timeout=60)
        assert reply["content"]["status"] == "ok"
        printed = "".join(o["content"].get("text", "") for o in outputs)
        assert plotting.FigureSettings.from_json(printed) == settings
        assert reply["content"]["execution_count"] == 1  # the set-up line left no count
    finally:
        kc.stop_channels()
        km.shutdown_kernel(now=True)
