"""Fuzzing the whole Python API with hypothesis: NaN, inf, subnormals, empty, huge and strided arrays.

Whatever the input, each function returns an array of the documented shape
and dtype or raises TypeError, ValueError or IndexError naming the
argument; it never crashes, hangs or writes out of bounds. Where the input
is valid the result keeps the documented properties: a vertex's result is
the same computed alone or in a batch, NaN stays in its own vertex, finite
inputs give (s, t) in [0, 1].

CI runs a modest number of examples per test (derandomized under
``HYPOTHESIS_PROFILE=ci``); for a longer run, the nightly profile (1e6
cases over the fuzz tests; ``tests/conftest.py``), or a count of your own:

    HYPOTHESIS_PROFILE=long .venv/bin/python -m pytest -q tests/test_fuzz_api.py tests/test_render_fuzz.py
    SPHEREMAP_FUZZ_EXAMPLES=5000 .venv/bin/python -m pytest -q tests/test_fuzz_api.py

BENCHMARKS.md records the runs made so far.
"""

from __future__ import annotations

import io
import os

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

import fuzzing
import spheremap

EXAMPLES = fuzzing.examples(150)
fuzz = settings(max_examples=EXAMPLES, deadline=None, suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])

SPECIAL = [0.0, -0.0, 1e-45, -1e-45, 1e-310, 1e-38, 3e38, -3e38, 1e300, np.inf, -np.inf, np.nan]
ERRORS = (TypeError, ValueError, IndexError)


def _specials(dtype):
    """SPECIAL in ``dtype``, without the values that overflow it (they would only repeat inf)."""
    with np.errstate(over="ignore"):
        cast = [np.dtype(dtype).type(v) for v in SPECIAL]
    return [c for c, v in zip(cast, SPECIAL) if np.isfinite(c) or not np.isfinite(v)]


def values(dtype):
    if np.dtype(dtype).kind == "f":
        width = 8 * np.dtype(dtype).itemsize
        return st.one_of(
            st.floats(-100, 100, width=width),
            st.floats(width=width, allow_nan=True, allow_infinity=True, allow_subnormal=True),
            st.sampled_from(_specials(dtype)),
        )
    info = np.iinfo(dtype) if np.dtype(dtype).kind in "iu" else None
    if info is not None:
        return st.integers(int(max(info.min, -1000)), int(min(info.max, 1000)))
    return st.booleans()


DTYPES = [np.float32, np.float64, np.float16, np.int32, np.int64, np.uint8, np.bool_]


@st.composite
def arrays(draw, last, max_rows=40):
    """An array (..., last), sometimes with another trailing size, sometimes a strided view."""
    dtype = draw(st.sampled_from(DTYPES))
    lead = draw(st.lists(st.integers(0, max_rows), min_size=0, max_size=2).map(tuple))
    trailing = draw(st.sampled_from([last] * 8 + [last - 1, last + 1, 0]))
    strided = draw(st.booleans())
    shape = lead + (trailing * (2 if strided else 1),)
    a = draw(hnp.arrays(dtype, shape, elements=values(dtype)))
    if strided and a.ndim:
        a = a[..., ::2]  # a view that is not contiguous
    if draw(st.booleans()) and a.ndim >= 2:
        a = np.asfortranarray(a)
    return a


def matrices():
    m = hnp.arrays(np.float64, (4, 4), elements=st.one_of(st.floats(-5, 5), st.sampled_from([0.0, 1e300, np.nan, np.inf])))
    affine = hnp.arrays(np.float64, (3, 4), elements=st.floats(-5, 5)).map(lambda t: np.vstack([t, [0, 0, 0, 1]]))
    return st.one_of(st.none(), affine, m, hnp.arrays(np.float64, st.sampled_from([(3, 3), (4,), (4, 4, 1)]), elements=st.floats(-1, 1)))


def _valid_pair(p, n):
    if p.shape[-1:] != (3,) or n.shape[-1:] != (3,):
        return False
    try:
        np.broadcast_shapes(p.shape[:-1], n.shape[:-1])
    except ValueError:
        return False
    return True


