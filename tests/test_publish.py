"""The book site (make html / make html-teacher), the student handouts (make handout) and the
book's PDF (make pdf).

Both editions are built once for the whole module, side by side, each by
``python -m imulib.tooling.publish html`` with npm and node absent from PATH (make html needs
only Python and pip): the student edition told a repository and a JupyterHub, the teacher's
edition told nothing. Static checks parse the HTML (links, anchors, downloads, answers, titles,
captions, citations, launch links); one headless-Chromium session opens every page with the
network cut off and checks what a reader sees: maths typeset by the bundled MathJax, every image
decoded, nothing loaded from outside the folder, no sideways scrolling at phone width, and on
every chapter page the how-to-run box, numbered captions, a citation, the commit and usable
settings grids.
"""

import datetime
import functools
import html.parser
import http.server
import json
import os
import re
import shutil
import subprocess
import sys
import threading
from importlib.metadata import version
from pathlib import Path

import nbformat
import pytest

from imulib.tooling import publish, staging

ROOT = Path(__file__).resolve().parents[1]
CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
# .ci/run sets IMULIB_REQUIRE_BROWSER: there a missing Chromium fails instead of skipping.
REQUIRED = bool(os.environ.get("IMULIB_REQUIRE_BROWSER"))
if CHROMIUM is None and REQUIRED:
    raise RuntimeError("IMULIB_REQUIRE_BROWSER is set but Debian chromium is not installed")
EXTERNAL = ("http:", "https:", "//", "mailto:")
needs_chromium = pytest.mark.skipif(
    CHROMIUM is None, reason="Debian chromium not installed (.ci/run installs it)"
)
#: What the student edition is told at build time (make html REPO=… HUB=…), and its date.
REPO, HUB = "https://github.com/example-org/imulib", "https://hub.example.edu"
EPOCH, EPOCH_DATE = "1700000000", "2023-11-14"  # 1700000000 s after 1970-01-01 UTC


def _path_without_node(where: Path) -> str:
    """A PATH with git only (the commit on every page): no npm, no node, no python."""
    where.mkdir()
    (where / "git").symlink_to(shutil.which("git"))
    path = str(where)
    assert shutil.which("npm", path=path) is None and shutil.which("node", path=path) is None
    return path


@pytest.fixture(scope="module")
def sites(tmp_path_factory):
    """Both editions, built once for the module by the command line, npm and node off PATH."""
    out = tmp_path_factory.mktemp("sites")
    env = {k: v for k, v in os.environ.items() if not k.startswith(("IMULIB_", "SOURCE_DATE"))}
    env["PATH"] = _path_without_node(out / "bin")
    told = {
        "student": (["--repo", REPO, "--hub", HUB], {"SOURCE_DATE_EPOCH": EPOCH}),
        "teacher": (["--teacher"], {}),
    }
    command = [sys.executable, "-m", "imulib.tooling.publish", "html", "--out"]
    builds = {  # side by side: the machine's two cores
        edition: subprocess.Popen(
            [*command, str(out / edition), *args],
            cwd=ROOT,
            env=env | more,
            text=True,
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
        )
        for edition, (args, more) in told.items()
    }
    for edition, build in builds.items():
        log = build.communicate(timeout=900)[0]
        assert build.returncode == 0, f"{edition} edition:\n{log[-3000:]}"
    return {edition: out / edition for edition in told}


@pytest.fixture(scope="module")
def site(sites):
    return sites["student"]


class _Page(html.parser.HTMLParser):
    def __init__(self):
        super().__init__()
        self.links, self.ids, self.external, self.title, self._in_title = [], set(), [], "", False

    def handle_starttag(self, tag, attrs):
        a = dict(attrs)
        if "id" in a:
            self.ids.add(a["id"])
        self._in_title = tag == "title"
        for key in ("href", "src"):
            value = a.get(key)
            if not value or value.startswith(("data:", "javascript:")):
                continue
            if value.startswith(EXTERNAL):
                if tag != "a":  # a script, style, font or image from elsewhere
                    self.external.append(value)
            else:
                self.links.append(value)

    def handle_data(self, data):
        if self._in_title:
            self.title += data

    def handle_endtag(self, tag):
        self._in_title = False


def _parse(page: Path) -> _Page:
    parser = _Page()
    parser.feed(page.read_text(encoding="utf-8"))
    return parser


def _chapter_titles():
    return {p.stem: staging._title(nbformat.read(p, as_version=4)) for p in publish.chapters()}


