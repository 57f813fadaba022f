"""The documented special cases of sphere_texcoords, in every precision mode and instruction set.

From the ``sphere_texcoords`` docstring ("Special cases, the same in every mode"):

* the rim singularity r = (0, 0, -1): the rim point in the direction of the
  eye-space normal's (x, y), finite, and the limit as the surface turns
  toward the viewer;
* a zero normal reflects nothing: r = u;
* a vertex at the eye is taken to lie straight ahead, u = (0, 0, -1);
* a vector with an infinite component is replaced by its limiting direction;
* NaN in a vertex gives NaN in that vertex only;
* (and, from the accuracy contract) subnormal inputs, and every result lies
  in the map's disk.

The float32 kernels are called with the instruction set forced
(``spheremap._core``); float64 goes through the public API.
"""

from __future__ import annotations

import math
import os
import sys

import numpy as np
import pytest

try:
    import spheremap_cases as C
except ImportError:  # tests/ not on sys.path (rootdir-based import mode)
    sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
    import spheremap_cases as C

import spheremap

ISAS = C.ISAS
MODES = C.MODES
BOUND = C.TEXCOORD_BOUND
F32_ROUND = 6e-8  # half an ulp of numbers just below 1, and then some

every_mode_and_isa = pytest.mark.parametrize(
    "mode,isa", [(m, i) for m in MODES for i in ISAS], ids=[f"{m}-{i}" for m in MODES for i in ISAS]
)


def _rim_point(nx: float, ny: float):
    h = math.hypot(nx, ny)
    return (0.5 + 0.5 * nx / h, 0.5 + 0.5 * ny / h)


# (position, normal): r is exactly (0, 0, -L). Expected: the rim point along the normal's (x, y).
SINGULAR = [
    ((0, 0, -1), (1, 0, 0)),
    ((0, 0, -1), (0, -1, 0)),
    ((0, 0, -1), (-1, 0, 0)),
    ((0, 0, -1), (0, 1, 0)),
    ((0, 0, -7), (0.6, 0.8, 0)),
    ((0, 0, -1e-3), (-600, 800, 0)),
    ((0, 0, -1), (3e-20, -4e-20, 0)),  # |n|^2 far below the vector path's range
    ((0, 0, -2.0**100), (2.0**-60, 2.0**-60, 0)),
    # Off the axis: p = (a, 0, -b) with a^2 + b^2 = c^2 and n along u + (0, 0, 1).
    ((3, 0, -4), (-3, 0, -1)),  # front-facing normal (n.u < 0): the rim point at s = 0
    ((3, 0, -4), (3, 0, 1)),  # the same surface seen from behind: its own normal's side
    ((2, 3, -6), (-2, -3, -1)),
    ((0, 5, -12), (0, -5, -1)),
    ((-20, 0, -21), (20, 0, -8)),
    ((1, 2, -2), (1, 2, 1)),
]
SINGULAR_IDS = [f"p={p}-n={n}" for p, n in SINGULAR]


def _singular_arrays(scale_p: float = 1.0, scale_n: float = 1.0):
    p = np.array([c for c, _ in SINGULAR], np.float64) * scale_p
    n = np.array([c for _, c in SINGULAR], np.float64) * scale_n
    want = np.array([_rim_point(nv[0], nv[1]) for nv in n])
    return p, n, want


def test_singular_cases_are_singular():
    p, n, _ = _singular_arrays()
    # R = p |n|^2 - 2 (n.p) n, exact in float64 for these small integers and powers of two.
    nn = (n * n).sum(axis=1, keepdims=True)
    r = p * nn - 2 * (n * p).sum(axis=1, keepdims=True) * n
    assert (r[:, :2] == 0).all() and (r[:, 2] < 0).all()
    with pytest.raises(ZeroDivisionError):
        C.mp_textbook(p[0], n[0])
    # The documented examples.
    np.testing.assert_array_equal(_singular_arrays()[2][:2], [[1.0, 0.5], [0.5, 0.0]])


