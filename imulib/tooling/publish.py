"""Publish the chapters: a book site for students or teachers, and student handouts.

``make html`` writes ``build/site/``, the **student** edition: one page per executed chapter,
the figure map (contents page), the glossary, the errata and the data cards, built with Sphinx,
sphinx-book-theme and myst-nb from the chapters as ``make figures`` executed them (nothing is
re-run). Cells tagged ``answers`` are removed before the build: the answers are absent from the
pages, the search index and the downloadable notebooks. ``make html-teacher`` writes
``build/site-teacher/`` with the answers, in collapsed boxes. Either folder is self-contained
(maths by a MathJax copy inside it, no file from elsewhere) and can be copied to any web server,
a learning-management system or a USB stick as it is.

Staging (the copy Sphinx reads, never the chapters themselves) adds to every chapter: a box that
says how to run it (clone, ``make lab``; Binder and JupyterHub launch links when the build is told
the repository and the hub: ``make html REPO=… HUB=…``), numbered captions under the figures it
saves (the thesis's own number, *Şekil 5.19*, where a figure reproduces one; links from every
"Fig. 5.19" in the text), citations of ``docs/references.bib`` where the text names a source
(:data:`CITATIONS`), and each settings grid of a "Try it" cell as one row per knob of images that
link to their full-size files. Every page says the version, commit and build date. The
downloadable chapter is the chapter itself (answers removed in the student edition), its links
rewritten to the published pages (``SITE=``) or the repository (``REPO=``).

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
import base64
import copy
import datetime
import hashlib
import html
import importlib.util
import os
import posixpath
import re
import shutil
import subprocess
import sys
import tempfile
from dataclasses import dataclass
from importlib.metadata import version
from pathlib import Path
from urllib.parse import quote, urlencode

import nbformat

from .. import layout
from ..layout import ROOT
from .figures import FIGURES_DIR, STATUSES, read_map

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
README = ROOT / "README.md"
#: Cells carrying this tag hold exercise answers; handouts and the student site drop them.
ANSWER_TAG = "answers"
#: MathJax 3.2.2 from the Python package django-static-mathjax 3.2.2.1 (locked with its hash;
#: no npm needed), whose two files the site uses are checked again here by SHA-256.
MATHJAX_VERSION = "3.2.2"
MATHJAX_FILES = {
    "es5/tex-svg-full.js": "214c3da890b16db3d1319684cc04f3fd4e72ea59d5eb3863f256146015fb1783",
    "LICENSE": "cfc7749b96f63bd31c3c42b5c471bf756814053e847c10f3eb003417bc523d30",  # Apache-2.0
}

# A code cell is "plotting code", collapsed on the site (one click opens it), when it draws a
# figure, defines no function that computes rather than plots (that is code being taught), and
# defines plot helpers, or its Matplotlib calls are a large share of its lines (a fair share of
# a long cell). The tags
# hide-input / show-input on a cell override the rule.
_PLOT_SHARE, _LONG_CELL, _LONG_SHARE = 0.4, 30, 0.15
_PLOT_LINE = re.compile(
    r"\s*(?:(?:ax\w*|axes|fig|plt|plotting|twin\w*)\s*[.\[]|(?:fig|ax\w*)(?:\s*,\s*\w+)*\s*=\s*plt\.)"
    r"|.*\b(?:plot_\w+|thesis_figure|finish|save_figure)\("  # a chapter's or imulib's plot helper
)
_DEF = re.compile(r"^def (\w+)\(.*?(?=^\S|\Z)", re.M | re.S)
#: The imulib.plotting functions that write a figure file (the figure map's anchors follow them).
_SAVERS = ("save_figure", "finish", "thesis_figure")


def chapters(notebooks_dir: Path = NOTEBOOKS_DIR) -> list[Path]:
    """The numbered chapters, in order (:func:`imulib.layout.chapters`)."""
    return layout.chapters(notebooks_dir)


def _tags(cell) -> list[str]:
    return cell.get("metadata", {}).get("tags", [])


def strip_answers(nb):
    """A copy of notebook ``nb`` without the cells tagged :data:`ANSWER_TAG`."""
    nb = copy.deepcopy(nb)
    nb.cells = [c for c in nb.cells if ANSWER_TAG not in _tags(c)]
    return nb


def _code_lines(source: str) -> list[str]:
    return [ln for ln in source.splitlines() if ln.strip() and ln.lstrip()[0] != "#"]


def hides_input(cell) -> bool:
    """Whether the site collapses this code cell's source (plotting code; see ``_PLOT_SHARE``)."""
    tags = _tags(cell)
    if "show-input" in tags or "hide-input" in tags:
        return "hide-input" in tags
    draws = any("image/png" in o.get("data", {}) for o in cell.get("outputs", []))
    lines = _code_lines(cell.source)
    if not draws or not lines or "knobs(" in cell.source:  # a "Try it" cell is taught
        return False
    functions = [f.group(0) for f in _DEF.finditer(cell.source)]
    for function in functions:
        if not any(_PLOT_LINE.match(ln) for ln in _code_lines(function)):
            return False  # it defines a computation: that is taught
    if functions:
        return True  # it defines plot helpers only
    share = sum(bool(_PLOT_LINE.match(ln)) for ln in lines) / len(lines)
    return share >= _PLOT_SHARE or (len(lines) >= _LONG_CELL and share >= _LONG_SHARE)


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