def test_one_page_per_chapter_titled_with_the_chapter_title(site):
    for stem, title in _chapter_titles().items():
        page = _parse(site / f"{stem}.html")
        assert page.title.split(" \u2014 MEMS")[0].strip() == title
    for page in ("index", "glossary", "errata", "data/index", "search"):
        assert (site / f"{page}.html").exists()


@pytest.mark.parametrize("edition", ["student", "teacher"])
def test_every_local_link_image_and_anchor_resolves_and_nothing_is_fetched(sites, edition):
    site, parsed = sites[edition], {}
    pages = sorted(p for p in site.rglob("*.html") if "_static" not in p.parts)
    for page in pages:
        parsed[page] = _parse(page)
    n_links = 0
    for page, p in parsed.items():
        assert p.external == [], f"{page.name} loads from outside the site: {p.external[:3]}"
        for link in p.links:
            path, _, anchor = link.partition("#")
            path = path.split("?")[0]  # the theme's ?digest= cache busters
            target = (page.parent / path).resolve() if path else page
            assert target.exists(), f"{page.relative_to(site)} links to missing {link}"
            if anchor and target.suffix == ".html":
                ids = parsed.get(target) or _parse(target)
                assert anchor in ids.ids, f"{page.relative_to(site)}: no #{anchor} in {path}"
            n_links += 1
    assert n_links > 500  # sidebar, in-page contents, figure map, downloads


def test_figure_map_links_land_on_each_figure(site):
    index = (site / "index.html").read_text(encoding="utf-8")
    for e in publish.read_map():
        if e.file:
            stem = e.notebook.removesuffix(".ipynb")
            anchor = e.file.removesuffix(".png")
            assert f'href="{stem}.html#{anchor}"' in index, f"Şekil {e.figure}"
            assert f'id="{anchor}"' in (site / f"{stem}.html").read_text(encoding="utf-8")


def _answer_fragments():
    """A plain-prose run of words from each answers cell (no maths, no markup)."""
    fragments = {}
    for path in publish.chapters():
        nb = nbformat.read(path, as_version=4)
        cells = [c for c in nb.cells if publish.ANSWER_TAG in c.metadata.get("tags", [])]
        assert cells, f"{path.name} has no answers cell"
        text = re.sub(r"<[^>]+>", " ", cells[0].source)
        fragments[path.stem] = re.findall(r"[A-Za-z][A-Za-z ,;:]{30,}[A-Za-z]", text)[1][:30]
    return fragments


def test_student_site_has_no_answers_anywhere_and_the_teacher_site_has_them(sites):
    fragments = _answer_fragments()
    for path in sorted(sites["student"].rglob("*")):
        if path.suffix in (".html", ".js", ".ipynb", ".txt"):
            text = path.read_text(encoding="utf-8", errors="replace")
            for stem, fragment in fragments.items():
                assert fragment not in text, f"{path.name} has the answers of {stem}"
            if path.suffix == ".ipynb":
                nb = nbformat.reads(text, as_version=4)
                assert all(publish.ANSWER_TAG not in c.metadata.get("tags", []) for c in nb.cells)
    for stem, fragment in fragments.items():
        teacher = (sites["teacher"] / f"{stem}.html").read_text(encoding="utf-8")
        assert fragment in teacher and "dropdown" in teacher


def test_each_chapter_offers_its_notebook_and_handout(site):
    for path in publish.chapters():
        page = (site / f"{path.stem}.html").read_text(encoding="utf-8")
        for download in (f"downloads/{path.name}", f"downloads/handout/{path.name}"):
            assert f'href="{download}"' in page and (site / download).exists()
        handout = nbformat.read(site / "downloads" / "handout" / path.name, as_version=4)
        assert all(c.outputs == [] for c in handout.cells if c.cell_type == "code")


def test_tables_in_blockquotes_glossary_and_errata_render(site):
    errata = (site / "errata.html").read_text(encoding="utf-8")
    glossary = (site / "glossary.html").read_text(encoding="utf-8")
    assert errata.count("<table") >= 4 and "ivmeölçer" in glossary and "<table" in glossary
    for page in [*site.glob("[0-9][0-9]*-*.html"), site / "errata.html"]:
        text = page.read_text(encoding="utf-8")
        prose = re.sub(r"<pre>.*?</pre>", "", text, flags=re.S)  # code may build a table
        assert "|---|" not in prose, f"{page.name} shows a Markdown table as text"
        assert "DIGEST" not in text and "thesis-tr" not in text


