"""Property tests of the public API (float32 and float64), mostly with hypothesis.

Tolerances, and where they come from:

* float32 sphere_texcoords: the documented per-mode bound (``TEXCOORD_BOUND``).
* float64 sphere_texcoords: the docstring's ``4e-16 / angle`` growth near the
  rim, with a 1e-14 floor (``f64_tol``); the docstring's literal "below 1e-14
  except within 1e-6 radians" has its own test.
* Where two float32 results are compared whose *inputs* were rounded
  differently (a scaled copy, a transformed copy), each is within the bound
  of its own exact value and the exact values differ by the input rounding,
  which the map amplifies near its rim as 1/angle: measured at most 2e-8 /
  angle for well-conditioned matrices (the excess over the bound times the
  angle to (0, 0, -1)), allowed 1e-7 / angle (``rounding_tol``).
"""

from __future__ import annotations

import os
import subprocess
import sys

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

try:
    import spheremap_cases as C
except ImportError:  # tests/ not on sys.path (rootdir-based import mode)
    sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
    import spheremap_cases as C

import spheremap as sm
from spheremap import reference as ref

MODES = C.MODES
BOUND = C.TEXCOORD_BOUND
EPS = {np.float32: 2.0**-24, np.float64: 2.0**-53}

PROP = settings(
    max_examples=60,
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much, HealthCheck.data_too_large],
)

dtypes = st.sampled_from([np.float32, np.float64])
modes = st.sampled_from(MODES)


def f64_tol(theta):
    """Documented float64 accuracy against the exact result: 1e-14, except within 1e-2 rad
    of the singular direction, where it grows as 4e-16 / angle."""
    with np.errstate(divide="ignore"):
        return np.where(np.asarray(theta) >= 1e-2, 1e-14, 4e-16 / np.asarray(theta))


def bound(dtype, mode, theta):
    """Kernel vs reference. float64: both are float64 results, so twice the documented error."""
    return C.texcoord_bound(mode, theta) if dtype == np.float32 else 2 * f64_tol(theta)


def rounding_tol(dtype, mode, theta):
    """Two results from differently rounded inputs (see the module docstring)."""
    with np.errstate(divide="ignore"):
        if dtype == np.float32:
            return 2 * C.texcoord_bound(mode, theta) + 1e-7 / theta
        return 2 * f64_tol(theta) + 1e-15 / theta


def safe_norm(v):
    """Euclidean length of each row without underflow or overflow."""
    v = np.asarray(v, np.float64)
    big = np.abs(v).max(axis=-1, keepdims=True)
    scale = np.where(big > 0, big, 1.0)
    return np.linalg.norm(v / scale, axis=-1) * scale[..., 0]


def finite(dtype, **kw):
    return st.floats(width=32 if dtype == np.float32 else 64, allow_nan=False, allow_infinity=False, **kw)


@st.composite
def any_vertices(draw, dtype, max_count=24):
    count = draw(st.integers(1, max_count))
    p = draw(hnp.arrays(dtype, (count, 3), elements=finite(dtype)))
    n = draw(hnp.arrays(dtype, (count, 3), elements=finite(dtype)))
    return p, n


@st.composite
def ordinary_vertices(draw, dtype, max_count=24):
    """Positions with components in [-4, 4] (|p| >= 1/4) and normals in [-2, 2] (|n| >= 1/2)."""
    count = draw(st.integers(1, max_count))
    p = draw(hnp.arrays(np.float64, (count, 3), elements=st.floats(-4, 4)))
    n = draw(hnp.arrays(np.float64, (count, 3), elements=st.floats(-2, 2)))
    assume((np.linalg.norm(p, axis=1) >= 0.25).all() and (np.linalg.norm(n, axis=1) >= 0.5).all())
    return p.astype(dtype), n.astype(dtype)


# ---------------------------------------------------------------------------
# sphere_texcoords against the reference


@PROP
@given(data=st.data(), dtype=dtypes, mode=modes)
def test_matches_reference(data, dtype, mode):
    p, n = data.draw(any_vertices(dtype))
    got = sm.sphere_texcoords(p, n, precision=mode)
    assert got.dtype == dtype
    want = ref.sphere_texcoords(p, n)
    theta = C.rim_angle(p, n)
    err = C.max_dist(got, want)
    assert (err <= bound(dtype, mode, theta)).all(), C.describe_worst(err / bound(dtype, mode, theta), p, n, got, want)


