"""One version: Cargo.toml's, which the package, its metadata and the docs report."""

import importlib.metadata
import re
import runpy
import tomllib
from pathlib import Path

import spheremap

ROOT = Path(__file__).resolve().parent.parent


def cargo_version():
    return tomllib.loads((ROOT / "Cargo.toml").read_text())["package"]["version"]


def test_pyproject_takes_the_version_from_cargo():
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    assert "version" not in project
    assert "version" in project["dynamic"]


def test_every_place_reports_cargos_version():
    version = cargo_version()
    assert re.fullmatch(r"\d+\.\d+\.\d+([a-z0-9.+-]*)", version)
    assert spheremap.__version__ == version
    assert importlib.metadata.version("spheremap") == version
    conf = runpy.run_path(str(ROOT / "docs" / "conf.py"))
    assert conf["release"] == version
    assert version.startswith(conf["version"] + ".")


def test_the_changelog_has_an_unreleased_section_and_this_version():
    text = (ROOT / "CHANGELOG.md").read_text()
    headings = re.findall(r"^## \[([^\]]+)\]", text, flags=re.M)
    assert headings[0] == "Unreleased"
    assert cargo_version() in headings
