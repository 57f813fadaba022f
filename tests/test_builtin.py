"""Built-in meshes and environment: closed, consistently wound, exact normals."""

import numpy as np
import pytest

import spheremap
from spheremap import knot_mesh, sphere_mesh, torus_mesh

MESHES = {
    "sphere": lambda: sphere_mesh(stacks=24, slices=48),
    "sphere-coarse": lambda: sphere_mesh(stacks=2, slices=3),
    "torus": lambda: torus_mesh(segments=48, sides=16),
    "knot": lambda: knot_mesh(segments=192, sides=12),
    "knot-3-5": lambda: knot_mesh(3, 5, tube=0.08, segments=256, sides=8),
}


@pytest.fixture(params=sorted(MESHES), scope="module")
def mesh(request):
    return MESHES[request.param]()


def test_normals_are_unit(mesh):
    np.testing.assert_allclose(np.linalg.norm(mesh.normals, axis=1), 1.0, atol=1e-6)


def test_winding_agrees_with_normals(mesh):
    v = mesh.vertices.astype(np.float64)
    t = mesh.triangles
    face = np.cross(v[t[:, 1]] - v[t[:, 0]], v[t[:, 2]] - v[t[:, 0]])
    assert (np.linalg.norm(face, axis=1) > 0).all(), "degenerate triangle"
    face /= np.linalg.norm(face, axis=1, keepdims=True)
    # Each triangle's counter-clockwise normal agrees with every one of its vertex normals.
    for k in range(3):
        assert ((face * mesh.normals[t[:, k]]).sum(axis=1) > 0).all()


def test_closed_and_oriented(mesh):
    t = mesh.triangles
    n = len(mesh)
    edges = np.concatenate([t[:, [0, 1]], t[:, [1, 2]], t[:, [2, 0]]])
    directed = edges[:, 0] * n + edges[:, 1]
    reverse = edges[:, 1] * n + edges[:, 0]
    # Every directed edge once, and its reverse once: closed, two triangles an edge, consistent.
    assert len(np.unique(directed)) == len(directed)
    assert np.isin(reverse, directed).all()
    # Outward: positive enclosed volume (divergence theorem).
    v = mesh.vertices.astype(np.float64)
    volume = (v[t[:, 0]] * np.cross(v[t[:, 1]], v[t[:, 2]])).sum() / 6
    assert volume > 0


def test_sizes_and_volumes():
    assert abs((s := sphere_mesh(2.0, stacks=64, slices=128)).bounding_sphere()[1] - 2.0) < 1e-6
    v = s.vertices.astype(np.float64)
    t = s.triangles
    assert (v[t[:, 0]] * np.cross(v[t[:, 1]], v[t[:, 2]])).sum() / 6 == pytest.approx(4 / 3 * np.pi * 8, rel=2e-3)
    tor = torus_mesh(1.0, 0.25, segments=128, sides=64)
    v, t = tor.vertices.astype(np.float64), tor.triangles
    assert (v[t[:, 0]] * np.cross(v[t[:, 1]], v[t[:, 2]])).sum() / 6 == pytest.approx(2 * np.pi**2 * 0.25**2, rel=5e-3)


def test_knot_tube_is_round_and_untwisted():
    m = knot_mesh(segments=128, sides=16)
    p = m.vertices.reshape(128, 16, 3).astype(np.float64)
    centre = p.mean(axis=1)
    r = np.linalg.norm(p - centre[:, None], axis=2)
    np.testing.assert_allclose(r, 0.14, rtol=2e-3)
    # The frame closes without a seam: the last ring's first vertex is next to the first ring's.
    gap = np.linalg.norm(p[-1, 0] - p[0, 0])
    step = np.linalg.norm(p[1, 0] - p[0, 0])
    assert gap < 1.5 * step


@pytest.mark.parametrize(
    "call, error",
    [
        (lambda: sphere_mesh(-1.0), ValueError),
        (lambda: sphere_mesh(stacks=1), ValueError),
        (lambda: torus_mesh(1.0, 2.0), ValueError),
        (lambda: knot_mesh(2, 4), ValueError),
        (lambda: knot_mesh(tube="thick"), TypeError),
    ],
)
def test_bad_mesh_parameters(call, error):
    with pytest.raises(error):
        call()


def test_default_environment_is_cached_and_read_only():
    a = spheremap.default_environment(32)
    b = spheremap.default_environment(32)
    assert a is b
    assert not a.flags.writeable
    assert a.shape == (32, 32, 3) and 0 <= a.min() and a.max() <= 1
    turned = spheremap.default_environment(32, eye_from_world=spheremap.Transform.rotation(90, [0, 1, 0]).matrix)
    assert turned is not a and not np.allclose(turned, a)


def test_default_sky_layout():
    sky = spheremap.default_sky
    up, down, horizon = sky([[0, 1, 0], [0, -1, 0], [1, 0, 0]])
    assert up[2] > up[0]  # blue overhead
    assert abs(down[0] - down[2]) < 0.2  # grey-ish tiles below
    assert horizon.mean() > up.mean()  # pale towards the horizon
    sun = sky([spheremap.SUN_DIRECTION])[0]
    assert sun.min() > 0.85
    # Shapes broadcast over leading axes.
    assert sky(np.zeros((2, 5, 3)) + [0, 1, 0]).shape == (2, 5, 3)


def test_default_scene():
    scene = spheremap.default_scene()
    assert scene.mesh.name == "trefoil"
    st = scene.texcoords()
    assert st.shape == (len(scene.mesh), 2)
    assert np.isfinite(st).all()