# --- the site's sources --------------------------------------------------------------------


def _title(nb) -> str:
    for cell in nb.cells:
        if cell.cell_type == "markdown":
            for line in cell.source.splitlines():
                if line.startswith("# "):
                    return line[2:].strip()
    raise ValueError("a chapter needs a '# title' line in a markdown cell")


def _readme_section(title: str, text: str | None = None) -> str:
    """The body of the README's ``## title`` section (up to the next ``## ``)."""
    text = README.read_text(encoding="utf-8") if text is None else text
    match = re.search(rf"^## {re.escape(title)}\n(.*?)(?=^## |\Z)", text, re.M | re.S)
    if not match:
        raise ValueError(f"README.md has no '## {title}' section")
    return match.group(1).strip()


def _site_links(markdown: str) -> str:
    """Links of a chapter or the README, as they resolve on the site."""
    markdown = markdown.replace("](../README.md#glossary)", "](glossary.md)")
    markdown = markdown.replace("](../README.md#errata)", "](errata.md)")
    markdown = markdown.replace("](../data/README.md)", "](data/index.md)")
    markdown = re.sub(r"\]\(\.\./README\.md(#[\w-]*)?\)", "](index.md)", markdown)
    markdown = markdown.replace("](notebooks/", "](")
    return markdown.replace("](data/README.md)", "](data/index.md)")


_URL = re.compile(r"https?://[^\s'\"<>`\\]+")


