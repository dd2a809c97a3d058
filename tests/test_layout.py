"""The package's layout: the build tooling sits above the science, never below it."""

from imports import modules_loaded_by_importing_imulib


def test_the_science_never_imports_the_tooling():
    # Importing every module outside imulib.tooling (the CLI, the kernel and the chapters'
    # widgets included) must not load imulib.tooling: data flows from the science to the
    # runner, the figure map and the site, not back.
    # walk_packages imports the (empty) package itself to list it; its modules must not load
    loaded = modules_loaded_by_importing_imulib(skip_prefix="imulib.tooling")
    assert [k for k in loaded if k.startswith("imulib.tooling.")] == []
