"""The figure regression check of the chapters' one execution (nbval does not compare images).

``make test`` runs this file in the same pytest session as nbval, after the chapters
(tests/conftest.py); run alone, it executes the chapters itself with papermill.
"""

from pathlib import Path

import pytest
from conftest import FIGURE_NUDGE, NBVAL_SETTINGS, figure_saves, seed_with_committed_figures

from imulib import layout, plotting
from imulib.tooling import figures, notebooks

ROOT = Path(__file__).resolve().parents[1]
CHAPTERS = layout.chapters()


def _chapters_run_by_nbval(session) -> set[str]:
    return {
        Path(str(item.fspath)).name
        for item in session.items
        if type(item).__module__.startswith("nbval")
    }


@pytest.fixture(scope="session")
def regenerated(request, tmp_path_factory):
    """The figures of this session's one execution of the chapters, and its save log.

    Under ``make test`` nbval has just executed every chapter (tests/conftest.py points their
    figures at ``build/test/``, seeded with the committed figures, and nudges the plotted
    values). Run without nbval, the chapters are executed here, the same way, with papermill.
    """
    if _chapters_run_by_nbval(request.session) >= {nb.name for nb in CHAPTERS}:
        assert request.session.testsfailed == 0, "a chapter failed under nbval: see above"
        return NBVAL_SETTINGS.figures_dir, NBVAL_SETTINGS.log
    run_dir = tmp_path_factory.mktemp("figure-run")
    out, log = run_dir / "figures", run_dir / "figures.jsonl"
    seed_with_committed_figures(out)
    settings = plotting.FigureSettings(figures_dir=out, log=log, nudge=FIGURE_NUDGE)
    for nb in CHAPTERS:
        notebooks.run(nb, output=run_dir / nb.name, settings=settings)
    return out, log


def test_regenerated_figures_equal_the_committed_ones_as_images(regenerated):
    out, _ = regenerated
    # Fails naming each figure that really changed and its RMS (plotting.RMS_TOLERANCE).
    assert figures.compare(out) == []


def test_regenerated_figures_leave_the_committed_bytes_in_place(regenerated):
    # What `make figures` does to a clean checkout on a CPU whose last bits differ: every
    # figure saved is either byte-identical or kept, so `git status` stays clean.
    out, log = regenerated
    assert figures.check(out, figures.MANIFEST) == []
    saved = {e["file"]: e for e in figure_saves(log, out)}
    assert set(saved) == set(figures.read_manifest(figures.MANIFEST)), "a figure was not saved"
    changed = [f"{n}: {e['status']}, RMS {e['rms']}" for n, e in saved.items()
               if e["status"] not in ("identical", "kept")]  # fmt: skip
    assert changed == []


def test_the_nudged_run_really_differed_from_the_committed_one(regenerated):
    # The proof is only worth something if the floats did move the pixels: the nudge (conftest)
    # moves antialiased edges by a fraction of a grey level, as NumPy's AVX-512 kernels do to
    # ch02-bias-instability.png (RMS 0.005). A good share of the figures must have been kept
    # (bytes differed, pixels within the tolerance), not just found identical.
    out, log = regenerated
    events = figure_saves(log, out)
    kept = [e for e in events if e["status"] == "kept"]
    # Measured: 7 of the 66 figures kept, up to RMS 0.05 (13 of 64 before the chapters changed).
    assert len(kept) >= 3, f"only {len(kept)} of {len(events)} figures differed"
    assert 0 < max(e["rms"] for e in kept) <= plotting.RMS_TOLERANCE
