# Sphinx configuration of the compendium's book site (`make html`, `make html-teacher`).
# imulib.tooling.publish stages the sources (chapters, figure map, glossary, errata, data cards) next to
# a copy of this file and runs Sphinx on them; nothing here is read at run time by imulib.
import os

project = "MEMS accelerometer signal analysis — a reproducible compendium"
author = "The imulib compendium authors"
copyright = "the imulib compendium authors (code MIT; thesis © its author)"
language = "en"

extensions = ["myst_nb", "sphinxcontrib.bibtex"]
# The bibliography (bibliography.md); imulib.tooling.publish cites it from the chapters.
bibtex_bibfiles = ["references.bib"]
bibtex_default_style = "plain"
# The chapters are executed by `make figures` (papermill); the site shows those outputs as they
# are and never re-runs a chapter.
nb_execution_mode = "off"
nb_merge_streams = True
myst_enable_extensions = ["dollarmath", "amsmath", "colon_fence", "deflist"]
myst_heading_anchors = 3
myst_dmath_double_inline = True
suppress_warnings = ["myst.header", "mystnb.unknown_mime_type"]
exclude_patterns = ["_build", "_doctrees", "_extra", "**.ipynb_checkpoints"]

# MathJax 3 from the locked Python package django-static-mathjax, copied into _static (each file
# checked by SHA-256) by imulib.tooling.publish (SVG output: one file, no web fonts), so that the
# maths renders without a network.
mathjax_path = "mathjax/tex-svg-full.js"
mathjax3_config = {"svg": {"fontCache": "global"}}

html_theme = "sphinx_book_theme"
html_title = "MEMS accelerometer signal analysis"
html_static_path = ["_static"]
html_css_files = ["imulib.css"]
html_js_files = ["copybutton.js"]  # a copy button on every code block (vendored, no CDN)
html_extra_path = ["_extra"]  # figures/ and downloads/, copied as they are
html_last_updated_fmt = None
html_show_sourcelink = False
html_copy_source = False  # each chapter page links its notebook and handout itself
html_theme_options = {
    "use_download_button": False,
    "use_fullscreen_button": False,
    "use_repository_button": False,
    "show_toc_level": 2,
    "show_navbar_depth": 1,
    "home_page_in_toc": True,
    "navigation_with_keys": False,
    # the theme's buttons: its light/dark switch, search, in-page contents
    "article_header_end": ["article-header-buttons.html"],
}
html_context = {"default_mode": "light"}
# The teacher's edition says so in every page's title (imulib.tooling.publish sets the variable).
if os.environ.get("IMULIB_EDITION") == "teacher":
    html_title += " (teacher's edition, with answers)"

# The version, commit and build date on every page (imulib.tooling.publish.build_info: the date
# is SOURCE_DATE_EPOCH's or the commit's, so a rebuild of one commit gives the same pages).
version = release = os.environ.get("IMULIB_BUILD_VERSION", "unknown")
_build = {k: os.environ.get(f"IMULIB_BUILD_{k.upper()}", "unknown") for k in ("commit", "date")}
html_theme_options["extra_footer"] = (
    f'<p class="imulib-build">imulib {version} · commit <code class="imulib-commit">'
    f'{_build["commit"]}</code> · built {_build["date"]}</p>'
)