def test_float64_accuracy_as_documented_against_mpmath():
    """sphere_texcoords docstring (a1aa123): float64 'within 1e-14, except that within 1e-2
    radians of the singular direction the error grows as 4e-16 / angle'.

    (Until a1aa123 it said 'except within 1e-6 radians', which this test showed false:
    5e-11 at 1.3e-6 rad, 3e-14 at 1e-3 rad.)
    """
    s = C.NumpySampler(np.random.default_rng(9))
    count = 160
    u = C.view_dirs(s, count, 80.0)
    u[:20] = [0.0, 0.0, -1.0]
    theta = s.loguniform(1e-8, 1.0, count)
    n = C.rim_normals(s, u, theta) * s.loguniform(1e-3, 1e3, count)[:, None]
    p = u * s.loguniform(1e-2, 1e3, count)[:, None]
    got = sm.sphere_texcoords(p, n)
    mp_st = np.array([C.mp_textbook(a, b) for a, b in zip(p, n)])
    err = C.max_dist(got, mp_st)
    tol = f64_tol(C.rim_angle(p, n))
    assert (err <= tol).all(), C.describe_worst(err / tol, p, n, got, mp_st)
    assert (theta < 1e-2).sum() > 50 and (theta >= 1e-2).sum() > 20


@PROP
@given(data=st.data(), dtype=dtypes, mode=modes)
def test_inside_the_disk(data, dtype, mode):
    p, n = data.draw(any_vertices(dtype))
    st_ = sm.sphere_texcoords(p, n, precision=mode).astype(np.float64)
    r2 = (st_[:, 0] - 0.5) ** 2 + (st_[:, 1] - 0.5) ** 2
    assert (r2 <= 0.25 + (BOUND[mode] if dtype == np.float32 else 2e-14)).all(), st_


# ---------------------------------------------------------------------------
# Scale invariance


def exact_ldexp(v, k):
    """v * 2^k, rejecting the example (hypothesis.assume) unless that is exact in v's dtype."""
    with np.errstate(over="ignore", under="ignore"):
        out = np.ldexp(v, k).astype(v.dtype)
        assume(np.isfinite(out).all() and np.array_equal(np.ldexp(out.astype(np.float64), -k), v.astype(np.float64)))
    return out


@PROP
@given(data=st.data(), dtype=dtypes, mode=modes, kp=st.integers(-4, 4), kn=st.integers(-4, 4))
def test_power_of_two_scaling_changes_nothing(data, dtype, mode, kp, kn):
    """Exact scaling: the result is bit-for-bit the same, except within 1e-6 rad of the
    singular direction, where a lane may change path and the mode's bound applies."""
    p, n = data.draw(ordinary_vertices(dtype))
    ps, ns = exact_ldexp(p, kp), exact_ldexp(n, kn)
    base = sm.sphere_texcoords(p, n, precision=mode)
    scaled = sm.sphere_texcoords(ps, ns, precision=mode)
    theta = C.rim_angle(p, n)
    far = theta > 1e-6
    np.testing.assert_array_equal(scaled[far], base[far])
    assert (C.max_dist(scaled, base)[~far] <= 2 * bound(dtype, mode, theta[~far])).all()


@PROP
@given(data=st.data(), dtype=dtypes, mode=modes, kp=st.integers(-120, 100), kn=st.integers(-60, 60))
def test_large_power_of_two_scaling_within_bound(data, dtype, mode, kp, kn):
    """Scaling far out of the vector path's range (float64 fallback lanes): the reference is
    exactly invariant, and the kernel stays within its bound of it."""
    p, n = data.draw(ordinary_vertices(dtype))
    ps, ns = exact_ldexp(p, kp), exact_ldexp(n, kn)
    want = ref.sphere_texcoords(p, n)
    np.testing.assert_array_equal(ref.sphere_texcoords(ps, ns), want)
    err = C.max_dist(sm.sphere_texcoords(ps, ns, precision=mode), want)
    assert (err <= bound(dtype, mode, C.rim_angle(p, n))).all()


@PROP
@given(
    data=st.data(),
    dtype=dtypes,
    mode=modes,
    cp=st.floats(1e-3, 1e3),
    cn=st.floats(1e-3, 1e3),
)
def test_arbitrary_positive_scaling_within_bound(data, dtype, mode, cp, cn):
    p, n = data.draw(ordinary_vertices(dtype))
    base = sm.sphere_texcoords(p, n, precision=mode)
    scaled = sm.sphere_texcoords((p * cp).astype(dtype), (n * cn).astype(dtype), precision=mode)
    theta = C.rim_angle(p, n)
    assert (C.max_dist(scaled, base) <= rounding_tol(dtype, mode, theta)).all()


