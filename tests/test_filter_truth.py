"""The box-filtered truth the texture filters are judged by, and today's filters held to it (issue 22).

The truth (``analytic_scenes.box_truth``) is a numpy ray caster: k x k
rays per pixel into a closed-form surface, float64, exact normals,
GL_SPHERE_MAP, GL_LINEAR in the 8-bit sky map, averaged. It is checked
here on its own terms (its sampler against the renderer's, its geometry
against the sphere's closed-form silhouette, its convergence in k, a brute
15x15 on chosen pixels), and then each filter of ``BOUNDS`` is held to a
PSNR bound against it. Nothing is compared with the renderer's own
supersampled output.

To hold a new filter, add its rows to ``BOUNDS``; a filter ``render``
does not accept (yet) is skipped with the reason.
"""

from __future__ import annotations

import functools

import numpy as np
import pytest

import analytic_scenes as an
import spheremap
from spheremap import _core

SIZE = 64
K = 9


def _small_cases():
    sphere = an.Case("sphere", an._sphere(96, 192), an._ellipsoid((1, 1, 1)), (0.0, 0.6, 3.2))
    torus = an.Case("torus", an._torus_mesh(192, 96), an._torus(1.0, 0.4), (0.0, 1.0, 3.9))
    return {c.name: c for c in (sphere, torus)}


CASES = _small_cases()


@functools.lru_cache(maxsize=None)
def env() -> np.ndarray:
    return an.sky_map_u8(512)


@functools.lru_cache(maxsize=None)
def truth(name: str, k: int = K):
    case = CASES[name]
    return an.box_truth(case.surface, case.modelview, case.projection(SIZE), SIZE, env(), k)


@functools.lru_cache(maxsize=None)
def mesh(name: str):
    return spheremap.PreparedMesh(*CASES[name].mesh())


def draw(name: str, **options) -> np.ndarray:
    case = CASES[name]
    return spheremap.render(mesh(name), env(), modelview=case.modelview, projection=case.projection(SIZE),
                            size=SIZE, **options)


# ---------------------------------------------------------------------------
# The truth itself


def test_sampler_agrees_with_the_renderers():
    """The numpy GL_LINEAR (float64) is the renderer's (float32) to 0.05 of 255, rim and beyond included."""
    rng = np.random.default_rng(22)
    radius = np.concatenate([rng.uniform(0, 0.5, 20000), 0.5 - rng.uniform(0, 0.004, 20000),
                             0.5 + rng.uniform(0, 0.01, 2000)])
    angle = rng.uniform(0, 2 * np.pi, len(radius))
    st = np.stack([0.5 + radius * np.cos(angle), 0.5 + radius * np.sin(angle)], -1).astype(np.float32)
    theirs = _core.sample_envmap(env(), st, "bilinear")
    ours = an.sample_bilinear(env(), st[:, 0].astype(np.float64), st[:, 1].astype(np.float64))
    assert np.max(np.abs(ours - theirs)) < 0.05


def test_sampler_ignores_texels_outside_the_disk():
    """A map whose outside texels are bright: lookups at the rim show none of it."""
    m = np.zeros((32, 32, 3), np.uint8)
    y, x = np.mgrid[0:32, 0:32]
    outside = ((2 * x + 1) / 32 - 1) ** 2 + ((2 * y + 1) / 32 - 1) ** 2 > 1
    m[outside] = 255
    a = np.linspace(0, 2 * np.pi, 500)
    for r in (0.47, 0.499, 0.5, 0.6):
        got = an.sample_bilinear(m, 0.5 + r * np.cos(a), 0.5 + r * np.sin(a))
        assert np.max(got) == 0.0


def test_one_sample_is_the_pixel_centre_truth():
    """k = 1 is analytic_scenes.truth (its own ray setup, the renderer's sampler, rounded to 8 bits).

    Within one level (rounding, and a texel the two 8-bit conversions of the
    float map may round apart), and within 0.3 on average.
    """
    case = an.CASES["torus 32x16, side"]
    img, full, _ = an.box_truth(case.surface, case.modelview, case.projection(SIZE), SIZE, an.sky_map_u8(SIZE), 1)
    want, mask = an.truth("torus 32x16, side", SIZE)
    assert np.array_equal(full, mask)
    assert np.max(np.abs(img[mask] - want[mask])) <= 1.05
    assert np.mean(np.abs(img[mask] - want[mask])) <= 0.3