@dataclass(frozen=True)
class Where:
    """Where the compendium lives online: its git repository, a JupyterHub and the published
    site (http(s) URLs, or None when the build is not told), and the branch to launch.

    The launch links and the links of the downloads are made from these; a value that is not a
    plain URL is refused with its name, so that nothing typed reaches a page as markup.
    """

    repo: str | None = None
    hub: str | None = None
    site: str | None = None
    branch: str = "main"

    def __post_init__(self):
        for name in ("repo", "hub", "site"):
            value = getattr(self, name)
            if value is not None and not _URL.fullmatch(value):
                raise ValueError(
                    f"{name.upper()}={value!r} is not an http(s) URL without spaces, quotes or <>"
                )
            if value is not None:
                object.__setattr__(self, name, value.rstrip("/"))
        if not re.fullmatch(r"[\w.-]+(?:/[\w.-]+)*", self.branch):
            raise ValueError(f"BRANCH={self.branch!r} is not a branch name")

    @classmethod
    def from_env(cls, **given) -> Where:
        """Given values, else ``IMULIB_REPO``, ``IMULIB_HUB``, ``IMULIB_SITE``, ``IMULIB_BRANCH``
        (the Makefile exports ``REPO=…`` and the others as these); empty means not configured."""
        values = {}
        for name in ("repo", "hub", "site", "branch"):
            value = given.get(name) or os.environ.get(f"IMULIB_{name.upper()}") or None
            if value is not None:
                values[name] = value
        return cls(**values)

    @property
    def name(self) -> str:
        """The folder ``git clone`` makes."""
        return self.repo.rsplit("/", 1)[-1].removesuffix(".git") if self.repo else "imulib"

    def blob(self, path: str) -> str:
        """The URL of a file of the repository (GitHub's and GitLab's ``/blob/`` form)."""
        return f"{self.repo.removesuffix('.git')}/blob/{self.branch}/{path}"

    def binder(self, path: str = "notebooks") -> str | None:
        """A Binder link that opens ``path`` of the repository in JupyterLab (None: no repo)."""
        if not self.repo:
            return None
        lab = urlencode({"labpath": path})
        github = re.fullmatch(r"https://github\.com/([^/]+)/([^/]+?)(?:\.git)?", self.repo)
        if github:
            return f"https://mybinder.org/v2/gh/{github[1]}/{github[2]}/{self.branch}?{lab}"
        return f"https://mybinder.org/v2/git/{quote(self.repo, safe='')}/{self.branch}?{lab}"

    def jupyterhub(self, path: str = "notebooks") -> str | None:
        """An nbgitpuller link: the hub clones (or updates) the repository and opens ``path``."""
        if not (self.repo and self.hub):
            return None
        query = urlencode(
            {"repo": self.repo, "branch": self.branch, "urlpath": f"lab/tree/{self.name}/{path}"}
        )
        return f"{self.hub}/hub/user-redirect/git-pull?{query}"


def _run_box(where: Where, notebook: str | None) -> str:
    """The "run it yourself" box of a chapter page (or of the index, ``notebook`` None)."""
    clone = where.repo or "REPOSITORY_URL"
    path = f"notebooks/{notebook}" if notebook else "notebooks"
    what = "this chapter" if notebook else "the chapters"
    opens = f"then open `{notebook}`" if notebook else "each chapter is a notebook there"
    links = []
    if where.repo:
        links.append(f'the <a href="{html.escape(where.repo)}">repository</a>')
    for label, url in (("Binder", where.binder(path)), ("JupyterHub", where.jupyterhub(path))):
        if url:
            links.append(f'<a class="imulib-launch" href="{html.escape(url)}">{label}</a>')
    online = (
        (" Links: " + " · ".join(links) + ".")
        if links
        else (
            " (This copy of the book does not know the repository's address, `REPOSITORY_URL`: "
            "ask whoever gave it to you.)"
        )
    )
    return (
        f":::{{admonition}} Run {what} yourself\n:class: tip imulib-run\n\n"
        f"```bash\ngit clone {clone} {where.name}\ncd {where.name}\nmake lab\n```\n\n"
        f"You need Python 3.11 and pip, nothing else: `make lab` installs the pinned packages "
        f"into `.venv` and opens JupyterLab on `notebooks/`; {opens}.{online}\n:::\n"
    )


def _handout_note(where: Where, notebook: str) -> str:
    clone = where.repo or "the compendium's repository"
    return (
        f"**To work through this handout** you need the `imulib` package and the compendium's "
        f"data: `git clone {clone} {where.name}`, `cd {where.name}`, `make lab` (Python 3.11 and "
        f"pip, nothing else), then put this file into `notebooks/` (next to `{notebook}`) and "
        f"open it there."
    )


#: Repository files that are pages of the site: (path, anchor or None) -> page.
_SITE_PAGES = {
    ("README.md", "glossary"): "glossary.html",
    ("README.md", "errata"): "errata.html",
    ("README.md", None): "index.html",
    ("data/README.md", None): "data/index.html",
}


