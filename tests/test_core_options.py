"""The compiled render's options travel by name: a misspelt, missing or misplaced one fails loudly.

``_core.render`` takes one ``_core.RenderOptions`` (and the material one
``_core.Material``) whose fields are keyword-only and all required, so the
Python wrapper and the core cannot disagree on an order the way 20
positional arguments could (two swapped bools passed stubtest before).
"""

from __future__ import annotations

import numpy as np
import pytest

import spheremap as sm
from spheremap import _core

VERTS = np.array([[-1, -1, 0], [1, -1, 0], [1, 1, 0], [-1, 1, 0]], np.float32)
NORMS = np.tile(np.float32([0, 0, 1]), (4, 1))
TRIS = np.array([[0, 1, 2], [0, 2, 3]], np.int64)
ENV = np.zeros((8, 8, 3), np.uint8)
ENV[...] = (200, 100, 50)
MV = np.eye(4)
MV[2, 3] = -3.0
PROJ = np.array([[1.0, 0, 0, 0], [0, 1.0, 0, 0], [0, 0, -11 / 9, -20 / 9], [0, 0, -1.0, 0]])


def options(**changes):
    base = dict(modelview=MV, projection=PROJ, width=16, height=12, mode="vertex", filter="bilinear",
                background=(0, 0, 0), cull=False, supersample=1, material=None, return_depth=False,
                mapping="sphere", precision="exact")
    base.update(changes)
    return base


def test_render_options_give_the_public_render():
    """The same options by name draw the public function's picture, and each named field reaches the core."""
    material = sm.Material(color=(0.9, 0.2, 0.1), reflectivity=0.3, light=(1.0, 1.0, 2.0), ambient=0.25)
    want, want_depth = sm.render(VERTS, NORMS, TRIS, ENV, modelview=MV, projection=PROJ, size=(16, 12),
                                 mode="pixel", supersample=2, material=material, return_depth=True,
                                 background=(5, 6, 7), precision="exact")
    core_material = _core.Material(color=(0.9, 0.2, 0.1), reflectivity=0.3, light=(1.0, 1.0, 2.0), ambient=0.25)
    got, depth = _core.render(VERTS, NORMS, TRIS, ENV, _core.RenderOptions(**options(
        mode="pixel", supersample=2, material=core_material, return_depth=True, background=(5, 6, 7))))
    assert got.shape == (12, 16, 3) and np.array_equal(got, want)
    assert depth is not None and np.array_equal(depth, want_depth)
    assert tuple(got[0, 0]) == (5, 6, 7)  # the background, not the material's colour
    _, no_depth = _core.render(VERTS, NORMS, TRIS, ENV, _core.RenderOptions(**options()))
    assert no_depth is None


@pytest.mark.parametrize("name", sorted(options()))
def test_a_missing_option_is_named(name):
    kwargs = options()
    del kwargs[name]
    with pytest.raises(TypeError, match=f"missing 1 required keyword argument: '{name}'"):
        _core.RenderOptions(**kwargs)


@pytest.mark.parametrize("wrong, right", [("supersamples", "supersample"), ("depth", "return_depth"),
                                          ("precision_name", "precision"), ("cull_back_faces", "cull")])
def test_a_misspelt_option_is_named(wrong, right):
    kwargs = options()
    kwargs[wrong] = kwargs.pop(right)
    with pytest.raises(TypeError, match=f"unexpected keyword argument '{wrong}'"):
        _core.RenderOptions(**kwargs)


def test_options_cannot_be_passed_by_position():
    with pytest.raises(TypeError, match="positional"):
        _core.RenderOptions(*options().values())
    with pytest.raises(TypeError, match="positional"):
        _core.Material((1.0, 1.0, 1.0), 0.5, (0.0, 0.0, 1.0), 0.2)


@pytest.mark.parametrize("name, value, message", [
    ("mode", "bilinear", "mode must be one of 'vertex', 'pixel'"),
    ("filter", "vertex", "filter must be one of 'nearest', 'bilinear'"),
    ("mapping", "exact", "mapping must be one of 'sphere', 'normal', 'matcap'"),
    ("precision", "sphere", "precision must be one of 'exact', 'fast', 'approx'"),
])
def test_a_value_in_the_wrong_option_is_refused(name, value, message):
    """Names traded between options are refused by the option that gets them."""
    with pytest.raises(ValueError, match=message):
        _core.RenderOptions(**options(**{name: value}))


def test_material_fields_are_named():
    with pytest.raises(TypeError, match="missing 1 required keyword argument: 'ambient'"):
        _core.Material(color=(1.0, 1.0, 1.0), reflectivity=0.5, light=(0.0, 0.0, 1.0))
    with pytest.raises(TypeError, match="unexpected keyword argument 'colour'"):
        _core.Material(colour=(1.0, 1.0, 1.0), reflectivity=0.5, light=(0.0, 0.0, 1.0), ambient=0.2)
    with pytest.raises(TypeError):
        _core.RenderOptions(**options(material=(1.0, 1.0, 1.0, 0.5, 0.0, 0.0, 1.0, 0.2)))  # the old packing


def test_the_package_reads_names_and_limits_from_the_core():
    """One source: the public constants are the compiled core's own objects, and the core enforces them."""
    import importlib

    from spheremap import _arrays, cli, scene

    render_module = importlib.import_module("spheremap.render")

    assert render_module.MODES is _core.MODES and render_module.FILTERS is _core.FILTERS
    assert render_module.MAX_REFINE_LEVEL == _core.MAX_REFINE_LEVEL
    assert scene.MAPPINGS is _core.MAPPINGS and _arrays.PRECISIONS is _core.PRECISIONS
    assert (cli._MAX_SIDE, cli._MAX_SAMPLES) == (_core.MAX_SIDE, _core.MAX_SAMPLES)
    for name in _core.MODES:
        _core.RenderOptions(**options(mode=name))
    for name in _core.FILTERS:
        _core.RenderOptions(**options(filter=name))
    for name in _core.MAPPINGS:
        _core.RenderOptions(**options(mapping=name))
    for name in _core.PRECISIONS:
        _core.RenderOptions(**options(precision=name))
    k = _core.MAX_SUPERSAMPLE
    _core.render(VERTS, NORMS, TRIS, ENV, _core.RenderOptions(**options(width=2, height=2, supersample=k)))
    with pytest.raises(ValueError, match=f"supersample must be in 1..={k}"):
        _core.render(VERTS, NORMS, TRIS, ENV, _core.RenderOptions(**options(supersample=k + 1)))
    with pytest.raises(ValueError, match=f"at most {_core.MAX_SIDE} samples a side"):
        _core.render(VERTS, NORMS, TRIS, ENV, _core.RenderOptions(**options(width=_core.MAX_SIDE + 1, height=1)))
    for scheme in _core.REFINE_SCHEMES:
        assert _core.refine(VERTS, NORMS, TRIS, level=2, scheme=scheme) is not None
    with pytest.raises(ValueError, match="level"):
        _core.refine(VERTS, NORMS, TRIS, level=_core.MAX_REFINE_LEVEL + 1)
