"""precision="auto" and choose_precision: the choice, its reason, and that it holds.

The choice is only as good as the bounds it reads, so the central test runs
the chosen mode on every instruction set over every hard data set of
``spheremap_cases`` (silhouettes, the rim, the float32 reflection's switch
angles, unnormalised and extreme inputs) and checks the measured error
against the tolerance the choice promised, for map sizes from 16 to 16384
texels and several tolerances.
"""

from __future__ import annotations

import functools
import math
import os
import sys

import numpy as np
import pytest

try:
    import spheremap_cases as C
except ImportError:  # tests/ not on sys.path (rootdir-based import mode)
    sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
    import spheremap_cases as C

spheremap = pytest.importorskip("spheremap")
from spheremap import choose_precision  # noqa: E402
from spheremap.precision import DEFAULT_TOLERANCE_TEXELS, texcoord_bound  # noqa: E402

ISAS = spheremap.supported_isas()
MAP_SIZES = [16, 64, 256, 512, 1024, 2048, 4096, 16384]
TOLERANCES = [DEFAULT_TOLERANCE_TEXELS, 0.5, 1.0 / 64, 1.0 / 4096]
COUNT = 20_000


@functools.lru_cache(maxsize=None)
def measured(mode: str, isa: str) -> float:
    """Worst error of a mode on an ISA over every hard data set, less the
    documented near-singular growth (within 1e-7 rad of the singular
    direction every mode, exact included, may add 3.3e-16 / angle)."""
    worst = 0.0
    for name in C.DATASETS:
        p, n = C.make(name, COUNT)
        err = C.max_dist(C.kernel(p, n, mode, isa), C.make_oracle(name, COUNT))
        extra = C.texcoord_bound(mode, C.make_theta(name, COUNT), isa) - C.texcoord_bound(mode, np.inf, isa)
        finite = np.isfinite(err)
        worst = max(worst, float(np.max(err[finite] - extra[finite], initial=0.0)))
    return worst


@pytest.mark.parametrize("isa", ISAS)
def test_bounds_hold_on_the_hard_cases(isa):
    for mode in ("exact", "fast", "approx"):
        assert measured(mode, isa) <= texcoord_bound(mode, isa), (mode, isa, measured(mode, isa))


@pytest.mark.parametrize("isa", ISAS)
@pytest.mark.parametrize("tolerance", TOLERANCES, ids=lambda t: f"tol{t:g}")
def test_the_choice_keeps_its_promise(isa, tolerance):
    for size in MAP_SIZES:
        choice = choose_precision(size, tolerance_texels=tolerance, isa=isa)
        assert choice.isa == isa and choice.map_size == size
        assert choice.tolerance == pytest.approx(tolerance / size)
        assert choice.bound == texcoord_bound(choice.precision, isa)
        err = measured(choice.precision, isa)
        if choice.bound <= choice.tolerance:
            assert err <= choice.tolerance, (size, tolerance, choice)
        else:  # nothing fits: exact, and the reason says so
            assert choice.precision == "exact" and "no mode" in choice.reason
        # The cheapest that fits: every cheaper mode's bound is over the tolerance.
        ladder = ["approx", "fast", "exact"]
        for cheaper in ladder[: ladder.index(choice.precision)]:
            assert texcoord_bound(cheaper, isa) > choice.tolerance, (size, tolerance, choice)


def test_choices_on_known_sizes():
    # The bounds: exact 4e-7, fast 5e-6, approx 4.2e-4 on sse2 and avx2, 1.2e-4 on avx512, 6.8e-5 on neon.
    tol = DEFAULT_TOLERANCE_TEXELS
    assert tol == 1 / 256
    assert choose_precision(512, isa="sse2").precision == "fast"  # 0.0026 texel
    assert choose_precision(1024, isa="sse2").precision == "exact"  # fast would be 0.0051
    assert choose_precision(8, isa="sse2").precision == "approx"  # 0.0034
    assert choose_precision(16, isa="sse2").precision == "fast"
    if "avx512" in ISAS:
        assert choose_precision(32, isa="avx512").precision == "approx"  # 0.0038
        assert choose_precision(64, isa="avx512").precision == "fast"
    if "neon" in ISAS:  # approx 6.8e-5
        assert choose_precision(32, isa="neon").precision == "approx"  # 0.0022
        assert choose_precision(64, isa="neon").precision == "fast"  # approx would be 0.0044
    assert choose_precision(1024, tolerance_texels=1 / 8, isa="sse2").precision == "fast"
    assert choose_precision(256, tolerance_texels=1 / 8, isa="sse2").precision == "approx"
    assert choose_precision(16384, isa="sse2").precision == "exact"  # 0.0066 > 1/256: nothing fits
    assert "no mode" in choose_precision(16384, isa="sse2").reason
    assert choose_precision(None).precision == "exact"


def test_reason_says_why():
    choice = choose_precision(512, isa="sse2")
    text = str(choice)
    assert text == choice.reason
    assert "fast" in text and "512-texel" in text and "approx" in text and "sse2" in text
    assert "no map size" in choose_precision(None).reason


@pytest.mark.parametrize(
    "kwargs,exc,words",
    [
        (dict(map_size=0), ValueError, "map_size"),
        (dict(map_size=-4), ValueError, "map_size"),
        (dict(map_size=2.5), TypeError, "map_size"),
        (dict(map_size="1024"), TypeError, "map_size"),
        (dict(map_size=512, tolerance_texels=0), ValueError, "tolerance_texels"),
        (dict(map_size=512, tolerance_texels=math.nan), ValueError, "tolerance_texels"),
        (dict(map_size=512, tolerance_texels=math.inf), ValueError, "tolerance_texels"),
        (dict(map_size=512, tolerance_texels="a"), TypeError, "tolerance_texels"),
        (dict(map_size=512, isa="avx9000"), ValueError, "isa"),
    ],
)
def test_bad_arguments_name_themselves(kwargs, exc, words):
    size = kwargs.pop("map_size")
    with pytest.raises(exc, match=words):
        choose_precision(size, **kwargs)