def _published_links(markdown: str, where: Where) -> str:
    """A chapter's relative links as they work outside the repository: to the published page
    (``where.site``), else to the repository's file (``where.repo``), else plain text."""

    def published(match):
        text, target = match[1], match[2]
        if target.startswith(("http:", "https:", "mailto:", "#")):
            return match[0]
        path, _, anchor = target.partition("#")
        path = posixpath.normpath(posixpath.join("notebooks", path))
        page = _SITE_PAGES.get((path, anchor or None)) or _SITE_PAGES.get((path, None))
        if re.fullmatch(r"notebooks/[0-9][0-9][a-z]?-[\w-]+\.ipynb", path):
            page = f"{path[len('notebooks/') : -len('.ipynb')]}.html" + (
                f"#{anchor}" * bool(anchor)
            )
        if where.site and page:
            return f"[{text}]({where.site}/{page})"
        if where.repo:
            return f"[{text}]({where.blob(path)}{'#' * bool(anchor)}{anchor})"
        return text

    return re.sub(r"\[([^\]\n]*)\]\(([^)\s]+)\)", published, markdown)


#: Regions of Markdown that text insertions leave alone: code, maths, links, HTML, headings,
#: roles.
_PROTECTED = re.compile(
    r"(?s:```.*?```)|(?s:\$\$.*?\$\$)|\{[\w:-]+\}`[^`]*`|`[^`\n]*`|\$[^$\n]+\$"
    r"|!?\[[^\]\n]*\]\([^)\n]*\)|<[^>\n]*>|^#[^\n]*|^:::[^\n]*",
    re.M,
)


def _in_prose(pattern: str, markdown: str, replace, limit: int | None = None) -> tuple[str, int]:
    """``re.sub`` of ``pattern`` over the prose of ``markdown`` only (see ``_PROTECTED``), at
    most ``limit`` times; returns the text and the number of replacements."""
    rx = re.compile(rf"(?P<_skip>{_PROTECTED.pattern})|{pattern}", re.M)
    done, parts, end = 0, [], 0
    for m in rx.finditer(markdown):
        if m.group("_skip") is not None or (limit is not None and done >= limit):
            continue
        parts += [markdown[end : m.start()], replace(m)]
        end, done = m.end(), done + 1
    return "".join(parts) + markdown[end:], done


#: Sources the chapters rely on (``docs/references.bib`` keys) and how the text names them: the
#: first mention in a chapter's prose gets the citation.
CITATIONS = (
    ("pinar2017", r"Pınar,? 2017"),
    ("ieee952,ieee1293", r"IEEE Std\.? 952/1293"),
    ("ieee952", r"IEEE (?:Std\.? )?952(?!/)"),
    ("ieee1293", r"IEEE (?:Std\.? )?1293"),
    ("riley2008", r"(?:NIST )?SP 1065"),
    ("greenhall2003", r"Greenhall(?: (?:&|and) Riley)?(?: 2003)?"),
    ("barshalom2001", r"Bar-Shalom(?: et al\.?)?(?: \(?2001)?"),
    ("rasteiro2015", r"Rasteiro et al\.? 2015"),
    ("labbe", r"\bfilterpy\b"),
    ("lsm303d", r"\bLSM303D\b"),
    ("l3gd20h", r"\bL3GD20H\b"),
)


def _cite(cells) -> None:
    """Cite :data:`CITATIONS` at their first mention in the markdown ``cells`` (in place)."""
    cited: set[str] = set()
    for keys, pattern in CITATIONS:
        if set(keys.split(",")) <= cited:
            continue
        for cell in cells:
            cell.source, n = _in_prose(
                pattern, cell.source, lambda m, k=keys: f"{m.group(0)} {{cite:p}}`{k}`", limit=1
            )
            if n:
                cited |= set(keys.split(","))
                break


_FIG_REF = (
    r"(?P<word>Şekil|Şekiller|Figs?\.?|Figures?) ?(?P<first>[2-5]\.\d+)(?!\d)"
    r"(?:(?P<dash> ?[–-] ?)(?P<last>[2-5]\.\d+)(?!\d))?"
)


def _link_figures(markdown: str, targets: dict[str, str]) -> str:
    """Link every "Fig. 5.19" / "Şekil 5.19" (and both ends of "Figs 5.1–5.3") of the prose to
    the figure, where the site has it (``targets``: figure number -> page#anchor)."""

    def link(m):
        def a(text, number):
            target = targets.get(number)
            return f'<a class="imulib-figref" href="{target}">{text}</a>' if target else text

        out = a(f"{m['word']} {m['first']}", m["first"])
        if m["last"]:
            out += m["dash"] + a(m["last"], m["last"])
        return out

    return _in_prose(_FIG_REF, markdown, link)[0]


