"""The static site (make html) and the student handouts (make handout)."""

import functools
import html.parser
import http.server
import os
import shutil
import subprocess
import threading

import nbformat
import pytest

from imulib import publish


class _Links(html.parser.HTMLParser):
    def __init__(self):
        super().__init__()
        self.links = []

    def handle_starttag(self, tag, attrs):
        a = dict(attrs)
        for key in ("href", "src"):
            if tag in ("a", "img") and a.get(key):
                self.links.append(a[key])


@pytest.fixture(scope="module")
def site(tmp_path_factory):
    out = tmp_path_factory.mktemp("site")
    publish.build_site(out)
    return out


def test_site_has_a_page_per_chapter_and_every_local_link_exists(site):
    pages = sorted(p.name for p in site.glob("*.html"))
    assert pages == sorted(["index.html"] + [f"{p.stem}.html" for p in publish.chapters()])
    for page in site.glob("*.html"):
        parser = _Links()
        parser.feed(page.read_text(encoding="utf-8"))
        local = [
            link.split("#")[0]
            for link in parser.links
            if not link.startswith(("http:", "https:", "data:", "#", "mailto:"))
        ]
        for link in local:
            if link:
                assert (site / link).exists(), f"{page.name} links to missing {link}"


def test_index_is_the_figure_map(site):
    text = (site / "index.html").read_text(encoding="utf-8")
    for e in publish.read_map():
        assert f"<td>{e.figure}</td>" in text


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


CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
# .ci/run sets IMULIB_REQUIRE_BROWSER: there a missing Chromium fails instead of skipping.
if CHROMIUM is None and os.environ.get("IMULIB_REQUIRE_BROWSER"):
    raise RuntimeError("IMULIB_REQUIRE_BROWSER is set but Debian chromium is not installed")

CHECKER = """<!DOCTYPE html><html><body><iframe id="f" src="{page}" width="1200" height="900">
</iframe><script>
document.getElementById('f').onload = function () {{
  const imgs = Array.from(this.contentDocument.images);
  const wait = imgs.map(i => i.complete ? Promise.resolve() :
                        new Promise(r => {{ i.onload = i.onerror = r; }}));
  Promise.all(wait).then(() => {{
    const ok = imgs.filter(i => i.naturalWidth > 0 && i.naturalHeight > 0).length;
    document.body.setAttribute('data-result', ok + '/' + imgs.length);
  }});
}};
</script></body></html>"""


@pytest.mark.skipif(CHROMIUM is None, reason="Debian chromium not installed (.ci/run installs it)")
@pytest.mark.parametrize("page", ["index.html", "01-sensor.html"])
def test_pages_render_their_figures_in_headless_chromium(site, tmp_path, page):
    (site / "check.html").write_text(CHECKER.format(page=page))
    handler = functools.partial(http.server.SimpleHTTPRequestHandler, directory=str(site))
    server = http.server.ThreadingHTTPServer(("127.0.0.1", 0), handler)
    threading.Thread(target=server.serve_forever, daemon=True).start()
    try:
        url = f"http://127.0.0.1:{server.server_address[1]}/check.html"
        dom = subprocess.run(
            [CHROMIUM, "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic",
             "--no-first-run", "--disable-background-networking", "--disable-component-update",
             "--disable-sync", f"--user-data-dir={tmp_path / 'profile'}",
             "--virtual-time-budget=15000", "--dump-dom", url],
            capture_output=True, text=True, timeout=120, check=True,
        ).stdout  # fmt: skip
    finally:
        server.shutdown()
    marker = 'data-result="'
    assert marker in dom, dom[-500:]
    ok, total = map(int, dom.split(marker, 1)[1].split('"', 1)[0].split("/"))
    if page == "index.html":  # one thumbnail per reproduced thesis figure
        expected = sum(bool(e.file) for e in publish.read_map())
    else:  # a chapter shows at least one figure inline
        expected = max(total, 1)
    assert ok == total == expected, f"{page}: {ok} of {total} images rendered, {expected} expected"
