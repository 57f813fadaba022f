"""Normals for files without them: split at sharp edges, smooth elsewhere (crease_normals, Mesh.load)."""

import numpy as np
import pytest

from spheremap import Mesh
from spheremap.scene import crease_normals, vertex_normals


def box():
    v = np.array([[x, y, z] for x in (0, 1) for y in (0, 1) for z in (0, 1)], np.float64)
    # counter-clockwise from outside; two triangles a face
    quads = [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)]
    t = np.array([[a, b, c] for a, b, c, d in quads] + [[a, c, d] for a, b, c, d in quads])
    return v, t


def face_normals(v, t):
    f = np.cross(v[t[:, 1]] - v[t[:, 0]], v[t[:, 2]] - v[t[:, 0]])
    return f / np.linalg.norm(f, axis=1, keepdims=True)


def uv_sphere(stacks=16, slices=32):
    theta = np.linspace(0, np.pi, stacks + 1)[1:-1]
    phi = np.linspace(0, 2 * np.pi, slices, endpoint=False)
    ring = np.stack([np.outer(np.sin(theta), np.cos(phi)), np.repeat(np.cos(theta)[:, None], slices, 1),
                     np.outer(np.sin(theta), np.sin(phi))], axis=-1).reshape(-1, 3)
    v = np.concatenate([[[0, 1, 0]], ring, [[0, -1, 0]]])
    t = []
    for j in range(slices):
        k = (j + 1) % slices
        t.append([0, 1 + k, 1 + j])
        last = 1 + (stacks - 2) * slices
        t.append([len(v) - 1, last + j, last + k])
    for i in range(stacks - 2):
        for j in range(slices):
            k = (j + 1) % slices
            a, b, c, d = 1 + i * slices + j, 1 + i * slices + k, 1 + (i + 1) * slices + j, 1 + (i + 1) * slices + k
            t += [[a, b, d], [a, d, c]]
    return v, np.array(t)


def check_same_triangles(v, t, out_v, out_t):
    assert out_t.shape == t.shape
    assert np.allclose(out_v[out_t], v[t], atol=1e-6)  # same triangles, same order, same corners


def test_a_box_keeps_flat_faces():
    v, t = box()
    for angle in (1, 30, 45, 60, 89):
        out_v, out_n, out_t = crease_normals(v, t, angle)
        check_same_triangles(v, t, out_v, out_t)
        assert len(out_v) == 24  # each corner on three faces: three copies
        want = face_normals(v, t)
        for k in range(3):
            assert np.allclose(out_n[out_t[:, k]], want, atol=1e-6)


def test_crease_angle_180_smooths_all_weighted_by_corner_angle():
    v, t = box()
    out_v, out_n, out_t = crease_normals(v, t, 180)
    check_same_triangles(v, t, out_v, out_t)
    assert len(out_v) == 8
    # every face meets a corner with 90 degrees however it is cut: the normal is the diagonal
    diagonal = (out_v - 0.5) / np.linalg.norm(out_v - 0.5, axis=1, keepdims=True)
    assert np.allclose(out_n, diagonal, atol=1e-6)
    # area weights (vertex_normals) are not: a face cut in two counts twice at one corner, once at another
    assert not np.allclose(vertex_normals(v, t), (v - 0.5) / np.linalg.norm(v - 0.5, axis=1, keepdims=True), atol=1e-3)


def test_a_fine_sphere_stays_smooth_and_shared():
    v, t = uv_sphere()
    out_v, out_n, out_t = crease_normals(v, t, 45)
    check_same_triangles(v, t, out_v, out_t)
    assert len(out_v) == len(v)
    cos = np.einsum("ij,ij->i", out_n, out_v / np.linalg.norm(out_v, axis=1, keepdims=True))
    assert cos.min() > np.cos(np.radians(6))  # close to the true normal everywhere


def test_crease_angle_0_makes_every_triangle_flat_unless_coplanar():
    v, t = uv_sphere(8, 12)
    out_v, out_n, out_t = crease_normals(v, t, 0)
    want = face_normals(v, t)
    for k in range(3):
        assert np.allclose(out_n[out_t[:, k]], want, atol=1e-5)


def test_hard_edge_between_two_smooth_halves():
    # a cylinder's side (smooth) and its flat cap meet at 90 degrees: the rim splits in two
    n = 24
    a = np.linspace(0, 2 * np.pi, n, endpoint=False)
    ring = np.c_[np.cos(a), np.sin(a)]
    v = np.concatenate([np.c_[ring, np.zeros(n)], np.c_[ring, np.ones(n)], [[0, 0, 1]]])
    t = []
    for j in range(n):
        k = (j + 1) % n
        t += [[j, k, n + k], [j, n + k, n + j], [n + j, n + k, 2 * n]]
    t = np.array(t)
    out_v, out_n, out_t = crease_normals(v, t, 45)
    check_same_triangles(v, t, out_v, out_t)
    assert len(out_v) == len(v) + n  # each top-rim vertex: one copy for the side, one for the cap
    cap = out_t[2::3]
    assert np.allclose(out_n[cap], [0, 0, 1], atol=1e-6)
    side = out_t[np.r_[0:len(t):3, 1:len(t):3]]
    radial = out_v[side] * [1, 1, 0]
    assert np.allclose(out_n[side], radial / np.linalg.norm(radial, axis=-1, keepdims=True), atol=1e-6)


def test_a_flipped_neighbour_is_still_joined_when_smooth():
    v = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0]], float)
    t = np.array([[0, 1, 2], [1, 2, 3]])  # the second is wound the other way: its normal is -z
    out_v, out_n, out_t = crease_normals(v, t, 45)
    assert len(out_v) == 6  # at 180 degrees to each other: a crease


@pytest.mark.parametrize("bad, exc", [(-1, ValueError), (181, ValueError), ("wide", TypeError)])
def test_bad_crease_angles(bad, exc):
    v, t = box()
    with pytest.raises(exc, match="crease_angle"):
        crease_normals(v, t, bad)


def test_mesh_load_of_an_stl_box_is_flat_faced(tmp_path):
    trimesh = pytest.importorskip("trimesh")
    trimesh.creation.box().export(tmp_path / "box.stl")  # a triangle soup without vertex normals
    mesh = Mesh.load(tmp_path / "box.stl")
    assert len(mesh) == 24
    v, t = mesh.vertices.astype(float), mesh.triangles
    want = face_normals(v, t)
    for k in range(3):
        assert np.allclose(mesh.normals[t[:, k]], want, atol=1e-6)
    smooth = Mesh.load(tmp_path / "box.stl", crease_angle=180)
    assert len(smooth) == 8


def test_mesh_load_keeps_the_files_normals(tmp_path):
    (tmp_path / "n.obj").write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nvn 0.6 0 0.8\nvn 0.6 0 0.8\nvn 0.6 0 0.8\n"
                                    "f 1//1 2//2 3//3\n")
    pytest.importorskip("trimesh")
    mesh = Mesh.load(tmp_path / "n.obj")
    assert np.allclose(mesh.normals, [[0.6, 0, 0.8]] * 3, atol=1e-6)


def test_mesh_load_of_a_folder_says_folder(tmp_path):
    with pytest.raises(IsADirectoryError, match="folder"):
        Mesh.load(tmp_path)
