"""spheremap.render: rasterization rules, depth, clipping, robustness.

The comparison with Mesa is in test_render_mesa.py; these tests hold the
renderer to the rules themselves. Coverage is counted with
``_core.render_coverage`` (every triangle adds 1 to each pixel it covers,
no depth test), which runs the same setup and edge tests as ``render``.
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

W, H = 64, 48


def ortho(width=W, height=H):
    """Window coordinates as object coordinates: x, y in pixels, z in [-1, 1] -> depth [0, 1]."""
    m = np.diag([2.0 / width, 2.0 / height, -1.0, 1.0])
    m[0, 3] = m[1, 3] = -1.0
    return m


def coverage(v, tri, size=(W, H), proj=None, cull=False, supersample=1):
    v = np.ascontiguousarray(v, np.float32)
    tri = np.ascontiguousarray(tri, np.int64)
    proj = ortho(*size) if proj is None else proj
    return _core.render_coverage(v, tri, np.eye(4), np.ascontiguousarray(proj, np.float64),
                                 size[0], size[1], cull, supersample)


def flat_env(color=(200, 100, 50), size=8):
    env = np.empty((size, size, 3), np.uint8)
    env[...] = color
    return env


def draw(v, tri, size=(W, H), **kw):
    v = np.asarray(v, np.float32)
    n = np.tile(np.float32([0, 0, 1]), (len(v), 1))
    kw.setdefault("modelview", np.eye(4))
    kw.setdefault("projection", ortho(*size))
    env = kw.pop("envmap", flat_env())
    return spheremap.render(v, n, tri, env, size=size, **kw)


# ---------------------------------------------------------------------------
# Fill rule


def jittered_grid(rng, x0, y0, x1, y1, nx, ny, jitter):
    """A tessellated quad whose interior vertices are moved at random (sub-pixel positions)."""
    xs = np.linspace(x0, x1, nx + 1)
    ys = np.linspace(y0, y1, ny + 1)
    yy, xx = np.meshgrid(ys, xs, indexing="ij")
    inner = (slice(1, -1), slice(1, -1))
    xx[inner] += rng.uniform(-jitter, jitter, xx[inner].shape)
    yy[inner] += rng.uniform(-jitter, jitter, yy[inner].shape)
    v = np.stack([xx, yy, np.zeros_like(xx)], -1).reshape(-1, 3)
    r, c = np.meshgrid(np.arange(ny), np.arange(nx), indexing="ij")
    a = r * (nx + 1) + c
    t = np.concatenate([np.stack([a, a + 1, a + nx + 2], -1), np.stack([a, a + nx + 2, a + nx + 1], -1)])
    return v, t.reshape(-1, 3)


@pytest.mark.parametrize("seed", range(4))
def test_tessellated_quad_covers_each_pixel_once(seed):
    """Shared edges: no pixel drawn twice, none missed, same pixels as the two-triangle quad."""
    rng = np.random.default_rng(seed)
    x0, y0, x1, y1 = rng.uniform(2, 10), rng.uniform(2, 8), rng.uniform(50, 62), rng.uniform(38, 46)
    v, t = jittered_grid(rng, x0, y0, x1, y1, 9, 7, jitter=2.0)
    if seed % 2:
        t = t[:, ::-1]  # clockwise: the rule must not depend on winding
    many = coverage(v, t)
    corners = np.array([[x0, y0, 0], [x1, y0, 0], [x1, y1, 0], [x0, y1, 0]])
    two = coverage(corners, [[0, 1, 2], [0, 2, 3]])
    assert many.max() == 1, "a pixel covered twice"
    assert np.array_equal(many, two), "the tessellation covers other pixels than the quad"
    assert two.sum() > 1000


def test_fan_on_pixel_centres_covers_each_pixel_once():
    """Edges through pixel centres at many slopes, including horizontal and vertical ones."""
    cx, cy = 32.5, 24.5
    ring = [(cx + dx, cy + dy) for dx, dy in
            [(20, 0), (20, 10), (20, 20), (10, 20), (0, 20), (-7, 20), (-20, 20), (-20, 3),
             (-20, 0), (-20, -20), (-3, -20), (0, -20), (11, -20), (20, -20), (20, -9)]]
    v = np.array([(cx, cy)] + ring)
    v = np.c_[v, np.zeros(len(v))]
    k = len(ring)
    t = np.array([[0, 1 + i, 1 + (i + 1) % k] for i in range(k)])
    many = coverage(v, t)
    assert many.max() == 1
    # The ring is a square (with extra points on its sides): a fan from one of
    # its corners covers the same pixels, through other shared edges.
    other = coverage(v, [[1, 1 + i, 2 + i] for i in range(1, k - 1)])
    assert other.max() == 1
    assert np.array_equal(many, other)
    assert many.sum() == 40 * 40


def test_fill_rule_with_supersampling_and_perspective():
    rng = np.random.default_rng(7)
    v, t = jittered_grid(rng, -1, -1, 1, 1, 12, 12, jitter=0.05)
    v[:, 2] = 0.15 * np.sin(2 * v[:, 0]) * np.cos(2 * v[:, 1])  # gentle: no fold seen from the camera
    v = v.astype(np.float32)
    proj = rs.perspective(50, W / H, 0.5, 10) @ rs.look_at((0.2, -0.4, 2.5), (0, 0, 0))
    for k in (1, 3):
        many = coverage(v, t, proj=proj, supersample=k)
        assert many.shape == (H * k, W * k)
        assert many.max() == 1


def test_top_left_rule_owns_shared_edges():
    """Two triangles of a square with edges on pixel centres: exactly one owns each edge pixel."""
    v = [[10.5, 10.5, 0], [20.5, 10.5, 0], [20.5, 20.5, 0], [10.5, 20.5, 0]]
    both = coverage(v, [[0, 1, 2], [0, 2, 3]])
    assert both.max() == 1
    # GL window rows, bottom up: rows 10..19 and columns 10..19 of the 11 x 11 centres on the square.
    rows, cols = np.nonzero(both[::-1])
    assert (rows.min(), rows.max(), cols.min(), cols.max()) == (10, 19, 10, 19)


# ---------------------------------------------------------------------------
# Degenerate, non-finite and culled triangles


def test_degenerate_triangles_are_skipped():
    v = np.array([[5, 5, 0], [30, 5, 0], [30, 30, 0], [17.5, 17.5, 0], [5.2, 5.0, 0]])
    tris = [[0, 0, 1], [0, 1, 1], [2, 2, 2], [0, 3, 2], [0, 4, 1]]  # repeated indices, collinear ones
    assert coverage(v, tris).sum() == 0
    img = draw(v, tris)
    assert (img == 0).all()


def test_nan_and_inf_vertices_drop_only_their_triangles():
    rng = np.random.default_rng(3)
    v, t = jittered_grid(rng, 4, 4, 60, 44, 6, 5, jitter=1.0)
    full = coverage(v, t)
    bad = v.copy()
    bad[9] = [np.nan, 0, 0]
    bad[17] = [np.inf, 3, 0]
    keep = ~np.isin(t, [9, 17]).any(axis=1)
    assert 0 < keep.sum() < len(t)
    assert np.array_equal(coverage(bad, t), coverage(v, t[keep]))
    assert full.sum() > coverage(v, t[keep]).sum()
    # A NaN normal drops its triangles too (their texture coordinates are NaN).
    n = np.tile(np.float32([0, 0, 1]), (len(v), 1))
    n[9] = np.nan
    env = flat_env()
    a = spheremap.render(v, n, t, env, modelview=np.eye(4), projection=ortho(), size=(W, H))
    b = spheremap.render(v, n, t[~np.isin(t, [9]).any(axis=1)], env, modelview=np.eye(4),
                         projection=ortho(), size=(W, H))
    assert np.array_equal(a, b)


def test_cull_drops_clockwise_triangles():
    v = [[5, 5, 0], [40, 5, 0], [20, 40, 0]]
    assert coverage(v, [[0, 1, 2]], cull=True).sum() > 0
    assert coverage(v, [[0, 2, 1]], cull=True).sum() == 0
    assert coverage(v, [[0, 2, 1]], cull=False).sum() > 0


def test_cull_keeps_the_image_of_a_closed_mesh():
    s = rs.scenes((96, 80))["sphere"]
    a = spheremap.render(s.vertices, s.normals, s.triangles, s.envmap, **s.kwargs())
    b = spheremap.render(s.vertices, s.normals, s.triangles, s.envmap, cull=True, **s.kwargs())
    assert np.array_equal(a, b)


# ---------------------------------------------------------------------------
# Depth


def quad(x0, y0, x1, y1, z):
    return [[x0, y0, z], [x1, y0, z], [x1, y1, z], [x0, y1, z]]


def test_nearer_surface_wins_in_either_order():
    v = np.array(quad(5, 5, 40, 40, 0.5) + quad(20, 20, 60, 45, -0.2), np.float32)
    n = np.tile(np.float32([0, 0, 1]), (8, 1))
    red, blue = flat_env((255, 0, 0)), flat_env((0, 0, 255))
    t_far, t_near = np.array([[0, 1, 2], [0, 2, 3]]), np.array([[4, 5, 6], [4, 6, 7]])
    kw = dict(modelview=np.eye(4), projection=ortho(), size=(W, H))
    # Two draws would need two maps; one map with a far quad and a near quad does: depth by order.
    for order in ([t_far, t_near], [t_near, t_far]):
        img, depth = spheremap.render(v, n, np.concatenate(order), red, return_depth=True, **kw)
        # ortho maps z = 0.5 to depth 0.25 and z = -0.2 to 0.6: the z = 0.5 quad is nearer.
        assert depth[H - 1 - 30, 30] == pytest.approx(0.25)
        assert depth[H - 1 - 10, 10] == pytest.approx(0.25)
        assert depth[H - 1 - 30, 50] == pytest.approx(0.6)
        assert depth[0, 0] == 1.0
    del blue


def test_equal_depth_first_drawn_wins():
    v = np.array(quad(5, 5, 40, 40, 0.0), np.float32)
    n = np.array([[0, 0, 1]] * 4, np.float32)
    env = rs.sphere_map(32)
    # Same quad twice, the second with different normals (a different colour): GL_LESS keeps the first.
    v2 = np.concatenate([v, v])
    n2 = np.concatenate([n, np.array([[0.6, 0, 0.8]] * 4, np.float32)])
    t = np.array([[0, 1, 2], [0, 2, 3], [4, 5, 6], [4, 6, 7]])
    kw = dict(modelview=np.eye(4), projection=ortho(), size=(W, H))
    first = spheremap.render(v, n, t[:2], env, **kw)
    both = spheremap.render(v2, n2, t, env, **kw)
    assert np.array_equal(first, both)


def test_depth_buffer_is_window_depth():
    near, far, d = 1.0, 10.0, 4.0
    proj = rs.frustum(-1, 1, -1, 1, near, far)
    v = np.array(quad(-5, -5, 5, 5, -d), np.float32)
    n = np.array([[0, 0, 1]] * 4, np.float32)
    _, depth = spheremap.render(v, n, [[0, 1, 2], [0, 2, 3]], flat_env(), modelview=np.eye(4),
                                projection=proj, size=(32, 32), return_depth=True)
    z_ndc = (far + near) / (far - near) - 2 * far * near / ((far - near) * d)
    assert depth.dtype == np.float32 and depth.shape == (32, 32)
    np.testing.assert_allclose(depth, 0.5 * z_ndc + 0.5, rtol=1e-6)


# ---------------------------------------------------------------------------
# Clipping


def test_triangles_behind_the_eye_draw_nothing():
    proj = rs.perspective(60, 1, 0.1, 100)
    v = np.array([[-1, -1, 2], [1, -1, 2], [0, 1, 3]], np.float32)  # z > 0: behind the eye
    assert coverage(v, [[0, 1, 2]], size=(32, 32), proj=proj).sum() == 0


def test_near_plane_clipping_keeps_only_the_part_in_front():
    """A floor from behind the eye to far ahead covers exactly the rows below the horizon."""
    proj = rs.perspective(60, W / H, 0.1, 1000)
    v = np.array([[-500, -1, 5], [500, -1, 5], [500, -1, -500], [-500, -1, -500]], np.float32)
    t = [[0, 1, 2], [0, 2, 3]]
    c = coverage(v, t, proj=proj)
    assert c.max() == 1
    rows = c.any(axis=1)
    # Below the horizon (the lower half of the image, image row 0 at the top), nothing above.
    assert rows[H // 2 + 1:].all() and not rows[: H // 2 - 1].any()
    # Each triangle of the split floor crosses the near plane; the seam between them stays closed.
    assert (c[H // 2 + 2:] == 1).all()


def test_giant_triangles_are_clipped_to_the_guard_band():
    """Vertices far outside the window (and far outside the fixed-point range) still cover it exactly."""
    for big in (1e4, 1e7, 1e12):
        v = [[-big, -big, 0], [big, -big, 0], [0, big, 0]]
        c = coverage(v, [[0, 1, 2]])
        assert (c == 1).all(), big


# ---------------------------------------------------------------------------
# Bad input


def good_args():
    v = np.array([[0, 0, -3], [1, 0, -3], [0, 1, -3]], np.float32)
    n = np.array([[0, 0, 1]] * 3, np.float32)
    return dict(vertices=v, normals=n, triangles=np.array([[0, 1, 2]]), envmap=flat_env(),
                modelview=np.eye(4), projection=rs.perspective(60, 1, 0.5, 10), size=(16, 16))


def call(**changes):
    kw = good_args()
    kw.update(changes)
    return spheremap.render(kw.pop("vertices"), kw.pop("normals"), kw.pop("triangles"), kw.pop("envmap"), **kw)


def test_good_args_render():
    assert call().shape == (16, 16, 3)


@pytest.mark.parametrize("tri, where", [([[0, 1, 2], [0, 1, 3]], "triangle 1"),
                                        ([[0, 1, 2], [2, 1, 0], [0, -1, 2]], "triangle 2"),
                                        ([[7, 1, 2]], "triangle 0")])
def test_out_of_range_indices_raise_index_error_naming_the_triangle(tri, where):
    with pytest.raises(IndexError, match=where):
        call(triangles=np.array(tri))


@pytest.mark.parametrize("bad", [[(250_000, 1, 7), (280_000, 0, -1)], [(3, 2, 9), (250_000, 1, 7)],
                                 [(299_999, 2, 3)]])
def test_a_large_mesh_names_its_first_bad_triangle(bad):
    # Over 2^19 indices: checked in blocks over the thread pool, the first
    # bad one still the one named.
    tri = np.tile(np.array([0, 1, 2]), (300_000, 1))
    for t, k, value in bad:
        tri[t, k] = value
    t, _, value = bad[0]
    with pytest.raises(IndexError, match=f"triangle {t} has vertex index {value},"):
        call(triangles=tri)
    kw = good_args()
    with pytest.raises(IndexError, match=f"triangle {t} has vertex index {value},"):
        spheremap.PreparedMesh(kw["vertices"], kw["normals"], tri)


def test_huge_unsigned_indices_raise_index_error():
    with pytest.raises(IndexError, match="triangle 0"):
        call(triangles=np.array([[0, 1, 2**63 + 5]], np.uint64))


@pytest.mark.parametrize("tri, exc", [(np.array([[0.0, 1.0, 2.0]]), TypeError),
                                      (np.array([[True, False, True]]), TypeError),
                                      (np.array([0, 1, 2]), ValueError),
                                      (np.array([[0, 1, 2, 0]]), ValueError)])
def test_bad_index_arrays(tri, exc):
    with pytest.raises(exc, match="triangles"):
        call(triangles=tri)


@pytest.mark.parametrize("env, exc", [(np.zeros((0, 4, 3), np.uint8), ValueError),
                                      (np.zeros((4, 0, 3), np.uint8), ValueError),
                                      (np.zeros((4, 4), np.uint8), ValueError),
                                      (np.zeros((4, 4, 2), np.uint8), ValueError),
                                      (np.zeros((4, 4, 3), np.complex64), TypeError),
                                      (np.full((4, 4, 3), np.nan, np.float32), ValueError)])
def test_bad_textures(env, exc):
    with pytest.raises(exc, match="envmap"):
        call(envmap=env)


@pytest.mark.parametrize("size", [(0, 16), (16, 0), (-1, 4), (100_000_000, 100_000_000), (1 << 40, 2),
                                  (20000, 10)])
def test_zero_or_absurd_sizes_raise_value_error(size):
    with pytest.raises(ValueError, match="size|large"):
        call(size=size)


def test_absurd_supersampling_raises_before_allocating():
    with pytest.raises(ValueError, match="large"):
        call(size=(8000, 8000), supersample=16)
    with pytest.raises(ValueError, match="supersample"):
        call(supersample=0)


@pytest.mark.parametrize("name", ["modelview", "projection"])
@pytest.mark.parametrize("m", [np.eye(3), np.eye(4)[:3], np.zeros(16), [[1, 2], [3, 4]]])
def test_non_4x4_matrices_raise_value_error(name, m):
    with pytest.raises(ValueError, match=name):
        call(**{name: m})


def test_bad_matrices_raise_value_error():
    nan = np.eye(4)
    nan[0, 1] = np.nan
    with pytest.raises(ValueError, match="projection"):
        call(projection=nan)
    singular = np.eye(4)
    singular[2, 2] = 0
    with pytest.raises(ValueError, match="modelview"):
        call(modelview=singular)
    with pytest.raises(TypeError, match="modelview"):
        call(modelview="eye")


def test_bad_vertices_and_options():
    with pytest.raises(ValueError, match="vertices"):
        call(vertices=np.zeros((3, 2), np.float32))
    with pytest.raises(ValueError, match="same shape"):
        call(normals=np.zeros((4, 3), np.float32))
    with pytest.raises(ValueError, match="mode"):
        call(mode="phong")
    with pytest.raises(ValueError, match="filter"):
        call(filter="mipmap")
    with pytest.raises(ValueError, match="background"):
        call(background=(0, 0, 300))
    with pytest.raises(ValueError, match="material"):
        call(material=spheremap.Material(reflectivity=2.0))
    with pytest.raises(TypeError, match="material"):
        call(material={"reflectivity": 0.5})


def test_empty_mesh_renders_background():
    img = call(vertices=np.zeros((0, 3), np.float32), normals=np.zeros((0, 3), np.float32),
               triangles=np.zeros((0, 3), np.int64), background=(1, 2, 3))
    assert (img == [1, 2, 3]).all()


def test_thread_count_does_not_change_the_image():
    s = rs.scenes((300, 200))["dense_knot"]
    images = []
    try:
        for threads in (1, 2, 3):
            spheremap.set_num_threads(threads)
            images.append(spheremap.render(s.vertices, s.normals, s.triangles, s.envmap, mode="pixel",
                                           return_depth=True, **s.kwargs()))
    finally:
        spheremap.set_num_threads(0)
    for img, depth in images[1:]:
        assert np.array_equal(img, images[0][0]) and np.array_equal(depth, images[0][1])


def test_clipped_shared_edges_stay_watertight():
    """A tessellated floor around and behind the eye: many triangles cut by the near plane
    and the guard band share edges; no pixel is covered twice and none below the horizon is missed."""
    gv, _, gt = rs.grid(20, 20, 2000.0, y=-1.0)
    rng = np.random.default_rng(5)
    gv = gv + np.c_[rng.uniform(-30, 30, len(gv)), np.zeros(len(gv)), rng.uniform(-30, 30, len(gv))].astype(np.float32)
    proj = rs.perspective(70, W / H, 0.05, 5000) @ rs.look_at((0.3, 0.0, 0.2), (1.0, -0.2, -3.0))
    c = coverage(gv, gt, proj=proj)
    assert c.max() == 1
    rows = np.nonzero(c.any(axis=1))[0]
    # Everything from the first covered row down is covered (the floor fills the lower part).
    assert (c[rows.min() + 1:] == 1).all()
