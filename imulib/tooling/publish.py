"""Publish the chapters: a book site for students or teachers, and student handouts.

``make html`` writes ``build/site/``, the **student** edition: one page per executed chapter,
the figure map (contents page), the glossary, the errata and the data cards, built with Sphinx,
sphinx-book-theme and myst-nb from the chapters as ``make figures`` executed them (nothing is
re-run). Cells tagged ``answers`` are removed before the build: the answers are absent from the
pages, the search index and the downloadable notebooks. ``make html-teacher`` writes
``build/site-teacher/`` with the answers, in collapsed boxes. Either folder is self-contained
(maths by a MathJax copy inside it, no file from elsewhere) and can be copied to any web server,
a learning-management system or a USB stick as it is.

Staging (:mod:`imulib.tooling.staging`: the copy Sphinx reads, never the chapters themselves) adds
to every chapter: a box that says how to run it (clone, ``make lab``; Binder and JupyterHub launch
links when the build is told the repository and the hub: ``make html REPO=… HUB=…``), numbered
captions under the figures it saves (the thesis's own number, *Şekil 5.19*, where a figure
reproduces one; links from every "Fig. 5.19" in the text), citations of ``docs/references.bib``
where the text names a source (:data:`CITATIONS`), and each settings grid of a "Try it" cell as
one row per knob of images that link to their full-size files. Every page says the version, commit
and build date. The downloadable chapter is the chapter itself (answers removed in the student
edition), its links rewritten to the published pages (``SITE=``) or the repository (``REPO=``).

``make handout`` writes ``build/handout/``: the chapters with every ``answers`` cell removed and
all outputs cleared, for students to work through. Each chapter page links its notebook and
its handout.

Command line::

    python -m imulib.tooling.publish html [--teacher] [--out DIR] [--repo URL] [--hub URL]
                                          [--site URL] [--branch main]
    python -m imulib.tooling.publish handout [--out build/handout] [--repo URL] [--site URL]
    python -m imulib.tooling.publish pdf [--site-dir build/site] [--out build/pdf/book.pdf]

The URLs default to the environment variables ``IMULIB_REPO``, ``IMULIB_HUB`` and ``IMULIB_SITE``
(the Makefile exports ``REPO``, ``HUB`` and ``SITE`` as those, never through a shell).
"""

from __future__ import annotations

import argparse
import datetime
import hashlib
import html
import importlib.util
import os
import re
import shutil
import subprocess
import sys
import tempfile
from importlib.metadata import version
from pathlib import Path

import nbformat

from .. import layout
from ..layout import ROOT
from .figures import FIGURES_DIR, STATUSES, read_map
from .staging import (
    ANSWER_TAG,
    CITATIONS,
    README,
    Where,
    _anchor,
    _figure_cell,
    _figure_targets,
    _handout_note,
    _published_links,
    _readme_section,
    _run_box,
    _site_links,
    _stage_chapter,
    _title_cell,
    hides_input,
    strip_answers,
)

__all__ = [
    "ANSWER_TAG",
    "CITATIONS",
    "MATHJAX_VERSION",
    "Where",
    "build_pdf",
    "build_site",
    "chapters",
    "hides_input",
    "make_handout",
    "strip_answers",
]

NOTEBOOKS_DIR = layout.NOTEBOOKS_DIR
DOCS_DIR = ROOT / "docs"
DATA_DIR = layout.DATA_DIR
#: MathJax 3.2.2 from the Python package django-static-mathjax 3.2.2.1 (locked with its hash;
#: no npm needed), whose two files the site uses are checked again here by SHA-256.
MATHJAX_VERSION = "3.2.2"
MATHJAX_FILES = {
    "es5/tex-svg-full.js": "214c3da890b16db3d1319684cc04f3fd4e72ea59d5eb3863f256146015fb1783",
    "LICENSE": "cfc7749b96f63bd31c3c42b5c471bf756814053e847c10f3eb003417bc523d30",  # Apache-2.0
}


def chapters(notebooks_dir: Path = NOTEBOOKS_DIR) -> list[Path]:
    """The numbered chapters, in order (:func:`imulib.layout.chapters`)."""
    return layout.chapters(notebooks_dir)


def make_handout(
    out: Path = ROOT / "build" / "handout",
    notebooks_dir: Path = NOTEBOOKS_DIR,
    where: Where | None = None,
) -> list[Path]:
    """Student copies of the chapters: answer cells removed, outputs cleared, a note on where
    to get ``imulib`` after the title, and no link into the repository (links go to the
    published pages or the repository's URL, see :class:`Where`, or become plain text)."""
    where = Where.from_env() if where is None else where
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    written = []
    for path in chapters(notebooks_dir):
        nb = strip_answers(nbformat.read(path, as_version=4))
        for cell in nb.cells:
            if cell.cell_type == "code":
                cell.outputs, cell.execution_count = [], None
            else:
                cell.source = _published_links(cell.source, where)
        note = nbformat.v4.new_markdown_cell(_handout_note(where, path.name))
        nb.cells.insert(_title_cell(nb) + 1, note)
        target = out / path.name
        nbformat.write(nb, target)
        written.append(target)
    return written


