"""Accuracy bounds of the float32 kernels, per precision mode and per instruction set.

The bounds under test are the documented ones (``spheremap.sphere_texcoords``,
``rsqrt`` and ``normalize`` docstrings); this module is where their numbers
come from. Run it as a script (``python tests/test_accuracy.py``) to print
the measured worst case of every data set, mode and instruction set.

sphere_texcoords is called through ``spheremap._core`` with the instruction
set forced, on C-contiguous float32 arrays. The oracle is
``spheremap.reference.sphere_texcoords`` on the same float32 values in
float64; near the rim the oracle itself is checked against the GL formula
evaluated in 50-digit mpmath (``test_reference_matches_mpmath_near_rim``).

Data sets (``spheremap_cases``): random vertices in front of the eye with
unit and unnormalised normals, silhouettes, near-rim reflections on and off
the axis, the edge of the old float64 ring (asin(1/16) from the singular
direction), reflections straddling the vector path's rho^2 >= 2^-80 limit
(down to 1e-21 rad from the singular direction), power-of-two scaling over
2^-140..2^120, subnormal components, components spanning 1e-30..1e30, and
vertices 80..180 degrees off axis. Each data set also has a hypothesis
strategy, built from the same generator code.
"""

from __future__ import annotations

import itertools
import math
import os
import sys

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings, target
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

try:
    import spheremap_cases as C
except ImportError:  # tests/ not on sys.path (rootdir-based import mode)
    sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
    import spheremap_cases as C

from spheremap import _core
from spheremap import reference as ref

ISAS = C.ISAS
MODES = C.MODES
BOUND = C.TEXCOORD_BOUND
DATASET_NAMES = tuple(C.DATASETS)

HYPOTHESIS = settings(
    max_examples=25,
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large, HealthCheck.filter_too_much],
)


def check_within(what: str, p, n, got, want, bound) -> float:
    """Assert |got - want| <= bound (a number, or one per vertex) and NaN only where the
    oracle is NaN; return the max error."""
    got = np.asarray(got, np.float64)
    want = np.asarray(want, np.float64)
    nan_got, nan_want = np.isnan(got).any(axis=-1), np.isnan(want).any(axis=-1)
    assert np.array_equal(nan_got, nan_want), (
        f"{what}: NaN mismatch at vertices {np.flatnonzero(nan_got != nan_want)[:10].tolist()} "
        f"(first: p={p[np.argmax(nan_got != nan_want)].tolist()}, n={n[np.argmax(nan_got != nan_want)].tolist()})"
    )
    err = np.where(nan_want, 0.0, C.max_dist(np.nan_to_num(got), np.nan_to_num(want)))
    worst = float(err.max()) if err.size else 0.0
    bound = np.broadcast_to(np.asarray(bound, np.float64), err.shape)
    over = err > bound
    if over.any():
        excess = np.where(over, err, 0.0)
        i = int(np.argmax(excess))
        raise AssertionError(
            f"{what}: {int(over.sum())} vertices over the bound; the worst has error {err[i]:.4g} > bound "
            f"{bound[i]:.3g}; " + C.describe_worst(excess, p, n, got, want)
        )
    return worst


# ---------------------------------------------------------------------------
# sphere_texcoords: every data set, every mode, every instruction set


@pytest.mark.parametrize("isa", ISAS)
@pytest.mark.parametrize("mode", MODES)
@pytest.mark.parametrize("dataset", DATASET_NAMES)
def test_texcoords_within_bound(dataset, mode, isa):
    p, n = C.make(dataset)
    got = C.kernel(p, n, mode, isa)
    bound = C.texcoord_bound(mode, C.make_theta(dataset), isa)
    check_within(f"{dataset} {mode} {isa}", p, n, got, C.make_oracle(dataset), bound)