def test_sphere_silhouette_is_where_the_closed_form_puts_it():
    """The sphere's pixels: all inside its projected disc, and every pixel wholly inside that disc is full."""
    _, full, anyhit = truth("sphere")
    case = CASES["sphere"]
    dist = np.linalg.norm(case.eye)
    # Seen from dist, the unit sphere's silhouette is a cone of half-angle asin(1 / dist) about the view axis.
    radius_px = np.tan(np.arcsin(1 / dist)) / np.tan(np.radians(case.fovy) / 2) * SIZE / 2
    y, x = np.mgrid[0:SIZE, 0:SIZE] + 0.5
    centre_dist = np.hypot(x - SIZE / 2, y - SIZE / 2)
    assert not np.any(anyhit & (centre_dist > radius_px + 0.75))
    assert np.all(full[centre_dist < radius_px - 0.75])
    assert np.all(full <= anyhit)


@pytest.mark.parametrize("name", ["sphere", "torus"])
def test_truth_converges_as_k_grows(name):
    """Mean |difference| over full pixels shrinks from 7->9 to 9->11 samples a side, and is small."""
    images = {k: truth(name, k) for k in (7, 9, 11)}
    mask = images[7][1] & images[9][1] & images[11][1]
    d79 = np.mean(np.abs(images[7][0][mask] - images[9][0][mask]))
    d911 = np.mean(np.abs(images[9][0][mask] - images[11][0][mask]))
    assert d911 < d79
    assert d911 < 0.5  # measured 0.08 (sphere), 0.17 (torus)


def test_truth_agrees_with_a_brute_15x15_where_it_is_hardest():
    """At the 40 full pixels where 9x9 and 5x5 differ most (where the map aliases), 9x9 is within
    ``BRUTE_RMS_BOUND`` (RMS, 0..255) of a brute 15x15, and less than half as far from it as 5x5."""
    case = CASES["sphere"]
    image9, full9, _ = truth("sphere")
    image5, full5, _ = truth("sphere", 5)
    both = full9 & full5
    diff = np.where(both, np.abs(image9 - image5).max(axis=-1), -1)
    order = np.argsort(diff.ravel())[::-1][:40]
    rows, cols = np.unravel_index(order, diff.shape)
    pixels = np.stack([cols, rows], -1)
    brute, full, _ = an.box_truth(case.surface, case.modelview, case.projection(SIZE), SIZE, env(), 15,
                                  pixels=pixels)
    assert np.all(full)
    err9 = np.sqrt(np.mean((image9[rows, cols] - brute) ** 2))
    err5 = np.sqrt(np.mean((image5[rows, cols] - brute) ** 2))
    assert err9 < 0.5 * err5
    assert err9 < BRUTE_RMS_BOUND


# ---------------------------------------------------------------------------
# The filters held to it

