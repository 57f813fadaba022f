"""The shared argument checks of spheremap._arrays, one of each kind, as every caller sees them."""

import warnings

import numpy as np
import pytest

import spheremap
from spheremap import _arrays


def test_unit_rows_divides_by_the_length_and_guards_zero_rows():
    v = np.array([[3.0, 0.0, 4.0], [0.0, 0.0, 0.0], [np.nan, 1.0, 0.0], [0.0, -2.0, 0.0]])
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no division by zero, no invalid value
        got = _arrays.unit_rows(v)
        aimed = _arrays.unit_rows(v, [0.0, 0.0, -1.0])
    np.testing.assert_array_equal(got, [[0.6, 0.0, 0.8], [0.0, 0.0, 0.0], [0.0, 0.0, 0.0], [0.0, -1.0, 0.0]])
    np.testing.assert_array_equal(aimed[[1, 2]], [[0.0, 0.0, -1.0], [0.0, 0.0, -1.0]])
    np.testing.assert_array_equal(aimed[[0, 3]], got[[0, 3]])
    # float32 in, float32 out; any leading shape
    assert _arrays.unit_rows(np.ones((2, 5, 3), np.float32)).dtype == np.float32


@pytest.mark.parametrize("bad, error, words", [
    ([[0, 0], [1, 1]], ValueError, "vertices must have shape (N, 3), got shape (2, 2)"),
    ("mesh.obj", TypeError, "vertices must be a numeric array-like, got the string 'mesh.obj'"),
])
def test_vertex_arrays_are_refused_alike_by_mesh_render_prepared_and_refine(bad, error, words):
    n, t, env = [[0, 0, 1]] * 3, [[0, 1, 2]], np.zeros((4, 4, 3), np.uint8)
    calls = [
        lambda: spheremap.Mesh(bad, None, t),
        lambda: spheremap.PreparedMesh(bad, n, t),
        lambda: spheremap.refine(bad, n, t, level=2),
        lambda: spheremap.render(bad, n, t, env, modelview=np.eye(4), projection=np.eye(4), size=8),
    ]
    for call in calls:
        with pytest.raises(error) as info:
            call()
        assert words in str(info.value)


def test_triangles_are_refused_alike_and_only_a_mesh_checks_indices_itself():
    v, n = [[0, 0, 0], [1, 0, 0], [0, 1, 0]], [[0, 0, 1]] * 3
    for call in (lambda t: spheremap.Mesh(v, n, t), lambda t: spheremap.PreparedMesh(v, n, t)):
        with pytest.raises(TypeError, match="triangles must be an integer array, got dtype float64"):
            call([[0.0, 1.0, 2.0]])
        with pytest.raises(ValueError, match=r"triangles must have shape \(M, 3\), got shape \(1, 2\)"):
            call([[0, 1]])
    with pytest.raises(IndexError, match=r"triangle 1 has a vertex index outside 0\.\.2: \[0, 1, 3\]"):
        spheremap.Mesh(v, n, [[0, 1, 2], [0, 1, 3]])  # checked in Python, naming the triangle's indices
    with pytest.raises(IndexError, match=r"triangle 1 has vertex index 3, outside 0\.\.2"):
        spheremap.PreparedMesh(v, n, [[0, 1, 2], [0, 1, 3]])  # checked by the compiled core
    assert spheremap.Mesh(v, n, []).triangles.shape == (0, 3)  # a mesh takes an empty list as no triangles


def test_sphere_maps_are_refused_alike_by_render_texture_and_scene():
    panorama = np.zeros((8, 16, 3), np.uint8)
    scene = spheremap.Scene(spheremap.sphere_mesh(stacks=4, slices=8), envmap=None)
    for call in (lambda e: spheremap.Texture(e), lambda e: setattr(scene, "envmap", e)):
        with pytest.raises(ValueError, match="envmap is 16x8, a 2:1 image"):
            call(panorama)
        with pytest.raises(ValueError, match=r"envmap as a float image must be in \[0, 1\].*divide by 255"):
            call(np.full((8, 8, 3), 200.0))
        with pytest.raises(TypeError, match="envmap must be a uint8 or float array, got dtype bool"):
            call(np.zeros((8, 8, 3), bool))
    # the shape message names what each caller takes
    with pytest.raises(ValueError, match=r"envmap must have shape \(H, W, 3\) or \(H, W, 4\), got shape \(8, 8\)"):
        spheremap.Texture(np.zeros((8, 8)))
    with pytest.raises(ValueError, match=r"envmap must be a sphere map \(H, W, 3\|4\) or an Environment, got shape"):
        scene.envmap = np.zeros((8, 8))
    a = np.zeros((8, 8, 3), np.float64)
    scene.envmap = a
    assert scene.envmap is a  # kept as given, not the converted copy the check made