def _check_batch_every_isa_and_mode(p, n, label):
    want = C.oracle(p, n)
    theta = C.rim_angle(p, n)
    worst = 0.0
    for isa in ISAS:
        for mode in MODES:
            got = C.kernel(p, n, mode, isa)
            e = check_within(f"{label} {mode} {isa}", p, n, got, want, C.texcoord_bound(mode, theta, isa))
            # Relative to the bound, so the search climbs toward any mode's limit.
            worst = max(worst, e / BOUND[mode])
    target(worst, label="error / bound")


@pytest.mark.parametrize("dataset", DATASET_NAMES)
@HYPOTHESIS
@given(data=st.data())
def test_texcoords_within_bound_hypothesis(dataset, data):
    count = data.draw(st.integers(1, 24), label="count")
    p, n = C.to_f32(*C.DATASETS[dataset](C.HypothesisSampler(data), count))
    _check_batch_every_isa_and_mode(p, n, dataset)


finite_f32 = st.floats(width=32, allow_nan=False, allow_infinity=False)


@st.composite
def any_finite_f32_vertices(draw):
    count = draw(st.integers(1, 20), label="count")
    p = draw(hnp.arrays(np.float32, (count, 3), elements=finite_f32), label="p")
    n = draw(hnp.arrays(np.float32, (count, 3), elements=finite_f32), label="n")
    return p, n


@HYPOTHESIS
@given(pn=any_finite_f32_vertices())
def test_texcoords_whole_float32_domain_hypothesis(pn):
    """Any finite float32 positions and normals whatsoever (zeros, subnormals, the largest floats)."""
    _check_batch_every_isa_and_mode(*pn, "any finite float32")


# ---------------------------------------------------------------------------
# The oracle itself, against 50 digits, where the rim makes it hardest


def nearest_rim_cases():
    """The vertices whose reflection is nearest the singular direction, from every near-rim data set."""
    ps, ns = [], []
    for name, take in (("near_rim", 150), ("silhouette", 100), ("off_axis", 100), ("rim_threshold", 150)):
        p, n = C.make(name)
        theta = C.rim_angle(p, n)
        order = np.argsort(np.where(theta > 0, theta, np.inf))[:take]
        ps.append(p[order])
        ns.append(n[order])
    p, n = C.make("ring_boundary")
    ps.append(p[:100])
    ns.append(n[:100])
    return np.concatenate(ps), np.concatenate(ns)


_MP_CACHE = {}


def mp_oracle_near_rim():
    if not _MP_CACHE:
        p, n = nearest_rim_cases()
        _MP_CACHE["cases"] = (p, n, np.array([C.mp_textbook(a, b) for a, b in zip(p, n)]))
    return _MP_CACHE["cases"]


def test_reference_matches_mpmath_near_rim():
    """The float64 reference is right to far better than any bound it is used to check.

    Nearest-rim cases reach ~1e-21 rad from (0, 0, -1); the reference's own
    error there is measured against the textbook formula in 50 digits.
    """
    p, n, mp_st = mp_oracle_near_rim()
    theta = C.rim_angle(p, n)
    assert theta.min() < 1e-15 and (theta > 0).all()
    got = C.oracle(p, n)
    err = C.max_dist(got, mp_st)
    assert err.max() <= BOUND["exact"] / 100, C.describe_worst(err, p, n, got, mp_st)
    # And as float64 arithmetic predicts: a few ulps of 1/2, amplified at most as 1/angle.
    assert (err <= 1e-15 + 2e-16 / theta).all(), C.describe_worst(err - 2e-16 / theta, p, n, got, mp_st)


@pytest.mark.parametrize("isa", ISAS)
@pytest.mark.parametrize("mode", MODES)
def test_texcoords_match_mpmath_near_rim(mode, isa):
    p, n, mp_st = mp_oracle_near_rim()
    bound = C.texcoord_bound(mode, C.rim_angle(p, n), isa)
    check_within(f"mpmath near-rim {mode} {isa}", p, n, C.kernel(p, n, mode, isa), mp_st, bound)


# ---------------------------------------------------------------------------
# Instruction sets agree with each other