#: (scene, mode, filter, supersample) -> the least PSNR in dB against the
#: 9x9 truth at 64², about 1 dB under the value measured (in the comment,
#: avx2, 2026-12-21). Renders are deterministic; the margin is for other
#: instruction sets' rounding and small changes elsewhere in the renderer.
#: The truth itself is good to about 54-62 dB here (9x9 against 11x11), so
#: bounds above 50 dB would measure the truth, not the filter.
BOUNDS = {
    ("sphere", "vertex", "bilinear", 1): 25.0,  # 26.06
    ("sphere", "vertex", "bilinear", 2): 34.8,  # 35.84
    ("sphere", "vertex", "bilinear", 4): 49.0,  # 50.00
    ("sphere", "pixel", "bilinear", 1): 25.0,  # 26.03
    ("sphere", "pixel", "bilinear", 2): 34.8,  # 35.83
    ("sphere", "pixel", "bilinear", 4): 49.0,  # 49.99
    ("torus", "vertex", "bilinear", 1): 22.6,  # 23.61
    ("torus", "vertex", "bilinear", 2): 30.4,  # 31.41
    ("torus", "vertex", "bilinear", 4): 38.9,  # 39.93
    ("torus", "pixel", "bilinear", 1): 22.6,  # 23.61
    ("torus", "pixel", "bilinear", 2): 30.4,  # 31.44
    ("torus", "pixel", "bilinear", 4): 38.8,  # 39.86
    ("sphere", "vertex", "nearest", 1): 24.3,  # 25.33
    ("torus", "pixel", "nearest", 1): 22.0,  # 23.09
    ("sphere", "vertex", "trilinear", 1): 30.9,  # 31.92
    ("sphere", "pixel", "trilinear", 1): 30.8,  # 31.88
    ("torus", "vertex", "trilinear", 1): 25.6,  # 26.67
    ("torus", "pixel", "trilinear", 1): 25.6,  # 26.67
    ("sphere", "vertex", "anisotropic", 1): 40.2,  # 41.23
    ("sphere", "pixel", "anisotropic", 1): 40.1,  # 41.10
    ("torus", "vertex", "anisotropic", 1): 39.3,  # 40.37
    ("torus", "pixel", "anisotropic", 1): 39.1,  # 40.14
    ("sphere", "pixel", "trilinear", 2): 39.3,  # 40.33
    ("torus", "pixel", "trilinear", 2): 30.9,  # 31.94
    ("sphere", "pixel", "anisotropic", 2): 46.6,  # 47.69
    ("torus", "pixel", "anisotropic", 2): 47.2,  # 48.21
}
#: RMS (0..255) of 9x9 against a brute 15x15 at the 40 hardest pixels: measured 0.59.
BRUTE_RMS_BOUND = 1.0


def _accepted(name: str) -> bool:
    try:
        draw("sphere", filter=name, mode="vertex")
    except ValueError:
        return False
    return True


@pytest.mark.parametrize("key", sorted(BOUNDS), ids=lambda k: "-".join(map(str, k)))
def test_filter_psnr_bound(key):
    scene, mode, filt, supersample = key
    if not _accepted(filt):
        pytest.skip(f"render() does not accept filter={filt!r} yet")
    want, full, _ = truth(scene)
    got = an.psnr_against(draw(scene, mode=mode, filter=filt, supersample=supersample), want, full)
    assert got >= BOUNDS[key], f"{key}: {got:.2f} dB, bound {BOUNDS[key]} dB"


def test_the_truth_sees_aliasing():
    """4x4 supersampling beats one bilinear tap by at least 6 dB on both scenes: the truth is not a blur of one tap."""
    for scene in CASES:
        want, full, _ = truth(scene)
        one = an.psnr_against(draw(scene, mode="pixel"), want, full)
        many = an.psnr_against(draw(scene, mode="pixel", supersample=4), want, full)
        assert many >= one + 6, (scene, one, many)


# ---------------------------------------------------------------------------
# Mesa's mipmapped and anisotropic contenders


@pytest.fixture(scope="module")
def mesa():
    import os

    import mesa_gl

    ok, why = mesa_gl.available()
    if not ok:
        if os.environ.get("CI", "").strip().lower() in ("1", "true", "yes"):
            pytest.fail(f"Mesa OpenGL is unavailable: {why} (CI is set)", pytrace=False)
        pytest.skip(f"Mesa OpenGL is unavailable: {why}")
    return mesa_gl