@fuzz
@given(arrays(3), arrays(3), matrices(), st.sampled_from(["exact", "fast", "approx", "other"]))
def test_sphere_texcoords_never_crashes(p, n, modelview, precision):
    try:
        got = spheremap.sphere_texcoords(p, n, modelview, precision=precision)
    except ERRORS as exc:
        assert str(exc)
        assert precision == "other" or not _valid_pair(p, n) or modelview is not None
        return
    assert precision != "other" and _valid_pair(p, n)
    lead = np.broadcast_shapes(p.shape[:-1], n.shape[:-1])
    assert got.shape == lead + (2,)
    assert got.dtype == np.result_type(np.float32, p.dtype, n.dtype)
    pb = np.broadcast_to(p, lead + (3,)).reshape(-1, 3)
    nb = np.broadcast_to(n, lead + (3,)).reshape(-1, 3)
    flat = got.reshape(-1, 2)
    with np.errstate(invalid="ignore"):
        clean = ~(np.isnan(pb.astype(np.float64)).any(axis=1) | np.isnan(nb.astype(np.float64)).any(axis=1))
    if modelview is None:
        # finite or infinite, a vertex without NaN lands on the map
        assert np.isfinite(flat[clean]).all()
        assert (flat[clean] >= -1e-6).all() and (flat[clean] <= 1 + 1e-6).all()
    # a vertex's result is the same alone as in the batch
    for k in range(0, len(flat), max(1, len(flat) // 5)):
        alone = spheremap.sphere_texcoords(pb[k:k + 1], nb[k:k + 1], modelview, precision=precision)
        np.testing.assert_array_equal(alone[0], flat[k])


@fuzz
@given(arrays(2))
def test_sphere_directions_never_crashes(a):
    try:
        d = spheremap.sphere_directions(a)
    except ERRORS:
        assert a.shape[-1:] != (2,)
        return
    assert d.shape == a.shape[:-1] + (3,)
    flat = d.reshape(-1, 3)
    inside = np.isfinite(flat).all(axis=1)
    np.testing.assert_allclose(np.linalg.norm(flat[inside].astype(np.float64), axis=1), 1.0, rtol=1e-3 if d.dtype == np.float32 else 1e-12)


@fuzz
@given(arrays(3), arrays(3), st.sampled_from(["exact", "fast", "approx"]))
def test_vector_functions_never_crash(a, b, precision):
    for call, valid, shape in (
        (lambda: spheremap.normalize(a, precision=precision), a.shape[-1:] == (3,), a.shape),
        (lambda: spheremap.reflect(a, b), _valid_pair(a, b), None),
        (lambda: spheremap.rsqrt(a, precision=precision), True, a.shape),
    ):
        try:
            out = call()
        except ERRORS as exc:
            assert str(exc) and not valid, exc  # valid input is never refused
            continue
        assert valid
        assert isinstance(out, np.ndarray) and out.dtype.kind == "f"
        if shape is not None:
            assert out.shape == shape


@fuzz
@given(matrices(), arrays(3))
def test_transforms_never_crash(m, a):
    for call in (
        lambda: spheremap.normal_matrix(m),
        lambda: spheremap.transform_points(m, a),
        lambda: spheremap.transform_normals(m, a),
    ):
        try:
            out = call()
        except ERRORS as exc:
            assert str(exc)
            continue
        assert isinstance(out, np.ndarray)


@fuzz
@given(arrays(3), arrays(3), matrices(), st.sampled_from(["normal", "matcap"]))
def test_fakes_never_crash(p, n, modelview, mapping):
    try:
        got = spheremap.sphere_texcoords(p, n, modelview, mapping=mapping)
    except ERRORS as exc:
        assert str(exc)
        return
    assert got.shape == np.broadcast_shapes(p.shape[:-1], n.shape[:-1]) + (2,)


@fuzz
@given(arrays(3, max_rows=12), arrays(3, max_rows=12), st.data())
def test_dask_equals_numpy_on_any_input(p, n, data):
    da = pytest.importorskip("dask.array")
    import spheremap.dask as smd

    try:
        want = spheremap.sphere_texcoords(p, n)
    except ERRORS as exc:
        with pytest.raises(type(exc)):
            smd.sphere_texcoords(p, n).compute()
        return
    chunks = tuple(data.draw(st.integers(1, max(1, s))) for s in p.shape)
    got = smd.sphere_texcoords(da.from_array(p, chunks=chunks), n).compute()
    assert got.dtype == want.dtype
    np.testing.assert_array_equal(got.view(np.uint8), want.view(np.uint8))


# ---------------------------------------------------------------------------
# The image and mesh loaders on damaged files


def _png(data):
    from PIL import Image

    buf = io.BytesIO()
    Image.fromarray(data).save(buf, format="PNG")
    return buf.getvalue()


GOOD_FILES = {
    ".png": _png(np.arange(48, dtype=np.uint8).reshape(4, 4, 3)),
    ".hdr": b"#?RADIANCE\nFORMAT=32-bit_rle_rgbe\n\n-Y 2 +X 2\n" + bytes([128, 64, 32, 129] * 4),
    ".obj": b"v 0 0 0\nv 1 0 0\nv 0 1 0\nvn 0 0 1\nf 1//1 2//1 3//1\n",
    ".off": b"OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n",
    ".ply": b"ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\n"
            b"element face 1\nproperty list uchar int vertex_indices\nend_header\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n",
}


@st.composite
def damaged(draw):
    suffix = draw(st.sampled_from(sorted(GOOD_FILES)))
    data = bytearray(GOOD_FILES[suffix])
    for _ in range(draw(st.integers(0, 6))):
        how = draw(st.sampled_from(["flip", "cut", "insert"]))
        if not data:
            break
        k = draw(st.integers(0, len(data) - 1))
        if how == "flip":
            data[k] = draw(st.integers(0, 255))
        elif how == "cut":
            del data[k:]
        else:
            data[k:k] = draw(st.binary(max_size=16))
    return suffix, bytes(data)


@settings(max_examples=EXAMPLES, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(damaged())
def test_loaders_reject_damaged_files_with_value_error(tmp_path, case):
    suffix, data = case
    path = tmp_path / f"f{suffix}"
    path.write_bytes(data)
    try:
        if suffix in (".png", ".hdr"):
            image = spheremap.load_image(path)
            assert image.ndim == 3 and image.shape[2] in (3, 4)
        else:
            pytest.importorskip("trimesh")
            mesh = spheremap.Mesh.load(path)
            assert len(mesh) > 0 and mesh.triangles.shape[1] == 3
    except (ValueError, IndexError) as exc:
        assert str(exc)