@pytest.mark.parametrize("pair", list(itertools.combinations(ISAS, 2)), ids="-".join)
@pytest.mark.parametrize("dataset", DATASET_NAMES)
def test_isas_agree_in_exact_mode(dataset, pair):
    p, n = C.make(dataset)
    a, b = (C.kernel(p, n, "exact", isa) for isa in pair)
    check_within(f"{dataset} exact {pair[0]} vs {pair[1]}", p, n, a, b, C.texcoord_bound("exact", C.make_theta(dataset)))


FMA_ISAS = [isa for isa in ("scalar", "neon", "avx2", "avx512") if isa in ISAS]


@pytest.mark.skipif(len(FMA_ISAS) < 2, reason="needs two instruction sets with fused multiply-add")
@pytest.mark.parametrize("dataset", DATASET_NAMES)
def test_fma_isas_bitwise_identical_in_exact_mode(dataset):
    """scalar (Rust's fused mul_add), NEON, AVX2 and AVX-512 run the same IEEE operations in exact mode."""
    p, n = C.make(dataset)
    results = {isa: C.kernel(p, n, "exact", isa) for isa in FMA_ISAS}
    first = FMA_ISAS[0]
    for isa in FMA_ISAS[1:]:
        diff = ~((results[isa] == results[first]) | (np.isnan(results[isa]) & np.isnan(results[first]))).all(axis=1)
        assert not diff.any(), (
            f"{dataset}: {isa} and {first} differ at {int(diff.sum())} vertices; "
            + C.describe_worst(diff.astype(float), p, n, results[isa], results[first])
        )


def test_old_ring_edge_reproducer():
    """The worst vertex found at asin(1/16) from the rim on commit 46e09fc (2.16e-6, exact, all FMA ISAs; 2.56e-6 SSE2).

    That build sent only lanes inside rx^2 + ry^2 <= |r|^2/256 to float64 and
    formed r in float32 everywhere else; the error grew as 1.1e-7/angle to
    the ring's edge. Kept as a regression test.
    """
    p = np.array(
        [
            [308.6941833496094, -23.416128158569336, -69.34435272216797],
            [28.891786575317383, 5.249246597290039, -15.417447090148926],
            [-0.05857936292886734, 0.0006548651726916432, -0.027363989502191544],
        ],
        np.float32,
    )
    n = np.array(
        [
            [-17.39958953857422, 0.20219390094280243, -13.935565948486328],
            [-2.5921483039855957, -0.6626542210578918, -1.6092872619628906],
            [59.49835968017578, -4.7775559425354, -37.82698440551758],
        ],
        np.float32,
    )
    theta = C.rim_angle(p, n)
    assert np.allclose(theta, C.RING_THETA, rtol=1e-3)
    mp_st = np.array([C.mp_textbook(a, b) for a, b in zip(p, n)])
    assert C.max_dist(C.oracle(p, n), mp_st).max() < 1e-14
    for isa in ISAS:
        for mode in MODES:
            bound = C.texcoord_bound(mode, theta, isa)
            check_within(f"46e09fc reproducer {mode} {isa}", p, n, C.kernel(p, n, mode, isa), mp_st, bound)


# ---------------------------------------------------------------------------
# rsqrt


RSQRT_BOUND = {"exact": 1.2e-7, "fast": 5e-7, "approx": 3.7e-4}
# rsqrt14: 2^-14; NEON: vrsqrte and one vrsqrts step, 1.7e-5 (docstring).
RSQRT_APPROX_BY_ISA = {"avx512": 6.2e-5, "neon": 1.8e-5}


def rsqrt_bound(mode: str, isa: str) -> float:
    return RSQRT_APPROX_BY_ISA.get(isa, RSQRT_BOUND[mode]) if mode == "approx" else RSQRT_BOUND[mode]


def rsqrt_kernel(x: np.ndarray, mode: str, isa: str) -> np.ndarray:
    x = np.ascontiguousarray(x, dtype=np.float32)
    out = np.empty_like(x)
    _core.rsqrt_into(x, out, mode, isa)
    return out


