"""Every docstring example of the package runs and gives the output it shows (doctest).

Run as part of the unit tests, whatever command collects ``tests/`` (``make test``, ``make
unit`` or a plain ``pytest tests``): one test per module that has examples.
"""

import doctest
import importlib
import pkgutil

import pytest

import imulib


def _modules_with_examples() -> list[str]:
    names = [imulib.__name__]
    names += [m.name for m in pkgutil.walk_packages(imulib.__path__, "imulib.")]
    finder = doctest.DocTestFinder()
    out = []
    for name in sorted(names):
        if name.endswith("__main__"):  # running it is the command line
            continue
        module = importlib.import_module(name)
        if any(test.examples for test in finder.find(module)):
            out.append(name)
    return out


MODULES = _modules_with_examples()


def test_the_science_modules_have_examples():
    # The entry points a reader starts from each show one.
    for name in ("imulib.units", "imulib.kalman.filter", "imulib.allan.deviation", "imulib.noise"):
        assert name in MODULES


@pytest.mark.parametrize("name", MODULES)
def test_docstring_examples(name):
    result = doctest.testmod(importlib.import_module(name), optionflags=doctest.ELLIPSIS)
    assert result.attempted > 0
    assert result.failed == 0, f"{result.failed} of {result.attempted} examples failed in {name}"
