"""Publish the chapters: a book site for students or teachers, and student handouts.

``make html`` writes ``build/site/``, the **student** edition: one page per executed chapter,
the figure map (contents page), the glossary, the errata and the data cards, built with Sphinx,
sphinx-book-theme and myst-nb from the chapters as ``make figures`` executed them (nothing is
re-run). Cells tagged ``answers`` are removed before the build: the answers are absent from the
pages, the search index and the downloadable notebooks. ``make html-teacher`` writes
``build/site-teacher/`` with the answers, in collapsed boxes. Either folder is self-contained
(maths by a MathJax copy inside it, no file from elsewhere) and can be copied to any web server,
a learning-management system or a USB stick as it is.

``make handout`` writes ``build/handout/``: the chapters with every ``answers`` cell removed and
all outputs cleared, for students to work through. Each chapter page links its notebook and
its handout.

Command line::

    python -m imulib.tooling.publish html [--teacher] [--out DIR] --mathjax mathjax-3.2.2.tgz
    python -m imulib.tooling.publish handout [--out build/handout]
"""

from __future__ import annotations

import argparse
import base64
import copy
import hashlib
import html
import os
import re
import shutil
import sys
import tarfile
from pathlib import Path

import nbformat

from . import ROOT
from .figures import FIGURES_DIR, STATUSES, read_map

__all__ = [
    "ANSWER_TAG",
    "MATHJAX_VERSION",
    "build_site",
    "chapters",
    "hides_input",
    "make_handout",
    "strip_answers",
]

