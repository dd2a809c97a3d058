"""The book site (make html / make html-teacher) and the student handouts (make handout).

The site is built once per edition from the committed, executed chapters. Static checks parse
the HTML (links, anchors, downloads, answers, titles); the headless-Chromium test opens every
page with the network cut off and checks what a reader sees: maths typeset by the bundled
MathJax, every image decoded, nothing loaded from outside the folder, no sideways scrolling
at phone width.
"""

import functools
import html.parser
import http.server
import json
import os
import re
import shutil
import subprocess
import threading
from pathlib import Path

import nbformat
import pytest

from imulib.tooling import publish

ROOT = Path(__file__).resolve().parents[1]
MATHJAX = ROOT / "build" / "vendor" / f"mathjax-{publish.MATHJAX_VERSION}.tgz"
CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
# .ci/run sets IMULIB_REQUIRE_BROWSER: there a missing Chromium or npm fails instead of skipping.
REQUIRED = bool(os.environ.get("IMULIB_REQUIRE_BROWSER"))
if CHROMIUM is None and REQUIRED:
    raise RuntimeError("IMULIB_REQUIRE_BROWSER is set but Debian chromium is not installed")
EXTERNAL = ("http:", "https:", "//", "mailto:")


def _mathjax(tmp_path_factory) -> Path:
    if MATHJAX.exists():
        return MATHJAX
    if shutil.which("npm") is None:
        (pytest.fail if REQUIRED else pytest.skip)(
            "no MathJax tarball (make html fetches it with npm, which is missing)"
        )
    where = tmp_path_factory.mktemp("vendor")
    subprocess.run(["npm", "pack", "--silent", f"mathjax@{publish.MATHJAX_VERSION}"],
                   cwd=where, check=True, capture_output=True, timeout=300)  # fmt: skip
    return where / MATHJAX.name


@pytest.fixture(scope="module")
def sites(tmp_path_factory):
    mathjax = _mathjax(tmp_path_factory)
    out = tmp_path_factory.mktemp("sites")
    return {
        edition: publish.build_site(
            out / edition, teacher=edition == "teacher", mathjax=mathjax
        ).parent  # fmt: skip
        for edition in ("student", "teacher")
    }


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
    return {p.stem: publish._title(nbformat.read(p, as_version=4)) for p in publish.chapters()}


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
    for page in [*site.glob("[0-9][0-9]-*.html"), site / "errata.html"]:
        text = page.read_text(encoding="utf-8")
        prose = re.sub(r"<pre>.*?</pre>", "", text, flags=re.S)  # code may build a table
        assert "|---|" not in prose, f"{page.name} shows a Markdown table as text"
        assert "DIGEST" not in text and "thesis-tr" not in text


def test_plotting_code_is_collapsed_and_teaching_code_is_not(site):
    page = (site / "03-kalman-cv.html").read_text(encoding="utf-8")
    assert page.count("tag_hide-input") >= 5
    # the hand-written filter (the code being taught) is shown
    assert re.search(r'<div class="cell docutils container">\s*<div class="cell_input', page)
    shown = re.search(r'<div class="cell docutils container">\s*<div class="cell_input[^§]*?'
                      r'class="nf">kalman_by_hand<', page)  # fmt: skip
    assert shown and "tag_hide-input" not in shown.group(0)


def test_handout_drops_answers_and_outputs(tmp_path):
    written = publish.make_handout(tmp_path)
    assert [p.name for p in written] == [p.name for p in publish.chapters()]
    for original, handout in zip(publish.chapters(), written, strict=True):
        full = nbformat.read(original, as_version=4)
        student = nbformat.read(handout, as_version=4)
        n_answers = sum(publish.ANSWER_TAG in c.metadata.get("tags", []) for c in full.cells)
        assert n_answers >= 1, f"{original.name} has no answers cell"
        assert len(student.cells) == len(full.cells) - n_answers
        assert all(publish.ANSWER_TAG not in c.metadata.get("tags", []) for c in student.cells)
        assert all(c.outputs == [] for c in student.cells if c.cell_type == "code")


def test_a_wrong_mathjax_tarball_is_refused(tmp_path):
    fake = tmp_path / "mathjax.tgz"
    fake.write_bytes(b"not mathjax")
    with pytest.raises(ValueError, match="sha512"):
        publish._mathjax(fake, tmp_path / "static")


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
  return {page: src, width: width, title: doc.title, raw: raw, foreign: foreign,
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


@pytest.mark.skipif(CHROMIUM is None, reason="Debian chromium not installed (.ci/run installs it)")
def test_site_in_headless_chromium_with_the_network_off(site, tmp_path):
    pages = ["index.html", *(f"{p.stem}.html" for p in publish.chapters()), "glossary.html",
             "errata.html", "data/index.html"]  # fmt: skip
    answers = list(_answer_fragments().values())
    checker = CHECKER.replace("PAGES", json.dumps(pages)).replace("ANSWERS", json.dumps(answers))
    (site / "check.html").write_text(checker)
    handler = functools.partial(http.server.SimpleHTTPRequestHandler, directory=str(site))
    handler.log_message = lambda *args: None
    server = http.server.ThreadingHTTPServer(("127.0.0.1", 0), handler)
    threading.Thread(target=server.serve_forever, daemon=True).start()
    try:
        url = f"http://127.0.0.1:{server.server_address[1]}/check.html"
        dom = subprocess.run(
            [CHROMIUM, "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic",
             "--no-first-run", "--disable-background-networking", "--disable-component-update",
             "--disable-sync", f"--user-data-dir={tmp_path / 'profile'}",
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
    (tmp_path / "chromium.json").write_text(json.dumps(results, indent=1))
    titles = _chapter_titles()
    assert len(results) == 2 * len(pages)
    assert results[-1]["filesLinked"] > 40  # pages, figures, downloads fetched once each
    for r in results:
        where = f"{r['page']} at {r['width']} px"
        assert r["raw"] == [], f"{where}: maths left as source: {r['raw'][:3]}"
        assert r["foreign"] == [], f"{where}: fetched from outside: {r['foreign'][:3]}"
        assert r["broken"] == [], f"{where}: broken images {r['broken'][:3]}"
        assert r["deadLinks"] == [], f"{where}: dead links {r['deadLinks'][:3]}"
        assert r["answers"] == [], f"{where} shows an answer: {r['answers'][:1]}"
        assert r["mathjaxErrors"] == 0, where
        assert r["overflow"] <= 0, f"{where}: {r['overflow']} px wider than the screen"
        stem = r["page"].removesuffix(".html")
        if stem in titles:
            assert r["title"].startswith(titles[stem]), where
            assert r["images"] > 0, where
            if stem[:2] in ("02", "03", "04"):  # the issue counted 92, 80, 65 raw $ spans
                assert r["maths"] > 50, where
