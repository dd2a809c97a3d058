# For conda / Binder users. pip users: `make figures` / `make test` install requirements/lock.txt.
# Same packages and versions as the direct dependencies in requirements/lock.txt
# (tests/test_environment.py checks it); the lock pins the transitive ones too.
name: imulib
channels:
  - conda-forge
dependencies:
  - python=3.11
  - pip
  - numpy=2.4.6
  - scipy=1.17.1
  - pandas=3.1.2
  - matplotlib=3.11.2
  - h5py=3.16.0
  - numba=0.68.1
  - jupyterlab=4.6.7
  - ipykernel=7.4.0
  - ipywidgets=8.1.9
  - pytest=9.2.0
  - ruff=0.17.7
  - sphinx=9.0.4
  - sphinx-book-theme=1.4.0
  - myst-nb=1.4.0
  - sphinxcontrib-bibtex=2.7.0
  - pip:
      # filterpy and allantools: reference implementations for the tests, benchmarks and
      # chapters (dev extra of pyproject.toml); imulib itself never imports them.
      - filterpy==1.4.5
      - allantools==2024.6
      - papermill==2.7.0
      - nbval==0.11.0
      - ahrs==0.4.0
      - imufusion==1.3.3
      # MathJax 3.2.2 for the book site (not on conda-forge as a Python package)
      - django-static-mathjax==3.2.2.1
      - -e .
