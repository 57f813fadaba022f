"""The fake sphere mappings: their definitions, their exact cases, and their documented error figures."""

import re

import numpy as np
import pytest

import spheremap
from spheremap import fakes, mapping_error, matcap_texcoords, normal_texcoords


def random_front_facing(n=20000, seed=0):
    rng = np.random.default_rng(seed)
    p = rng.normal(size=(n, 3))
    p[:, 2] = -3.0 * np.abs(p[:, 2]) - 0.1
    nrm = rng.normal(size=(n, 3))
    nrm /= np.linalg.norm(nrm, axis=1, keepdims=True)
    keep = (p * nrm).sum(axis=1) < 0
    return p[keep], nrm[keep]


def reflection(p, n):
    u = p / np.linalg.norm(p, axis=1, keepdims=True)
    return u, u - 2.0 * (n * u).sum(axis=1, keepdims=True) * n


def looked_up_angle(st, r):
    d = spheremap.sphere_directions(st)
    return np.degrees(np.arctan2(np.linalg.norm(np.cross(d, r), axis=1), (d * r).sum(axis=1)))


def test_normal_only_is_exact_for_an_orthographic_view():
    _, n = random_front_facing()
    p = np.zeros_like(n)
    p[:, 2] = -5.0
    n = n[n[:, 2] > 0]  # front-facing for a view along -z
    p = p[: len(n)]
    np.testing.assert_allclose(normal_texcoords(p, n), spheremap.sphere_texcoords(p, n), atol=1e-12)


def test_normal_only_error_is_the_off_axis_angle():
    p, n = random_front_facing()
    u, r = reflection(p, n)
    err = looked_up_angle(normal_texcoords(p, n), r)
    off_axis = np.degrees(np.arccos(-u[:, 2]))
    up = n[:, 2] >= 0
    np.testing.assert_allclose(err[up], off_axis[up], atol=1e-6)


def test_matcap_looks_up_the_reflection_turned_by_its_basis():
    p, n = random_front_facing()
    u, r = reflection(p, n)
    st = matcap_texcoords(p, n)
    v = -u
    x = np.stack([v[:, 2], np.zeros(len(v)), -v[:, 0]], -1)
    x /= np.linalg.norm(x, axis=1, keepdims=True)
    y = np.cross(v, x)
    basis = np.stack([x, y, v], axis=1)  # rows x, y, v
    turned = np.einsum("nij,nj->ni", basis, r)
    d = spheremap.sphere_directions(st)
    np.testing.assert_allclose(d, turned, atol=1e-9)
    # So its error is at most the basis's rotation angle.
    rotation = np.degrees(np.arccos(np.clip((np.trace(basis, axis1=1, axis2=2) - 1) / 2, -1, 1)))
    assert (looked_up_angle(st, r) <= rotation + 1e-6).all()


def test_matcap_silhouettes_reach_the_rim():
    p, n = random_front_facing()
    u = p / np.linalg.norm(p, axis=1, keepdims=True)
    n = n - (n * u).sum(1, keepdims=True) * u  # perpendicular to the eye ray: a silhouette
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    st = matcap_texcoords(p, n)
    np.testing.assert_allclose(np.linalg.norm(st - 0.5, axis=1), 0.5, atol=1e-9)
    st = matcap_texcoords(p, n, scale=0.495)  # three.js's inset
    np.testing.assert_allclose(np.linalg.norm(st - 0.5, axis=1), 0.495, atol=1e-9)


def test_modelview_dtype_out_and_broadcasting():
    scene = spheremap.default_scene()
    mv = scene.modelview()
    v, n = scene.mesh.vertices, scene.mesh.normals
    eye_p = spheremap.transform_points(mv, v.astype(np.float64))
    eye_n = spheremap.transform_normals(mv, n.astype(np.float64))
    for fn in (normal_texcoords, matcap_texcoords):
        a = fn(v, n, mv)
        assert a.dtype == np.float32 and a.shape == (len(v), 2)
        np.testing.assert_allclose(a, fn(eye_p, eye_n), atol=1e-6)
        out = np.empty_like(a)
        assert fn(v, n, mv, out=out) is out
    assert normal_texcoords(np.zeros((4, 1, 3)), [0, 0, 1]).shape == (4, 1, 2)
    # Degenerate views: a vertex straight above the eye, a vertex at the eye.
    assert np.isfinite(matcap_texcoords([[0, 5, 0], [0, 0, 0]], [[0, -1, 0], [0, 0, 1]])).all()
    with pytest.raises(ValueError, match="scale"):
        matcap_texcoords(v, n, scale=-1)
    with pytest.raises(ValueError, match="normals must have shape"):
        normal_texcoords(v, n[:, :2])


def documented_figures():
    """The table in fakes.py's notes, as {(scene, mapping): (max, mean, max dist, mean dist)}."""
    rows = re.findall(
        r"^(built-in|sphere)\s+(normal|matcap)\s+([\d.]+) deg\s+([\d.]+) deg\s+([\d.]+)\s+([\d.]+)\s*$",
        fakes.__doc__,
        flags=re.M,
    )
    assert len(rows) == 4
    return {(s, m): tuple(float(x) for x in rest) for s, m, *rest in rows}


def test_documented_error_figures_are_regenerated():
    scene = spheremap.default_scene()
    sphere = spheremap.sphere_mesh()
    sphere_view = spheremap.Camera.look_at([0, 0, 2.2], [0, 0, 0], fovy=60).view_matrix()
    cases = {
        "built-in": (scene.mesh.vertices, scene.mesh.normals, scene.modelview()),
        "sphere": (sphere.vertices, sphere.normals, sphere_view),
    }
    documented = documented_figures()
    for (name, mapping), want in documented.items():
        v, n, mv = cases[name]
        fn = normal_texcoords if mapping == "normal" else matcap_texcoords
        got = mapping_error(fn(v, n, mv), v, n, mv)
        print(f"{name:8s} {mapping}: max {got['max_angle']:.1f} deg, mean {got['mean_angle']:.1f} deg, "
              f"max dist {got['max_distance']:.3f}, mean dist {got['mean_distance']:.3f} ({got['count']} vertices)")
        figures = (got["max_angle"], got["mean_angle"], got["max_distance"], got["mean_distance"])
        # The table gives angles to 0.1 degree and distances to 0.001.
        for value, stated, rounding in zip(figures, want, (0.051, 0.051, 0.0051, 0.0051)):
            assert abs(value - stated) <= rounding, (name, mapping, figures, want)


def test_mapping_error_of_the_exact_mapping_is_zero():
    p, n = random_front_facing(2000)
    e = mapping_error(spheremap.sphere_texcoords(p, n), p, n)
    assert e["max_angle"] < 1e-4 and e["max_distance"] < 1e-9 and e["count"] == len(p)
