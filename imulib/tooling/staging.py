"""A chapter as a page of the book site: the staging that :mod:`imulib.tooling.publish` does to
each executed chapter before Sphinx reads it (never to the chapter itself).

Answers removed (:func:`strip_answers`), plotting cells collapsed (:func:`hides_input`), the
"run this chapter yourself" box (:class:`Where`: repository, hub, site), links to the published
pages, citations of ``docs/references.bib`` (:data:`CITATIONS`), numbered captions under the
figures a chapter saves and links from every "Fig. N.M" to them, settings grids as rows of
full-size links, and the downloadable copy.
"""

from __future__ import annotations

import base64
import copy
import hashlib
import html
import os
import posixpath
import re
from dataclasses import dataclass
from pathlib import Path
from urllib.parse import quote, urlencode

import nbformat

from ..layout import ROOT
from .figures import FIGURES_DIR, read_map

#: The README, whose sections the site's pages quote.
README = ROOT / "README.md"
#: Cells carrying this tag hold exercise answers; handouts and the student site drop them.
ANSWER_TAG = "answers"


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
