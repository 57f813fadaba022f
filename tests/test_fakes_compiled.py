"""The compiled normal-only and matcap lookups against their numpy oracles (issue 27, item 4).

``spheremap.normal_texcoords`` and ``spheremap.matcap_texcoords`` run in
the compiled core; ``spheremap.reference`` keeps the numpy definitions.
Bounds (stated in ``_fake_texcoords``): 3e-7 for float32 results, 2e-15
for float64, over random inputs and the hard cases (zero, NaN, infinite,
huge and tiny vectors, a vertex on the vertical through the eye or at it),
on every instruction set.
"""

from __future__ import annotations

import numpy as np
import pytest

import spheremap
from spheremap import _core, reference

BOUND = {np.float32: 3e-7, np.float64: 2e-15}
LOOKUPS = {
    "normal": (spheremap.normal_texcoords, reference.normal_texcoords),
    "matcap": (spheremap.matcap_texcoords, reference.matcap_texcoords),
}


def _hard_cases(dtype) -> tuple[np.ndarray, np.ndarray]:
    big = np.finfo(dtype).max / 4
    tiny = np.finfo(dtype).tiny * 8
    inf, nan = np.inf, np.nan
    rows = [
        ([0, 0, -1], [0, 0, 0]),
        ([0, 0, -1], [nan, 0, 1]),
        ([nan, 0, -1], [0, 0, 1]),
        ([0, 0, -1], [inf, 0, 1]),
        ([0, 0, -1], [-inf, inf, 1]),
        ([inf, 0, -1], [0, 1, 0]),
        ([big, -big, big], [big, big, -big]),
        ([tiny, tiny, -tiny], [tiny, -tiny, tiny]),
        ([1e-30, 0, -1e30], [1e-30, 2e-30, 1e-30]),
        ([0, 3, 0], [0.3, 0.4, 0.5]),  # on the vertical through the eye
        ([0, -3, 0], [0.3, 0.4, -0.5]),
        ([0, 0, 0], [0.3, 0.4, 0.5]),  # at the eye
        ([0, 0, -1], [1, 0, 0]),  # the rim
        ([0, 0, -1], [0, -1, 0]),
        ([3, 0, -4], [0.8, 0, 0.6]),  # a silhouette off axis
    ]
    p = np.array([r[0] for r in rows], dtype=np.float64).astype(dtype)
    n = np.array([r[1] for r in rows], dtype=np.float64).astype(dtype)
    return p, n


def _inputs(dtype, count=5000, seed=0) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    p = rng.normal(size=(count, 3)) * np.exp(rng.uniform(-5, 5, size=(count, 1)))
    n = rng.normal(size=(count, 3)) * np.exp(rng.uniform(-5, 5, size=(count, 1)))
    hp, hn = _hard_cases(dtype)
    # The hard cases at every position within a vector, and in the tail.
    for k in range(len(hp)):
        at = [7 * k, count // 2 + k, count - 1 - k]
        p[at], n[at] = hp[k], hn[k]
    return p.astype(dtype), n.astype(dtype)


def _agree(got: np.ndarray, want: np.ndarray, bound: float) -> None:
    assert got.shape == want.shape
    nan = np.isnan(want)
    np.testing.assert_array_equal(np.isnan(got), nan)
    err = np.abs(got.astype(np.float64) - want)[~nan]
    assert err.max(initial=0.0) <= bound, f"max error {err.max()} over bound {bound}"
    g = got[~np.isnan(got)]
    assert ((g >= 0) & (g <= 1)).all(), "coordinates outside [0, 1]"


@pytest.mark.parametrize("dtype", [np.float32, np.float64])
@pytest.mark.parametrize("lookup", list(LOOKUPS))
def test_compiled_lookup_agrees_with_the_oracle_on_every_isa(lookup, dtype):
    p, n = _inputs(dtype)
    want = LOOKUPS[lookup][1](p, n)
    _agree(LOOKUPS[lookup][0](p, n), want, BOUND[dtype])
    for isa in _core.supported_isas():
        out = np.empty((len(p), 2), dtype)
        _core.fake_texcoords_into(lookup, p, n, out, 0.5, isa)
        _agree(out, want, BOUND[dtype])


@pytest.mark.parametrize("dtype", [np.float32, np.float64])
def test_hard_cases_give_the_documented_values(dtype):
    p, n = _hard_cases(dtype)
    st = spheremap.normal_texcoords(p, n)
    np.testing.assert_array_equal(st[0], [0.5, 0.5])  # zero normal: the centre
    assert np.isnan(st[1]).all() and not np.isnan(st[2]).any()  # positions are not read
    np.testing.assert_allclose(st[3], [1.0, 0.5])  # infinite: its limiting direction
    np.testing.assert_allclose(st[4], [0.5 - 0.5 / 2**0.5, 0.5 + 0.5 / 2**0.5], atol=1e-7)
    m = spheremap.matcap_texcoords(p, n)
    assert np.isnan(m[1]).all() and np.isnan(m[2]).all()
    np.testing.assert_array_equal(m[0], [0.5, 0.5])
    np.testing.assert_allclose(np.hypot(*(m[14] - 0.5)), 0.5, atol=1e-7)  # the silhouette reaches the rim


@pytest.mark.parametrize("lookup", list(LOOKUPS))
def test_modelview_broadcast_and_out(lookup):
    f, oracle = LOOKUPS[lookup]
    rng = np.random.default_rng(3)
    p = rng.normal(size=(4, 1, 3)) - [0, 0, 3]
    n = rng.normal(size=(1, 5, 3))
    mv = np.eye(4)
    mv[:3, :3] = [[0.0, -2.0, 0.0], [2.0, 0.0, 0.0], [0.0, 0.0, 2.0]]
    mv[:3, 3] = [0.5, -0.25, -4.0]
    _agree(f(p, n, mv), oracle(p, n, mv), BOUND[np.float64])
    out = np.full((4, 5, 2), -1.0, np.float32)
    got = f(p.astype(np.float32), n.astype(np.float32), mv, out=out)
    assert got is out
    _agree(out, oracle(p.astype(np.float32), n.astype(np.float32), mv), BOUND[np.float32] * 2)


def test_matcap_scale_and_bad_arguments():
    p, n = _inputs(np.float64, 200)
    _agree(spheremap.matcap_texcoords(p, n, scale=0.495), reference.matcap_texcoords(p, n, scale=0.495), 2e-15)
    with pytest.raises(ValueError, match="scale"):
        spheremap.matcap_texcoords(p, n, scale=0)
    with pytest.raises(ValueError, match="mapping must be one of 'normal', 'matcap'"):
        _core.fake_texcoords_into("sphere", p, n, np.empty((len(p), 2)), 0.5)
    with pytest.raises(ValueError, match="out"):
        _core.fake_texcoords_into("normal", p, n, np.empty((len(p), 3)), 0.5)
    with pytest.raises(ValueError):
        spheremap.normal_texcoords(p[:3], n[:4])
