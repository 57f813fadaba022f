"""Curved refinement: convergence to analytic surfaces, watertightness, bad input.

The accuracy targets are issue 10's: ``refine="auto"`` at 512x512 against
the analytic surface (``analytic_scenes``), in dB of PSNR over GL's
per-vertex picture of the same coarse mesh.
"""

from __future__ import annotations

import os
import sys

import numpy as np
import pytest

sys.path.insert(0, os.path.dirname(__file__))
import analytic_scenes as an  # noqa: E402

import spheremap  # noqa: E402
from spheremap import _core, refine  # noqa: E402

# Issue 10's targets: gain over the unrefined per-vertex render, in dB.
TARGETS = {
    "sphere 24x12": 12.0,
    "torus 32x16, side": 10.0,
    "torus 64x32, side": 10.0,
    "torus 32x16, above": 5.0,
}


@pytest.mark.parametrize("mode", ["vertex", "pixel"])
@pytest.mark.parametrize("name", list(TARGETS))
def test_auto_refinement_converges_to_the_analytic_surface(name, mode):
    base = an.psnr(an.render(name, "vertex"), name)
    refined = an.psnr(an.render(name, mode, refine="auto"), name)
    assert refined - base >= TARGETS[name], f"{name}, {mode}: {base:.1f} -> {refined:.1f} dB"


def test_uniform_refinement_converges_with_the_level():
    name = "ellipsoid 24x12"
    scores = [an.psnr(an.render(name, "pixel", refine=level), name) for level in (1, 2, 4, 8)]
    assert all(b > a + 1.0 for a, b in zip(scores, scores[1:])), scores


def test_refine_none_is_the_mesh_as_given():
    name = "sphere 24x12"
    assert np.array_equal(an.render(name, "vertex"), an.render(name, "vertex", refine=None))
    assert np.array_equal(an.render(name, "vertex", size=64), an.render(name, "vertex", refine=1, size=64))


# ---------------------------------------------------------------------------
# What refine returns


def test_uniform_level_cuts_every_triangle_into_level_squared():
    m = spheremap.sphere_mesh(stacks=6, slices=12)
    for level in (2, 3, 7):
        v, n, t = refine(m.vertices, m.normals, m.triangles, level=level)
        assert t.shape == (len(m.triangles) * level**2, 3) and t.dtype == np.int64
        assert v.dtype == n.dtype == np.float32 and v.shape == n.shape
        assert np.array_equal(v[: len(m)], m.vertices)  # the input vertices come first
        assert t.min() >= 0 and t.max() < len(v)
        assert np.allclose(np.linalg.norm(n, axis=1), 1, atol=1e-6)
        # Winding is kept: every small triangle faces outward like the sphere.
        a, b, c = (v[t[:, i]].astype(np.float64) for i in range(3))
        assert (np.sum(np.cross(b - a, c - a) * (a + b + c), axis=1) > 0).all()


def test_refined_sphere_points_lie_near_the_sphere_and_their_normals_near_the_radius():
    m = spheremap.sphere_mesh(stacks=12, slices=24)
    v, n, _ = refine(m.vertices, m.normals, m.triangles, level=8)
    radius = np.linalg.norm(v, axis=1)
    flat = np.linalg.norm(refine(m.vertices, m.normals, m.triangles, level=1)[0], axis=1)
    assert np.abs(radius - 1).max() < 2e-3  # measured 1.1e-3 (the pole fans are the worst)
    assert np.abs(flat - 1).max() < 1e-6
    cos = np.sum(n * v, axis=1) / radius
    assert np.degrees(np.arccos(np.clip(cos, -1, 1))).max() < 1.5  # measured 1.21 degrees