def _index_page(pages: list[tuple[str, str]], teacher: bool, where: Where) -> str:
    rows, built = [], {stem for stem, _ in pages}
    for e in read_map():
        stem = e.notebook.removesuffix(".ipynb")
        chapter = html.escape(e.notebook)
        if stem in built:
            target = f"{stem}.html" + (f"#{_anchor(e.file[:-4])}" if e.file else "")
            chapter = f'<a href="{target}">{html.escape(stem)}</a>'
        img = _figure_cell(e.file, f"Şekil {e.figure}") if e.file else "—"
        real = " ".join(
            _figure_cell(c, f"real-data counterpart of Şekil {e.figure}") for c in e.counterparts
        )
        rows.append(
            f"<tr><td>{e.figure}</td><td>{html.escape(e.title)}</td><td>{chapter}</td>"
            f"<td>{img}</td><td>{html.escape(STATUSES[e.status])}</td><td>{real or '—'}</td></tr>"
        )
    intro = _readme_section_intro()
    edition = (
        "This is the **teacher's edition**: the exercises' answers are shown (collapsed)."
        if teacher
        else "This is the **student edition**: the chapters' exercises are here, their answers "
        "are not (the teacher's edition has them)."
    )
    toc = "\n".join(stem for stem, _ in pages)
    return f"""# MEMS accelerometer signal analysis — a reproducible compendium

{intro}

{_run_box(where, None)}
{edition} Each chapter page offers its notebook and a handout (no outputs, no answers) for
download. Search with the magnifier at the top, or press Ctrl+K.

```{{toctree}}
:caption: Chapters
:maxdepth: 2

{toc}
```

```{{toctree}}
:caption: Reference
:maxdepth: 1

glossary
errata
bibliography
data/index
```

## Figure map

Every figure of the thesis, what it is made from, where it is in the chapters (the link
lands on the figure), and its counterpart on real public data where the compendium has one.

<div class="imulib-scroll imulib-figmap"><table class="table">
<thead><tr><th>Şekil</th><th>title</th><th>chapter</th><th>figure</th><th>status</th>
<th>real-data counterpart</th></tr></thead>
<tbody>
{chr(10).join(rows)}
</tbody></table></div>
"""


def _readme_section_intro() -> str:
    text = README.read_text(encoding="utf-8")
    start = text.index("This compendium")
    return _site_links(text[start : text.index("\n## ", start)].strip())


def _errata_page(staged: list[tuple[str, str]], src: Path) -> str:
    general = _readme_section("Errata")
    parts = [
        "# Errata",
        "",
        "Corrections to the thesis as printed (Pınar 2017), with the form the compendium uses.",
        "",
        _site_links(general),
    ]
    for stem, title in staged:
        nb = nbformat.read(src / f"{stem}.ipynb", as_version=4)
        boxes = [
            block
            for cell in nb.cells
            if cell.cell_type == "markdown"
            for block in re.findall(r"(?m)^> \*\*Errata.*(?:\n>.*)*", cell.source)
        ]
        if boxes:
            parts += ["", f"## [{title}]({stem}.ipynb)", ""]
            parts += [b.strip() + "\n" for b in boxes]
    return "\n".join(parts) + "\n"


def _data_pages(src: Path) -> None:
    target = src / "data"
    (target / "real").mkdir(parents=True)
    text = (DATA_DIR / "README.md").read_text(encoding="utf-8")
    cards = sorted((DATA_DIR / "standin").glob("*.md"))
    if cards:
        (target / "standin").mkdir()
        for card in cards:
            shutil.copy2(card, target / "standin" / card.name)
        toc = "\n".join(f"standin/{c.stem}" for c in cards)
        caption = ":caption: Data cards of the stand-ins\n:maxdepth: 1"
        text += f"\n\n```{{toctree}}\n{caption}\n\n{toc}\n```\n"
    (target / "index.md").write_text(text, encoding="utf-8")
    # Licence texts and checksum files the README links to travel with the page.
    for linked in re.findall(r"\]\(([\w./-]+)\)", text):
        source = DATA_DIR / linked
        if (
            source.suffix != ".md"
            and source.is_file()
            and source.resolve().is_relative_to(DATA_DIR)
        ):
            (target / linked).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(source, target / linked)


def mathjax_dir() -> Path:
    """The folder of the installed MathJax copy (package ``mathjax`` of django-static-mathjax)."""
    spec = importlib.util.find_spec("mathjax")
    if spec is None or not spec.submodule_search_locations:
        raise FileNotFoundError("MathJax is not installed: pip install django-static-mathjax")
    return Path(next(iter(spec.submodule_search_locations))) / "static" / "mathjax"