def test_plotting_code_is_collapsed_and_teaching_code_is_not(site):
    page = (site / "03-kalman-cv.html").read_text(encoding="utf-8")
    # The plot helpers live in imulib.chapters (one call per figure is left in the cells); the
    # guard cell at the end is tagged hide-input and collapsed.
    assert page.count("tag_hide-input") >= 1 and 'class="nf">plot_' not in page
    # the hand-written filter (the code being taught) is shown
    assert re.search(r'<div class="cell docutils container">\s*<div class="cell_input', page)
    shown = re.search(r'<div class="cell docutils container">\s*<div class="cell_input[^§]*?'
                      r'class="nf">kalman_by_hand<', page)  # fmt: skip
    assert shown and "tag_hide-input" not in shown.group(0)


def test_handout_drops_answers_and_outputs_and_links_nowhere_into_the_repository(tmp_path):
    written = publish.make_handout(tmp_path, where=publish.Where())
    assert [p.name for p in written] == [p.name for p in publish.chapters()]
    for original, handout in zip(publish.chapters(), written, strict=True):
        full = nbformat.read(original, as_version=4)
        student = nbformat.read(handout, as_version=4)
        n_answers = sum(publish.ANSWER_TAG in c.metadata.get("tags", []) for c in full.cells)
        assert n_answers >= 1, f"{original.name} has no answers cell"
        # one cell added: where to get imulib (after the title)
        assert len(student.cells) == len(full.cells) - n_answers + 1
        note = student.cells[publish._title_cell(student) + 1].source
        assert "git clone" in note and "make lab" in note and original.name in note
        assert all(publish.ANSWER_TAG not in c.metadata.get("tags", []) for c in student.cells)
        assert all(c.outputs == [] for c in student.cells if c.cell_type == "code")
        for cell in student.cells:
            if cell.cell_type == "markdown":  # no relative link: none resolves in a handout
                links = re.findall(r"\]\(([^)\s]+)\)", cell.source)
                assert all(u.startswith(("https:", "http:", "#")) for u in links), links


def test_outside_links_go_to_the_published_pages_or_the_repository():
    text = (
        "[glossary](../README.md#glossary), [next](02-error-model.ipynb#the-model), "
        "[data](../data/README.md), [licence](../data/real/LICENSE), [web](https://x.org/a), "
        "[here](#top)"
    )
    site = publish.Where(site="https://book.example.org/", repo=REPO)
    assert publish._published_links(text, site) == (
        "[glossary](https://book.example.org/glossary.html), "
        "[next](https://book.example.org/02-error-model.html#the-model), "
        "[data](https://book.example.org/data/index.html), "
        f"[licence]({REPO}/blob/main/data/real/LICENSE), [web](https://x.org/a), [here](#top)"
    )
    repo = publish.Where(repo=REPO + ".git", branch="v1")
    assert publish._published_links("[g](../README.md#glossary)", repo) == (
        f"[g]({REPO}/blob/v1/README.md#glossary)"
    )
    assert publish._published_links(text, publish.Where()) == (
        "glossary, next, data, licence, [web](https://x.org/a), [here](#top)"
    )


@pytest.mark.parametrize(
    "field, value",
    [("repo", 'https://x.org/a" onclick="alert(1)'), ("hub", "javascript:alert(1)"),
     ("site", "https://x.org/a b"), ("repo", "https://x.org/`rm -rf`"), ("branch", "a;b")],
)  # fmt: skip
def test_a_url_that_is_not_plain_is_refused_with_its_name(field, value):
    with pytest.raises(ValueError, match=field.upper()):
        publish.Where(**{field: value})


def test_launch_links_for_binder_and_nbgitpuller():
    where = publish.Where(repo=REPO, hub=HUB + "/")
    assert where.binder("notebooks/03-kalman-cv.ipynb") == (
        "https://mybinder.org/v2/gh/example-org/imulib/main?labpath=notebooks%2F03-kalman-cv.ipynb"
    )
    assert where.jupyterhub("notebooks") == (
        "https://hub.example.edu/hub/user-redirect/git-pull?repo=https%3A%2F%2Fgithub.com"
        "%2Fexample-org%2Fimulib&branch=main&urlpath=lab%2Ftree%2Fimulib%2Fnotebooks"
    )
    other = publish.Where(repo="https://git.example.org/group/imulib.git")
    assert other.binder().startswith(
        "https://mybinder.org/v2/git/https%3A%2F%2Fgit.example.org%2Fgroup%2Fimulib.git/main?"
    )
    assert other.jupyterhub() is None and publish.Where().binder() is None