@every_mode_and_isa
# Powers of two only: any other factor would round the off-axis cases off the singularity.
@pytest.mark.parametrize("scale", [(1.0, 1.0), (2.0**-60, 2.0**40), (2.0**20, 2.0**-30), (2.0**-3, 2.0**7)])
def test_rim_singularity_gives_rim_point_along_normal(mode, isa, scale):
    p, n, want = _singular_arrays(*scale)
    got = C.kernel(p, n, mode, isa)
    assert np.isfinite(got).all(), got
    err = C.max_dist(got, want)
    assert err.max() <= F32_ROUND, [(SINGULAR_IDS[i], got[i].tolist(), want[i].tolist()) for i in np.flatnonzero(err > F32_ROUND)]
    # On the rim: |(s, t) - (1/2, 1/2)| = 1/2.
    np.testing.assert_allclose(np.hypot(got[:, 0] - 0.5, got[:, 1] - 0.5), 0.5, atol=F32_ROUND)


@pytest.mark.parametrize("dtype", [np.float32, np.float64])
@pytest.mark.parametrize("precision", MODES)
def test_rim_singularity_public_api(dtype, precision):
    p, n, want = _singular_arrays()
    got = spheremap.sphere_texcoords(p.astype(dtype), n.astype(dtype), precision=precision)
    assert got.dtype == dtype
    np.testing.assert_allclose(got, want, rtol=0, atol=F32_ROUND if dtype == np.float32 else 1e-15)
    np.testing.assert_allclose(spheremap.reference.sphere_texcoords(p, n), want, rtol=0, atol=1e-15)


def _tilt_toward_viewer(p, n, eps):
    """n turned by eps (radians) toward the eye (-u); negative eps turns it away."""
    u = np.asarray(p, float) / np.linalg.norm(p)
    nh = np.asarray(n, float) / np.linalg.norm(n)
    w = -u - np.dot(-u, nh) * nh
    w /= np.linalg.norm(w)
    return math.cos(eps) * nh + math.sin(eps) * w


EPS_F64 = [10.0**-k for k in range(1, 8)]


@pytest.mark.parametrize("p,n", SINGULAR, ids=SINGULAR_IDS)
def test_rim_point_is_the_limit_from_the_front_float64(p, n):
    """Turning the surface toward the viewer by eps converges to the returned point (as eps^2/4);
    turning it away converges to the opposite rim point: the value is the front-side limit."""
    p = np.array(p, float)
    st0 = spheremap.sphere_texcoords(p, np.array(n, float))
    front = np.array([spheremap.sphere_texcoords(p, _tilt_toward_viewer(p, n, e)) for e in EPS_F64])
    back = np.array([spheremap.sphere_texcoords(p, _tilt_toward_viewer(p, n, -e)) for e in EPS_F64])
    d_front = C.max_dist(front, st0)
    d_back = C.max_dist(back, 1.0 - st0)
    eps = np.array(EPS_F64)
    assert (d_front <= eps**2 / 4 * 1.01 + 1e-9).all(), d_front
    assert (d_back <= eps**2 / 4 * 1.01 + 1e-9).all(), d_back
    assert (np.diff(d_front[:4]) < 0).all()  # converging, not just small
    assert np.hypot(*(front[-1] - back[-1])) > 0.999  # one-sided: the two sides end at opposite points


PLANAR_SINGULAR = [(p, n) for p, n in SINGULAR if (np.array(p) == 0).sum() >= 1 and (np.array(n) == 0).sum() >= 1]


@every_mode_and_isa
def test_rim_point_is_the_limit_from_the_front_float32(mode, isa):
    """The same in float32, for singular cases whose tilt stays in a coordinate plane (so the
    rounding of the tilted normal cannot turn the reflection's azimuth)."""
    eps = np.array([10.0**-k for k in range(1, 6)])
    for p, n in PLANAR_SINGULAR:
        p = np.array(p, float)
        st0 = C.kernel(p[None], np.array(n, float)[None], mode, isa)[0].astype(float)
        front = C.kernel(np.tile(p, (len(eps), 1)), np.array([_tilt_toward_viewer(p, n, e) for e in eps]), mode, isa)
        back = C.kernel(np.tile(p, (len(eps), 1)), np.array([_tilt_toward_viewer(p, n, -e) for e in eps]), mode, isa)
        d_front = C.max_dist(front, st0)
        d_back = C.max_dist(back, 1.0 - st0)
        assert (d_front <= eps**2 / 4 * 1.01 + BOUND[mode] + F32_ROUND).all(), (p, n, d_front)
        assert (d_back <= eps**2 / 4 * 1.01 + BOUND[mode] + F32_ROUND).all(), (p, n, d_back)