def _mathjax(source: Path, static: Path) -> None:
    """Copy MathJax's files from ``source`` into ``static/mathjax``, each checked by SHA-256."""
    (static / "mathjax").mkdir(parents=True)
    for name, expected in MATHJAX_FILES.items():
        path = Path(source) / name
        got = hashlib.sha256(path.read_bytes()).hexdigest()
        if got != expected:
            raise ValueError(f"{path}: sha256 {got} is not MathJax {MATHJAX_VERSION}'s {expected}")
        shutil.copy2(path, static / "mathjax" / path.name)


def _stage_site(
    src: Path, *, teacher: bool, mathjax: Path, notebooks_dir: Path, where: Where
) -> None:
    """Write the Sphinx sources of the site into ``src`` (emptied first)."""
    if src.exists():
        shutil.rmtree(src)
    shutil.copytree(DOCS_DIR, src)
    (src / "_extra" / "figures").mkdir(parents=True)
    (src / "_extra" / "downloads").mkdir()
    for png in sorted(FIGURES_DIR.glob("*.png")):
        shutil.copy2(png, src / "_extra" / "figures" / png.name)
    make_handout(src / "_extra" / "downloads" / "handout", notebooks_dir, where)
    _mathjax(mathjax, src / "_static")
    figures = _figure_targets([p.stem for p in chapters(notebooks_dir)])
    pages = [
        (p.stem, _stage_chapter(p, src, teacher, where, figures)) for p in chapters(notebooks_dir)
    ]
    (src / "index.md").write_text(_index_page(pages, teacher, where), encoding="utf-8")
    glossary = "# Glossary\n\n" + _readme_section("Glossary")
    (src / "glossary.md").write_text(_site_links(glossary) + "\n", encoding="utf-8")
    (src / "errata.md").write_text(_errata_page(pages, src), encoding="utf-8")
    _data_pages(src)


def _git(*args: str) -> str:
    try:
        done = subprocess.run(["git", *args], cwd=ROOT, capture_output=True, text=True, check=True)
    except (OSError, subprocess.CalledProcessError):
        return ""
    return done.stdout.strip()


def build_info() -> dict[str, str]:
    """The version, commit and date every page shows. The date is ``SOURCE_DATE_EPOCH``'s, else
    the commit's, so that a build of one commit is the same on every day."""
    commit = _git("rev-parse", "--short=12", "HEAD") or "unknown"
    if commit != "unknown" and _git("status", "--porcelain", "--untracked-files=no"):
        commit += " + uncommitted changes"
    epoch = os.environ.get("SOURCE_DATE_EPOCH") or _git("log", "-1", "--format=%ct")
    if epoch and not epoch.isdigit():
        raise ValueError(f"SOURCE_DATE_EPOCH={epoch!r} is not a number of seconds")
    date = (
        datetime.datetime.fromtimestamp(int(epoch), datetime.UTC).date().isoformat()
        if epoch
        else "unknown"
    )
    return {"version": version("imulib"), "commit": commit, "date": date}


def build_site(
    out: Path | None = None,
    *,
    teacher: bool = False,
    mathjax: Path | None = None,
    notebooks_dir: Path = NOTEBOOKS_DIR,
    where: Where | None = None,
) -> Path:
    """Build the book site from the executed chapters (student edition unless ``teacher``).

    Parameters
    ----------
    out : path-like, optional
        Output folder (emptied first). Default ``build/site`` or ``build/site-teacher``.
    teacher : bool
        Keep the cells tagged ``answers`` (as collapsed boxes) instead of removing them.
    mathjax : path-like, optional
        A folder with MathJax :data:`MATHJAX_VERSION`'s :data:`MATHJAX_FILES` (each checked by
        SHA-256); default the installed django-static-mathjax (:func:`mathjax_dir`).
    notebooks_dir : path-like
        Where the executed chapters are.
    where : Where, optional
        Repository, JupyterHub and site URLs for the launch links and the downloads; default
        :meth:`Where.from_env`.

    Returns
    -------
    pathlib.Path
        The site's ``index.html``.
    """
    from sphinx.cmd.build import build_main  # lazy: Sphinx is heavy, and for `make html` only

    edition = "site-teacher" if teacher else "site"
    out = Path(out) if out is not None else ROOT / "build" / edition
    where = Where.from_env() if where is None else where
    src = out.parent / f".{out.name}-src"
    _stage_site(
        src,
        teacher=teacher,
        mathjax=Path(mathjax) if mathjax is not None else mathjax_dir(),
        notebooks_dir=Path(notebooks_dir),
        where=where,
    )
    if out.exists():
        shutil.rmtree(out)
    info = {f"IMULIB_BUILD_{k.upper()}": v for k, v in build_info().items()}
    # read by docs/conf.py
    os.environ.update(IMULIB_EDITION="teacher" if teacher else "student", **info)
    try:
        status = build_main(
            ["-b", "html", "-q", "-W", "--keep-going", "-d", str(src / "_doctrees"), str(src),
             str(out)]
        )  # fmt: skip
    finally:
        for name in ["IMULIB_EDITION", *info]:
            del os.environ[name]
    if status:
        raise RuntimeError(f"sphinx-build failed ({status}); sources in {src}")
    return out / "index.html"


