"""spheremap.render: per-pixel mode, texture filters, supersampling, material.

Texture lookups are tested directly through ``_core.sample_envmap``, which
samples the way the renderer does; per-pixel mode is held to a ray-traced
reference of a perfect mirror sphere.
"""

from __future__ import annotations

import os
import sys

import numpy as np
import pytest

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import render_scenes as rs  # noqa: E402

spheremap = pytest.importorskip("spheremap")
from spheremap import _core  # noqa: E402


def sample(env, st, filter="bilinear"):
    return _core.sample_envmap(env, np.ascontiguousarray(st, np.float32).reshape(-1, 2), filter)


def checker(size=8):
    """Texel (i, j) (column i, GL row j from the bottom) holds (10 i, 10 j, 7) in image convention."""
    env = np.zeros((size, size, 3), np.uint8)
    for j in range(size):
        for i in range(size):
            env[size - 1 - j, i] = (10 * i, 10 * j, 7)
    return env


# ---------------------------------------------------------------------------
# Texel centres (GL's convention) and clamping


def test_bilinear_at_texel_centres_is_the_texel():
    env = checker()
    ij = [(3, 3), (4, 2), (2, 5), (4, 4)]  # all inside the disk
    st = [((i + 0.5) / 8, (j + 0.5) / 8) for i, j in ij]
    got = sample(env, st)
    np.testing.assert_allclose(got, [[10 * i, 10 * j, 7] for i, j in ij], atol=1e-3)


def test_bilinear_between_centres_is_linear():
    env = checker()
    # Halfway between the centres of texels 3 and 4 in s, a quarter of the way from 2 to 3 in t.
    got = sample(env, [(4.0 / 8, 2.75 / 8)])[0]
    np.testing.assert_allclose(got, [35.0, 22.5, 7.0], atol=1e-3)


def test_nearest_takes_the_texel_containing_the_point():
    env = checker()
    for s_, i in [(3.01 / 8, 3), (3.99 / 8, 3), (4.0 / 8, 4), (4.5 / 8, 4)]:
        got = sample(env, [(s_, 4.2 / 8)], "nearest")[0]
        np.testing.assert_array_equal(got, [10 * i, 40, 7])


def test_texels_outside_the_disk_never_bleed_in():
    size = 16
    env = np.zeros((size, size, 3), np.uint8)
    t = (np.arange(size) + 0.5) / size
    y, x = np.meshgrid(t, t, indexing="ij")
    inside = (2 * x - 1) ** 2 + (2 * y - 1) ** 2 <= 1
    env[inside] = (0, 200, 0)
    env[~inside] = (255, 0, 0)  # must never show
    rng = np.random.default_rng(0)
    # Points all over the disk, many within a texel of the rim, and some beyond it.
    radius = np.concatenate([rng.uniform(0, 0.5, 500), rng.uniform(0.45, 0.5, 500), rng.uniform(0.5, 0.6, 100)])
    angle = rng.uniform(0, 2 * np.pi, radius.size)
    st = 0.5 + radius[:, None] * np.c_[np.cos(angle), np.sin(angle)]
    for f in ("bilinear", "nearest"):
        got = sample(env, st, f)
        assert got[:, 0].max() == 0.0, f
        np.testing.assert_allclose(got[:, 1], 200.0, rtol=1e-5)
    # NaN samples fall back to the centre of the map.
    assert sample(env, [(np.nan, np.nan)])[0].tolist() == [0.0, 200.0, 0.0]


def test_float_and_rgba_maps_match_uint8():
    env = rs.sphere_map(32)
    st = np.random.default_rng(1).uniform(0.2, 0.8, (50, 2))
    ref = sample(env, st)
    np.testing.assert_allclose(sample(env.astype(np.float32) / 255, st), ref, atol=1e-3)
    rgba = np.dstack([env, np.full(env.shape[:2], 9, np.uint8)])
    np.testing.assert_array_equal(sample(rgba, st), ref)


# ---------------------------------------------------------------------------
# Per-pixel mode: the reflection of the interpolated position and normal