# ---------------------------------------------------------------------------
# Zero normal, vertex at the eye


def _some_positions(count=64, seed=1):
    s = C.NumpySampler(np.random.default_rng(seed))
    p = C.view_dirs(s, count, 180.0) * C._distance(s, count)
    p[:4] = [[0, 0, -1], [0, 0, 5], [1, 0, 0], [1e-30, -2e-30, -3e-30]]
    return p.astype(np.float32)


@every_mode_and_isa
@pytest.mark.parametrize("zero", [(0.0, 0.0, 0.0), (-0.0, 0.0, -0.0)], ids=["+0", "-0"])
def test_zero_normal_reflects_nothing(mode, isa, zero):
    p = _some_positions()
    n = np.tile(np.float32(zero), (len(p), 1))
    got = C.kernel(p, n, mode, isa)
    want = C.oracle(p, n)
    assert C.max_dist(got, want).max() <= F32_ROUND
    # r = u: the same as any normal perpendicular to the view ray (n.u = 0 gives r = u too),
    # away from the axis where that normal would pick the singular rim point.
    off = np.hypot(p[:, 0], p[:, 1]) > 0.05 * np.linalg.norm(p, axis=1)
    perp = np.cross(p.astype(float), [0.3, -0.5, 0.7])
    assert C.max_dist(got[off], C.kernel(p[off], perp[off], mode, isa)).max() <= 2 * BOUND[mode]
    # A vertex straight behind the eye, seen through a zero normal, maps to the centre.
    np.testing.assert_allclose(got[1], [0.5, 0.5], atol=F32_ROUND)


EYE_POINTS = [(0.0, 0.0, 0.0), (-0.0, 0.0, -0.0), (0.0, -0.0, 0.0)]


@every_mode_and_isa
@pytest.mark.parametrize("eye_point", EYE_POINTS, ids=["+0", "-0,0,-0", "0,-0,0"])
def test_vertex_at_eye_is_straight_ahead(mode, isa, eye_point):
    s = C.NumpySampler(np.random.default_rng(2))
    n = (C.unit(s.normal((40, 3))) * s.loguniform(1e-3, 1e3, 40)[:, None]).astype(np.float32)
    n[:3] = [[1, 0, 0], [0, -1, 0], [0, 0, 1]]
    p = np.tile(np.float32(eye_point), (len(n), 1))
    ahead = np.tile(np.float32([0, 0, -1]), (len(n), 1))
    got = C.kernel(p, n, mode, isa)
    assert C.max_dist(got, C.oracle(ahead, n)).max() <= F32_ROUND
    assert C.max_dist(got, C.kernel(ahead, n, mode, isa)).max() <= BOUND[mode]
    np.testing.assert_allclose(got[:3], [[1, 0.5], [0.5, 0], [0.5, 0.5]], atol=F32_ROUND)


# ---------------------------------------------------------------------------
# NaN stays in its vertex


def _generic_batch(count, seed=3):
    s = C.NumpySampler(np.random.default_rng(seed))
    return C.to_f32(*C.ds_random_scaled(s, count))


@every_mode_and_isa
@pytest.mark.parametrize("count", [37, 48])
def test_nan_stays_in_its_vertex(mode, isa, count):
    """NaN in any component of one vertex, at every position: every lane of a 16-, 8- and
    4-lane block, and the padded tail (37 = 2*16 + 5 = 4*8 + 5 = 9*4 + 1)."""
    p, n = _generic_batch(count)
    base = C.kernel(p, n, mode, isa)
    assert np.isfinite(base).all()
    for i in range(count):
        for which, comp in ((0, 0), (0, 1), (0, 2), (1, 0), (1, 1), (1, 2)):
            pp, nn = p.copy(), n.copy()
            (pp, nn)[which][i, comp] = np.nan
            got = C.kernel(pp, nn, mode, isa)
            assert np.isnan(got[i]).all(), f"vertex {i}, {'pn'[which]}[{comp}] = NaN -> {got[i]}"
            others = np.arange(count) != i
            np.testing.assert_array_equal(got[others], base[others], err_msg=f"NaN at vertex {i} leaked")


