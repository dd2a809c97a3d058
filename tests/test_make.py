"""Whatever a user types into a make variable is data (issue 25, class 1).

``make chapter NB=01 LOG='`touch pwned`'`` ran the command: the recipe pasted LOG, FORMAT and
OPTIONS into double quotes, and make itself expands ``$(...)`` in any variable given on the
command line when it exports it to a recipe. Each test below uses a command that would create
a marker file if any value were run as code, and proves that it is never created.

* dry runs (``make -n``, a few ms each): for every variable of every target, and every hostile
  value, the commands make would run are exactly those of a harmless value: the value is never
  part of a command, so no shell can parse it;
* real runs: ``make chapter`` with every chapter variable hostile at once fails (exit 2) naming
  each value verbatim, i.e. it arrived as data; ``make figures`` with a hostile ``JOBS``; and
  one whole chapter on a log whose name has spaces, quotes, backticks and ``$(...)``.
"""

import ast
import os
import subprocess
from pathlib import Path

import nbformat
import pytest

ROOT = Path(__file__).resolve().parents[1]


def hostile_values(marker: Path) -> list[str]:
    """Values that run ``touch marker`` if a shell or make ever parses them as code."""
    touch = f"touch {marker}"
    return [
        f"`{touch}`",
        f"$({touch})",
        f"$$({touch})",
        f"$(shell {touch})",
        f"x'; {touch}; '",
        f'x"; {touch}; "',
        f"a b ; {touch}",
        f"x\n{touch}\n",
        f"{{`{touch}`}}",
    ]


def make(*args, check_status=None) -> subprocess.CompletedProcess:
    # Not the jobserver of a `make test` that runs this file: a fresh make.
    env = {k: v for k, v in os.environ.items() if k not in ("MAKEFLAGS", "MFLAGS", "MAKELEVEL")}
    proc = subprocess.run(
        ["make", "--no-print-directory", "-C", str(ROOT), *args],
        capture_output=True, text=True, env=env, timeout=600,
    )  # fmt: skip
    if check_status is not None:
        assert proc.returncode == check_status, proc.stderr
    return proc


# variable -> a target that uses it. -W requirements/lock.txt makes the venv's recipe part of
# every dry run (it uses PYTHON). The Makefile's own variables cannot be overridden at all.
TARGETS = {
    "NB": "chapter",
    "LOG": "chapter",
    "FORMAT": "chapter",
    "OPTIONS": "chapter",
    "OUT": "chapter",
    "PYTHON": "env",
    "JOBS": "figures",
    "REWRITE": "figures",
    "VENV": "figures",
    "PY": "test",
    "KERNEL": "nbval",
    "NOTEBOOKS": "figures",
    "REPO": "html",
    "HUB": "html",
    "SITE": "html",
    "BRANCH": "handout",
    "JUPYTER_PATH": "figures",
}


@pytest.mark.parametrize("variable", sorted(TARGETS))
def test_no_variable_reaches_a_shell_as_code_dry_run(tmp_path, variable):
    marker = tmp_path / "pwned"
    target = TARGETS[variable]
    dry = ("-n", "-W", "requirements/lock.txt", target)
    harmless = make(*dry, f"{variable}=harmless").stdout
    assert "harmless" not in harmless  # the value is not in any command
    for value in hostile_values(marker):
        proc = make(*dry, f"{variable}={value}")
        assert proc.stdout == harmless, (variable, value, proc.stdout)
        assert not marker.exists(), (variable, value)


def test_make_chapter_takes_every_value_as_data(tmp_path):
    # Real runs, all chapter variables hostile at once (and one the Makefile does not know,
    # which make would still export, expanded): nothing runs, and the error quotes each value
    # as typed, so each arrived whole (repr: a newline shows as \n). The dry runs above try
    # each value alone; here three values carry them all.
    marker = tmp_path / "pwned"
    values = hostile_values(marker)
    for value in (" ".join(values[:4] + values[6:]), values[4], values[5]):
        names = ("NB", "LOG", "FORMAT", "OPTIONS")
        proc = make("chapter", *(f"{n}={value}" for n in names), f"OUT={value}",
                    f"UNKNOWN={value}")  # fmt: skip
        assert proc.returncode == 2, proc.stderr
        assert not marker.exists(), value
        for name in names:
            assert f"{name}={value!r}" in proc.stderr, (name, value, proc.stderr)
        assert "Traceback" not in proc.stderr