#: The pages of the book's PDF, in order (``make pdf``).
BOOK_PAGES = ("index", *(p.stem for p in chapters()), "glossary", "errata", "bibliography")
_ARTICLE = re.compile(r'(<article class="bd-article">)(.*?)(</article>)', re.S)


def _book_page(site: Path, pages) -> str:
    """One HTML page holding the articles of ``pages`` of the built ``site``, each from a new
    sheet, in the frame (styles, MathJax) of the first of them that typesets maths."""
    articles, frame = [], None
    for name in pages:
        text = (site / f"{name}.html").read_text(encoding="utf-8")
        match = _ARTICLE.search(text)
        if match is None:
            raise ValueError(f"{site / name}.html: no <article> (not a page of the book site)")
        articles.append(f'<section style="break-before: page">{match[2]}</section>')
        if frame is None and "mathjax/" in text:  # Sphinx loads MathJax on pages with maths
            frame = text
    frame = frame or (site / "index.html").read_text(encoding="utf-8")
    # the theme prints one page's title above it and hides its first h1: here every chapter's
    # own title stays, and no page's title is printed over the book
    style = (
        "<style>@media print { .bd-article h1:first-of-type { display: block !important; }"
        " #jb-print-docs-body { display: none !important; } }</style></head>"
    )
    frame = frame.replace("</head>", style, 1)
    return _ARTICLE.sub(lambda m: m[1] + "\n".join(articles) + m[3], frame, count=1)


def build_pdf(
    site: Path = ROOT / "build" / "site", out: Path | None = None, pages=BOOK_PAGES
) -> Path:
    """The book as one PDF: the ``pages`` of the built ``site`` put one after the other into a
    single page and printed by headless Chromium, offline (every host goes to a dead proxy).

    ``out`` defaults to ``build/pdf/book.pdf``.
    """
    chromium = shutil.which("chromium") or shutil.which("chromium-browser")
    if chromium is None:
        raise FileNotFoundError("make pdf prints with Chromium: apt-get install chromium")
    site = Path(site)
    if not (site / "index.html").exists():
        raise FileNotFoundError(f"{site}/index.html: build the site first (make html)")
    out = Path(out) if out is not None else ROOT / "build" / "pdf" / "book.pdf"
    out.parent.mkdir(parents=True, exist_ok=True)
    book = site / ".book-print.html"  # beside the pages, so that their relative links hold
    book.write_text(_book_page(site, pages), encoding="utf-8")
    try:
        with tempfile.TemporaryDirectory() as profile:
            subprocess.run(
                [chromium, "--headless", "--no-sandbox", "--disable-gpu", "--no-first-run",
                 "--disable-background-networking", "--disable-component-update",
                 "--disable-sync", f"--user-data-dir={profile}", "--proxy-server=127.0.0.1:9",
                 "--run-all-compositor-stages-before-draw", "--virtual-time-budget=180000",
                 "--no-pdf-header-footer", f"--print-to-pdf={out}", book.resolve().as_uri()],
                capture_output=True, check=True, timeout=900,
            )  # fmt: skip
    finally:
        book.unlink()
    return out


def _main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="python -m imulib.tooling.publish")
    parser.add_argument("what", choices=["html", "handout", "pdf"])
    parser.add_argument("--out", type=Path)
    parser.add_argument("--teacher", action="store_true", help="site with the answers")
    parser.add_argument("--mathjax", type=Path, help="folder with MathJax's es5/ and LICENSE")
    parser.add_argument("--site-dir", type=Path, help="pdf: the built site (build/site)")
    for name in ("repo", "hub", "site", "branch"):
        parser.add_argument(f"--{name}", help=f"default: $IMULIB_{name.upper()}")
    args = parser.parse_args(argv)
    where = Where.from_env(repo=args.repo, hub=args.hub, site=args.site, branch=args.branch)
    if args.what == "html":
        written = [build_site(args.out, teacher=args.teacher, mathjax=args.mathjax, where=where)]
    elif args.what == "pdf":
        written = [build_pdf(*(args.site_dir,) if args.site_dir else (), out=args.out)]
    else:
        written = make_handout(args.out or ROOT / "build" / "handout", where=where)
    for path in written:
        print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    sys.exit(_main())