class _Sub(np.ndarray):
    pass


def test_the_plain_call_path_takes_only_plain_arrays_and_agrees_with_the_general_one():
    # sphere_texcoords checks its common case in Rust (_core.sphere_texcoords_plain)
    # and hands everything else to the general path, by returning None.
    from spheremap import _core, reference

    rng = np.random.default_rng(3)
    p = (rng.normal(size=(40, 3)) + [0.0, 0.0, -4.0]).astype(np.float32)
    n = rng.normal(size=(40, 3)).astype(np.float32)
    want = reference.sphere_texcoords(p, n)
    for dtype in (np.float32, np.float64):
        pd, nd = p.astype(dtype), n.astype(dtype)
        got = _core.sphere_texcoords_plain(pd, nd, None, "fast")
        assert type(got) is np.ndarray and got.dtype == dtype and got.shape == (40, 2)
        np.testing.assert_allclose(got, want, atol=5e-6)
        out = np.full((40, 2), np.nan, dtype)
        assert _core.sphere_texcoords_plain(pd, nd, out, "exact") is out
        np.testing.assert_array_equal(out, spheremap.sphere_texcoords(pd, nd))
    swapped = np.dtype(np.float32).newbyteorder()
    p_swapped, n_swapped = p.astype(swapped), n.astype(swapped)
    declined = {
        "auto": (p, n, None, "auto"),
        "precision not a str": (p, n, None, None),
        "unknown precision": (p, n, None, "quick"),
        "subclass": (p.view(_Sub), n, None, "fast"),
        "list": (p.tolist(), n, None, "fast"),
        "byte-swapped": (p_swapped, n_swapped, None, "fast"),
        "mixed dtypes": (p, n.astype(np.float64), None, "fast"),
        "integers": (p.astype(np.int32), n.astype(np.int32), None, "fast"),
        "(N, 4)": (np.ones((40, 4), np.float32), np.ones((40, 4), np.float32), None, "fast"),
        "(1, N, 3)": (p[None], n[None], None, "fast"),
        "broadcast normals": (p, n[:1], None, "fast"),
        "out (2N,)": (p, n, np.empty(80, np.float32), "fast"),
        "out float64": (p, n, np.empty((40, 2)), "fast"),
        "out subclass": (p, n, np.empty((40, 2), np.float32).view(_Sub), "fast"),
        # Refused by the kernel with a ValueError: the general path decides.
        "strided": (p[::2], n[::2], None, "fast"),
        "out overlapping": (p, n, p.reshape(-1)[:80].reshape(40, 2), "fast"),
        "out read-only": (p, n, np.zeros((40, 2), np.float32).copy(), "fast"),
    }
    declined["out read-only"][2].flags.writeable = False
    for case, args in declined.items():
        assert _core.sphere_texcoords_plain(*args) is None, case
    # ... and the public function still does what the general path does with them.
    np.testing.assert_allclose(spheremap.sphere_texcoords(p[::2], n[::2], precision="fast"), want[::2], atol=5e-6)
    np.testing.assert_allclose(spheremap.sphere_texcoords(p_swapped, n_swapped, precision="fast"), want, atol=5e-6)
    with pytest.raises(ValueError, match="out"):
        spheremap.sphere_texcoords(p, n, out=declined["out read-only"][2])
    with pytest.raises(ValueError, match="overlap"):
        spheremap.sphere_texcoords(p, n, out=declined["out overlapping"][2])


def test_an_output_too_large_to_make_raises_memory_error_not_a_panic():
    # A broadcast view is an exact ndarray of shape (N, 3), so the plain call
    # path makes the (N, 2) output itself; numpy's refusal must come back as
    # numpy's MemoryError (as np.empty raises it), not as a Rust panic.
    from spheremap import _core

    huge = np.broadcast_to(np.zeros(3, np.float32), (1 << 42, 3))
    with pytest.raises(MemoryError):
        _core.sphere_texcoords_plain(huge, huge, None, "fast")
    with pytest.raises(MemoryError):
        spheremap.sphere_texcoords(huge, huge, precision="fast")
