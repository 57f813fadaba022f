"""The Examples sections of the docstrings, run as tests.

The modules are found by walking the package with pkgutil, so a new
module's examples run without being listed anywhere. A module without
examples is fine; one with examples must pass them all.
"""

import doctest
import importlib
import pkgutil
from pathlib import Path

import pytest

import spheremap

MODULES = sorted(
    info.name for info in pkgutil.walk_packages(spheremap.__path__, "spheremap.") if not info.name.endswith("__main__")
)


def test_discovery_finds_the_modules():
    # The walk sees every module of the package, private ones included, and
    # the extension itself has no Python source to search.
    assert "spheremap.texgen" in MODULES and "spheremap._fake_texcoords" in MODULES
    assert "spheremap.dask" in MODULES and "spheremap.precision" in MODULES
    assert len(MODULES) >= 25


def _examples(name):
    module = importlib.import_module(name)
    return module, sum(len(t.examples) for t in doctest.DocTestFinder().find(module))


def test_examples_exist_in_the_modules_that_had_them():
    # The four modules the old hand-written list left out, and the rest.
    counts = {name: _examples(name)[1] for name in MODULES}
    for name in ("spheremap.precision", "spheremap.prepared", "spheremap.refinement", "spheremap.dask"):
        assert counts[name] > 0, name
    assert sum(counts.values()) >= 150


@pytest.mark.parametrize("name", MODULES)
def test_docstring_examples(name):
    module, count = _examples(name)
    if count == 0:
        pytest.skip(f"{name} has no examples")
    result = doctest.testmod(module, optionflags=doctest.NORMALIZE_WHITESPACE)
    assert result.attempted == count
    assert result.failed == 0


PAGES = sorted(p.name for p in (Path(__file__).resolve().parent.parent / "docs").glob("*.md") if ">>>" in p.read_text())


def test_a_page_has_examples():
    assert "getting-started.md" in PAGES


@pytest.mark.parametrize("page", PAGES)
def test_documentation_page_examples(page):
    # The ">>>" examples of the documentation's own pages run too.
    path = Path(__file__).resolve().parent.parent / "docs" / page
    result = doctest.testfile(str(path), module_relative=False, optionflags=doctest.NORMALIZE_WHITESPACE)
    assert result.attempted > 0
    assert result.failed == 0