NOTEBOOKS_DIR = ROOT / "notebooks"
DOCS_DIR = ROOT / "docs"
DATA_DIR = ROOT / "data"
README = ROOT / "README.md"
#: Cells carrying this tag hold exercise answers; handouts and the student site drop them.
ANSWER_TAG = "answers"
#: MathJax from the npm registry (``npm pack mathjax@3.2.2``), checked against its integrity hash.
MATHJAX_VERSION = "3.2.2"
MATHJAX_INTEGRITY = (
    "sha512-Bt+SSVU8eBG27zChVewOicYs7Xsdt40qm4+UpHyX7k0/"
    "O9NliPc+x77k1/FEsPsjKPZGJvtRZM1vO+geW0OhGw=="
)
_MATHJAX_FILES = ("package/es5/tex-svg-full.js", "package/LICENSE")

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
    """The numbered chapters, in order."""
    return sorted(notebooks_dir.glob("[0-9][0-9]-*.ipynb"))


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
    out: Path = ROOT / "build" / "handout", notebooks_dir: Path = NOTEBOOKS_DIR
) -> list[Path]:
    """Student copies of the chapters: answer cells removed, outputs cleared."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    written = []
    for path in chapters(notebooks_dir):
        nb = strip_answers(nbformat.read(path, as_version=4))
        for cell in nb.cells:
            if cell.cell_type == "code":
                cell.outputs, cell.execution_count = [], None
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
    """Put an HTML anchor before every saved figure of ``nb`` so the figure map can land on it.

    A figure is found by its literal name in the cell that saves it
    (``plotting.save_figure(fig, "fig-5.13")``); the cells that save under computed names get
    the chapter's remaining thesis figures, in figure order, one per image they show.
    """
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
    for cell in saving:
        images = [i for i, o in enumerate(cell.outputs) if "image/png" in o.get("data", {})]
        if not named[id(cell)]:
            named[id(cell)], left = left[: len(images)], left[len(images) :]
        for pos, stem in reversed(list(zip(images, named[id(cell)], strict=False))):
            anchor = nbformat.v4.new_output(
                "display_data", data={"text/html": f'<span id="{_anchor(stem)}"></span>'}
            )
            cell.outputs.insert(pos, anchor)


def _teacher_answers(source: str) -> str:
    """An answers cell as a collapsed MyST dropdown (the teacher's edition)."""
    body = re.sub(r"^\s*<details><summary>.*?</summary>\s*", "", source, flags=re.S)
    body = re.sub(r"\s*</details>\s*$", "", body)
    return f":::{{admonition}} Answers\n:class: dropdown\n\n{body}\n:::\n"


def _stage_chapter(path: Path, src: Path, teacher: bool) -> str:
    nb = nbformat.read(path, as_version=4)
    if not teacher:
        nb = strip_answers(nb)
    title = _title(nb)
    for cell in nb.cells:
        if cell.cell_type == "markdown":
            cell.source = _site_links(cell.source)
            if ANSWER_TAG in _tags(cell):
                cell.source = _teacher_answers(cell.source)
        elif hides_input(cell):
            tags = cell.setdefault("metadata", {}).setdefault("tags", [])
            if "hide-input" not in tags:
                tags.append("hide-input")
    _figure_anchors(nb, path.name)
    edition = "with the answers" if teacher else "without the answers"
    downloads = (
        f'<p class="imulib-downloads">Download this chapter: '
        f'<a href="downloads/{path.name}" download>notebook</a> (executed, {edition}) · '
        f'<a href="downloads/handout/{path.name}" download>handout</a> '
        f"(no outputs, no answers, to work through)</p>"
    )
    heading = next(i for i, c in enumerate(nb.cells) if c.cell_type == "markdown")
    nb.cells.insert(heading + 1, nbformat.v4.new_markdown_cell(downloads))
    nbformat.write(nb, src / path.name)
    nbformat.write(nb, src / "_extra" / "downloads" / path.name)
    return title


def _index_page(pages: list[tuple[str, str]], teacher: bool) -> str:
    rows, built = [], {stem for stem, _ in pages}
    for e in read_map():
        stem = e.notebook.removesuffix(".ipynb")
        chapter = html.escape(e.notebook)
        if stem in built:
            target = f"{stem}.html" + (f"#{_anchor(e.file[:-4])}" if e.file else "")
            chapter = f'<a href="{target}">{html.escape(stem)}</a>'
        img = "—"
        if e.file:
            img = (
                f'<a href="figures/{e.file}"><img src="figures/{e.file}" loading="lazy" '
                f'alt="Şekil {e.figure}"></a>'
            )
        rows.append(
            f"<tr><td>{e.figure}</td><td>{html.escape(e.title)}</td><td>{chapter}</td>"
            f"<td>{img}</td><td>{html.escape(STATUSES[e.status])}</td></tr>"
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
data/index
```

## Figure map

Every figure of the thesis, what it is made from, and where it is in the chapters (the link
lands on the figure).

<div class="imulib-scroll imulib-figmap"><table class="table">
<thead><tr><th>Şekil</th><th>title</th><th>chapter</th><th>figure</th><th>status</th></tr></thead>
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


def _mathjax(tarball: Path, static: Path) -> None:
    data = Path(tarball).read_bytes()
    algo, expected = MATHJAX_INTEGRITY.split("-", 1)
    got = base64.b64encode(hashlib.new(algo, data).digest()).decode()
    if got != expected:
        raise ValueError(f"{tarball}: {algo} {got} is not MathJax {MATHJAX_VERSION}'s {expected}")
    (static / "mathjax").mkdir(parents=True)
    with tarfile.open(tarball) as tar:
        for name in _MATHJAX_FILES:
            member = tar.extractfile(name)
            (static / "mathjax" / Path(name).name).write_bytes(member.read())


def _stage_site(src: Path, *, teacher: bool, mathjax: Path, notebooks_dir: Path) -> None:
    """Write the Sphinx sources of the site into ``src`` (emptied first)."""
    if src.exists():
        shutil.rmtree(src)
    shutil.copytree(DOCS_DIR, src)
    (src / "_extra" / "figures").mkdir(parents=True)
    (src / "_extra" / "downloads").mkdir()
    for png in sorted(FIGURES_DIR.glob("*.png")):
        shutil.copy2(png, src / "_extra" / "figures" / png.name)
    make_handout(src / "_extra" / "downloads" / "handout", notebooks_dir)
    _mathjax(mathjax, src / "_static")
    pages = [(p.stem, _stage_chapter(p, src, teacher)) for p in chapters(notebooks_dir)]
    (src / "index.md").write_text(_index_page(pages, teacher), encoding="utf-8")
    glossary = "# Glossary\n\n" + _readme_section("Glossary")
    (src / "glossary.md").write_text(_site_links(glossary) + "\n", encoding="utf-8")
    (src / "errata.md").write_text(_errata_page(pages, src), encoding="utf-8")
    _data_pages(src)


def build_site(
    out: Path | None = None,
    *,
    teacher: bool = False,
    mathjax: Path | None = None,
    notebooks_dir: Path = NOTEBOOKS_DIR,
) -> Path:
    """Build the book site from the executed chapters (student edition unless ``teacher``).

    Parameters
    ----------
    out : path-like, optional
        Output folder (emptied first). Default ``build/site`` or ``build/site-teacher``.
    teacher : bool
        Keep the cells tagged ``answers`` (as collapsed boxes) instead of removing them.
    mathjax : path-like
        The npm tarball of MathJax :data:`MATHJAX_VERSION` (``npm pack mathjax@3.2.2``; the
        Makefile fetches it into ``build/vendor/``); its integrity hash is checked.
    notebooks_dir : path-like
        Where the executed chapters are.

    Returns
    -------
    pathlib.Path
        The site's ``index.html``.
    """
    from sphinx.cmd.build import build_main

    edition = "site-teacher" if teacher else "site"
    out = Path(out) if out is not None else ROOT / "build" / edition
    if mathjax is None:
        mathjax = ROOT / "build" / "vendor" / f"mathjax-{MATHJAX_VERSION}.tgz"
    src = out.parent / f".{out.name}-src"
    _stage_site(src, teacher=teacher, mathjax=Path(mathjax), notebooks_dir=Path(notebooks_dir))
    if out.exists():
        shutil.rmtree(out)
    os.environ["IMULIB_EDITION"] = "teacher" if teacher else "student"  # read by docs/conf.py
    try:
        status = build_main(
            ["-b", "html", "-q", "-W", "--keep-going", "-d", str(src / "_doctrees"), str(src),
             str(out)]
        )  # fmt: skip
    finally:
        del os.environ["IMULIB_EDITION"]
    if status:
        raise RuntimeError(f"sphinx-build failed ({status}); sources in {src}")
    return out / "index.html"


def _main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="python -m imulib.tooling.publish")
    parser.add_argument("what", choices=["html", "handout"])
    parser.add_argument("--out", type=Path)
    parser.add_argument("--teacher", action="store_true", help="site with the answers")
    parser.add_argument("--mathjax", type=Path, help=f"mathjax-{MATHJAX_VERSION}.tgz")
    args = parser.parse_args(argv)
    if args.what == "html":
        index = build_site(args.out, teacher=args.teacher, mathjax=args.mathjax)
        print(f"wrote {index}")
    else:
        for p in make_handout(*(args.out,) if args.out else ()):
            print(f"wrote {p}")
    return 0


if __name__ == "__main__":
    sys.exit(_main())