def test_make_passes_repo_and_hub_to_python_as_data(tmp_path):
    """make html REPO=… HUB=…: the values reach the build as typed, and no shell runs them.

    The Makefile runs in a copy of the checkout's build files whose ``.venv/bin/python`` records
    its environment and arguments (the Makefile's own PY and STAMP cannot be overridden)."""
    for name in ("Makefile", "pyproject.toml", "requirements/lock.txt", "requirements/build.txt"):
        (tmp_path / name).parent.mkdir(parents=True, exist_ok=True)
        shutil.copy(ROOT / name, tmp_path / name)
    result = tmp_path / "seen.json"
    python = tmp_path / ".venv" / "bin" / "python"
    python.parent.mkdir(parents=True)
    python.write_text(
        f"#!{sys.executable}\n"
        "import json, os, sys\n"
        "json.dump({k: os.environ.get(k) for k in ('IMULIB_REPO', 'IMULIB_HUB')} | "
        f"{{'argv': sys.argv[1:]}}, open({str(result)!r}, 'w'))\n"
    )
    python.chmod(0o755)
    stamp = tmp_path / ".venv" / ".installed"
    stamp.touch()
    later = max((tmp_path / n).stat().st_mtime for n in ("pyproject.toml", "requirements")) + 10
    os.utime(stamp, (later, later))  # newer than the copied lock files: the venv is up to date
    marker = tmp_path / "ran"
    typed = {
        "REPO": f'https://x.org/a;touch {marker}; echo "$$(touch {marker})" \'`touch {marker}`',
        "HUB": f"https://hub.org/'\"; touch {marker} #",
    }
    env = {k: v for k, v in os.environ.items() if k not in ("MAKEFLAGS", "MFLAGS", "MAKELEVEL")}
    subprocess.run(
        ["make", "--no-print-directory", "-s", "html", *(f"{k}={v}" for k, v in typed.items())],
        cwd=tmp_path, check=True, capture_output=True, timeout=60, env=env,
    )  # fmt: skip
    seen = json.loads(result.read_text())
    assert seen["IMULIB_REPO"] == typed["REPO"] and seen["IMULIB_HUB"] == typed["HUB"]
    assert seen["argv"] == ["-m", "imulib.tooling.publish", "html"]
    assert not marker.exists()


def test_a_wrong_mathjax_file_is_refused(tmp_path):
    for name in publish.MATHJAX_FILES:
        (tmp_path / "mj" / name).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / "mj" / name).write_text("not mathjax")
    with pytest.raises(ValueError, match="sha256"):
        publish._mathjax(tmp_path / "mj", tmp_path / "static")


def test_the_installed_mathjax_is_the_pinned_one(tmp_path):
    publish._mathjax(publish.mathjax_dir(), tmp_path)
    assert "Apache License" in (tmp_path / "mathjax" / "LICENSE").read_text()
    assert 'VERSION="3.2.2"' in (tmp_path / "mathjax" / "tex-svg-full.js").read_text()


def _chapter_pages(site):
    return {
        p.stem: (site / f"{p.stem}.html").read_text(encoding="utf-8") for p in publish.chapters()
    }


def test_figures_carry_numbered_captions_with_the_thesis_numbers(site):
    pages = _chapter_pages(site)
    for e in publish.read_map():
        if e.file:
            page = pages[e.notebook.removesuffix(".ipynb")]
            caption = f'<span class="imulib-fignum">Şekil {e.figure}</span>'
            assert caption in page, f"Şekil {e.figure} has no caption"
            after = page[page.index(f'id="{e.file[:-4]}"') :]
            assert after.index("<img") < after.index(caption), f"Şekil {e.figure}"
    for stem, page in pages.items():
        own = re.findall(r'imulib-fignum">Figure (\d+)\.([a-z])<', page)
        assert {int(n) for n, _ in own} <= {int(stem[:2])}
        assert [x for _, x in own] == list("abcdefghijklmnopqrstuvwxyz"[: len(own)])
        assert page.count("imulib-fignum") >= 1, stem