def test_auto_leaves_a_mesh_finer_than_the_pixels_alone():
    m = spheremap.sphere_mesh(stacks=256, slices=512)
    case = an.CASES["sphere 24x12"]
    kw = dict(modelview=case.modelview, projection=case.projection(), size=96)
    v, n, t = refine(m.vertices, m.normals, m.triangles, **kw)
    assert np.array_equal(t, m.triangles) and np.array_equal(v, m.vertices)
    env = an.envmap(64)
    a = spheremap.render(m.vertices, m.normals, m.triangles, env, **kw)
    b = spheremap.render(m.vertices, m.normals, m.triangles, env, refine="auto", **kw)
    assert np.array_equal(a, b)


def test_auto_makes_nothing_outside_the_frame():
    m = spheremap.sphere_mesh(stacks=12, slices=24)
    case = an.CASES["sphere 24x12"]
    kw = dict(projection=case.projection(), size=256)
    shifted = case.modelview.copy()
    shifted[0, 3] += 8.0  # far to the right of the frustum
    _, _, t = refine(m.vertices, m.normals, m.triangles, modelview=shifted, **kw)
    assert len(t) == len(m.triangles)
    half = case.modelview.copy()
    half[0, 3] += 1.2  # half in view: only that half is cut
    _, _, t_half = refine(m.vertices, m.normals, m.triangles, modelview=half, **kw)
    _, _, t_all = refine(m.vertices, m.normals, m.triangles, modelview=case.modelview, **kw)
    assert len(m.triangles) < len(t_half) < 0.8 * len(t_all)


def test_auto_cuts_edges_to_about_the_target_length():
    m = spheremap.sphere_mesh(stacks=12, slices=24)
    case = an.CASES["sphere 24x12"]
    proj, mv, size = case.projection(), case.modelview, 512
    for target in (2.0, 8.0):
        v, _, t = refine(m.vertices, m.normals, m.triangles, max_edge_pixels=target, modelview=mv,
                         projection=proj, size=size)
        clip = np.c_[v, np.ones(len(v))] @ (proj @ mv).T
        win = (clip[:, :2] / clip[:, 3:] + 1) * size / 2
        edges = np.concatenate([np.linalg.norm(win[t[:, i]] - win[t[:, (i + 1) % 3]], axis=1) for i in range(3)])
        # Edges are cut to at most the target; the grid's diagonals and the
        # cells next to a coarser edge are longer, but not by more than 3x.
        assert np.median(edges) <= target
        assert edges.max() <= 3 * target


# ---------------------------------------------------------------------------
# Watertight: a closed surface covers every pixel an even number of times
#
# With no depth test, a ray from the eye crosses a closed surface an even
# number of times, so in a coverage render (which counts the triangles over
# each sample) every count is even: a crack shows as an odd count. The
# meshes have hard edges (one position with several normals) and welded
# duplicate vertices.


def cube():
    """24 vertices (four per face, face normals), 12 triangles, counter-clockwise outside."""
    v, n, t = [], [], []
    for axis in range(3):
        for sign in (-1.0, 1.0):
            normal = np.zeros(3)
            normal[axis] = sign
            u, w = np.eye(3)[(axis + 1) % 3], np.eye(3)[(axis + 2) % 3]
            if sign < 0:
                u, w = w, u  # u x w is the outward normal
            base = len(v)
            for a, b in [(-1, -1), (1, -1), (1, 1), (-1, 1)]:
                v.append(normal + a * u + b * w)
                n.append(normal)
            t += [[base, base + 1, base + 2], [base, base + 2, base + 3]]
    return np.array(v, np.float32), np.array(n, np.float32), np.array(t)


