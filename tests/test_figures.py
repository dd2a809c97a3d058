"""The figure map and the figure regression check (nbval does not compare images)."""

import re
from pathlib import Path

import pytest

from imulib import figures, notebooks

ROOT = Path(__file__).resolve().parents[1]
CHAPTERS = sorted((ROOT / "notebooks").glob("[0-9][0-9]-*.ipynb"))

# The thesis's list of figures ("ŞEKİLLER LİSTESİ", front matter of the thesis): 2.1–2.4, 3.1–3.3,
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
        if e.status in ("real", "simulated", "real+simulated"):
            assert (ROOT / "notebooks" / e.notebook).is_file(), e
        if e.status == "not-yet":
            assert not e.file, f"{e.figure}: a figure that is not made yet must not list a file"


def test_readme_table_is_generated_from_the_csv():
    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    assert figures.readme_block(figures.read_map()) in readme
    rows = re.findall(r"^\| (\d\.\d+) \|", readme, re.M)
    assert rows == THESIS_FIGURES


def test_bad_status_is_named(tmp_path):
    bad = tmp_path / "FIGURES.csv"
    bad.write_text("figure,title,notebook,file,status\n2.1,x,01-sensor.ipynb,,maybe\n")
    with pytest.raises(ValueError, match="line 2: unknown status 'maybe'"):
        figures.read_map(bad)


def test_committed_figures_match_the_manifest():
    assert figures.check() == []


@pytest.fixture(scope="module")
def regenerated(tmp_path_factory):
    """Every chapter re-executed with papermill, figures written to a scratch folder."""
    out = tmp_path_factory.mktemp("figures")
    executed = tmp_path_factory.mktemp("executed")
    for nb in CHAPTERS:
        notebooks.run(nb, parameters={"figures_dir": str(out)}, output=executed / nb.name)
    return out


def test_regenerated_figures_are_byte_identical(regenerated):
    # Same pinned Matplotlib/FreeType (wheels bundle FreeType), Agg, seeded data and no PNG
    # metadata: the bytes hold across runs and machines of this kind. If they ever cannot,
    # compare the arrays behind each figure instead and say so here.
    assert figures.check(regenerated, figures.MANIFEST) == []