def test_figure_numbers_in_the_text_link_to_the_figure(site):
    n = 0
    for stem, page in _chapter_pages(site).items():
        for href, number in re.findall(
            r'<a class="imulib-figref" href="([^"]+)">(?:[^<]*? )?([2-5]\.\d+)</a>', page
        ):
            assert href.endswith(f"#fig-{number}"), (stem, href, number)
            n += 1
    assert n > 50  # the chapters name thesis figures more than 50 times


def test_figure_references_leave_code_maths_links_and_headings_alone():
    targets = {"5.19": "04.html#fig-5.19", "5.1": "03.html#fig-5.1", "5.3": "03.html#fig-5.3"}
    text = (
        "# Fig. 5.19\nSee Fig. 5.19, `Fig. 5.19`, $Fig. 5.19$, [Fig. 5.19](x.md), Fig. 5.190 "
        "and Figs 5.1–5.3."
    )
    assert staging._link_figures(text, targets) == (
        '# Fig. 5.19\nSee <a class="imulib-figref" href="04.html#fig-5.19">Fig. 5.19</a>, '
        "`Fig. 5.19`, $Fig. 5.19$, [Fig. 5.19](x.md), Fig. 5.190 and "
        '<a class="imulib-figref" href="03.html#fig-5.1">Figs 5.1</a>–'
        '<a class="imulib-figref" href="03.html#fig-5.3">5.3</a>.'
    )


def test_citations_go_after_the_first_mention_in_the_prose():
    cells = [
        nbformat.v4.new_markdown_cell("# LSM303D\n`LSM303D`, $LSM303D$, [LSM303D](x.md)"),
        nbformat.v4.new_markdown_cell("The LSM303D, the LSM303D; IEEE Std 952/1293; Pınar 2017."),
    ]
    staging._cite(cells)
    assert cells[0].source == "# LSM303D\n`LSM303D`, $LSM303D$, [LSM303D](x.md)"
    assert cells[1].source == (
        "The LSM303D {cite:p}`lsm303d`, the LSM303D; IEEE Std 952/1293 {cite:p}`ieee952,ieee1293`;"
        " Pınar 2017 {cite:p}`pinar2017`."
    )


def test_every_chapter_cites_the_bibliography_and_every_source_is_cited(site):
    bibliography = (site / "bibliography.html").read_text(encoding="utf-8")
    entries = re.findall(r"^@\w+\{(\w+),", (ROOT / "docs/references.bib").read_text(), re.M)
    cited = set()
    for stem, page in _chapter_pages(site).items():
        targets = re.findall(r'class="reference internal" href="bibliography\.html#([\w-]+)"', page)
        assert targets, f"{stem} cites nothing"
        cited |= set(targets)
    assert len(cited) == len(entries) == 10  # each entry of references.bib, once at least
    assert all(f'id="{t}"' in bibliography for t in cited)


def test_counterpart_column_in_the_figure_map(site):
    index = (site / "index.html").read_text(encoding="utf-8")
    assert "<th>real-data counterpart</th>" in index
    for e in publish.read_map():
        row = re.search(rf"<tr><td>{re.escape(e.figure)}</td>.*?</tr>", index).group(0)
        cells = re.findall(r"<td>(.*?)</td>", row)
        assert len(cells) == 6
        for c in e.counterparts:
            assert f'src="figures/{c}"' in cells[5], f"Şekil {e.figure}: {c}"
        assert e.counterparts or cells[5] == "—"


def test_run_box_and_launch_links_only_where_configured(sites):
    for edition, site in sites.items():
        for name in ["index", *(p.stem for p in publish.chapters())]:
            page = (site / f"{name}.html").read_text(encoding="utf-8")
            box = re.search(r'class="[^"]*imulib-run[^"]*">(.*?You need.*?</p>)', page, re.S)
            assert box, f"{edition} {name}: no how-to-run box"
            code = re.sub(r"<[^>]+>", "", re.search(r"<pre>(.*?)</pre>", box[1], re.S)[1])
            lines = html.unescape(code).strip().splitlines()
            if edition == "student":
                assert lines == [f"git clone {REPO} imulib", "cd imulib", "make lab"]
                nb = "notebooks" + (f"%2F{name}.ipynb" if name != "index" else "")
                binder = f"https://mybinder.org/v2/gh/example-org/imulib/main?labpath={nb}"
                assert f'href="{binder}"' in box[1] and f'href="{REPO}"' in box[1]
                assert f'href="{HUB}/hub/user-redirect/git-pull?repo=' in box[1]
            else:
                assert len(lines) == 3 and lines[1:] == ["cd imulib", "make lab"]
                assert "mybinder" not in page and "git-pull" not in page
                assert "imulib-launch" not in page