def capped_cylinder(segments=10):
    """Smooth side, flat caps, the rims shared as positions with two normals."""
    a = 2 * np.pi * np.arange(segments) / segments
    ring = np.stack([np.cos(a), np.zeros_like(a), -np.sin(a)], -1)
    top, bottom = ring + [0, 1, 0], ring - [0, 1, 0]
    side_v = np.concatenate([bottom, top])
    side_n = np.concatenate([ring, ring])
    j = np.arange(segments)
    k = (j + 1) % segments
    side_t = np.concatenate([np.stack([j, k, k + segments], -1), np.stack([j, k + segments, j + segments], -1)])
    cap_top_v = np.concatenate([top, [[0, 1, 0]]])
    cap_bottom_v = np.concatenate([bottom, [[0, -1, 0]]])
    o1 = len(side_v)
    o2 = o1 + segments + 1
    top_t = np.stack([np.full(segments, o1 + segments), o1 + j, o1 + k], -1)
    bottom_t = np.stack([np.full(segments, o2 + segments), o2 + k, o2 + j], -1)
    v = np.concatenate([side_v, cap_top_v, cap_bottom_v])
    n = np.concatenate([side_n, np.tile([0, 1, 0], (segments + 1, 1)), np.tile([0, -1, 0], (segments + 1, 1))])
    return v.astype(np.float32), n.astype(np.float32), np.concatenate([side_t, top_t, bottom_t])


def seamed_sphere():
    """A UV sphere whose seam column and poles are duplicated vertices (with equal normals)."""
    sys.path.insert(0, os.path.dirname(__file__))
    import render_scenes as rs

    return rs.uv_sphere(7, 11)


CLOSED = {"cube": cube, "capped cylinder": capped_cylinder, "seamed sphere": seamed_sphere}


def views(count, seed):
    rng = np.random.default_rng(seed)
    for _ in range(count):
        axis = rng.normal(size=3)
        axis /= np.linalg.norm(axis)
        angle = rng.uniform(0, 2 * np.pi)
        k = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
        rot = np.eye(3) + np.sin(angle) * k + (1 - np.cos(angle)) * k @ k
        mv = np.eye(4)
        mv[:3, :3] = rot
        mv[2, 3] = -rng.uniform(2.6, 6.0)
        yield mv


def assert_closed(v, t, mv, proj, size):
    counts = _core.render_coverage(
        np.ascontiguousarray(v, np.float32), np.ascontiguousarray(t, np.int64), mv, proj, size, size
    )
    assert (counts > 0).sum() > size * size // 20, "the mesh should fill part of the frame"
    odd = counts % 2 == 1
    assert not odd.any(), f"{int(odd.sum())} samples see a crack"


@pytest.mark.parametrize("name", list(CLOSED))
def test_closed_meshes_stay_closed_at_uniform_levels(name):
    v, n, t = CLOSED[name]()
    proj = an.perspective(50, 1.0, 0.5, 20.0)
    for level, mv in zip((2, 3, 5, 8) * 3, views(12, 1)):
        rv, _, rt = refine(v, n, t, level=level)
        assert_closed(rv, rt, mv, proj, 192)


@pytest.mark.parametrize("name", list(CLOSED))
def test_closed_meshes_stay_closed_when_each_edge_has_its_own_level(name):
    v, n, t = CLOSED[name]()
    proj = an.perspective(50, 1.0, 0.5, 20.0)
    levels_seen = set()
    for mv in views(16, 2):
        rv, _, rt = refine(v, n, t, modelview=mv, projection=proj, size=192, max_edge_pixels=5.0)
        levels_seen.add(len(rt))
        assert_closed(rv, rt, mv, proj, 192)
    assert len(levels_seen) > 8  # the views did give different cuts


def test_the_closedness_check_sees_a_missing_triangle():
    v, n, t = capped_cylinder()
    rv, _, rt = refine(v, n, t, level=4)
    proj = an.perspective(50, 1.0, 0.5, 20.0)
    mv = np.eye(4)
    mv[2, 3] = -4.0
    with pytest.raises(AssertionError, match="crack"):
        assert_closed(rv, rt[1:], mv, proj, 192)