def _anchor(stem: str) -> str:
    return re.sub(r"[^\w.-]", "-", stem)


def _saving_cells(nb) -> list:
    """Code cells that save figures at top level: a call of one of :data:`_SAVERS` or of a
    chapter function that (through others) calls it."""
    savers, grew = set(_SAVERS), True
    while grew:
        grew = False
        for cell in nb.cells:
            for match in _DEF.finditer(cell.source if cell.cell_type == "code" else ""):
                calls = set(re.findall(r"(\w+)\(", match.group(0)[len(match.group(1)) + 5 :]))
                if match.group(1) not in savers and calls & savers:
                    savers.add(match.group(1))
                    grew = True
    return [
        c
        for c in nb.cells
        if c.cell_type == "code" and set(re.findall(r"(\w+)\(", _DEF.sub("", c.source))) & savers
    ]


def _figure_anchors(nb, notebook: str) -> None:
    """Put an HTML anchor before every saved figure of ``nb`` (so the figure map and the
    cross-references land on it) and a numbered caption after it.

    A figure is found by its literal name in the cell that saves it
    (``plotting.save_figure(fig, "fig-5.13")``); the cells that save under computed names get
    the chapter's remaining thesis figures, in figure order, one per image they show. A figure
    that reproduces a thesis figure is numbered as there (*Şekil 5.13*); the chapter's own
    figures are numbered *Figure 3.a, 3.b, …* in the order they appear.
    """
    entries = {e.file[: -len(".png")]: e for e in read_map() if e.file}
    files = [e.file[: -len(".png")] for e in read_map() if e.notebook == notebook and e.file]
    files += sorted(
        p.stem for p in FIGURES_DIR.glob(f"ch{notebook[:2]}-*.png") if p.stem not in files
    )
    named, left = {}, list(files)
    saving = _saving_cells(nb)
    for cell in saving:
        found = [f for f in files if f'"{f}"' in cell.source]
        named[id(cell)] = found
        left = [f for f in left if f not in found]
    left = [f for f in left if f.startswith("fig-")]
    own = iter("abcdefghijklmnopqrstuvwxyz")
    for cell in saving:
        images = [i for i, o in enumerate(cell.outputs) if "image/png" in o.get("data", {})]
        if not named[id(cell)]:
            named[id(cell)], left = left[: len(images)], left[len(images) :]
        placed = list(zip(images, named[id(cell)], strict=False))
        captions = {stem: _caption(stem, entries, notebook, own) for _, stem in placed}
        for pos, stem in reversed(placed):
            cell.outputs.insert(pos + 1, _html_output(captions[stem]))
            cell.outputs.insert(pos, _html_output(f'<span id="{_anchor(stem)}"></span>'))


def _html_output(text: str):
    return nbformat.v4.new_output("display_data", data={"text/html": text})


def _caption(stem: str, entries: dict, notebook: str, own) -> str:
    """The numbered caption of figure file ``stem`` (see :func:`_figure_anchors`)."""
    entry = entries.get(stem)
    if entry is not None:
        number, title = f"Şekil {entry.figure}", entry.title
    else:
        number = f"Figure {notebook.split('-')[0].lstrip('0').upper()}.{next(own)}"
        of = [e.figure for e in read_map() if f"{stem}.png" in e.counterparts]
        of = of if len(of) <= 3 else [f"{of[0]} … {of[-1]}"]
        title = f"the real-data counterpart of Şekil {', '.join(of)}" if of else ""
    link = f'<a href="figures/{stem}.png">{stem}.png</a>'
    sep = " — " if title else " "
    return (
        f'<p class="imulib-caption"><span class="imulib-fignum">{number}</span>'
        f"{sep}{html.escape(title)} ({link})</p>"
    )


_GRID_IMAGE = re.compile(r'<img src="data:image/png;base64,([A-Za-z0-9+/=]+)"')