def test_version_commit_and_date_on_every_page(sites):
    commit = subprocess.run(["git", "rev-parse", "--short=12", "HEAD"], cwd=ROOT,
                            capture_output=True, text=True, check=True).stdout.strip()  # fmt: skip
    when = subprocess.run(["git", "log", "-1", "--format=%ct"], cwd=ROOT,
                          capture_output=True, text=True, check=True).stdout  # fmt: skip
    committed = datetime.datetime.fromtimestamp(int(when), datetime.UTC).date().isoformat()
    for edition, date in (("student", EPOCH_DATE), ("teacher", committed)):
        for page in sorted(sites[edition].glob("*.html")):
            if page.name in ("search.html", "genindex.html"):
                continue
            text = page.read_text(encoding="utf-8")
            found = re.search(r'imulib ([^ ]+) · commit <code class="imulib-commit">([^<]+)</code>'
                              r" · built ([\d-]+)", text)  # fmt: skip
            assert found, f"{edition} {page.name}"
            assert found[1] == version("imulib") and found[2].startswith(commit)
            assert found[3] == date, f"{edition} {page.name}: {found[3]}"


def test_a_source_date_epoch_that_is_not_a_number_is_refused(monkeypatch):
    monkeypatch.setenv("SOURCE_DATE_EPOCH", "yesterday")
    with pytest.raises(ValueError, match="SOURCE_DATE_EPOCH"):
        publish.build_info()


def test_downloaded_chapter_is_the_chapter_with_its_links_made_to_work_outside(sites):
    for edition, site in sites.items():
        for path in publish.chapters():
            original = nbformat.read(path, as_version=4)
            if edition == "student":
                original = publish.strip_answers(original)
            got = nbformat.read(site / "downloads" / path.name, as_version=4)
            assert len(got.cells) == len(original.cells), f"{edition} {path.name}"
            for mine, theirs in zip(got.cells, original.cells, strict=True):
                if theirs.cell_type == "code":  # outputs untouched: no injected anchors
                    assert mine.source == theirs.source and mine.outputs == theirs.outputs
                else:
                    links = re.findall(r"\]\(([^)\s]+)\)", mine.source)
                    assert all(u.startswith(("https:", "http:", "#")) for u in links), links
            text = json.dumps(got.cells)
            assert "<span id=" not in text and "downloads/" not in text
            if edition == "student":
                assert f"]({REPO}/blob/main/README.md#glossary)" in text


def test_the_book_page_for_the_pdf_holds_every_page_from_a_new_sheet(site):
    book = publish._book_page(site, publish.BOOK_PAGES)
    assert book.count("<article") == 1 and "mathjax/tex-svg-full.js" in book
    assert book.count('<section style="break-before: page">') == len(publish.BOOK_PAGES)
    for stem, title in _chapter_titles().items():
        assert html.escape(title, quote=False).split(":")[0] in book, stem
    assert 'class="bibtex-citation"' in book and "imulib-knob-grid" in book


@needs_chromium
def test_make_pdf_prints_the_book_offline(site, tmp_path):
    pdf = publish.build_pdf(site, tmp_path / "book.pdf", pages=["index", "01-sensor"])
    data = pdf.read_bytes()
    pages = len(re.findall(rb"/Type\s*/Page\b", data))
    assert data.startswith(b"%PDF-") and pages >= 20, pages  # measured: 14 + 12 pages apart
    assert not (site / ".book-print.html").exists()


# --- what a reader sees: headless Chromium, network off -----------------------------------