@every_mode_and_isa
def test_nan_with_other_special_values(mode, isa):
    p = np.float32([[np.nan, np.inf, -1], [0, 0, 0], [0, 0, -1], [np.nan, 0, 0], [1, 2, -3]])
    n = np.float32([[0, 0, 1], [np.nan, 0, 0], [-np.inf, np.nan, 1], [0, 0, 0], [1, 1, 1]])
    got = C.kernel(p, n, mode, isa)
    assert np.isnan(got[:4]).all() and np.isfinite(got[4]).all()


# ---------------------------------------------------------------------------
# Infinite components: the limiting direction


INF = np.inf
INF_CASES = [
    # (position, normal, finite stand-in position, finite stand-in normal)
    ((INF, 1, -2), (0, 0, 1), (1, 0, 0), (0, 0, 1)),
    ((-INF, 0, 5), (0.3, 0.4, 1), (-1, 0, 0), (0.3, 0.4, 1)),
    ((1, -INF, -1), (0, 1, 1), (0, -1, 0), (0, 1, 1)),
    ((0, 0, -INF), (0.6, 0, 0.8), (0, 0, -1), (0.6, 0, 0.8)),
    ((INF, INF, -INF), (1, 2, 3), (1, 1, -1), (1, 2, 3)),
    ((1, 2, -3), (INF, 0, 1), (1, 2, -3), (1, 0, 0)),
    ((1, 2, -3), (INF, -INF, 1), (1, 2, -3), (1, -1, 0)),
    ((0, 0, -1), (0, -INF, 7), (0, 0, -1), (0, -1, 0)),  # limiting normal is a silhouette: rim point
    ((-INF, 3, 1e30), (5, INF, -INF), (-1, 0, 0), (0, 1, -1)),
]


@pytest.mark.parametrize("case", INF_CASES, ids=[f"p={c[0]}-n={c[1]}" for c in INF_CASES])
def test_infinite_components_take_the_limiting_direction(case):
    p, n, p_lim, n_lim = (np.array([c], np.float32) for c in case)
    results = {(m, i): C.kernel(p, n, m, i) for m in MODES for i in ISAS}
    first = next(iter(results.values()))
    assert np.isfinite(first).all()
    for key, r in results.items():
        np.testing.assert_array_equal(r, first, err_msg=f"{key} differs: the same in every mode and ISA")
    assert C.max_dist(first, C.oracle(p, n)).max() <= F32_ROUND
    assert C.max_dist(first, C.oracle(p_lim, n_lim)).max() <= F32_ROUND
    for m in MODES:
        np.testing.assert_allclose(spheremap.sphere_texcoords(p.astype(np.float64), n, precision=m), first, atol=F32_ROUND)


# ---------------------------------------------------------------------------
# Subnormal inputs


def _subnormal_cases(count=48, seed=4):
    rng = np.random.default_rng(seed)
    p, n = _generic_batch(count, seed)
    sub_p = (rng.choice([-1, 1], (count, 3)) * rng.integers(1, 1 << 23, (count, 3))).astype(np.float64) * C.F32_TINY
    sub_n = (rng.choice([-1, 1], (count, 3)) * rng.integers(1, 1 << 23, (count, 3))).astype(np.float64) * C.F32_TINY
    third = count // 3
    p[:third] = sub_p[:third]  # subnormal position, normal normal
    n[third : 2 * third] = sub_n[third : 2 * third]  # subnormal normal
    p[2 * third :] = sub_p[2 * third :]  # both
    n[2 * third :] = sub_n[2 * third :]
    p[0] = [C.F32_TINY, 0, -C.F32_TINY]
    n[0] = [0, 0, C.F32_TINY]
    assert (np.abs(p[:third]) < C.F32_NORMAL).all() and (np.abs(n[third:]) < C.F32_NORMAL).all()
    return p, n


def test_subnormal_inputs_same_in_every_mode_and_isa():
    p, n = _subnormal_cases()
    want = C.oracle(p, n)
    first = C.kernel(p, n, MODES[0], ISAS[0])
    assert np.isfinite(first).all()
    assert C.max_dist(first, want).max() <= F32_ROUND
    for m in MODES:
        for i in ISAS:
            np.testing.assert_array_equal(C.kernel(p, n, m, i), first, err_msg=f"{m}/{i}")


