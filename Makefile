# Reproducible research compendium: MEMS accelerometer signal analysis (Pınar 2017, re-derived).
#
#   make figures   set up .venv, verify the data, run every chapter with papermill, write figures/
#   make test      set up .venv, lint, nbval on every chapter, unit tests, figure regression
#   make lab       register the project's Jupyter kernel and open JupyterLab on notebooks/
#   make data      verify data/ against its checksum manifest (re-extract the public recordings)
#   make clean     delete everything generated (figures, stand-in data, executed copies, caches)
#   make manifest  record the current figures as the reference (after an intended change;
#                  one smaller than the figure tolerance needs `make figures REWRITE=1` first)
#   make bench     benchmarks against filterpy/allantools -> benchmarks/results.json
#   make warm      compile imulib's loops into numba's cache (figures and test do it first)
#   make html      the student book site (no answers) in build/site, from the executed chapters
#   make html-teacher  the same with the answers, in build/site-teacher
#   make handout   student copies of the chapters without the answers, in build/handout
#   make pdf       the student book as one PDF (headless Chromium), build/pdf/book.pdf
#   make chapter   one chapter on your own log: make chapter NB=01 LOG=my.log FORMAT=pololu
#   make lock      re-resolve requirements/lock.txt from pyproject.toml (maintainers only)
#
# Every target that runs Python first makes sure .venv matches requirements/lock.txt.

# Whatever a user types is data. Make expands $(...) in a variable given on the command line
# (when a recipe uses it, and when it exports it to any recipe), so each one is redefined first
# as its literal text and exported as that; a recipe reads a user's variable only from the
# environment, quoted ("$$LOG"), never as text pasted into the shell command; the Makefile's own
# variables cannot be overridden (override). tests/test_make.py runs every variable below with
# hostile values.
$(foreach v,$(.VARIABLES),$(if $(filter command line,$(origin $(v))),$(eval override $(v) := $$(value $(v)))$(eval export $(v))))

# The user's variables (read by recipes as "$$NAME"):
export PYTHON ?= python3.11
# Chapters executed at once by `make figures` (they are independent); the machine has 2 cores.
export JOBS ?= 2
export REWRITE
override VENV     := .venv
override PY       := $(VENV)/bin/python
override KERNEL   := imulib
override STAMP    := $(VENV)/.installed
override NOTEBOOKS := $(sort $(wildcard notebooks/[0-9][0-9]-*.ipynb notebooks/[0-9][0-9][a-z]-*.ipynb))

override export PYTHONHASHSEED := 0
override export PYDEVD_DISABLE_FILE_VALIDATION := 1
override export JUPYTER_PLATFORM_DIRS := 1
# Papermill, nbval and the tests find the kernel of *this* checkout's venv first, before any
# "imulib" kernel registered for the user (by `make lab` in another checkout, say).
override export JUPYTER_PATH := $(CURDIR)/$(VENV)/share/jupyter

.PHONY: all env warm figures test test-chapters test-units lint unit nbval lab data clean manifest lock html html-teacher handout pdf chapter bench

all: figures

env: $(STAMP)

# The venv is reused while the lock files are unchanged; pip checks every hash.
$(STAMP): requirements/lock.txt requirements/build.txt pyproject.toml
	test -x $(PY) || "$$PYTHON" -m venv $(VENV)
	$(PY) -m pip install --quiet --disable-pip-version-check --require-hashes -r requirements/build.txt
	$(PY) -m pip install --quiet --disable-pip-version-check --require-hashes --no-build-isolation -r requirements/lock.txt
	$(PY) -m pip install --quiet --disable-pip-version-check --no-deps --no-build-isolation -e .
	$(PY) -m imulib.kernel install --sys-prefix >/dev/null
	$(LAB_SETUP)
	touch $@

# JupyterLab's settings for the project (jupyter/overrides.json: no news prompt, no update
# check, no widget state saved into the chapters) go into the venv, where its Lab reads them.
override LAB_SETUP = mkdir -p $(VENV)/share/jupyter/lab/settings && \
	cp jupyter/overrides.json $(VENV)/share/jupyter/lab/settings/overrides.json

data: $(STAMP)
	$(PY) -m imulib.datasets --verify

# numba compiles imulib's loops once into its cache before anything runs them side by side
# (imulib/tooling/warm.py; a few seconds when the cache is warm).
warm: $(STAMP)
	$(PY) -m imulib.tooling.warm

figures: $(STAMP) data warm
	$(PY) -m imulib.tooling.notebooks run "--jobs=$$JOBS" "--rewrite=$$REWRITE" $(NOTEBOOKS)
	@$(PY) -m imulib.tooling.figures check || echo "(a changed parameter changes figures; after an intended change: make manifest)"

