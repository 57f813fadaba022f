"""spheremap.render(mode="vertex") against Mesa's llvmpipe drawing the same scenes.

Mesa draws with glTexGen(GL_SPHERE_MAP) + GL_NORMALIZE, GL_REPLACE,
GL_LINEAR, GL_CLAMP_TO_EDGE, depth test GL_LESS and no culling
(``mesa_gl.render_sphere_mapped``). The contract: coverage agreeing on at
least 99.9% of covered pixels, and a PSNR of at least 40 dB, here measured
over the pixels either renderer covers (stricter than over the whole image,
whose background always agrees). For scale: llvmpipe and softpipe agree at
54 to 64 dB on such scenes.

Coverage is read off the images: the background is a colour the test maps
never contain. Run with ``-s`` to see each scene's figures.
"""

from __future__ import annotations

import os
import sys

import numpy as np
import pytest

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import mesa_gl  # noqa: E402
import render_scenes  # noqa: E402

spheremap = pytest.importorskip("spheremap")

IN_CI = os.environ.get("CI", "").strip().lower() in ("1", "true", "yes")
MIN_COVERAGE = 0.999
MIN_PSNR_DB = 40.0


@pytest.fixture(scope="module")
def mesa():
    ok, why = mesa_gl.available()
    if not ok:
        if IN_CI:
            pytest.fail(f"Mesa OpenGL is unavailable: {why} (CI is set)", pytrace=False)
        pytest.skip(f"Mesa OpenGL is unavailable: {why}")
    return mesa_gl.context()


def compare(ours: np.ndarray, theirs: np.ndarray, background) -> tuple[float, float]:
    """(coverage agreement, PSNR in dB over the covered pixels)."""
    bg = np.asarray(background, np.uint8)
    a = (ours != bg).any(axis=-1)
    b = (theirs != bg).any(axis=-1)
    union = a | b
    agreement = 1.0 - (a ^ b).sum() / max(int(union.sum()), 1)
    diff = ours.astype(np.float64)[union] - theirs.astype(np.float64)[union]
    mse = float(np.mean(diff**2)) if diff.size else 0.0
    psnr = np.inf if mse == 0 else 10.0 * np.log10(255.0**2 / mse)
    return agreement, psnr


def stripes(size: int = 256) -> np.ndarray:
    """A sphere map with sharp detail (rings and spokes): harder than the smooth default."""
    t = (np.arange(size) + 0.5) / size
    y, x = np.meshgrid(1 - t, t, indexing="ij")
    r = np.hypot(2 * x - 1, 2 * y - 1)
    a = np.arctan2(2 * y - 1, 2 * x - 1)
    rings = 0.5 + 0.5 * np.cos(40 * r)
    spokes = 0.5 + 0.5 * np.cos(12 * a)
    img = np.stack([rings, 0.2 + 0.6 * spokes, 1 - rings], -1)
    return np.round(255 * img).astype(np.uint8)


SCENES = render_scenes.scenes()


@pytest.mark.parametrize("name", sorted(SCENES))
@pytest.mark.parametrize("texture", ["smooth", "stripes"])
def test_vertex_mode_matches_mesa(mesa, name, texture):
    s = SCENES[name]
    env = s.envmap if texture == "smooth" else stripes()
    bg = render_scenes.BACKGROUND
    theirs = mesa_gl.render_sphere_mapped(
        s.vertices, s.normals, s.triangles, env, s.modelview, s.projection, s.size, background=bg
    )
    ours = spheremap.render(s.vertices, s.normals, s.triangles, env, background=bg, **s.kwargs())
    agreement, psnr = compare(ours, theirs, bg)
    covered = int((theirs != np.asarray(bg, np.uint8)).any(-1).sum())
    print(f"\n{name} ({texture}): {len(s.triangles)} triangles, {covered} px covered, "
          f"coverage agreement {100 * agreement:.3f}%, PSNR {psnr:.1f} dB")
    assert covered > 1000, "the scene should cover a good part of the image"
    assert agreement >= MIN_COVERAGE
    assert psnr >= MIN_PSNR_DB


