"""The Examples sections of the public docstrings, run as tests."""

import doctest
import importlib

import pytest

MODULES = [
    "spheremap.texgen",
    "spheremap.vectors",
    "spheremap.transforms",
    "spheremap.threads",
    "spheremap.render",
    "spheremap.envmap",
    "spheremap.fakes",
    "spheremap._fake_texcoords",
    "spheremap.mesh",
    "spheremap.camera",
    "spheremap.scene",
    "spheremap.sky",
    "spheremap.builtin",
    "spheremap.images",
    "spheremap.color",
]


@pytest.mark.parametrize("name", MODULES)
def test_docstring_examples(name):
    module = importlib.import_module(name)
    result = doctest.testmod(module, optionflags=doctest.NORMALIZE_WHITESPACE)
    assert result.attempted > 0, f"{name} has no examples"
    assert result.failed == 0