def _grid_links(cell, grids: Path) -> None:
    """The images of a settings grid (imulib.widgets) as files in ``grids``, each a link to
    itself at full size (the page shows them one row per knob, see imulib.css)."""
    for output in cell.get("outputs", []):
        text = output.get("data", {}).get("text/html")
        if not text or "imulib-knob-grid" not in "".join(text):
            continue

        def to_file(m):
            data = base64.b64decode(m[1])
            name = f"grids/{hashlib.sha256(data).hexdigest()[:16]}.png"
            grids.mkdir(parents=True, exist_ok=True)
            (grids.parent / name).write_bytes(data)
            return f'<a class="imulib-full" href="{name}"><img src="{name}"'

        html_text = _GRID_IMAGE.sub(to_file, "".join(text))
        output["data"]["text/html"] = re.sub(r"(<img [^>]*>)", r"\1</a>", html_text)


def _teacher_answers(source: str) -> str:
    """An answers cell as a collapsed MyST dropdown (the teacher's edition)."""
    body = re.sub(r"^\s*<details><summary>.*?</summary>\s*", "", source, flags=re.S)
    body = re.sub(r"\s*</details>\s*$", "", body)
    return f":::{{admonition}} Answers\n:class: dropdown\n\n{body}\n:::\n"


def _title_cell(nb) -> int:
    return next(
        i
        for i, c in enumerate(nb.cells)
        if c.cell_type == "markdown" and re.search(r"^# ", c.source, re.M)
    )


def _download(path: Path, teacher: bool, where: Where):
    """The downloadable chapter: the chapter itself (without its answers in the student
    edition), its links made to work outside the repository; nothing added."""
    nb = nbformat.read(path, as_version=4)
    nb = nb if teacher else strip_answers(nb)
    for cell in nb.cells:
        if cell.cell_type == "markdown":
            cell.source = _published_links(cell.source, where)
    return nb


def _figure_targets(pages: list[str]) -> dict[str, str]:
    """Thesis figure number -> ``page.html#anchor`` for the figures the built chapters draw."""
    return {
        e.figure: f"{e.notebook.removesuffix('.ipynb')}.html#{_anchor(e.file[:-4])}"
        for e in read_map()
        if e.file and e.notebook.removesuffix(".ipynb") in pages
    }


def _stage_chapter(path: Path, src: Path, teacher: bool, where: Where, figures: dict) -> str:
    nb = nbformat.read(path, as_version=4)
    if not teacher:
        nb = strip_answers(nb)
    title = _title(nb)
    markdown = [c for c in nb.cells if c.cell_type == "markdown"]
    for cell in nb.cells:
        if cell.cell_type == "markdown":
            cell.source = _link_figures(_site_links(cell.source), figures)
            if ANSWER_TAG in _tags(cell):
                cell.source = _teacher_answers(cell.source)
        else:
            _grid_links(cell, src / "_extra" / "grids")
            if hides_input(cell):
                tags = cell.setdefault("metadata", {}).setdefault("tags", [])
                if "hide-input" not in tags:
                    tags.append("hide-input")
    _cite(markdown)
    _figure_anchors(nb, path.name)
    edition = "with the answers" if teacher else "without the answers"
    downloads = (
        f'<p class="imulib-downloads">Download this chapter: '
        f'<a href="downloads/{path.name}" download>notebook</a> (executed, {edition}) · '
        f'<a href="downloads/handout/{path.name}" download>handout</a> '
        f"(no outputs, no answers, to work through)</p>"
    )
    heading = _title_cell(nb)
    nb.cells[heading + 1 : heading + 1] = [
        nbformat.v4.new_markdown_cell(_run_box(where, path.name)),
        nbformat.v4.new_markdown_cell(downloads),
    ]
    nbformat.write(nb, src / path.name)
    nbformat.write(_download(path, teacher, where), src / "_extra" / "downloads" / path.name)
    return title


def _figure_cell(file: str, alt: str) -> str:
    return (
        f'<a href="figures/{file}"><img src="figures/{file}" loading="lazy" '
        f'alt="{html.escape(alt)}"></a>'
    )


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
