"""The mipmapped filters (issue 22): the pyramid's in-disk promise, footprints at the
hard places (rim, silhouettes, grazing angles), composition with supersampling, bad input.

Their accuracy against the box-filtered truth is held in test_filter_truth.py
(``BOUNDS``), and their agreement with Mesa's mipmaps in test_render_mesa.py.
"""

from __future__ import annotations

import numpy as np
import pytest

import spheremap
from spheremap import render

MIPMAPPED = ("trilinear", "anisotropic")


def _frustum(n=1.0, f=50.0, half=0.5):
    return np.array([[n / half, 0, 0, 0], [0, n / half, 0, 0],
                     [0, 0, -(f + n) / (f - n), -2 * f * n / (f - n)], [0, 0, -1, 0]])


def _view(distance):
    mv = np.eye(4)
    mv[2, 3] = -distance
    return mv


def _sphere():
    m = spheremap.sphere_mesh(1.0, stacks=48, slices=96)
    return m.vertices, m.normals, m.triangles


def _two_colour_map(size=64, inside=(90, 160, 210), outside=(255, 0, 255)):
    """A constant disk on a loud outside: any outside texel that reaches a level shows."""
    y, x = np.mgrid[0:size, 0:size]
    out = ((2 * x + 1) / size - 1) ** 2 + ((2 * y + 1) / size - 1) ** 2 > 1
    m = np.empty((size, size, 3), np.uint8)
    m[...] = inside
    m[out] = outside
    return m, np.array(inside, np.float64)


@pytest.mark.parametrize("mode", ["vertex", "pixel"])
@pytest.mark.parametrize("filt", MIPMAPPED)
@pytest.mark.parametrize("distance", [3.0, 12.0, 40.0])
def test_no_texel_outside_the_disk_reaches_any_level(mode, filt, distance):
    """A sphere (the rim of the map at its silhouette) seen near and so far that the
    coarsest levels are read: every pixel is the disk's colour to within 2 of 255 (the
    8-bit rounding of coarse texels' premultiplied colour, renormalised)."""
    env, inside = _two_colour_map()
    v, n, t = _sphere()
    img = render(v, n, t, env, modelview=_view(distance), projection=_frustum(), size=96, mode=mode,
                 filter=filt, background=(0, 0, 0))
    covered = img.any(axis=-1)
    assert covered.sum() >= 4
    err = np.abs(img[covered].astype(np.float64) - inside).max()
    assert err <= 2.0, f"{mode} {filt} at {distance}: {err}"


@pytest.mark.parametrize("mode", ["vertex", "pixel"])
def test_mipmapped_filters_equal_bilinear_where_the_map_is_magnified(mode):
    """A 16² map on a sphere filling a 256² image: every footprint is under a texel,
    level 0 only, so trilinear is bilinear (to the rounding); anisotropic averages
    bilinear's interpolant over footprints of about a tenth of a texel, which moves
    it only next to texel centres, where the interpolant has kinks: at most 8 and
    0.3 on average (measured 5 and 0.05)."""
    rng = np.random.default_rng(5)
    env = rng.integers(0, 256, (16, 16, 3), dtype=np.uint8)
    v, n, t = _sphere()
    kw = dict(modelview=_view(2.2), projection=_frustum(), size=256, mode=mode)
    bil = render(v, n, t, env, filter="bilinear", **kw)
    y, x = np.mgrid[0:256, 0:256]
    centre = np.hypot(x - 127.5, y - 127.5) < 60  # well inside the silhouette
    tri = render(v, n, t, env, filter="trilinear", **kw)
    assert np.abs(tri.astype(int) - bil.astype(int))[centre].max() <= 1
    aniso = render(v, n, t, env, filter="anisotropic", **kw)
    diff = np.abs(aniso.astype(int) - bil.astype(int))[centre]
    print(f"anisotropic against bilinear where magnified: max {diff.max()}, mean {diff.mean():.3f}")
    assert diff.max() <= 8 and diff.mean() <= 0.3


def _checker_plane(size=256):
    """A mirror floor seen at a grazing angle: reflections minify the map along one axis."""
    k = 64
    xs = np.linspace(-20, 20, k + 1)
    X, Z = np.meshgrid(xs, np.linspace(-40, 2, k + 1))
    v = np.stack([X.ravel(), np.full(X.size, -1.0), Z.ravel()], -1).astype(np.float32)
    n = np.tile(np.float32([0, 1, 0]), (len(v), 1))
    i = np.arange(k)[:, None] * (k + 1) + np.arange(k)[None, :]
    quads = np.stack([i, i + 1, i + k + 2, i, i + k + 2, i + k + 1], -1).reshape(-1, 3)
    return v, n, quads