CHECKER = """<!DOCTYPE html><html><body><iframe id="f"></iframe><script>
const pages = PAGES, answers = ANSWERS, widths = [1280, 420], out = [], seen = new Set();
const frame = document.getElementById('f');
function load(src, width) {
  return new Promise(resolve => {
    frame.onload = resolve; frame.style.width = width + 'px'; frame.style.height = '900px';
    frame.src = src;
  });
}
function skip(node) {
  return node.closest('pre, code, script, style, mjx-container, .highlight, textarea');
}
async function check(src, width) {
  await load(src, width);
  const w = frame.contentWindow, doc = frame.contentDocument;
  if (w.MathJax && w.MathJax.startup) { await w.MathJax.startup.promise; }
  await Promise.all(Array.from(doc.images).map(i => i.complete ? null : new Promise(
    r => { i.onload = i.onerror = r; })));
  const walker = doc.createTreeWalker(doc.body, NodeFilter.SHOW_TEXT);
  let raw = [];
  for (let n = walker.nextNode(); n; n = walker.nextNode()) {
    if (!skip(n.parentElement) && /[$]|\\\\[(\\[]/.test(n.data)) raw.push(n.data.slice(0, 80));
  }
  const origin = location.origin;
  const foreign = w.performance.getEntriesByType('resource').map(e => e.name)
    .filter(u => !u.startsWith(origin) && !u.startsWith('data:'));
  const broken = Array.from(doc.images).filter(i => !(i.naturalWidth > 0)).map(i => i.src);
  const deadLinks = [];
  for (const a of doc.querySelectorAll('a[href]')) {
    const url = new URL(a.getAttribute('href'), w.location.href);
    if (url.origin !== origin) continue;
    const file = url.href.split('#')[0];
    if (!seen.has(file)) {
      seen.add(file);
      const reply = await fetch(file, {method: 'HEAD'});
      if (!reply.ok) deadLinks.push(file);
    }
    if (url.hash && file === w.location.href.split('#')[0] &&
        !doc.getElementById(decodeURIComponent(url.hash.slice(1)))) deadLinks.push(url.hash);
  }
  const text = doc.body.innerText;
  const run = doc.querySelector('.imulib-run pre');
  const grids = Array.from(doc.querySelectorAll('.imulib-knob-grid')).map(row => {
    const images = Array.from(row.querySelectorAll('img'));
    return {tops: Array.from(new Set(images.map(i => i.getBoundingClientRect().top))),
            images: images.map(i => {
              const a = i.closest('a[href]');
              return {shown: i.getBoundingClientRect().width, natural: i.naturalWidth,
                      link: a ? new URL(a.getAttribute('href'), w.location.href).href : null,
                      src: i.src};
            })};
  });
  return {run: run ? run.innerText : '', grids: grids,
          captions: Array.from(doc.querySelectorAll('.imulib-caption .imulib-fignum'))
            .map(e => e.innerText),
          citations: Array.from(doc.querySelectorAll('.bibtex-citation a[href]'))
            .map(a => a.getAttribute('href')),
          commit: (doc.querySelector('.imulib-commit') || {}).innerText || '',
          themeSwitch: doc.querySelectorAll('.theme-switch-button').length,
          copyButtons: doc.querySelectorAll('button.imulib-copy').length,
          page: src, width: width, title: doc.title, raw: raw, foreign: foreign,
          broken: broken, images: doc.images.length, deadLinks: deadLinks,
          answers: answers.filter(a => text.includes(a)), filesLinked: seen.size,
          maths: doc.querySelectorAll('mjx-container').length,
          mathjaxErrors: doc.querySelectorAll('mjx-merror').length,
          overflow: doc.documentElement.scrollWidth - doc.documentElement.clientWidth};
}
(async () => {
  for (const p of pages) for (const w of widths) out.push(await check(p, w));
  document.body.setAttribute('data-result', JSON.stringify(out));
})();
</script></body></html>"""


PAGES = ["index.html", *(f"{p.stem}.html" for p in publish.chapters()), "glossary.html",
         "errata.html", "bibliography.html", "data/index.html"]  # fmt: skip


@pytest.fixture(scope="module")
def seen(site, tmp_path_factory):
    """What one headless-Chromium session, network off, sees on every page at 1280 and 420 px."""
    if CHROMIUM is None:
        pytest.skip("Debian chromium not installed (.ci/run installs it)")
    answers = list(_answer_fragments().values())
    checker = CHECKER.replace("PAGES", json.dumps(PAGES)).replace("ANSWERS", json.dumps(answers))
    (site / "check.html").write_text(checker)
    handler = functools.partial(http.server.SimpleHTTPRequestHandler, directory=str(site))
    handler.log_message = lambda *args: None
    server = http.server.ThreadingHTTPServer(("127.0.0.1", 0), handler)
    threading.Thread(target=server.serve_forever, daemon=True).start()
    profile = tmp_path_factory.mktemp("chromium")
    try:
        url = f"http://127.0.0.1:{server.server_address[1]}/check.html"
        dom = subprocess.run(
            [CHROMIUM, "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic",
             "--no-first-run", "--disable-background-networking", "--disable-component-update",
             "--disable-sync", f"--user-data-dir={profile / 'profile'}",
             # the network is off: every host but this test's server goes to a dead proxy
             "--proxy-server=127.0.0.1:9", "--proxy-bypass-list=127.0.0.1",
             "--virtual-time-budget=120000", "--dump-dom", url],
            capture_output=True, text=True, timeout=600, check=True,
        ).stdout  # fmt: skip
    finally:
        server.shutdown()
        (site / "check.html").unlink()
    marker = 'data-result="'
    assert marker in dom, dom[-500:]
    results = json.loads(html.unescape(dom.split(marker, 1)[1].split('"', 1)[0]))
    (profile / "chromium.json").write_text(json.dumps(results, indent=1))
    assert len(results) == 2 * len(PAGES)
    return results