# ---------------------------------------------------------------------------
# The inverse map


@st.composite
def disk_points(draw, radius):
    rho = draw(st.floats(0.0, radius))
    phi = draw(st.floats(0.0, 2 * np.pi))
    return 0.5 + rho * np.cos(phi), 0.5 + rho * np.sin(phi)


@PROP
@given(
    st_pts=st.lists(disk_points(0.49), min_size=1, max_size=16),
    dtype=dtypes,
    mode=modes,
    data=st.data(),
)
def test_sphere_directions_inverts_sphere_texcoords(st_pts, dtype, mode, data):
    """For d = sphere_directions(st), the normal along u - d reflects the view ray u into d,
    and sphere_texcoords gives st back (any vertex direction, on or off the axis)."""
    stv = np.array(st_pts, dtype=dtype)
    d = sm.sphere_directions(stv)
    assert d.dtype == dtype
    np.testing.assert_allclose(np.linalg.norm(d.astype(np.float64), axis=1), 1.0, atol=4 * EPS[dtype])
    np.testing.assert_allclose(d, ref.sphere_directions(stv), atol=2 * EPS[dtype])
    count = len(stv)
    s = C.HypothesisSampler(data)
    u = C.view_dirs(s, count, 80.0)
    u[: max(1, count // 3)] = [0.0, 0.0, -1.0]
    normal = C.unit(u - d.astype(np.float64)) * s.loguniform(1e-2, 1e2, count)[:, None]
    p = u * s.loguniform(1e-2, 1e2, count)[:, None]
    back = sm.sphere_texcoords(p.astype(dtype), normal.astype(dtype), precision=mode)
    # The disk radius 0.49 keeps the reflection 0.4 rad from the rim: conditioning below 2.
    tol = BOUND[mode] + 8 * EPS[np.float32] if dtype == np.float32 else 1e-13
    assert C.max_dist(back, stv).max() <= tol


def test_sphere_directions_outside_disk_is_nan():
    got = sm.sphere_directions([[1.0, 1.0], [0.5, 1.0 + 1e-9], [np.nan, 0.5], [0.5, 0.5], [1.0, 0.5]])
    assert np.isnan(got[:3]).all()
    np.testing.assert_array_equal(got[3:], [[0, 0, 1], [0, 0, -1]])


# ---------------------------------------------------------------------------
# Matrices


@st.composite
def well_conditioned_linear(draw, max_cond=50.0):
    a = draw(hnp.arrays(np.float64, (3, 3), elements=st.floats(-3, 3)))
    # Entries of ordinary size (test_normal_matrix_is_scale_invariant covers the extremes).
    assume(np.linalg.cond(a) < max_cond and abs(np.linalg.det(a)) > 1e-6)
    return a


@PROP
@given(a=well_conditioned_linear(), t=hnp.arrays(np.float64, (8, 3), elements=st.floats(-5, 5)), data=st.data())
def test_normal_matrix_keeps_normals_perpendicular(a, t, data):
    """Any invertible map with scale and shear: (N n) . (A t) = n . t = 0 for n perpendicular to t."""
    assume((np.linalg.norm(t, axis=1) > 1e-3).all())
    helper = data.draw(hnp.arrays(np.float64, (8, 3), elements=st.floats(-5, 5)))
    n = np.cross(t, helper)
    assume((np.linalg.norm(n, axis=1) > 1e-3 * np.linalg.norm(t, axis=1) * np.linalg.norm(helper, axis=1)).all())
    m4 = np.eye(4)
    m4[:3, :3] = a
    nm = sm.normal_matrix(m4)
    assert nm.shape == (3, 3) and nm.dtype == np.float64
    np.testing.assert_allclose(nm, ref.normal_matrix(m4), rtol=1e-12, atol=1e-12 * np.abs(nm).max())
    np.testing.assert_array_equal(sm.normal_matrix(a), nm)
    nt, tt = n @ nm.T, t @ a.T
    cos = (nt * tt).sum(axis=1) / (np.linalg.norm(nt, axis=1) * np.linalg.norm(tt, axis=1))
    assert np.abs(cos).max() <= 1e-12
    np.testing.assert_allclose(a.T @ nm, np.eye(3), atol=1e-12)


@pytest.mark.parametrize("k", [-400, -340, -200, -100, 100, 200, 340, 400])
def test_normal_matrix_is_scale_invariant(k):
    """normal_matrix(2^k A) = 2^-k normal_matrix(A): the singularity test is documented as
    relative ('below 1e-14 times the product of its row lengths').

    Regression: the determinant once overflowed or underflowed for entries
    beyond about 1e+-103, and diag(1e-110, 1e-110, 1e-110, 1) was refused.
    """
    a = np.array([[2.0, 1.0, 0.0], [0.5, 3.0, 1.0], [0.0, -1.0, 1.5]])
    m = np.eye(4)
    m[:3, :3] = np.ldexp(a, k)
    np.testing.assert_allclose(sm.normal_matrix(m), np.ldexp(sm.normal_matrix(a), -k), rtol=1e-14)
    p = np.array([[0.1, 0.2, -1.0]])
    got = sm.sphere_texcoords(np.ldexp(p, -k), [[0.0, 0.3, 1.0]], m)
    np.testing.assert_allclose(got, sm.sphere_texcoords(p, [[0.0, 0.3, 1.0]], np.pad(a, ((0, 1), (0, 1))) + np.diag([0, 0, 0, 1.0])), atol=1e-14)


def test_normal_matrix_nonuniform_scale_and_shear_example():
    m = np.diag([2.0, 0.5, 3.0, 1.0])
    m[0, 1] = 1.5  # shear x by y
    m[:3, 3] = [1, 2, 3]
    nm = sm.normal_matrix(m)
    tangent = np.array([1.0, -1.0, 0.0])
    normal = np.array([1.0, 1.0, 0.0])  # perpendicular to the tangent
    mt = m[:3, :3] @ tangent
    assert abs(np.dot(nm @ normal, mt)) < 1e-15 * np.linalg.norm(nm @ normal) * np.linalg.norm(mt)
    # The naive M n is not perpendicular: this map really needs the normal matrix.
    assert abs(np.dot(m[:3, :3] @ normal, mt)) > 0.1


@st.composite
def affine(draw):
    m = np.eye(4)
    m[:3, :3] = draw(well_conditioned_linear())
    m[:3, 3] = draw(hnp.arrays(np.float64, 3, elements=st.floats(-10, 10)))
    return m


@PROP
@given(m=affine(), dtype=dtypes, data=st.data())
def test_transform_points_and_normals_match_reference(m, dtype, data):
    count = data.draw(st.integers(1, 20))
    p = data.draw(hnp.arrays(dtype, (count, 3), elements=finite(dtype, min_value=-1e6, max_value=1e6)))
    n = data.draw(hnp.arrays(dtype, (count, 3), elements=finite(dtype, min_value=-1e6, max_value=1e6)))
    eps = EPS[dtype]
    got = sm.transform_points(m, p)
    want = ref.transform_points(m, p)
    assert got.dtype == dtype
    # Computed in float64 and rounded once.
    scale = np.abs(p.astype(np.float64)) @ np.abs(m[:3, :3]).T + np.abs(m[:3, 3])
    tiny = float(np.finfo(dtype).smallest_subnormal)  # rounding to a subnormal is absolute
    assert (np.abs(got - want) <= eps * np.abs(want) + 8 * 2.0**-53 * scale + tiny).all()
    got_n = sm.transform_normals(m, n)
    want_n = ref.transform_normals(m, n)
    assert got_n.dtype == dtype
    # Both in float64, in different orders: apart by eps64 times the normal matrix's condition.
    assert (np.abs(got_n - want_n) <= 2 * eps + 1e-13).all()
    raw = sm.transform_normals(m, n, normalize=False)
    want_raw = ref.transform_normals(m, n, normalize_result=False)
    # The normal matrix itself (an inverse) is only known to eps64 * cond * |N| per entry.
    nm_ref = ref.normal_matrix(m)
    nscale = np.abs(n.astype(np.float64)).sum(axis=1, keepdims=True) * np.abs(nm_ref).max() * np.linalg.cond(nm_ref)
    assert (np.abs(raw - want_raw) <= eps * np.abs(want_raw) + 8 * 2.0**-53 * nscale + tiny).all()


def _well_conditioned_scene(rng, count, linear, translation):
    """Object-space float32 vertices whose eye-space positions lie 5..50 in front of the eye,
    so |M| |p| / |M p| stays below ~3: the modelview is well conditioned for them."""
    s = C.NumpySampler(rng)
    q = C.view_dirs(s, count, 85.0) * s.uniform(5, 50, count)[:, None]
    p = np.linalg.solve(linear, (q - translation).T).T
    n = C.unit(s.normal((count, 3))) @ linear  # object-space normals: A^T n_eye
    return p, n


@pytest.mark.parametrize("dtype", [np.float32, np.float64])
@pytest.mark.parametrize("mode", MODES)
@pytest.mark.parametrize("seed", range(4))
def test_modelview_equals_transforming_first(seed, mode, dtype):
    rng = np.random.default_rng(seed)
    q, _ = np.linalg.qr(rng.standard_normal((3, 3)))
    shear = np.eye(3)
    shear[0, 1], shear[1, 2] = rng.uniform(-0.5, 0.5, 2)
    m = np.eye(4)
    m[:3, :3] = q @ np.diag(rng.uniform(0.5, 2.0, 3)) @ shear
    m[:3, 3] = rng.uniform(-1, 1, 3)
    p, n = _well_conditioned_scene(rng, 20_000, m[:3, :3], m[:3, 3])
    p, n = p.astype(dtype), n.astype(dtype)
    with_mv = sm.sphere_texcoords(p, n, m, precision=mode)
    first = sm.sphere_texcoords(sm.transform_points(m, p), sm.transform_normals(m, n), precision=mode)
    want = ref.sphere_texcoords(p, n, m)
    theta = C.rim_angle(ref.transform_points(m, p), ref.transform_normals(m, n))
    assert (C.max_dist(with_mv, first) <= rounding_tol(dtype, mode, theta)).all()
    # The kernel's own transform is float64 (docs/accuracy.md): the modelview form keeps the bound.
    assert (C.max_dist(with_mv, want) <= bound(dtype, mode, theta)).all()


@pytest.mark.parametrize("dtype", [np.float32, np.float64])
@pytest.mark.parametrize("mode", MODES)
@pytest.mark.parametrize("seed", range(4))
def test_object_space_form_equals_eye_space_for_rigid_modelview(seed, mode, dtype):
    rng = np.random.default_rng(100 + seed)
    q, _ = np.linalg.qr(rng.standard_normal((3, 3)))
    r = q * np.sign(np.linalg.det(q))
    t = rng.uniform(-2, 2, 3)
    m = np.eye(4)
    m[:3, :3], m[:3, 3] = r, t
    p, n = _well_conditioned_scene(rng, 20_000, r, t)
    p, n = p.astype(dtype), n.astype(dtype)
    eye = -r.T @ t
    obj = sm.sphere_texcoords_object(p, n, eye, r, precision=mode)
    assert obj.dtype == dtype
    eye_space = sm.sphere_texcoords(p, n, m, precision=mode)
    theta = C.rim_angle(ref.transform_points(m, p), ref.transform_normals(m, n))
    assert (C.max_dist(obj, eye_space) <= rounding_tol(dtype, mode, theta)).all()
    np.testing.assert_array_equal(sm.sphere_texcoords_object(p, n, eye, m, precision=mode), obj)  # 4x4 frame: its 3x3
    want = ref.sphere_texcoords_object(p.astype(np.float64), n.astype(np.float64), eye, r)
    assert (C.max_dist(obj, want) <= rounding_tol(dtype, mode, theta)).all()


@PROP
@given(data=st.data(), dtype=dtypes, mode=modes, eye=hnp.arrays(np.float64, 3, elements=st.floats(-10, 10)))
def test_object_space_form_without_frame_is_eye_space_of_moved_vertices(data, dtype, mode, eye):
    p, n = data.draw(ordinary_vertices(dtype))
    moved = (p.astype(np.float64) - eye).astype(dtype)
    np.testing.assert_array_equal(
        sm.sphere_texcoords_object(p, n, eye, precision=mode), sm.sphere_texcoords(moved, n, precision=mode)
    )


# ---------------------------------------------------------------------------
# reflect and normalize


@PROP
@given(data=st.data(), dtype=dtypes)
def test_reflect_matches_reference_and_keeps_length(data, dtype):
    count = data.draw(st.integers(1, 20))
    el = finite(dtype, min_value=-(2.0**50), max_value=2.0**50)
    i = data.draw(hnp.arrays(dtype, (count, 3), elements=el))
    n = data.draw(hnp.arrays(dtype, (count, 3), elements=finite(dtype)))
    got = sm.reflect(i, n)
    assert got.dtype == dtype
    eps = EPS[dtype]
    li = safe_norm(i)
    want = ref.reflect(i, n)
    # Documented: within 4 eps |i| of the exact reflection; the reference is another such result.
    # Subnormal components carry absolute, not relative, rounding: a floor of a few of them.
    tiny = 8 * float(np.finfo(dtype).smallest_subnormal)
    assert (np.abs(got - want) <= (8 * eps * li)[:, None] + tiny).all()
    lr = safe_norm(got)
    assert (np.abs(lr - li) <= 8 * eps * li + 2 * tiny).all()
    # A zero normal reflects nothing.
    np.testing.assert_array_equal(sm.reflect(i, np.zeros_like(n)), i)


@PROP
@given(data=st.data(), dtype=dtypes, mode=modes)
def test_normalize_gives_unit_length(data, dtype, mode):
    count = data.draw(st.integers(1, 20))
    v = data.draw(hnp.arrays(dtype, (count, 3), elements=finite(dtype)))
    assume((v != 0).any(axis=1).all())
    got = sm.normalize(v, precision=mode).astype(np.float64)
    length = np.linalg.norm(got, axis=1)
    comp = {"exact": 2.4e-7, "fast": 6e-7, "approx": 3.7e-4}[mode] if dtype == np.float32 else 2.0**-51
    assert (np.abs(length - 1.0) <= 2 * comp).all(), (v, got)
    assert (np.abs(got - ref.normalize(v)) <= comp).all()


# ---------------------------------------------------------------------------
# Shapes, layouts, dtypes, out=


def _scene(count=50, dtype=np.float32, seed=0):
    return C.make("random_scaled", 2000)[0][:count].astype(dtype), C.make("random_scaled", 2000)[1][:count].astype(dtype)


def test_leading_shapes_broadcast():
    p, n = _scene(20)
    P = p[:5].reshape(5, 1, 3)
    N = n[:4].reshape(1, 4, 3)
    got = sm.sphere_texcoords(P, N)
    assert got.shape == (5, 4, 2)
    flat = sm.sphere_texcoords(np.broadcast_to(P, (5, 4, 3)).reshape(-1, 3), np.broadcast_to(N, (5, 4, 3)).reshape(-1, 3))
    np.testing.assert_array_equal(got.reshape(-1, 2), flat)
    # A single normal (shape (3,)) for every vertex, and a 0-d leading shape.
    np.testing.assert_array_equal(sm.sphere_texcoords(p, n[0]), sm.sphere_texcoords(p, np.tile(n[0], (len(p), 1))))
    assert sm.sphere_texcoords(p[0], n[0]).shape == (2,)
    np.testing.assert_array_equal(sm.reflect(P, N), sm.reflect(np.broadcast_to(P, (5, 4, 3)), np.broadcast_to(N, (5, 4, 3))))
    np.testing.assert_array_equal(sm.normalize(p.reshape(2, 5, 2, 3)).reshape(-1, 3), sm.normalize(p))
    np.testing.assert_array_equal(sm.rsqrt(p.reshape(2, 5, 6)).reshape(-1, 3), sm.rsqrt(p))
    np.testing.assert_array_equal(
        sm.sphere_directions(np.full((2, 3, 2), 0.25)), np.broadcast_to(sm.sphere_directions([0.25, 0.25]), (2, 3, 3))
    )
    eye = np.array([0.5, -1.0, 2.0])
    np.testing.assert_array_equal(
        sm.sphere_texcoords_object(p, n, eye), sm.sphere_texcoords_object(p, n, np.tile(eye, (len(p), 1)))
    )


def _layouts(a):
    """The same values in other layouts."""
    big = np.zeros((a.shape[0] * 2, a.shape[1] + 2), a.dtype)
    big[::2, 1:-1] = a
    return {
        "strided": big[::2, 1:-1],
        "fortran": np.asfortranarray(a),
        "reversed": a[::-1].copy()[::-1],  # negative strides
        "transposed_view": np.ascontiguousarray(a.T).T,
        "readonly": np.frombuffer(a.tobytes(), a.dtype).reshape(a.shape),
    }


@pytest.mark.parametrize("layout", ["strided", "fortran", "reversed", "transposed_view", "readonly"])
def test_layouts_give_the_same_numbers(layout):
    p, n = _scene(37)
    a = np.abs(p)
    stv = (0.5 + 0.1 * np.tanh(p[:, :2])).astype(np.float32)
    lp, ln, la, lst = (_layouts(x)[layout] for x in (p, n, a, stv))
    assert not (lp.flags.c_contiguous and lp.flags.writeable)
    m = np.eye(4)
    m[:3, 3] = [0.1, 0.2, -0.3]
    checks = [
        (sm.sphere_texcoords, (p, n), (lp, ln)),
        (lambda a, b: sm.sphere_texcoords(a, b, m, precision="fast"), (p, n), (lp, ln)),
        (lambda a, b: sm.sphere_texcoords_object(a, b, [0, 0, 1]), (p, n), (lp, ln)),
        (sm.reflect, (p, n), (lp, ln)),
        (sm.normalize, (p,), (lp,)),
        (sm.rsqrt, (a,), (la,)),
        (lambda a: sm.transform_points(m, a), (p,), (lp,)),
        (lambda a: sm.transform_normals(m, a), (n,), (ln,)),
        (sm.sphere_directions, (stv,), (lst,)),
    ]
    for f, args, largs in checks:
        np.testing.assert_array_equal(f(*largs), f(*args))


def test_integer_float16_bool_and_list_inputs():
    pi = np.array([[1, 2, -3], [0, 0, -1], [5, -4, -2], [0, 0, 0]], dtype=np.int64)
    ni = np.array([[0, 0, 1], [1, 0, 0], [2, 3, 4], [1, 1, 1]], dtype=np.int64)
    as_f64 = sm.sphere_texcoords(pi.astype(np.float64), ni.astype(np.float64))
    for it in (np.int64, np.int32, np.uint32):
        got = sm.sphere_texcoords(pi.astype(it) if it != np.uint32 else np.abs(pi).astype(it), ni.astype(it))
        assert got.dtype == np.float64
    np.testing.assert_array_equal(sm.sphere_texcoords(pi, ni), as_f64)
    np.testing.assert_array_equal(sm.sphere_texcoords(pi.tolist(), ni.tolist()), as_f64)
    p16, n16 = pi.astype(np.float16), ni.astype(np.float16)
    got16 = sm.sphere_texcoords(p16, n16)
    assert got16.dtype == np.float32
    np.testing.assert_array_equal(got16, sm.sphere_texcoords(p16.astype(np.float32), n16.astype(np.float32)))
    b = np.array([[True, False, True]])
    np.testing.assert_array_equal(sm.normalize(b), sm.normalize(b.astype(np.float32)))
    np.testing.assert_array_equal(sm.rsqrt([1, 4, 16]), [1.0, 0.5, 0.25])
    assert sm.rsqrt([1, 4, 16]).dtype == np.float64
    np.testing.assert_array_equal(sm.reflect([[1, -1, 0]], [[0, 2, 0]]), [[1.0, 1.0, 0.0]])
    np.testing.assert_array_equal(sm.transform_points(np.eye(4, dtype=int).tolist(), [[1, 2, 3]]), [[1.0, 2.0, 3.0]])


@pytest.mark.parametrize(
    "dtype,want",
    [(np.float32, np.float32), (np.float64, np.float64), (np.float16, np.float32), (np.int64, np.float64), (np.int32, np.float64)],
)
def test_result_dtypes(dtype, want):
    p = np.array([[0, 0, -1], [1, 2, -3]]).astype(dtype)
    n = np.array([[0, 0, 1], [1, 1, 1]]).astype(dtype)
    assert sm.sphere_texcoords(p, n).dtype == want
    assert sm.sphere_texcoords(p, n, np.eye(4)).dtype == want
    assert sm.sphere_texcoords_object(p, n, [0, 0, 1]).dtype == want
    assert sm.rsqrt(np.abs(p)).dtype == want
    assert sm.normalize(n).dtype == want
    assert sm.reflect(p, n).dtype == want
    assert sm.transform_points(np.eye(4), p).dtype == want
    assert sm.transform_normals(np.eye(4), n).dtype == want
    assert sm.sphere_directions(np.full((2, 2), 1)).dtype in (np.float64,)
    # Mixed: the wider type wins.
    assert sm.sphere_texcoords(p.astype(np.float32), n.astype(np.float64)).dtype == np.float64


@pytest.mark.parametrize(
    "dtype, want",
    [
        (np.int8, np.float32),
        (np.int16, np.float32),
        (np.uint8, np.float32),
        (np.uint16, np.float32),
        (np.bool_, np.float32),
        (np.int32, np.float64),
        (np.uint32, np.float64),
        (np.int64, np.float64),
    ],
)
def test_integer_inputs_follow_documented_dtype(dtype, want):
    """Docstrings: numpy's promotion with float32 decides the result dtype."""
    p = np.array([[0, 0, 1], [1, 1, 1]]).astype(dtype)
    assert sm.sphere_texcoords(p, p).dtype == want
    assert sm.rsqrt(p).dtype == want
    assert sm.normalize(p).dtype == want


def test_out_is_filled_and_returned():
    p, n = _scene(37)
    m = np.eye(4)

    def contiguous_and_not(shape, dtype):
        c = np.full(shape, np.nan, dtype)
        wide = np.full(shape[:-1] + (shape[-1] * 2,), np.nan, dtype)
        return c, wide[..., ::2]

    cases = [
        (lambda out: sm.sphere_texcoords(p, n, out=out), (37, 2)),
        (lambda out: sm.sphere_texcoords(p, n, m, precision="approx", out=out), (37, 2)),
        (lambda out: sm.sphere_texcoords_object(p, n, [0, 0, 2], out=out), (37, 2)),
        (lambda out: sm.sphere_directions(np.full((37, 2), 0.3, np.float32), out=out), (37, 3)),
        (lambda out: sm.rsqrt(np.abs(p), out=out), (37, 3)),
        (lambda out: sm.normalize(p, out=out), (37, 3)),
        (lambda out: sm.reflect(p, n, out=out), (37, 3)),
        (lambda out: sm.transform_points(m, p, out=out), (37, 3)),
        (lambda out: sm.transform_normals(m, n, out=out), (37, 3)),
    ]
    for f, shape in cases:
        fresh = f(None)
        for out in contiguous_and_not(shape, np.float32):
            res = f(out)
            assert res is out
            np.testing.assert_array_equal(out, fresh)


# ---------------------------------------------------------------------------
# Threads


def test_results_identical_with_one_and_two_threads():
    count = 200_000
    rng = np.random.default_rng(12)
    p32, n32 = C.to_f32(*C.ds_random_scaled(C.NumpySampler(rng), count))
    p64, n64 = p32.astype(np.float64), n32.astype(np.float64)
    m = np.eye(4)
    m[:3, 3] = [0.5, 0, -1]
    calls = [
        lambda: [sm.sphere_texcoords(p32, n32, precision=k) for k in MODES],
        lambda: sm.sphere_texcoords(p64, n64),
        lambda: sm.sphere_texcoords(p32, n32, m),
        lambda: sm.sphere_texcoords_object(p32, n32, [0, 0, 1], np.eye(3)),
        lambda: [sm.rsqrt(np.abs(p32), precision=k) for k in MODES],
        lambda: sm.normalize(p32, precision="fast"),
        lambda: sm.reflect(p32, n32),
        lambda: sm.transform_points(m, p32),
        lambda: sm.transform_normals(m, n64),
        lambda: sm.sphere_directions(np.clip(np.abs(n32[:, :2]) / 4, 0, 0.5)),
    ]
    try:
        sm.set_num_threads(1)
        assert sm.get_num_threads() == 1
        one = [f() for f in calls]
        sm.set_num_threads(2)
        assert sm.get_num_threads() == 2
        two = [f() for f in calls]
    finally:
        sm.set_num_threads(0)
    for a, b in zip(one, two):
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b))


