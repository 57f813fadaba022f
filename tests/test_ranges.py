"""Coordinates stay in [0, 1]; a finite panorama near float32's limit stays finite (issue 27, item 24).

The sphere-map index lies in [0, 1] exactly, but each precision mode's
rounding could step past it by up to its bound at the rim (t = -4.1e-5 in
approx mode, -1.9e-8 in exact float32): every mode and dtype now clamps,
and a NaN input still gives NaN. The environment filters sum float32
colours; a texel near ``f32::MAX`` overflowed that sum to inf, and now the
mean is formed in float64 where it does.
"""

from __future__ import annotations

import numpy as np
import pytest

import spheremap


def _rim_cases(dtype, count=1 << 18, seed=5):
    """Eye rays grazing the surface: reflections nearly straight away from the
    viewer, whose (s, t) lie on the map's rim, where rounding can step out."""
    rng = np.random.default_rng(seed)
    theta = rng.uniform(0, 2 * np.pi, count)
    delta = np.exp(rng.uniform(np.log(1e-12), np.log(1e-2), count)) * rng.choice([-1, 1], count)
    n = np.stack([np.cos(theta), np.sin(theta), delta], axis=1)
    p = np.stack([rng.normal(size=count) * 1e-3, rng.normal(size=count) * 1e-3, -np.ones(count)], axis=1)
    return p.astype(dtype), n.astype(dtype)


@pytest.mark.parametrize("dtype", [np.float32, np.float64])
@pytest.mark.parametrize("precision", ["exact", "fast", "approx"])
def test_texcoords_at_the_rim_stay_in_the_unit_square(dtype, precision):
    p, n = _rim_cases(dtype)
    # NaN, infinite, zero and huge inputs among them.
    p[:4] = [[np.nan, 0, -1], [0, 0, -1], [0, 0, 0], [0, 0, -1]]
    n[:4] = [[0, 0, 1], [np.inf, 0, 0], [1, 0, 0], [0, 0, 0]]
    st = spheremap.sphere_texcoords(p, n, precision=precision)
    assert np.isnan(st[0]).all()
    rest = st[1:]
    assert not np.isnan(rest).any()
    assert rest.min() >= 0.0 and rest.max() <= 1.0, (rest.min(), rest.max())
    # The rim is reached: these are the cases that stepped outside.
    assert rest.min() < 1e-6 and rest.max() > 1 - 1e-6
    for isa in spheremap._core.supported_isas():
        got = np.empty((len(p), 2), dtype)
        spheremap._core.sphere_texcoords(p, n, got, precision, isa_name=isa)
        np.testing.assert_array_equal(np.isnan(got), np.isnan(st))
        assert np.nanmin(got) >= 0.0 and np.nanmax(got) <= 1.0, isa


def test_a_finite_panorama_near_the_float32_limit_gives_finite_maps():
    pano = np.full((32, 64, 3), 0.5, np.float32)
    pano[10:14, 20:24] = 3e38  # finite, but four of them sum past float32's max
    env = spheremap.Environment.from_equirect(pano)
    for made in (env.cube(16), env.sphere_map(16), env.equirect(32)):
        assert np.isfinite(made).all()
        assert made.max() <= 3e38 * (1 + 1e-6) and made.max() > 1e36
        assert made.min() >= 0.5 * (1 - 1e-6)