@every_mode_and_isa
def test_subnormal_inputs_equal_their_scaled_up_copies(mode, isa):
    """Subnormals are exact multiples of 2^-149: scaled up by 2^120 they are ordinary floats
    with the same direction, and the result is the same up to the mode's bound."""
    p, n = _subnormal_cases()
    got = C.kernel(p, n, mode, isa)

    def scaled_up(v):
        tiny = (np.abs(v) < C.F32_NORMAL).all(axis=1, keepdims=True)
        return np.where(tiny, np.ldexp(v.astype(np.float64), 120), v)

    big_p, big_n = scaled_up(p), scaled_up(n)
    assert (np.abs(big_p).max(axis=1) >= C.F32_NORMAL).all() and np.isfinite(big_n.astype(np.float32)).all()
    assert C.max_dist(got, C.kernel(big_p, big_n, mode, isa)).max() <= BOUND[mode] + F32_ROUND
    np.testing.assert_allclose(got, C.oracle(big_p, big_n), atol=F32_ROUND)


# ---------------------------------------------------------------------------
# Never outside the map's disk


def _special_batch():
    p, n, _ = _singular_arrays()
    inf_p = np.array([c[0] for c in INF_CASES], float)
    inf_n = np.array([c[1] for c in INF_CASES], float)
    sp, sn = _subnormal_cases()
    return (
        np.concatenate([p, inf_p, sp, _some_positions()[:16], np.zeros((3, 3))]).astype(np.float32),
        np.concatenate([n, inf_n, sn, np.zeros((16, 3)), np.eye(3)]).astype(np.float32),
    )


@every_mode_and_isa
@pytest.mark.parametrize("dataset", ["special"] + list(C.DATASETS))
def test_results_inside_the_disk(dataset, mode, isa):
    p, n = _special_batch() if dataset == "special" else C.make(dataset)
    st = C.kernel(p, n, mode, isa).astype(np.float64)
    assert np.isfinite(st).all()
    r2 = (st[:, 0] - 0.5) ** 2 + (st[:, 1] - 0.5) ** 2
    i = int(np.argmax(r2))
    assert r2[i] <= 0.25 + BOUND[mode], f"(s, t) = {st[i]} outside the disk for p={p[i]}, n={n[i]}"
    assert (st >= -BOUND[mode]).all() and (st <= 1 + BOUND[mode]).all()


@pytest.mark.parametrize("precision", ["exact", "fast", "approx"])
def test_float64_reflections_a_hair_from_the_singular_direction_stay_in_the_disk(precision):
    """A vertex at the eye (straight ahead) with a normal whose y and z are
    1e-140..1e-300 of its x reflects to R = (2 n_y n_x, ~0, -1): R_xy's
    squares are subnormal in float64. Their rounded sum put s at
    1 + 6.6e-14 (hypothesis found n = (5.9e-116, 8.4e-272, 8.4e-272)); the
    index now takes |R_xy| without squaring it there. The limit is the rim
    point along R_xy = 2 n_z (n_x, n_y): (0.5 + 0.5 sign(n_z n_x), 0.5), and
    where n_z = 0 (R exactly singular) the rim point along the normal's xy."""
    rng = np.random.default_rng(8)
    small = 10.0 ** -rng.uniform(140, 300, size=(400, 2))
    n = np.column_stack([10.0 ** rng.uniform(-200, 200, 400), small * rng.choice([-1, 1], size=(400, 2))])
    n = np.concatenate([n, [[5.9e-116, 8.4e-272, 8.4e-272], [1.0, 1e-156, 1e-156], [1.0, 1e-160, 0.0]]])
    n[:, 1:] *= np.abs(n[:, :1])  # y and z tiny relative to x
    p = np.zeros_like(n)
    st = spheremap.sphere_texcoords(p, n, precision=precision)
    r2 = (st[:, 0] - 0.5) ** 2 + (st[:, 1] - 0.5) ** 2
    assert (r2 <= 0.25).all(), st[np.argmax(r2)]
    side = np.where(n[:, 2] != 0, np.sign(n[:, 2]) * np.sign(n[:, 0]), np.sign(n[:, 0]))
    np.testing.assert_allclose(st, np.column_stack([0.5 + 0.5 * side, np.full(len(n), 0.5)]), atol=1e-12)