def _run(code: str, **env) -> str:
    full_env = dict(os.environ)
    full_env.pop("SPHEREMAP_NUM_THREADS", None)
    full_env.pop("SPHEREMAP_ISA", None)
    full_env.update(env)
    res = subprocess.run([sys.executable, "-c", code], env=full_env, capture_output=True, text=True, timeout=60)
    assert res.returncode == 0, res.stderr
    return res.stdout.strip()


def test_num_threads_environment_variable_is_honoured():
    code = (
        "import spheremap as sm\n"
        "a = sm.get_num_threads()\n"
        "sm.set_num_threads(1); b = sm.get_num_threads()\n"
        "sm.set_num_threads(0); c = sm.get_num_threads()\n"
        "print(a, b, c)"
    )
    assert _run(code, SPHEREMAP_NUM_THREADS="3") == "3 1 3"
    assert _run(code, SPHEREMAP_NUM_THREADS="1") == "1 1 1"
    assert int(_run("import spheremap; print(spheremap.get_num_threads())")) >= 1


def test_isa_environment_variable_is_honoured():
    assert _run("import spheremap; print(spheremap.isa())", SPHEREMAP_ISA="sse2") == "sse2"
    assert _run("import spheremap; print(spheremap.isa())", SPHEREMAP_ISA="scalar") == "scalar"
    best = sm.supported_isas()[-1]
    assert _run("import spheremap; print(spheremap.isa())", SPHEREMAP_ISA="no-such-isa") == best
    assert sm.isa() in sm.supported_isas()
