"""The package's layout: the build tooling sits above the science, never below it."""

from pathlib import Path

from imports import modules_loaded_by_importing_imulib


def test_the_science_never_imports_the_tooling():
    # Importing every module outside imulib.tooling (the CLI, the kernel and the chapters'
    # widgets included) must not load imulib.tooling: data flows from the science to the
    # runner, the figure map and the site, not back.
    # walk_packages imports the (empty) package itself to list it; its modules must not load
    loaded = modules_loaded_by_importing_imulib(skip_prefix="imulib.tooling")
    assert [k for k in loaded if k.startswith("imulib.tooling.")] == []


def test_the_checkout_layout_is_defined_once():
    # imulib.layout is the one module that finds the checkout from the package's own file; the
    # others take ROOT, DATA_DIR, FIGURES_DIR … from it.
    import re
    from pathlib import Path

    import imulib

    package = Path(imulib.__file__).parent
    finders = [
        str(p.relative_to(package))
        for p in sorted(package.rglob("*.py"))
        if re.search(r"__file__\)?\.resolve\(\)\.parents", p.read_text(encoding="utf-8"))
    ]
    assert finders == []
    from imulib import datasets, layout, plotting  # noqa: F401 (plotting: its figures folder)
    from imulib.tooling import ROOT, figures

    assert ROOT == layout.ROOT and figures.FIGURES_DIR == layout.FIGURES_DIR
    assert layout.ROOT == package.parent  # this checkout


def test_an_installed_package_finds_the_checkout_it_is_used_in():
    import tempfile

    from imulib.layout import MARKER, find_root

    # The system's temporary folder, not pytest's: `make test` puts tmp_path inside this
    # checkout, whose own figure map would then be found above "elsewhere".
    with tempfile.TemporaryDirectory() as tmp:
        _check_find_root(Path(tmp), MARKER, find_root)


def _check_find_root(tmp_path, MARKER, find_root):
    site = tmp_path / "site-packages" / "imulib"
    checkout, elsewhere = tmp_path / "my checkout", tmp_path / "elsewhere"
    (checkout / MARKER).parent.mkdir(parents=True)
    (checkout / MARKER).write_text("figure,title,notebook,file,status,counterpart\n")
    (checkout / "notebooks").mkdir()
    site.mkdir(parents=True)
    elsewhere.mkdir()
    assert find_root(site, checkout / "notebooks") == checkout  # a chapter's working directory
    assert find_root(site, elsewhere) == elsewhere  # no checkout: the working directory
    assert find_root(checkout / "imulib", elsewhere) == checkout  # an editable install


def test_the_tooling_imports_without_the_notebook_packages():
    # nbformat, jupyter_client and papermill are dev-only: the runner imports them where it
    # uses them, so the tooling's modules (bar the book builder, imulib.tooling.publish) load
    # with the library's own dependencies.
    import subprocess
    import sys

    code = (
        "import sys\n"
        "for name in ('nbformat', 'jupyter_client', 'papermill', 'nbclient'):\n"
        "    sys.modules[name] = None  # import fails\n"
        "import imulib.tooling, imulib.tooling.notebooks, imulib.tooling.chapter\n"
        "import imulib.tooling.figures, imulib.tooling.datacards\n"
    )
    subprocess.run([sys.executable, "-c", code], check=True, capture_output=True)


def test_one_owner_for_units_and_column_names():
    # sensors owns the unit → SI factors, columns the decoded column names; logs and the
    # robot reader use them, not copies.
    from imulib import channels, columns, logs, robot_mat, sensors

    assert logs.formats._TO_SI is sensors.UNIT_TO_SI
    assert channels._ROLE is columns.ROLE
    assert sensors.sensor("L3GD20H-gyro").native_to_si == sensors.UNIT_TO_SI["dps"]
    assert robot_mat._COLUMNS["SENSgyro"] is columns.GYRO
    assert columns.ACCEL + columns.GYRO + columns.MAG == tuple(
        f"{q}{a}_{u}" for q, u in (("a", "mps2"), ("g", "rads"), ("m", "T")) for a in "xyz"
    )


def test_gravity_is_spelt_g_mps2():
    # STYLE: names carry their SI unit.
    import importlib
    import inspect
    import pkgutil

    import imulib

    spelt_g = []
    for info in pkgutil.walk_packages(imulib.__path__, "imulib."):
        if info.name.startswith(("imulib.tooling", "imulib.cli")) or info.name.endswith("__main__"):
            continue
        module = importlib.import_module(info.name)
        for name, obj in vars(module).items():
            if inspect.isfunction(obj) and obj.__module__ == info.name:
                if "g" in inspect.signature(obj).parameters:
                    spelt_g.append(f"{info.name}.{name}")
    assert spelt_g == []


def _import_graph():
    """imulib's modules and their imports of each other, read from the source (module-level and
    function-level imports alike): {module: {module: line}}."""
    import ast
    from pathlib import Path

    root = Path(__file__).resolve().parents[1] / "imulib"
    modules = {}
    for path in root.rglob("*.py"):
        parts = list(path.relative_to(root.parent).with_suffix("").parts)
        is_package = parts[-1] == "__init__"
        modules[".".join(parts[:-1] if is_package else parts)] = (path, is_package)
    graph = {}
    for name, (path, is_package) in modules.items():
        edges = graph.setdefault(name, {})
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.Import):
                targets = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom):
                if node.level:
                    base = name.split(".")[: None if is_package else -1]
                    base = base[: len(base) - node.level + 1]
                    base = ".".join(base + ([node.module] if node.module else []))
                else:
                    base = node.module or ""
                targets = [f"{base}.{a.name}" if f"{base}.{a.name}" in modules else base
                           for a in node.names]  # fmt: skip
            else:
                continue
            for target in targets:
                while target and target not in modules:  # a name inside a module
                    target = target.rpartition(".")[0]
                if target and target != name:
                    edges.setdefault(target, node.lineno)
    return graph


def test_the_import_graph_has_no_circle():
    """No module reaches itself through the imports of others (issue 26: "the import graph has
    no circle"), counting the imports inside functions, which hide arrows from a reader."""
    graph = _import_graph()
    done, path, circles = set(), [], []

    def visit(name):
        if name in path:
            circles.append(path[path.index(name) :] + [name])
            return
        if name in done:
            return
        path.append(name)
        for target in graph[name]:
            visit(target)
        path.pop()
        done.add(name)

    for name in sorted(graph):
        visit(name)
    assert circles == [], "\n".join(
        " -> ".join(f"{a} (line {graph[a][b]})" for a, b in zip(c, c[1:], strict=False))
        for c in circles
    )


def test_nothing_imports_the_package_above_it():
    """A module imports its siblings and what is below them, never a package that contains
    it (issue 26: "nothing flowing back up"); the version string is the one exception."""
    graph = _import_graph()
    upward = [
        f"{name} imports {target} (line {line})"
        for name, edges in graph.items()
        for target, line in edges.items()
        if name.startswith(target + ".") and not (target == "imulib" and name == "imulib.cli")
    ]
    assert upward == []
