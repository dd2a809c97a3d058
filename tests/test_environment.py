"""The three package lists (pyproject ranges, the hash lock, environment.yml) agree."""

import re
import tomllib
from pathlib import Path

from imports import modules_loaded_by_importing_imulib
from packaging.requirements import Requirement
from packaging.utils import canonicalize_name

ROOT = Path(__file__).resolve().parents[1]


def lock_pins():
    text = (ROOT / "requirements/lock.txt").read_text()
    pins = {}
    entry = r"^([A-Za-z0-9_.\-]+)==([^\s\\]+) \\\n((?:\s+--hash=sha256:[0-9a-f]{64}.*\n)+)"
    for m in re.finditer(entry, text, re.M):
        pins[canonicalize_name(m[1])] = m[2]
    return pins, text


def direct_requirements():
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    reqs = project["dependencies"] + project["optional-dependencies"]["dev"]
    return [Requirement(r) for r in reqs]


def environment_yml():
    """Package → version from environment.yml (conda `name=ver` and pip `name==ver`)."""
    out = {}
    for line in (ROOT / "environment.yml").read_text().splitlines():
        m = re.match(r"^\s*-\s+([A-Za-z0-9_.\-]+)(==|=)([^\s#]+)\s*$", line)
        if m and m[1] != "python":
            out[canonicalize_name(m[1])] = m[3]
    return out


def test_every_locked_package_is_hash_pinned():
    pins, text = lock_pins()
    names = re.findall(r"^([A-Za-z0-9_.\-]+)==", text, re.M)
    assert len(names) == len(pins) > 50  # every `name==version` entry carries hashes
    assert "--index-url" not in text and "--find-links" not in text  # no machine paths


def test_lock_satisfies_pyproject_ranges():
    pins, _ = lock_pins()
    for req in direct_requirements():
        name = canonicalize_name(req.name)
        assert name in pins, f"{name} is in pyproject.toml but not in the lock"
        assert req.specifier.contains(pins[name], prereleases=True), (name, pins[name])


def test_environment_yml_lists_the_same_packages_and_versions():
    pins, _ = lock_pins()
    direct = {canonicalize_name(r.name) for r in direct_requirements()}
    env = environment_yml()
    assert set(env) == direct
    for name, version in env.items():
        assert pins[name] == version, f"{name}: environment.yml {version}, lock {pins[name]}"


def test_build_backend_is_pinned_too():
    text = (ROOT / "requirements/build.txt").read_text()
    assert re.search(r"^setuptools==\S+ \\\n\s+--hash=sha256:", text, re.M)


def test_imulib_never_imports_the_reference_implementations():
    # filterpy and allantools are dev/test dependencies (pyproject's dev extra): importing
    # every module of the package must not load them.
    loaded = modules_loaded_by_importing_imulib()
    assert {k.split(".")[0] for k in loaded} & {"filterpy", "allantools"} == set()


def test_reference_implementations_are_dev_dependencies_only():
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    runtime = {canonicalize_name(Requirement(r).name) for r in project["dependencies"]}
    dev = {canonicalize_name(Requirement(r).name) for r in project["optional-dependencies"]["dev"]}
    assert {"filterpy", "allantools"} <= dev
    assert not {"filterpy", "allantools"} & runtime