def test_auto_in_sphere_texcoords_is_the_chosen_mode():
    p, n = C.make("near_rim", 5000)
    for size in (64, 512, 4096):
        mode = choose_precision(size).precision
        got = spheremap.sphere_texcoords(p, n, precision="auto", map_size=size)
        np.testing.assert_array_equal(got, spheremap.sphere_texcoords(p, n, precision=mode))
    np.testing.assert_array_equal(spheremap.sphere_texcoords(p, n, precision="auto"),
                                  spheremap.sphere_texcoords(p, n, precision="exact"))


def test_kernels_refuse_auto_with_a_hint():
    with pytest.raises(ValueError, match="'auto' is for sphere_texcoords and render"):
        spheremap.rsqrt(np.ones(3, np.float32), precision="auto")


def _scene_arrays(size=256):
    scene = spheremap.default_scene()
    env = spheremap.default_environment(size)
    return scene, env


def test_render_defaults_to_auto_and_auto_is_the_chosen_mode():
    import inspect

    assert inspect.signature(spheremap.render).parameters["precision"].default == "auto"
    scene, env = _scene_arrays(512)
    mesh, cam = scene.mesh, scene.camera
    kw = dict(modelview=scene.modelview(), projection=cam.projection_matrix(1.0), size=128)
    chosen = choose_precision(512).precision
    for mode in ("vertex", "pixel"):
        auto = spheremap.render(mesh.vertices, mesh.normals, mesh.triangles, env, mode=mode, **kw)
        same = spheremap.render(mesh.vertices, mesh.normals, mesh.triangles, env, mode=mode,
                                precision=chosen, **kw)
        np.testing.assert_array_equal(auto, same)


@pytest.mark.parametrize("mode", ["vertex", "pixel"])
@pytest.mark.parametrize("precision", ["fast", "approx"])
def test_cheaper_modes_render_the_same_picture(mode, precision):
    """The rendered difference the ladder makes, on the built-in scene: approx and
    fast against exact, per vertex and per pixel, on a 512-texel map.

    Where the mode's bound on this instruction set is at most 1/16 texel of
    that map (fast everywhere, approx with AVX-512's rsqrt14) every difference
    is a rounding flip of one 8-bit level, and rare. Approx from rsqrtps (SSE2,
    AVX2) is bounded by 0.21 texel at 512 and changes the sky's sharp edges
    by several levels (measured: at most 5 per vertex and 8 per pixel, in
    1.1-1.5% of the values, 0.2-0.4% by more than one level): still rare,
    which is checked with twice those shares, and the reason
    ``precision="auto"`` does not choose it for such a map (tested above)."""
    scene, env = _scene_arrays(512)
    mesh, cam = scene.mesh, scene.camera
    kw = dict(modelview=scene.modelview(),
              projection=cam.projection_matrix(1.0), size=256, mode=mode)
    exact = spheremap.render(mesh.vertices, mesh.normals, mesh.triangles, env, precision="exact", **kw)
    other = spheremap.render(mesh.vertices, mesh.normals, mesh.triangles, env, precision=precision, **kw)
    diff = np.abs(exact.astype(int) - other.astype(int))
    if texcoord_bound(precision) * 512 <= 1 / 16:
        # Every difference is a rounding flip of one 8-bit level at most...
        assert diff.max() <= 1, (precision, mode, diff.max())
        # ...and rare.
        assert (diff > 0).mean() <= 0.01, (precision, mode, (diff > 0).mean())
    else:
        assert (diff > 0).mean() <= 0.03, (precision, mode, (diff > 0).mean())
        assert (diff > 1).mean() <= 0.008, (precision, mode, (diff > 1).mean())


@pytest.mark.parametrize("size", [256, 512, 1024])
def test_the_default_tolerance_is_invisible_in_8_bits(size):
    """The default tolerance's justification (spheremap.precision's notes): on the
    built-in scene's map, moving every lookup of the scene's own texture
    coordinates by 1/256 texel in the worst of eight directions changes the
    bilinear result by a whole 8-bit level for at most 1 lookup in 2000, and by
    half a level for at most 1 in 200; 1/8 texel, for contrast, changes over 10 %."""
    from spheremap import _core

    scene, env = _scene_arrays(size)
    env = np.ascontiguousarray(env)
    st = np.ascontiguousarray(
        spheremap.sphere_texcoords(scene.mesh.vertices, scene.mesh.normals, scene.modelview()), dtype=np.float32)
    base = _core.sample_envmap(env, st, "bilinear")

    def worst_change(texels):
        worst = np.zeros(len(st))
        for a in np.arange(8) * np.pi / 4:
            moved = np.ascontiguousarray(st + texels / size * np.float32([np.cos(a), np.sin(a)]), dtype=np.float32)
            worst = np.maximum(worst, np.abs(_core.sample_envmap(env, moved, "bilinear") - base).max(axis=1))
        return worst

    w = worst_change(DEFAULT_TOLERANCE_TEXELS)
    assert (w >= 1.0).mean() <= 1 / 2000, (w >= 1.0).mean()
    assert (w >= 0.5).mean() <= 1 / 200, (w >= 0.5).mean()
    assert (worst_change(1 / 8) >= 1.0).mean() > 0.10