def test_rims_refined_without_their_other_side_would_crack():
    """Why hard edges are kept straight: the side's PN curve bulges where the cap's does not.

    Refining the cylinder's side and caps as separate meshes (so that
    neither knows the rim is shared) curves the rim on the side only, and
    the check sees the gap; refined as one mesh it is closed (above).
    """
    v, n, t = capped_cylinder()
    segments = 10
    side, caps = t[: 2 * segments], t[2 * segments :]
    sv, _, st = refine(v, n, side, level=6)
    cv, _, ct = refine(v, n, caps, level=6)
    joined_v = np.concatenate([sv, cv])
    joined_t = np.concatenate([st, ct + len(sv)])
    proj = an.perspective(50, 1.0, 0.5, 20.0)
    cracked = 0
    for mv in views(6, 4):
        try:
            assert_closed(joined_v, joined_t, mv, proj, 192)
        except AssertionError:
            cracked += 1
    assert cracked >= 4


def test_hard_edges_stay_straight_and_flat_faces_flat():
    v, n, t = cube()
    rv, rn, _ = refine(v, n, t, level=6)
    # Every refined point stays on the cube's surface, with its face's normal.
    assert np.abs(np.abs(rv).max(axis=1) - 1).max() < 1e-6
    assert (np.abs(rn).max(axis=1) > 1 - 1e-6).all()


# ---------------------------------------------------------------------------
# Bad input


@pytest.fixture
def mesh():
    m = spheremap.sphere_mesh(stacks=4, slices=6)
    return m.vertices, m.normals, m.triangles


VIEW = dict(modelview=an.CASES["sphere 24x12"].modelview, projection=an.CASES["sphere 24x12"].projection(), size=64)


@pytest.mark.parametrize(
    "kwargs, error, match",
    [
        (dict(level=0), ValueError, "level must be in 1..64"),
        (dict(level=65), ValueError, "level must be in 1..64"),
        (dict(level=2.5), TypeError, "level must be an integer"),
        (dict(level=True), TypeError, "level must be an integer"),
        (dict(), ValueError, "needs either level"),
        (dict(level=2, **VIEW), ValueError, "excludes"),
        (dict(level=2, max_edge_pixels=3.0), ValueError, "excludes"),
        (dict(max_edge_pixels=3.0), ValueError, "needs either level"),
        (dict(VIEW, size=None), ValueError, "needs either level"),
        (dict(VIEW, max_edge_pixels=0.0), ValueError, "max_edge_pixels must be positive"),
        (dict(VIEW, max_edge_pixels=float("nan")), ValueError, "max_edge_pixels must be positive"),
        (dict(VIEW, max_edge_pixels="big"), TypeError, "max_edge_pixels must be a number"),
        (dict(VIEW, size=0), ValueError, "size must be positive"),
        (dict(VIEW, modelview=np.eye(3)), ValueError, "modelview must be a 4x4 matrix"),
        (dict(VIEW, projection=np.full((4, 4), np.nan)), ValueError, "projection has a NaN"),
        (dict(VIEW, modelview=np.ones((4, 4))), ValueError, "modelview is not affine"),
    ],
)
def test_bad_options_are_refused_by_name(mesh, kwargs, error, match):
    with pytest.raises(error, match=match):
        refine(*mesh, **kwargs)


def test_bad_meshes_are_refused_by_name(mesh):
    v, n, t = mesh
    with pytest.raises(ValueError, match="same shape"):
        refine(v, n[:-1], t, level=2)
    with pytest.raises(ValueError, match=r"vertices must have shape \(N, 3\)"):
        refine(v[:, :2], n[:, :2], t, level=2)
    with pytest.raises(IndexError, match="triangle 3 has vertex index"):
        bad = t.copy()
        bad[3, 1] = len(v)
        refine(v, n, bad, level=2)
    with pytest.raises(IndexError, match="triangle 0 has vertex index -1"):
        bad = t.copy()
        bad[0, 0] = -1
        refine(v, n, bad, level=2)
    with pytest.raises(TypeError, match="triangles must be an integer array"):
        refine(v, n, t.astype(float), level=2)