def _stripes(size=512):
    t = (np.arange(size) + 0.5) / size
    y, x = np.meshgrid(1 - t, t, indexing="ij")
    c = 0.5 + 0.5 * np.sign(np.sin(2 * np.pi * 24 * x) * np.sin(2 * np.pi * 24 * y))
    return np.round(255 * np.stack([c, c, c], -1)).astype(np.uint8)


@pytest.mark.parametrize("mode", ["vertex", "pixel"])
def test_grazing_reflection_is_smoother_with_mipmaps(mode):
    """A checkered map reflected by a floor at a grazing angle: one bilinear tap aliases
    (pixel-to-pixel differences large), trilinear averages the footprint (at most 0.6 of
    bilinear's mean neighbour difference), anisotropic keeps more detail than trilinear
    (more variation) but still at most 0.8 of bilinear's."""
    v, n, t = _checker_plane()
    env = _stripes()
    kw = dict(modelview=np.eye(4), projection=_frustum(n=0.5, f=100.0), size=192, mode=mode)

    def roughness(img):
        g = img.astype(np.float64).mean(-1)
        rows = slice(100, 160)  # the far part of the floor, where footprints are long
        return np.mean(np.abs(np.diff(g[rows], axis=1)))

    r = {f: roughness(render(v, n, t, env, filter=f, **kw)) for f in ("bilinear", "trilinear", "anisotropic")}
    assert r["trilinear"] <= 0.6 * r["bilinear"], r
    assert r["anisotropic"] <= 0.8 * r["bilinear"], r
    assert r["anisotropic"] >= r["trilinear"], r


@pytest.mark.parametrize("filt", MIPMAPPED)
def test_supersampling_composes_with_every_filter(filt):
    """supersample=2 with a mipmapped filter: each sample's footprint is half a pixel's,
    so the picture stays close to the single-sample one (within 12 dB of identical
    is not the point: it must differ from it, and stay closer to it than bilinear's)."""
    v, n, t = _sphere()
    env = _stripes(256)
    kw = dict(modelview=_view(3.0), projection=_frustum(), size=96, mode="pixel")
    one = render(v, n, t, env, filter=filt, **kw).astype(np.float64)
    two = render(v, n, t, env, filter=filt, supersample=2, **kw).astype(np.float64)
    bil = render(v, n, t, env, filter="bilinear", **kw).astype(np.float64)
    assert np.any(one != two)
    assert np.mean(np.abs(two - one)) < np.mean(np.abs(two - bil))


def test_a_texture_and_an_array_render_the_same():
    """The pyramid a Texture keeps is the one a plain array's render builds."""
    v, n, t = _sphere()
    env = _stripes(128)
    tex = spheremap.Texture(env)
    kw = dict(modelview=_view(4.0), projection=_frustum(), size=64, mode="pixel")
    for filt in MIPMAPPED:
        a = render(v, n, t, env, filter=filt, **kw)
        b = render(v, n, t, tex, filter=filt, **kw)
        c = render(v, n, t, tex, filter=filt, **kw)
        assert np.array_equal(a, b) and np.array_equal(b, c)


def test_max_anisotropy_one_is_trilinear_and_more_taps_change_the_picture():
    v, n, t = _checker_plane()
    env = _stripes()
    kw = dict(modelview=np.eye(4), projection=_frustum(n=0.5, f=100.0), size=96, mode="pixel")
    tri = render(v, n, t, env, filter="trilinear", **kw)
    one = render(v, n, t, env, filter="anisotropic", max_anisotropy=1, **kw)
    sixteen = render(v, n, t, env, filter="anisotropic", **kw)
    assert np.array_equal(tri, one)
    assert not np.array_equal(one, sixteen)


@pytest.mark.parametrize("bad, error, words", [
    (0, ValueError, "max_anisotropy must be in 1..64"),
    (65, ValueError, "max_anisotropy must be in 1..64"),
    (2.5, TypeError, "max_anisotropy must be an integer"),
    (True, TypeError, "max_anisotropy must be an integer"),
])
def test_bad_max_anisotropy(bad, error, words):
    v, n, t = _sphere()
    with pytest.raises(error, match=words):
        render(v, n, t, _stripes(16), modelview=_view(3.0), projection=_frustum(), size=8,
               filter="anisotropic", max_anisotropy=bad)


def test_unknown_filter_lists_every_filter():
    v, n, t = _sphere()
    with pytest.raises(ValueError) as e:
        render(v, n, t, _stripes(16), modelview=_view(3.0), projection=_frustum(), size=8, filter="mipmap")
    for name in ("nearest", "bilinear", "trilinear", "anisotropic"):
        assert repr(name) in str(e.value)