def test_mesa_honours_mipmaps_and_anisotropy(mesa):
    """llvmpipe's trilinear and 16x anisotropic pictures differ from its bilinear one and are nearer the truth.

    Sphere at 64², measured: 26.1 dB bilinear, 31.9 trilinear, 28.0
    trilinear + 16x (on a sphere llvmpipe's anisotropy loses to its
    trilinear). A kept texture draws the same pictures.
    """
    case = CASES["sphere"]
    v, n, t = case.mesh()
    want, full, _ = truth("sphere")

    def draw_mesa(**options):
        return mesa.render_sphere_mapped(v, n, t, env(), case.modelview, case.projection(SIZE), SIZE, **options)

    bilinear = draw_mesa()
    trilinear = draw_mesa(filter="trilinear")
    aniso = draw_mesa(filter="trilinear", max_anisotropy=16)
    assert mesa.max_anisotropy_limit() >= 16
    assert np.mean(np.any(bilinear != trilinear, -1)[full]) > 0.2
    assert np.mean(np.any(aniso != trilinear, -1)[full]) > 0.1
    psnr = {name: an.psnr_against(image, want, full)
            for name, image in (("bilinear", bilinear), ("trilinear", trilinear), ("aniso", aniso))}
    assert psnr["trilinear"] > psnr["bilinear"] + 3, psnr
    assert psnr["aniso"] > psnr["bilinear"] + 1, psnr
    for options, image in ((dict(filter="trilinear"), trilinear), (dict(filter="trilinear", max_anisotropy=16), aniso)):
        first = draw_mesa(keep_texture=True, **options)
        assert np.array_equal(first, image)
        assert np.array_equal(draw_mesa(keep_texture=True, **options), image)
    with pytest.raises(ValueError, match="filter"):
        draw_mesa(filter="anisotropic")
    with pytest.raises(ValueError, match="max_anisotropy"):
        draw_mesa(max_anisotropy=0.5)


# ---------------------------------------------------------------------------
# The knot's tube (benches/filter_truth.py), which judges turntable flicker


def test_knot_tube_is_the_built_in_knot():
    """The tube caster's curve is knot_mesh's (every vertex ``tube`` from it), and at 3x3 rays a pixel its
    picture matches a fine knot mesh drawn per pixel with 3x3 supersampling (the same sample positions):
    the same pixels covered, and 45 dB or better where wholly covered (measured 55.7 dB at 96²)."""
    import sys
    from pathlib import Path

    sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "benches"))
    import filter_truth as ft

    knot = spheremap.knot_mesh(segments=96, sides=8)
    ts = np.linspace(0, 2 * np.pi, 8192, endpoint=False)
    curve, _, _ = ft.knot_curve(ts)
    v = knot.vertices.astype(np.float64)
    dist = np.min(np.linalg.norm(v[:, None, :] - curve[None, :, :], axis=-1), axis=1)
    assert np.allclose(dist, 0.14, atol=2e-4)

    tt = ft.Turntable(size=48, frames=4, k=3, segments=1024, sides=96)
    (mv, pr), env_map = tt.views()[1], tt.sphere_map()
    image, full, anyhit = an.box_truth(ft.knot_cast(), mv, pr, tt.size, env_map, tt.k)
    fine = tt.mesh()
    drawn = spheremap.render(*fine, env_map, modelview=mv, projection=pr, size=tt.size, mode="pixel", supersample=3)
    covered = drawn.any(axis=-1)
    assert full.sum() > 300
    assert not np.any(full & ~covered) and not np.any(covered & ~anyhit)
    assert an.psnr_against(drawn, image, full) >= 45


def test_flicker_is_the_change_of_the_error_between_frames():
    """bench_filter's flicker: 0 for an error that stays, its size for one that comes and goes, masks obeyed."""
    import sys
    from pathlib import Path

    sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "benches"))
    import filter_truth as ft

    truths = np.full((4, 8, 8, 3), 100.0)
    masks = np.ones((4, 8, 8), bool)
    steady = [np.full((8, 8, 3), 110, np.uint8)] * 4
    assert ft.flicker(steady, truths, masks) == 0.0
    blinking = [np.full((8, 8, 3), 100 + 10 * (f % 2), np.uint8) for f in range(4)]
    assert ft.flicker(blinking, truths, masks) == 10.0
    masks[:, :, 4:] = False
    blinking[1][:, 4:] = 0  # outside the masks: not counted
    assert ft.flicker(blinking, truths, masks) == 10.0
