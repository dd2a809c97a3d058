"""imulib.jit and the warm-up: settings, a cache that cannot go stale, nothing left uncompiled."""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pytest

from imulib import jit
from imulib.tooling import warm


def test_every_compiled_loop_is_compiled_by_the_warm_up_and_cached():
    # make test runs the warm-up first, so here the groups only load the cached code; a
    # compiled loop that no group reaches has no cache index and fails this test.
    for name in warm.GROUPS:
        warm._run_group(name)
    found = warm.dispatchers()
    assert len(found) >= 10  # attitude, core, navigation, smoothing loops at least
    missing = [
        name
        for name, dispatcher in found.items()
        if not Path(dispatcher._cache._cache_file._index_path).is_file()
    ]
    assert not missing, f"not compiled by imulib.tooling.warm.GROUPS: {missing}"
    assert all(Path(d._cache._cache_path).is_relative_to(jit.CACHE_DIR) for d in found.values())


def test_one_set_of_settings_for_every_compiled_loop():
    for name, dispatcher in warm.dispatchers().items():
        options = dispatcher.targetoptions
        assert options.get("nogil") is True, name
        assert options.get("fastmath", False) is False, name
        assert options.get("error_model") == "numpy", name


def _copy_package(tmp_path) -> Path:
    package = tmp_path / "imulib"
    shutil.copytree(jit.PACKAGE, package, ignore=shutil.ignore_patterns("__pycache__"))
    return package


@pytest.mark.parametrize(
    ("edited", "changes"),
    [
        ("kalman/_core_compiled.py", True),  # compiled itself
        ("quaternion.py", True),  # imported by a compiled module: its code is compiled in
        ("jit.py", True),  # the settings
        ("kalman/exact.py", True),  # imports imulib.jit inside a function (numba loads lazily)
        ("allan/ci.py", True),  # imported by a compiled module (allan/deviation.py)
        ("sensors.py", False),  # no compiled loop depends on it
        ("tooling/warm.py", False),
    ],
)
def test_the_cache_folder_follows_the_compiled_code_and_what_it_imports(tmp_path, edited, changes):
    # numba checks only the time stamp of the file defining a function; the digest in the
    # folder's name covers what is compiled into it (imulib.jit's docstring)
    package = _copy_package(tmp_path)
    before = jit.source_digest(package)
    assert before == jit.source_digest(jit.PACKAGE)
    with (package / edited).open("a", encoding="utf-8") as file:
        file.write("\n# an edit\n")
    assert (jit.source_digest(package) != before) is changes


def test_a_compiled_loop_divides_by_zero_as_numpy_does():
    from imulib.kalman._core_compiled import inverse_small

    with np.errstate(divide="ignore", invalid="ignore"):
        out = inverse_small(np.zeros((1, 1)))
    assert np.isinf(out[0, 0])  # error_model="numpy": inf, not ZeroDivisionError