def test_too_large_an_output_is_refused_before_it_is_made():
    v, n, t = cube()
    many = np.tile(t, (30000, 1))
    with pytest.raises(ValueError, match="more than 67108864"):
        refine(v, n, many, level=64)


def test_non_finite_and_zero_normals_do_not_open_cracks(mesh):
    v, n, t = (a.copy() for a in mesh)
    n[3] = 0.0
    n[5] = np.nan
    rv, rn, rt = refine(v, n, t, level=4)
    assert np.isfinite(rv).all()
    mv = np.eye(4)
    mv[2, 3] = -3.5
    for view in views(6, 3):
        assert_closed(rv, rt, view, an.perspective(50, 1.0, 0.5, 20.0), 128)
    v[0] = np.nan  # a triangle with a NaN corner is passed through (and dropped by render)
    rv, _, rt = refine(v, n, t, level=4)
    touching = np.isin(t, [0]).any(axis=1).sum()
    assert (np.isnan(rv[rt]).any(axis=(1, 2))).sum() == touching


@pytest.mark.parametrize(
    "value, error, match",
    [
        ("Auto", ValueError, "refine must be None, 'auto' or an integer level"),
        (0, ValueError, "refine level must be in 1..64"),
        (100, ValueError, "refine level must be in 1..64"),
        (True, TypeError, "refine must be None, 'auto' or an integer level"),
        (2.0, TypeError, "refine must be None, 'auto' or an integer level"),
    ],
)
def test_render_refuses_bad_refine_values(mesh, value, error, match):
    with pytest.raises(error, match=match):
        spheremap.render(*mesh, an.envmap(16), refine=value, **VIEW)


# ---------------------------------------------------------------------------
# Scene, command line, turntable


def test_scene_render_passes_refine_through():
    scene = spheremap.Scene(spheremap.sphere_mesh(stacks=6, slices=12), spheremap.Camera([0, 0.5, 3.5]),
                            envmap=an.envmap(64))
    # render's own defaults (Scene.render's are the command line's: the sky behind, 2x2 samples)
    flat = dict(background=(0, 0, 0), supersample=1)
    plain = scene.render(96, **flat)
    auto = scene.render(96, refine="auto", **flat)
    direct = spheremap.render(scene.mesh.vertices, scene.mesh.normals, scene.mesh.triangles, an.envmap(64),
                              modelview=scene.modelview(), projection=scene.camera.projection_matrix(1.0),
                              size=96, refine="auto")
    assert np.array_equal(auto, direct) and not np.array_equal(auto, plain)
    with pytest.raises(ValueError, match="refine must be None, 'auto'"):
        scene.render(32, refine="yes")


def test_command_line_refine(tmp_path):
    from test_cli import one_line_error, run

    base = ["render", "--mesh", "sphere", "--size", "64", "--envmap-size", "64", "--supersample", "1"]
    done = run(*base, "-o", tmp_path / "flat.png")
    assert done.returncode == 0, done.stderr
    done = run(*base, "--refine", "3", "-o", tmp_path / "three.png")
    assert done.returncode == 0, done.stderr
    flat, three = (spheremap.load_image(tmp_path / f) for f in ("flat.png", "three.png"))
    assert flat.shape == three.shape and not np.array_equal(flat, three)
    done = run(*base, "--refine", "auto", "-o", tmp_path / "auto.png")
    assert done.returncode == 0, done.stderr
    one_line_error(run(*base, "--refine", "0", "-o", tmp_path / "x.png"), "--refine", "1..64", status=2)
    one_line_error(run(*base, "--refine", "many", "-o", tmp_path / "x.png"), "--refine", "'auto'", status=2)
    done = run("turntable", "--mesh", "torus", "--frames", "2", "--size", "24", "--envmap-size", "16",
               "--refine", "2", "-o", tmp_path / "t.gif")
    assert done.returncode == 0, done.stderr