def pixel_rays(projection, size):
    """Unit eye-space view directions through the pixel centres, (h, w, 3), GL rows (bottom first)."""
    w, h = size
    px, py = np.meshgrid(np.arange(w) + 0.5, np.arange(h) + 0.5)
    ndc = np.stack([2 * px / w - 1, 2 * py / h - 1, np.zeros_like(px), np.ones_like(px)], -1)
    eye = ndc @ np.linalg.inv(projection).T
    d = eye[..., :3] / eye[..., 3:]
    return d / np.linalg.norm(d, axis=-1, keepdims=True)


def reference_colour(env, p, n):
    """GL_SPHERE_MAP of eye-space points p and normals n (..., 3), sampled like the renderer, rounded."""
    u = p / np.linalg.norm(p, axis=-1, keepdims=True)
    n = n / np.linalg.norm(n, axis=-1, keepdims=True)
    r = u - 2 * np.sum(n * u, -1, keepdims=True) * n
    m = 2 * np.sqrt(r[..., 0] ** 2 + r[..., 1] ** 2 + (r[..., 2] + 1) ** 2)
    st = r[..., :2] / m[..., None] + 0.5
    c = sample(env, st.reshape(-1, 2)).reshape(p.shape)
    return np.floor(c + 0.5).astype(np.uint8)


def test_pixel_mode_is_the_exact_planar_mirror():
    """A flat mirror: per pixel is exact (within a rounding), per vertex is not."""
    from test_render_mesa import stripes

    env, size = stripes(256), (64, 64)
    proj = rs.perspective(60, 1, 0.5, 10)
    normal = np.array([-0.5, 0.0, 1.0]) / np.sqrt(1.25)
    v = np.array([[-4, -4, -5], [4, -4, -1], [4, 4, -1], [-4, 4, -5]], np.float32)
    n = np.tile(normal.astype(np.float32), (4, 1))
    tri = [[0, 1, 2], [0, 2, 3]]
    d = pixel_rays(proj, size)
    # Ray-plane intersection with the plane through (0, 0, -3).
    p = d * (np.array([0, 0, -3.0]) @ normal / (d @ normal))[..., None]
    exact = reference_colour(env, p, np.broadcast_to(normal, p.shape))[::-1]
    err = {}
    for mode in ("vertex", "pixel"):
        img = spheremap.render(v, n, tri, env, modelview=np.eye(4), projection=proj, size=size, mode=mode)
        err[mode] = np.abs(img.astype(int) - exact).max()
    assert err["pixel"] <= 1
    assert err["vertex"] > 50


def test_pixel_mode_interpolates_position_and_normal_perspective_correctly():
    """One triangle with three different normals, against barycentric interpolation in numpy."""
    env, size = rs.sphere_map(128), (48, 48)
    proj = rs.perspective(60, 1, 0.5, 10)
    v = np.array([[-2.0, -1.5, -3.0], [2.5, -1.0, -5.0], [0.0, 2.0, -2.5]])
    n = np.array([[0.9, -0.2, 0.4], [-0.3, -0.6, 0.7], [0.1, 0.8, 0.6]])
    img = spheremap.render(v, n, [[0, 1, 2]], env, modelview=np.eye(4), projection=proj, size=size,
                           mode="pixel")[::-1]
    d = pixel_rays(proj, size)
    # The point where each ray meets the triangle's plane, and its barycentric coordinates.
    normal = np.cross(v[1] - v[0], v[2] - v[0])
    p = d * ((v[0] @ normal) / (d @ normal))[..., None]
    area = np.linalg.norm(normal)
    lam = [np.cross(v[(i + 2) % 3] - v[(i + 1) % 3], p - v[(i + 1) % 3]) @ normal / area**2 for i in range(3)]
    covered = img.any(-1)
    inside = (lam[0] > 1e-3) & (lam[1] > 1e-3) & (lam[2] > 1e-3)
    assert (covered[inside]).all()
    # Vertex normals are made unit length (GL_NORMALIZE) before they are interpolated.
    unit = n / np.linalg.norm(n, axis=1, keepdims=True)
    n_pix = sum(lam[i][..., None] * unit[i] for i in range(3))
    want = reference_colour(env, p, n_pix)
    assert np.abs(img[inside].astype(int) - want[inside]).max() <= 1


def psnr(a, b, mask):
    mse = np.mean((a.astype(float)[mask] - b.astype(float)[mask]) ** 2)
    return 10 * np.log10(255**2 / max(mse, 1e-12))