def every_binade(per_binade: int = 2048, seed: int = 7) -> np.ndarray:
    """Positive float32: per_binade mantissas of every binade (biased exponent 1..254), the
    subnormals by leading-bit position, and the edges (smallest subnormal, smallest normal,
    largest finite, powers of two and their neighbours)."""
    rng = np.random.default_rng(seed)
    parts = []
    for e in range(1, 255):
        m = rng.integers(0, 1 << 23, per_binade, dtype=np.uint32)
        m[:4] = [0, 1, (1 << 23) - 1, 1 << 22]
        parts.append((np.uint32(e) << np.uint32(23)) | m)
    for k in range(23):  # subnormals with the leading bit at position k
        low = rng.integers(0, 1 << 23, per_binade // 4, dtype=np.uint32) & np.uint32((1 << k) - 1)
        parts.append((np.uint32(1) << np.uint32(k)) | low)
    x = np.concatenate(parts).view(np.float32)
    assert x.max() == np.float32(C.F32_MAX) and x.min() == np.float32(C.F32_TINY)
    # An odd length, so the padded tail is exercised too.
    return np.concatenate([x, np.float32([1.0, 2.0, 3.0])])


@pytest.mark.parametrize("isa", ISAS)
@pytest.mark.parametrize("mode", MODES)
def test_rsqrt_every_binade(mode, isa):
    x = every_binade()
    want = 1.0 / np.sqrt(x.astype(np.float64))
    rel = np.abs(rsqrt_kernel(x, mode, isa) / want - 1.0)
    i = int(np.argmax(rel))
    assert rel[i] <= rsqrt_bound(mode, isa), f"rsqrt {mode} {isa}: relative error {rel[i]:.4g} at x = {x[i]!r}"
    sub = x < C.F32_NORMAL
    assert rel[sub].max() <= RSQRT_BOUND["exact"], "subnormals must get their true result in every mode"


@pytest.mark.parametrize("isa", ISAS)
@pytest.mark.parametrize("mode", MODES)
def test_rsqrt_exhaustive_over_two_binades(mode, isa):
    """Every float32 in [1, 4): all mantissas at both exponent parities, which is all the
    hardware estimate's table sees (binade sweeps cover the extremes)."""
    start = np.float32(1.0).view(np.uint32)
    stop = np.float32(4.0).view(np.uint32)
    worst = 0.0
    for lo in range(int(start), int(stop), 1 << 22):
        x = np.arange(lo, min(lo + (1 << 22), int(stop)), dtype=np.uint32).view(np.float32)
        got = rsqrt_kernel(x, mode, isa).astype(np.float64)
        rel = np.abs(got * np.sqrt(x.astype(np.float64)) - 1.0)
        i = int(np.argmax(rel))
        worst = max(worst, float(rel[i]))
        assert rel[i] <= rsqrt_bound(mode, isa), f"rsqrt {mode} {isa}: relative error {rel[i]:.4g} at x = {x[i]!r}"
    assert worst > 0.0


RSQRT_SPECIALS = np.array(
    [0.0, -0.0, np.inf, -np.inf, -1.0, -C.F32_TINY, -C.F32_MAX, np.nan, -np.nan, C.F32_TINY, 1e-40, C.F32_NORMAL, C.F32_MAX],
    dtype=np.float32,
)


@pytest.mark.parametrize("isa", ISAS)
@pytest.mark.parametrize("mode", MODES)
def test_rsqrt_special_values(mode, isa):
    # At every position of a 16-lane block and in the tail.
    for offset in range(17):
        x = np.concatenate([np.full(offset, 4.0, np.float32), RSQRT_SPECIALS, np.full(5, 4.0, np.float32)])
        got = rsqrt_kernel(x, mode, isa)[offset : offset + len(RSQRT_SPECIALS)]
        assert got[0] == np.inf and got[2] == 0.0 and not np.signbit(got[2])
        assert got[1] == -np.inf  # IEEE: 1/sqrt(-0) = 1/-0, as the reference
        assert np.isnan(got[3:9]).all(), f"negative and NaN inputs must give NaN, got {got[3:9]}"
        assert np.isfinite(got[9:]).all()
        exact = 1.0 / np.sqrt(RSQRT_SPECIALS[9:].astype(np.float64))
        # Subnormals: their true result in every mode; the normal extremes: the mode's bound.
        np.testing.assert_allclose(got[9:11], exact[:2], rtol=RSQRT_BOUND["exact"])
        np.testing.assert_allclose(got[11:], exact[2:], rtol=rsqrt_bound(mode, isa))
        # Everything that is not a positive normal float is computed in float64 and rounded once.
        np.testing.assert_array_equal(got[:11], ref.rsqrt(RSQRT_SPECIALS[:11]).astype(np.float32))


def test_rsqrt_special_values_identical_everywhere():
    """Zero, infinities, negatives, NaN and subnormals: the same bits in every mode and ISA."""
    results = [rsqrt_kernel(RSQRT_SPECIALS[:11], mode, isa) for mode in MODES for isa in ISAS]
    for r in results[1:]:
        np.testing.assert_array_equal(r, results[0])


# ---------------------------------------------------------------------------
# normalize


NORMALIZE_BOUND = {"exact": 2.4e-7, "fast": 6e-7, "approx": 3.7e-4}


def normalize_bound(mode: str, isa: str) -> float:
    return RSQRT_APPROX_BY_ISA.get(isa, NORMALIZE_BOUND[mode]) if mode == "approx" else NORMALIZE_BOUND[mode]


def normalize_cases(count: int = 60_000, seed: int = 11) -> np.ndarray:
    """Vectors of every magnitude: 2^-152..2^127 scaled directions, and mixed-decade components."""
    rng = np.random.default_rng(seed)
    v = rng.standard_normal((count, 3))
    v = v / np.abs(v).max(axis=1, keepdims=True) * rng.uniform(0.5, 1.99, (count, 1))
    v = np.ldexp(v, rng.integers(-152, 127, count)[:, None])
    mixed = rng.choice([-1.0, 1.0], (count // 3, 3)) * 10.0 ** rng.uniform(-45, 38, (count // 3, 3))
    axes = np.eye(3)[rng.integers(0, 3, 200)] * rng.choice([-1.0, 1.0], (200, 1)) * C.F32_MAX
    out = np.concatenate([[[C.F32_MAX] * 3, [C.F32_TINY] * 3], axes, v, mixed]).astype(np.float32)
    assert np.isfinite(out).all() and len(out) % 16 != 0  # a padded tail too
    return out


@pytest.mark.parametrize("isa", ISAS)
@pytest.mark.parametrize("mode", MODES)
def test_normalize_component_error(mode, isa):
    v = normalize_cases()
    out = np.empty_like(v)
    _core.normalize_into(v, out, mode, isa)
    want = ref.normalize(v.astype(np.float64))
    err = np.abs(out - want).max(axis=1)
    i = int(np.argmax(err))
    assert err[i] <= normalize_bound(mode, isa), f"normalize {mode} {isa}: {err[i]:.4g} at v = {v[i].tolist()}"


@pytest.mark.parametrize("isa", ISAS)
@pytest.mark.parametrize("mode", MODES)
def test_normalize_special_values(mode, isa):
    v = np.array(
        [[0, 0, 0], [-0.0, 0, -0.0], [np.inf, 1, -2], [-np.inf, np.inf, 0], [1e-45, 0, 0], [3, 4, 0]],
        np.float32,
    )
    out = np.empty_like(v)
    _core.normalize_into(v, out, mode, isa)
    np.testing.assert_array_equal(out[:2], 0.0)  # a zero vector stays zero
    np.testing.assert_array_equal(out[2], [1, 0, 0])  # infinite components: the limiting direction
    np.testing.assert_allclose(out[3], [-(0.5**0.5), 0.5**0.5, 0], rtol=1e-7)
    np.testing.assert_array_equal(out[4], [1, 0, 0])
    np.testing.assert_allclose(out[5], [0.6, 0.8, 0], atol=normalize_bound(mode, isa))


NAN_VECTORS = np.array([[np.nan, 3, 4], [3, np.nan, 1e30], [np.nan, np.inf, 1], [np.nan, 0, 0], [1, 1, np.nan]], np.float32)


def test_normalize_nan_vector_gives_nan():
    """A vector with a NaN component has no direction, so every component is NaN.

    Regression: the float64 path once returned the other components
    unnormalised, e.g. (nan, 3, 4) -> (nan, 0.75, 1.0).
    """
    bad = []
    for mode in MODES:
        for isa in ISAS:
            out = np.empty_like(NAN_VECTORS)
            _core.normalize_into(NAN_VECTORS, out, mode, isa)
            for v, o in zip(NAN_VECTORS, out):
                if not np.isnan(o).all():
                    bad.append(f"{mode}/{isa}: {v.tolist()} -> {o.tolist()}")
    import spheremap

    for v, o in zip(NAN_VECTORS, spheremap.normalize(NAN_VECTORS.astype(np.float64))):
        if not np.isnan(o).all():
            bad.append(f"float64: {v.tolist()} -> {o.tolist()}")
    assert not bad, f"{len(bad)} NaN vectors normalised to non-NaN components, e.g.: " + "; ".join(bad[:6])


# ---------------------------------------------------------------------------
# The table behind the docstrings


def error_table():
    """{dataset: {(mode, isa): max error}} on the fixed-seed data sets."""
    table = {}
    for name in DATASET_NAMES:
        p, n = C.make(name)
        want = C.make_oracle(name)
        table[name] = {
            (mode, isa): float(np.nanmax(C.max_dist(C.kernel(p, n, mode, isa), want))) for mode in MODES for isa in ISAS
        }
    return table


def main() -> None:
    table = error_table()
    cols = [(m, i) for m in MODES for i in ISAS]
    print(f"max |error| in s or t, {C.DEFAULT_COUNT} float32 vertices per data set")
    print("| data set | " + " | ".join(f"{m} {i}" for m, i in cols) + " |")
    print("|---|" + "---|" * len(cols))
    for name, row in table.items():
        print(f"| {name} | " + " | ".join(f"{row[c]:.2g}" for c in cols) + " |")
    print("| **max** | " + " | ".join(f"{max(r[c] for r in table.values()):.2g}" for c in cols) + " |")
    print("| bound | " + " | ".join(f"{float(C.texcoord_bound(m, 1.0, i)):.2g}" for m, i in cols) + " |")
    p, n, mp_st = mp_oracle_near_rim()
    theta = C.rim_angle(p, n)
    print(
        f"\nreference vs 50-digit mpmath on {len(p)} nearest-rim vertices "
        f"(angle {theta.min():.2g}..{theta.max():.2g} rad): max {C.max_dist(C.oracle(p, n), mp_st).max():.3g}"
    )
    print("kernel vs mpmath there: " + ", ".join(
        f"{m}/{i} {C.max_dist(C.kernel(p, n, m, i), mp_st).max():.2g}" for m in MODES for i in ISAS))
    x = every_binade()
    want = 1.0 / np.sqrt(x.astype(np.float64))
    print("\nrsqrt max relative error (every binade): " + ", ".join(
        f"{m}/{i} {np.abs(rsqrt_kernel(x, m, i) / want - 1).max():.3g}" for m in MODES for i in ISAS))
    v = normalize_cases()
    w = ref.normalize(v.astype(np.float64))
    res = []
    for m in MODES:
        for i in ISAS:
            out = np.empty_like(v)
            _core.normalize_into(v, out, m, i)
            res.append(f"{m}/{i} {np.abs(out - w).max():.3g}")
    print("normalize max component error: " + ", ".join(res))
    for a, b in itertools.combinations(ISAS, 2):
        d = max(float(np.nanmax(C.max_dist(C.kernel(*C.make(nm), "exact", a), C.kernel(*C.make(nm), "exact", b))))
                for nm in DATASET_NAMES)
        print(f"exact {a} vs {b}: max {d:.3g}")


if __name__ == "__main__":
    main()