def test_fill_rule_matches_mesa_on_pixel_centres(mesa):
    """Edges through pixel centres: the same pixels as Mesa, on every side."""
    w = h = 16
    # Vertices on pixel centres (x + 0.5, y + 0.5 in window units), orthographic.
    ortho = np.diag([2.0 / w, 2.0 / h, -1.0, 1.0])
    ortho[0, 3] = ortho[1, 3] = -1.0
    pts = np.array([[2.5, 2.5], [12.5, 2.5], [12.5, 9.5], [2.5, 12.5], [7.5, 7.5], [9.5, 14.5]])
    v = np.c_[pts, np.zeros(len(pts))].astype(np.float32)
    n = np.tile(np.float32([0, 0, 1]), (len(v), 1))
    env = np.full((4, 4, 3), 200, np.uint8)
    for tri in ([0, 1, 2], [0, 2, 3], [2, 3, 5], [4, 2, 3], [1, 0, 4], [4, 1, 2]):
        t = np.array([tri])
        for order in (t, t[:, ::-1]):
            theirs = mesa_gl.render_sphere_mapped(v, n, order, env, np.eye(4), ortho, (w, h))
            ours = spheremap.render(v, n, order, env, modelview=np.eye(4), projection=ortho, size=(w, h))
            assert np.array_equal(ours[..., 0] > 0, theirs[..., 0] > 0), (tri, order)


#: filter="trilinear" against Mesa's glGenerateMipmap + GL_LINEAR_MIPMAP_LINEAR, per
#: scene and map: the least PSNR over covered pixels, about 1 dB under the value
#: measured (avx2, 2026-12-21; llvmpipe computes its level of detail from quad
#: differences, the renderer from the planes' exact derivatives).
#:
#: Where the scene reaches the map's coarse levels (silhouettes reflecting the
#: map's rim: the knot, the torus), Mesa's levels average the texels outside the
#: disk in and the renderer's by design do not, so the two pictures differ
#: there. With the renderer's pyramid built as Mesa's is (a measurement only,
#: not an option), every scene here agreed at 40.6 dB or more: the level of
#: detail itself matches.
TRILINEAR_MIN_PSNR_DB = {
    ("dense_knot", "smooth"): 33.5,  # 34.7
    ("dense_knot", "stripes"): 33.5,  # 34.8
    ("inside_sphere", "smooth"): 54.0,  # 55.3
    ("inside_sphere", "stripes"): 54.0,  # 55.3
    ("near_plane", "smooth"): 38.5,  # 39.7
    ("near_plane", "stripes"): 42.0,  # 43.0
    ("sphere", "smooth"): 52.5,  # 53.8
    ("sphere", "stripes"): 40.0,  # 41.2
    ("torus_nonuniform", "smooth"): 36.0,  # 37.1
    ("torus_nonuniform", "stripes"): 37.0,  # 38.3
}


@pytest.mark.parametrize("name", sorted(SCENES))
@pytest.mark.parametrize("texture", ["smooth", "stripes"])
def test_trilinear_matches_mesa_mipmaps(mesa, name, texture):
    """Mode vertex, filter="trilinear": Mesa's mipmapped picture to ``TRILINEAR_MIN_PSNR_DB``,
    and not farther from it than our bilinear picture is, less 1 dB (bilinear is 11-29 dB
    from it where the scene minifies the map: the level of detail is really used)."""
    s = SCENES[name]
    env = s.envmap if texture == "smooth" else stripes()
    bg = render_scenes.BACKGROUND
    theirs = mesa_gl.render_sphere_mapped(
        s.vertices, s.normals, s.triangles, env, s.modelview, s.projection, s.size, background=bg,
        filter="trilinear",
    )
    ours = spheremap.render(s.vertices, s.normals, s.triangles, env, background=bg, filter="trilinear", **s.kwargs())
    bilinear = spheremap.render(s.vertices, s.normals, s.triangles, env, background=bg, filter="bilinear",
                                **s.kwargs())
    agreement, psnr = compare(ours, theirs, bg)
    _, psnr_bilinear = compare(bilinear, theirs, bg)
    print(f"\n{name} ({texture}): trilinear against Mesa's mipmaps {psnr:.1f} dB (bilinear {psnr_bilinear:.1f} dB)")
    assert agreement >= MIN_COVERAGE
    assert psnr >= TRILINEAR_MIN_PSNR_DB[(name, texture)]
    assert psnr >= psnr_bilinear - 1.0