def test_pixel_and_vertex_modes_agree_on_a_fine_mesh_away_from_the_rim():
    s = rs.scenes((128, 128))["sphere"]
    v, n, t = rs.uv_sphere(96, 128)
    a = spheremap.render(v, n, t, s.envmap, modelview=s.modelview, projection=s.projection, size=(128, 128))
    b = spheremap.render(v, n, t, s.envmap, modelview=s.modelview, projection=s.projection, size=(128, 128),
                         mode="pixel")
    assert np.array_equal(a.any(-1), b.any(-1))  # the same coverage
    cov = a.any(-1)
    inner = cov & np.roll(cov, 6, 0) & np.roll(cov, -6, 0) & np.roll(cov, 6, 1) & np.roll(cov, -6, 1)
    assert psnr(a, b, inner) > 40


# ---------------------------------------------------------------------------
# Supersampling, culling, material


def test_supersampling_is_the_box_filtered_larger_image():
    s = rs.scenes((48, 40))["torus_nonuniform"]
    kw = dict(modelview=s.modelview, projection=s.projection)
    for k in (2, 3):
        small, depth = spheremap.render(s.vertices, s.normals, s.triangles, s.envmap, size=(48, 40),
                                        supersample=k, return_depth=True, background=(9, 9, 9), **kw)
        big, big_depth = spheremap.render(s.vertices, s.normals, s.triangles, s.envmap, size=(48 * k, 40 * k),
                                          return_depth=True, background=(9, 9, 9), **kw)
        blocks = big.astype(np.uint32).reshape(40, k, 48, k, 3).sum(axis=(1, 3))
        np.testing.assert_array_equal(small, (blocks + k * k // 2) // (k * k))
        np.testing.assert_array_equal(depth, big_depth.reshape(40, k, 48, k).min(axis=(1, 3)))


def test_supersampling_antialiases_edges():
    s = rs.scenes((64, 64))["sphere"]
    hard = spheremap.render(s.vertices, s.normals, s.triangles, np.full((4, 4, 3), 255, np.uint8),
                            size=(64, 64), modelview=s.modelview, projection=s.projection)
    soft = spheremap.render(s.vertices, s.normals, s.triangles, np.full((4, 4, 3), 255, np.uint8),
                            size=(64, 64), modelview=s.modelview, projection=s.projection, supersample=4)
    assert set(np.unique(hard)) == {0, 255}
    assert len(np.unique(soft)) > 10  # partial coverage along the silhouette


def test_material_mixes_base_colour_diffuse_and_reflection():
    v = np.array([[-1, -1, -2], [1, -1, -2], [1, 1, -2], [-1, 1, -2]], np.float32)
    n = np.tile(np.float32([0, 0, 1]), (4, 1))
    t = [[0, 1, 2], [0, 2, 3]]
    env = np.full((8, 8, 3), 200, np.uint8)
    kw = dict(modelview=np.eye(4), projection=rs.perspective(60, 1, 0.5, 10), size=(16, 16))
    M = spheremap.Material
    for mode in ("vertex", "pixel"):
        plain = spheremap.render(v, n, t, env, mode=mode, **kw)
        mirror = spheremap.render(v, n, t, env, mode=mode, material=M(reflectivity=1.0), **kw)
        assert np.array_equal(plain, mirror)
        # Facing the light, no ambient: the base colour at full strength.
        lit = spheremap.render(v, n, t, env, mode=mode, material=M(color=(1.0, 0.5, 0.0), reflectivity=0.0,
                                                                   light=(0, 0, 3), ambient=0.0), **kw)
        assert lit[8, 8].tolist() == [255, 128, 0]
        # Light from behind: only the ambient part; half reflective: halfway to the map.
        dark = spheremap.render(v, n, t, env, mode=mode, material=M(color=(1.0, 1.0, 1.0), reflectivity=0.5,
                                                                    light=(0, 0, -1), ambient=0.2), **kw)
        assert dark[8, 8].tolist() == [round(0.5 * 200 + 0.5 * 255 * 0.2)] * 3
        # At 60 degrees to the light: cos = 1/2.
        side = spheremap.render(v, n, t, env, mode=mode, material=M(color=(1.0, 1.0, 1.0), reflectivity=0.0,
                                                                    light=(np.sqrt(3), 0, 1), ambient=0.0), **kw)
        assert side[8, 8].tolist() == [128, 128, 128]