manifest: $(STAMP)
	$(PY) -m imulib.tooling.figures manifest
	$(PY) -m imulib.tooling.figures readme

lint: $(STAMP)
	$(VENV)/bin/ruff check imulib tests notebooks benchmarks
	$(VENV)/bin/ruff format --check imulib tests benchmarks

override NBVAL := --nbval --nbval-sanitize-with notebooks/sanitize.cfg --nbval-kernel-name $(KERNEL)

# The unit tests alone (the figure regression then executes the chapters itself).
unit: $(STAMP) data warm
	$(VENV)/bin/pytest tests

# The chapters alone under nbval (their figures go to build/test/, see tests/conftest.py).
nbval: $(STAMP) data warm
	$(VENV)/bin/pytest $(NBVAL) -p no:cacheprovider $(NOTEBOOKS)

# Two pytest sessions side by side, one per core: the chapters under nbval, executed once, with
# the figure regression that checks that same execution (tests/test_figure_regression.py, after
# the chapters in its session), and every other test. make fails if either session fails; each
# session's report is printed whole when it ends.
test: lint $(STAMP) data
	@$(MAKE) --no-print-directory -j2 --output-sync=target test-chapters test-units

# Each session ends with its ten slowest tests: where the time of `make test` goes.
DURATIONS := --durations=10 --durations-min=1

test-chapters: $(STAMP) data warm
	@mkdir -p build/pytest
	$(VENV)/bin/pytest $(NBVAL) $(DURATIONS) -p no:cacheprovider --basetemp=build/pytest/chapters $(NOTEBOOKS) tests/test_figure_regression.py

test-units: $(STAMP) data warm
	@mkdir -p build/pytest
	$(VENV)/bin/pytest $(DURATIONS) --basetemp=build/pytest/units --ignore=tests/test_figure_regression.py tests

# Speed and memory against filterpy and allantools (not a test): benchmarks/results.json.
bench: $(STAMP)
	$(PY) benchmarks/run.py --readme

# The book. MathJax comes from the locked Python package django-static-mathjax (no npm).
# Launch links and download links from make html REPO=<git URL> HUB=<JupyterHub URL>
# SITE=<published URL> BRANCH=<branch>: passed to Python as environment variables, as typed
# ($(value …): make expands nothing in them, no shell sees them); unset = no such links.
html html-teacher handout: export IMULIB_REPO := $(value REPO)
html html-teacher handout: export IMULIB_HUB := $(value HUB)
html html-teacher handout: export IMULIB_SITE := $(value SITE)
html html-teacher handout: export IMULIB_BRANCH := $(value BRANCH)

html: $(STAMP)
	$(PY) -m imulib.tooling.publish html

html-teacher: $(STAMP)
	$(PY) -m imulib.tooling.publish html --teacher

handout: $(STAMP)
	$(PY) -m imulib.tooling.publish handout

# The book as one PDF, build/pdf/book.pdf, printed from build/site by headless Chromium.
pdf: html
	$(PY) -m imulib.tooling.publish pdf

# Run one chapter on your own log, into $(OUT) (the compendium's figures are not touched):
#   make chapter NB=05 LOG=path/to/my.log FORMAT=pololu OPTIONS="{'rate_hz': 10}"
# (imulib.tooling.chapter checks every value, as data, and names each bad one.)
export OUT ?= out
export OPTIONS ?= {}
export NB LOG FORMAT
chapter: $(STAMP)
	$(PY) -m imulib.tooling.chapter "--nb=$$NB" "--log=$$LOG" "--format=$$FORMAT" \
	    "--options=$$OPTIONS" "--out=$$OUT"

# The kernel is in the venv already (for papermill and nbval); registering it for the user too
# lets any JupyterLab on this machine run the chapters with the project's environment.
lab: $(STAMP)
	@$(LAB_SETUP)
	$(PY) -m imulib.kernel install --user
	$(VENV)/bin/jupyter lab --notebook-dir=notebooks $(if $(filter 0,$(shell id -u)),--allow-root)

clean:
	rm -rf figures/*.png build .pytest_cache .ruff_cache data/standin/*.log data/standin/*.csv
	find . -name __pycache__ -not -path './$(VENV)/*' -prune -exec rm -rf {} +

lock:
	$(PY) -m pip install --quiet pip-tools
	$(VENV)/bin/pip-compile --quiet --generate-hashes --allow-unsafe --strip-extras --no-emit-index-url --no-emit-find-links --extra dev -o requirements/lock.txt pyproject.toml
	$(VENV)/bin/pip-compile --quiet --generate-hashes --allow-unsafe --strip-extras --no-emit-index-url --no-emit-find-links -o requirements/build.txt requirements/build.in
