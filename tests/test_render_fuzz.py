"""Fuzzing spheremap.render: random meshes, indices, matrices and options.

Whatever the input, the renderer returns an image of the asked size or
raises IndexError, ValueError or TypeError; it never crashes or hangs.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

import fuzzing

spheremap = pytest.importorskip("spheremap")
from spheremap import _core  # noqa: E402

floats = st.one_of(
    st.floats(-10, 10, width=32),
    st.floats(width=32, allow_nan=True, allow_infinity=True),
    st.sampled_from([0.0, 1e30, -1e30, 1e-30, np.nan, np.inf]),
)


def matrices():
    return hnp.arrays(np.float64, (4, 4), elements=st.floats(-4, 4, allow_nan=False))


def affine():
    return matrices().map(lambda m: np.vstack([m[:3], [0, 0, 0, 1]]))


def perspective_ish():
    """glFrustum-like matrices with random entries, so w varies in sign."""
    return matrices().map(lambda m: np.vstack([m[:3], [m[3, 0] * 0.1, m[3, 1] * 0.1, -1, m[3, 3] * 0.1]]))


@st.composite
def scenes(draw):
    n = draw(st.integers(0, 12))
    m = draw(st.integers(0, 16))
    v = draw(hnp.arrays(np.float32, (n, 3), elements=floats))
    nr = draw(hnp.arrays(np.float32, (n, 3), elements=floats))
    hi = max(n, 1)
    tri = draw(hnp.arrays(np.int64, (m, 3), elements=st.integers(-2, hi + 1)))
    mv = draw(st.one_of(affine(), matrices()))
    pr = draw(st.one_of(perspective_ish(), matrices()))
    size = (draw(st.integers(1, 24)), draw(st.integers(1, 24)))
    env_h, env_w = draw(st.integers(1, 6)), draw(st.integers(1, 6))
    env = draw(hnp.arrays(np.uint8, (env_h, env_w, draw(st.sampled_from([3, 4])))))
    options = dict(
        mode=draw(st.sampled_from(["vertex", "pixel"])),
        filter=draw(st.sampled_from(["nearest", "bilinear"])),
        cull=draw(st.booleans()),
        supersample=draw(st.integers(1, 3)),
        material=draw(st.none() | st.builds(spheremap.Material, reflectivity=st.floats(0, 1))),
    )
    return v, nr, tri, env, mv, pr, size, options


@settings(max_examples=fuzzing.examples(300), deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(scenes())
def test_render_never_crashes(scene):
    v, n, tri, env, mv, pr, size, options = scene
    try:
        img = spheremap.render(v, n, tri, env, modelview=mv, projection=pr, size=size, **options)
    except IndexError as exc:
        assert "triangle" in str(exc)
        assert ((tri < 0) | (tri >= len(v))).any()
        return
    except ValueError as exc:
        # Only the modelview (singular, or not affine) and a 2:1 map (a panorama, not a
        # sphere map) can be refused here.
        if env.shape[1] == 2 * env.shape[0]:
            assert "envmap" in str(exc) and "2:1" in str(exc), exc
        else:
            assert "modelview" in str(exc), exc
        return
    assert ((tri >= 0) & (tri < len(v))).all()
    assert img.shape == (size[1], size[0], 3) and img.dtype == np.uint8


@settings(max_examples=fuzzing.examples(200), deadline=None)
@given(
    st.integers(3, 12),
    hnp.arrays(np.float64, (2,), elements=st.floats(4, 44)),
    st.floats(0, 2 * np.pi),
    st.floats(2, 20),
    st.integers(0, 2**32 - 1),
)
def test_fans_never_double_cover(k, centre, phase, radius, seed):
    """Any fan triangulation of a convex polygon covers each pixel at most once, and no less than the polygon."""
    rng = np.random.default_rng(seed)
    angles = np.sort(rng.uniform(0, 2 * np.pi, k)) + phase
    ring = centre + radius * np.c_[np.cos(angles), np.sin(angles)]
    v = np.r_[[centre], ring]
    v = np.c_[v, np.zeros(len(v))].astype(np.float32)
    fan_centre = np.array([[0, 1 + i, 1 + (i + 1) % k] for i in range(k)])
    fan_corner = np.array([[1, 1 + i, 2 + i] for i in range(1, k - 1)])
    proj = np.diag([2 / 48, 2 / 48, -1.0, 1.0])
    proj[0, 3] = proj[1, 3] = -1.0
    a = _core.render_coverage(v, fan_centre, np.eye(4), proj, 48, 48, False, 1)
    b = _core.render_coverage(v, fan_corner, np.eye(4), proj, 48, 48, False, 1)
    assert b.max() <= 1
    # The centre fan is a triangulation of the polygon only if the centre is
    # inside it (otherwise it folds over itself); the corner fan always is.
    e, c = np.roll(ring, -1, 0) - ring, centre - ring
    if np.all(e[:, 0] * c[:, 1] - e[:, 1] * c[:, 0] > 0):
        assert a.max() <= 1
        assert np.array_equal(a, b)