def test_values_from_the_environment_are_data_too(tmp_path):
    marker = tmp_path / "pwned"
    value = " ".join(hostile_values(marker))
    env = {k: v for k, v in os.environ.items() if k not in ("MAKEFLAGS", "MFLAGS", "MAKELEVEL")}
    env.update(NB=value, LOG=value, FORMAT=value, OPTIONS=value, OUT=value, JOBS=value)
    proc = subprocess.run(["make", "--no-print-directory", "-C", str(ROOT), "chapter"],
                          capture_output=True, text=True, env=env, timeout=600)  # fmt: skip
    assert proc.returncode == 2 and not marker.exists()
    assert f"LOG={value!r}" in proc.stderr and f"NB={value!r}" in proc.stderr


def test_make_figures_takes_jobs_and_rewrite_as_data(tmp_path):
    marker = tmp_path / "pwned"
    value = f"2`touch {marker}`$(touch {marker})"
    # (-o data: the data are not verified again; the runner is what gets JOBS)
    proc = make("-o", "data", "figures", f"JOBS={value}", f"REWRITE=$(shell touch {marker})")
    assert proc.returncode == 2 and not marker.exists()
    assert f"invalid int value: {value!r}" in proc.stderr  # the runner's argparse got it whole


def test_make_chapter_on_a_log_whose_name_is_hostile(tmp_path):
    # The whole chapter, on a log in a folder with spaces, named with quotes, backticks and
    # $(...): it is read (the executed chapter names it), the output folder with spaces holds
    # the chapter and its figure, and no command ran.
    marker = f"pwned-{os.getpid()}"  # a file name holds no "/": where would it be made?
    places = [ROOT / marker, ROOT / "notebooks" / marker, tmp_path / marker]
    folder = tmp_path / "my data"
    folder.mkdir()
    log = folder / f"run 1 `touch {marker}` $(touch {marker}) ;'\".log"
    rows = [(0, 0, 16393 + (i % 7) - 3) for i in range(300)]
    log.write_text("".join(f"A: {a:6d} {b:6d} {c:6d}    M: 1 2 3\n" for a, b, c in rows))
    out = tmp_path / f"out dir $(touch {marker})"
    make("chapter", "NB=01", f"LOG={log}", "FORMAT=pololu", "OPTIONS={'rate_hz': 10}",
         f"OUT={out}", check_status=0)  # fmt: skip
    assert not any(p.exists() for p in places)
    executed = nbformat.read(out / "01-sensor.ipynb", as_version=4)
    injected = next(
        c for c in executed.cells if "injected-parameters" in c.metadata.get("tags", [])
    )
    given = {a.targets[0].id: ast.literal_eval(a.value) for a in ast.parse(injected.source).body}
    assert given["log_path"] == str(log) and given["log_options"] == {"rate_hz": 10}
    text = "".join(o.get("text", "") for c in executed.cells if c.cell_type == "code"
                   for o in c.outputs)  # fmt: skip
    assert "300 samples" in text
    assert [p.name for p in (out / "figures").iterdir()] == ["ch01-real-recording.png"]


def test_the_makefile_runs_the_chapters_the_package_lists():
    """`make nbval`/`make figures` run exactly imulib.layout.chapters(), appendices included
    (06a after 06): the Makefile's wildcard and the package's glob cannot drift apart."""
    from imulib import layout

    out = make("-n", "nbval", check_status=0).stdout
    listed = [w for w in out.split() if w.startswith("notebooks/") and w.endswith(".ipynb")]
    assert listed == [f"notebooks/{p.name}" for p in layout.chapters()]
    assert any(p.name.startswith("06a-") for p in layout.chapters())