def test_site_in_headless_chromium_with_the_network_off(seen):
    titles = _chapter_titles()
    assert seen[-1]["filesLinked"] > 40  # pages, figures, downloads fetched once each
    for r in seen:
        where = f"{r['page']} at {r['width']} px"
        assert r["raw"] == [], f"{where}: maths left as source: {r['raw'][:3]}"
        assert r["foreign"] == [], f"{where}: fetched from outside: {r['foreign'][:3]}"
        assert r["broken"] == [], f"{where}: broken images {r['broken'][:3]}"
        assert r["deadLinks"] == [], f"{where}: dead links {r['deadLinks'][:3]}"
        assert r["answers"] == [], f"{where} shows an answer: {r['answers'][:1]}"
        assert r["mathjaxErrors"] == 0, where
        assert r["overflow"] <= 0, f"{where}: {r['overflow']} px wider than the screen"
        assert r["themeSwitch"] >= 1, f"{where}: no light/dark switch"
        stem = r["page"].removesuffix(".html")
        if stem in titles:
            assert r["title"].startswith(titles[stem]), where
            assert r["images"] > 0, where
            if stem[:2] in ("02", "03", "04"):  # the issue counted 92, 80, 65 raw $ spans
                assert r["maths"] > 50, where


def test_every_chapter_page_shows_how_to_run_maths_captions_a_citation_and_the_commit(seen):
    commit = subprocess.run(["git", "rev-parse", "--short=12", "HEAD"], cwd=ROOT,
                            capture_output=True, text=True, check=True).stdout.strip()  # fmt: skip
    chapters = {f"{p.stem}.html" for p in publish.chapters()}
    # every chapter whose text has maths (chapters 1 and 5 have none yet: their few formulas
    # are plain text, which the fidelity issue typesets; then they are checked here too)
    maths = {f"{p.stem}.html" for p in publish.chapters() if _has_maths(p)}
    assert len(maths) >= 4
    for r in seen:
        where = f"{r['page']} at {r['width']} px"
        assert r["commit"].startswith(commit), where
        if r["page"] not in chapters | {"index.html"}:
            continue
        assert r["run"].split("\n")[:3] == [f"git clone {REPO} imulib", "cd imulib", "make lab"]
        assert r["copyButtons"] >= 1, where
        if r["page"] in chapters:
            assert r["maths"] > 0 or r["page"] not in maths, f"{where}: no typeset maths"
            assert r["captions"], f"{where}: no numbered figure caption"
            caption = r"Şekil \d\.\d+|Figure \d[A-Z]?\.[a-z]"  # 6A.a: the appendix of chapter 6
            assert all(re.fullmatch(caption, c) for c in r["captions"])
            assert any(c.startswith("bibliography.html#") for c in r["citations"]), where


def _has_maths(path):
    cells = nbformat.read(path, as_version=4).cells
    text = "\n".join(c.source for c in cells if c.cell_type == "markdown")
    return bool(re.search(r"\$[^$\n]+\$", re.sub(r"`[^`\n]*`", "", text)))


def test_settings_grids_one_row_per_knob_each_image_a_link_to_full_size(seen, site):
    n = 0
    for r in seen:
        for row in r["grids"]:
            where = f"{r['page']} at {r['width']} px"
            assert len(row["tops"]) == 1, f"{where}: a knob's images wrap: {row['tops']}"
            for image in row["images"]:
                assert image["shown"] >= 600 or (
                    image["link"] == image["src"] and image["natural"] > image["shown"]
                ), f"{where}: {image}"
                n += 1
    pages = _chapter_pages(site).values()
    assert n == 2 * sum(p.count('class="imulib-full"') for p in pages) >= 2 * 10  # two widths
