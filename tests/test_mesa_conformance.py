"""spheremap.sphere_texcoords against Mesa's real GL_SPHERE_MAP (llvmpipe).

Mesa is the reference implementation here; ``mesa_gl`` asks it through GL
feedback mode.  Each scene is a fixed, seeded set of float32 vertices,
normals and a modelview.

Tolerance, and where it comes from
----------------------------------
Mesa computes in float32 and its error in (s, t) grows like 1/m near the
rim of the map (m = 2 |r + (0, 0, 1)|): a rounding error of a few float32
ulps in r moves s by that much divided by m.  Measured over every scene
below against the float64 formula, max |mesa - f64| * m was 4.1e-7 and
max |mesa - f64| was 5.2e-6, at m = 0.02 (Mesa 22.3.6, llvmpipe, LLVM 15;
run with -s to see them per scene).  So
``|a - b| <= K / m + ABS_FLOOR`` is the shape of the bound, with
``MESA_DM_BOUND`` about 2.5 times the measurement; a candidate is allowed
its own K on top (``CANDIDATE_DM_BOUND``).

Vertices with m < ``M_MIN`` are left out: there r is within ~1e-3 of
(0, 0, -1), the direction to the map's rim is decided by rounding, and
Mesa returns NaN at m == 0 exactly (rsqrt(0) * 0) where spheremap
returns a rim point.  The test checks that Mesa's NaNs occur only there.

If Mesa cannot be reached the tests fail when CI is set (CI=true) and
skip elsewhere; without a built spheremap the tests that need it do the
same, while the Mesa-vs-float64 checks still run.
"""

from __future__ import annotations

import os
import sys

import numpy as np
import pytest

try:
    import mesa_gl
except ImportError:  # tests/ not on sys.path (e.g. a rootdir-based import mode)
    sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
    import mesa_gl

IN_CI = os.environ.get("CI", "").strip().lower() in ("1", "true", "yes")

# Measured max |mesa - f64| * m: 4.1e-7 (see the module docstring); 2.5x margin.
MESA_DM_BOUND = 1.0e-6
# Half a float32 ulp just below 1.0 is 3e-8; s, t are stored as float32 near 0.5..1.
ABS_FLOOR = 2.0e-7
# Closer to the rim than this the direction of r is not determined by float32 inputs.
M_MIN = 1.0e-3
# What each candidate may add to K on top of Mesa's own error.  "exact" is a
# float32 kernel, so it is given Mesa's own allowance; "fast" uses an estimated
# rsqrt refined by one Newton step (about 3e-7 relative, shared/NOTES.md),
# applied in two normalisations and in 1/m; spheremap.reference is float64.
# Checked with stand-ins (a float32 numpy textbook kernel; the same with every
# rsqrt off by 3e-7 relative): max |candidate - mesa| * m was 4.4e-7 and 1.2e-6.
CANDIDATE_DM_BOUND = {"exact": 1.0e-6, "fast": 4.0e-6, "reference": 0.0}


def _fail_or_skip(reason: str) -> None:
    if IN_CI:
        pytest.fail(reason + " (CI is set, so this fails instead of skipping)", pytrace=False)
    pytest.skip(reason)


@pytest.fixture(scope="module")
def mesa():
    ok, why = mesa_gl.available()
    if not ok:
        _fail_or_skip(f"Mesa OpenGL is unavailable: {why}")
    return mesa_gl.context()


@pytest.fixture(scope="module")
def spheremap_module():
    try:
        import spheremap
    except ImportError as exc:
        _fail_or_skip(f"spheremap is not importable (not built?): {exc}")
    return spheremap


# ---------------------------------------------------------------------------
# Scenes
# ---------------------------------------------------------------------------


def _rotation(axis, angle) -> np.ndarray:
    axis = np.asarray(axis, dtype=np.float64)
    axis = axis / np.linalg.norm(axis)
    k = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    return np.eye(3) + np.sin(angle) * k + (1 - np.cos(angle)) * (k @ k)


def _affine(linear, translation) -> np.ndarray:
    m = np.eye(4)
    m[:3, :3] = linear
    m[:3, 3] = translation
    return m.astype(np.float32)  # what GL receives; spheremap is given the same


def _look_at(eye, target, up) -> np.ndarray:
    eye, target, up = (np.asarray(v, dtype=np.float64) for v in (eye, target, up))
    forward = target - eye
    forward /= np.linalg.norm(forward)
    side = np.cross(forward, up)
    side /= np.linalg.norm(side)
    true_up = np.cross(side, forward)
    rot = np.stack([side, true_up, -forward])
    return _affine(rot, -rot @ eye)


def _unit(v):
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def uv_sphere(rings: int, segments: int, radius: float = 1.0):
    """Vertices, unit normals and triangles of a latitude-longitude sphere at the origin."""
    theta = np.linspace(0.0, np.pi, rings + 1)
    phi = np.linspace(0.0, 2.0 * np.pi, segments + 1)
    th, ph = np.meshgrid(theta, phi, indexing="ij")
    normals = np.stack([np.sin(th) * np.cos(ph), np.cos(th), np.sin(th) * np.sin(ph)], -1)
    normals = normals.reshape(-1, 3)
    idx = np.arange((rings + 1) * (segments + 1)).reshape(rings + 1, segments + 1)
    a, b = idx[:-1, :-1].ravel(), idx[:-1, 1:].ravel()
    c, d = idx[1:, :-1].ravel(), idx[1:, 1:].ravel()
    triangles = np.concatenate([np.stack([a, c, b], -1), np.stack([b, c, d], -1)])
    return (radius * normals).astype(np.float32), normals.astype(np.float32), triangles


def _random_in_front(rng, n):
    return np.c_[rng.uniform(-2, 2, (n, 2)), rng.uniform(-6, -1, n)].astype(np.float32)


def scene_random_unit():
    rng = np.random.default_rng(101)
    return _random_in_front(rng, 4000), _unit(rng.normal(size=(4000, 3))).astype(np.float32), None


def scene_random_unnormalised():
    rng = np.random.default_rng(102)
    normals = rng.normal(size=(4000, 3)) * 10.0 ** rng.uniform(-3, 3, (4000, 1))
    return _random_in_front(rng, 4000), normals.astype(np.float32), None


def scene_sphere_from_camera():
    positions, normals, _ = uv_sphere(48, 96)
    return positions, normals, _look_at([1.5, 2.0, 5.0], [0.0, 0.0, 0.0], [0.0, 1.0, 0.0])


def scene_rotation_translation():
    rng = np.random.default_rng(104)
    positions = rng.uniform(-1.5, 1.5, (4000, 3)).astype(np.float32)
    normals = _unit(rng.normal(size=(4000, 3))).astype(np.float32)
    return positions, normals, _affine(_rotation([1, 2, 3], 0.7), [0.3, -0.5, -4.0])


def scene_scale_shear():
    rng = np.random.default_rng(105)
    positions = rng.uniform(-1.5, 1.5, (4000, 3)).astype(np.float32)
    normals = rng.normal(size=(4000, 3)) * 10.0 ** rng.uniform(-2, 2, (4000, 1))
    linear = _rotation([1, -1, 0.5], 0.4) @ np.array([[2.0, 0.7, 0.0], [0.0, 0.5, 0.3], [0.0, 0.0, 1.5]])
    return positions, normals.astype(np.float32), _affine(linear, [0.2, 0.1, -6.0])


def scene_float32_wide_range():
    """Distances 1e-2..1e4 from the eye, normal lengths 1e-6..1e6."""
    rng = np.random.default_rng(106)
    direction = _unit(rng.normal(size=(4000, 3)))
    direction[:, 2] = -np.abs(direction[:, 2]) - 0.2
    positions = direction * 10.0 ** rng.uniform(-2, 4, (4000, 1))
    normals = rng.normal(size=(4000, 3)) * 10.0 ** rng.uniform(-6, 6, (4000, 1))
    return positions.astype(np.float32), normals.astype(np.float32), None


SCENES = {
    "random-unit-normals": scene_random_unit,
    "random-unnormalised-normals": scene_random_unnormalised,
    "sphere-from-camera": scene_sphere_from_camera,
    "rotation-translation": scene_rotation_translation,
    "scale-shear": scene_scale_shear,
    "float32-wide-range": scene_float32_wide_range,
}


# ---------------------------------------------------------------------------
# Comparison
# ---------------------------------------------------------------------------


def compared(mesa_st, m):
    """Vertices that take part in comparisons: Mesa finite and m >= M_MIN."""
    return np.isfinite(mesa_st).all(axis=-1) & (m >= M_MIN)


def assert_agrees_with_mesa(candidate, mesa_st, m, candidate_dm_bound, what):
    """|candidate - mesa| <= (MESA_DM_BOUND + candidate_dm_bound) / m + ABS_FLOOR per vertex."""
    candidate = np.asarray(candidate, dtype=np.float64)
    assert candidate.shape == mesa_st.shape, f"{what}: shape {candidate.shape} != {mesa_st.shape}"
    keep = compared(mesa_st, m)
    assert keep.mean() > 0.5, f"{what}: only {keep.sum()} of {keep.size} vertices comparable"
    cand, ref, mk = candidate[keep], mesa_st[keep].astype(np.float64), m[keep]
    bad_nan = ~np.isfinite(cand).all(axis=-1)
    err = np.where(bad_nan, np.inf, np.abs(cand - ref).max(axis=-1))
    tol = (MESA_DM_BOUND + candidate_dm_bound) / mk + ABS_FLOOR
    over = err > tol
    if over.any():
        worst = np.argsort(-(err / tol))[:5]
        rows = "\n".join(
            f"  vertex {np.flatnonzero(keep)[i]}: got {cand[i]}, mesa {ref[i]}, "
            f"|diff| {err[i]:.3g} > tol {tol[i]:.3g} (m = {mk[i]:.3g})"
            for i in worst
        )
        pytest.fail(f"{what}: {over.sum()} of {over.size} vertices disagree with Mesa\n{rows}")
    return float(err.max())


@pytest.fixture(scope="module")
def mesa_answers(mesa):
    """Mesa's (s, t), the float64 formula and m for every scene, computed once."""
    answers = {}
    for name, build in SCENES.items():
        positions, normals, modelview = build()
        st = mesa_gl.sphere_map_texcoords(positions, normals, modelview)
        reference = mesa_gl.reference_sphere_map(positions, normals, modelview)
        _, m = mesa_gl.reflection_vectors(positions, normals, modelview)
        answers[name] = (positions, normals, modelview, st, reference, m)
    return answers


# ---------------------------------------------------------------------------
# Mesa against the float64 formula: validates the helper, measures Mesa
# ---------------------------------------------------------------------------


@pytest.mark.parametrize("scene", list(SCENES))
def test_mesa_matches_float64_formula(mesa_answers, scene, record_property):
    positions, normals, modelview, st, reference, m = mesa_answers[scene]
    assert st.dtype == np.float32 and st.shape == (len(positions), 2)
    nan = ~np.isfinite(st).all(axis=-1)
    assert not (nan & (m >= M_MIN)).any(), "Mesa gave NaN away from the singularity"
    keep = compared(st, m)
    diff = np.abs(st[keep] - reference[keep]).max(axis=-1)
    record_property("max_abs_diff", float(diff.max()))
    record_property("max_abs_diff_times_m", float((diff * m[keep]).max()))
    print(f"\n{scene}: {keep.sum()} vertices, max|mesa-f64| = {diff.max():.3g}, "
          f"max|mesa-f64|*m = {(diff * m[keep]).max():.3g}, min m = {m[keep].min():.3g}")
    assert_agrees_with_mesa(reference, st, m, 0.0, f"float64 formula on {scene}")


def test_mesa_singularity_is_nan_or_centre(mesa):
    """r = (0, 0, -1) exactly: Mesa 22.3 gives NaN; older Mesa code gave the centre (0.5, 0.5)."""
    positions = np.array([[0, 0, -1], [0, 0, -5], [0.0, 0.0, -1.0]], np.float32)
    normals = np.array([[1, 0, 0], [0, 1, 0], [1, 1, 0]], np.float32)
    st = mesa_gl.sphere_map_texcoords(positions, normals)
    _, m = mesa_gl.reflection_vectors(positions, normals)
    assert np.all(m == 0)
    nan = np.isnan(st).all(axis=-1)
    centre = np.all(st == 0.5, axis=-1)
    assert np.all(nan | centre), f"unexpected answer at the singularity: {st}"
    assert not compared(st, m).any()


def test_modelview_convention(mesa):
    """eye = M @ [x, y, z, 1]: a translation in M's last column must move the vertex."""
    translate = _affine(np.eye(3), [0.0, 0.0, -5.0])
    # At (0, 0, -5) facing the eye, r = (0, 0, 1): the centre of the map.
    st = mesa_gl.sphere_map_texcoords([[0, 0, 0]], [[0, 0, 1]], translate)
    np.testing.assert_allclose(st, [[0.5, 0.5]], atol=1e-6)
    # Off axis, against the formula with the same convention; a rotation about
    # z checks the matrix is not transposed (the transpose rotates the other way).
    m = _affine(_rotation([0, 0, 1], 0.5) @ np.diag([1.0, 2.0, 1.0]), [0.5, -0.25, -3.0])
    p, n = [[0.3, 0.1, 0.2]], [[0.2, 0.5, 1.0]]
    st = mesa_gl.sphere_map_texcoords(p, n, m)
    np.testing.assert_allclose(st, mesa_gl.reference_sphere_map(p, n, m), atol=1e-6)
    transposed = m.copy()
    transposed[:3, :3] = m[:3, :3].T
    assert np.abs(st - mesa_gl.reference_sphere_map(p, n, transposed)).max() > 1e-2


def test_large_batch_is_ordered(mesa):
    rng = np.random.default_rng(7)
    positions = _random_in_front(rng, 70_000)  # more than one feedback chunk
    normals = rng.normal(size=(70_000, 3)).astype(np.float32)
    # (How long Mesa takes is not this test's business: issue 24.)
    st = mesa_gl.sphere_map_texcoords(positions, normals)
    _, m = mesa_gl.reflection_vectors(positions, normals)
    assert_agrees_with_mesa(mesa_gl.reference_sphere_map(positions, normals), st, m, 0.0, "70k batch")
    # Leading dimensions are kept.
    st2 = mesa_gl.sphere_map_texcoords(positions[:12].reshape(3, 4, 3), normals[:12].reshape(3, 4, 3))
    np.testing.assert_array_equal(st2.reshape(12, 2), st[:12])


# ---------------------------------------------------------------------------
# The comparison really fails on wrong answers
# ---------------------------------------------------------------------------


def test_comparison_rejects_wrong_answers(mesa_answers):
    positions, normals, modelview, st, reference, m = mesa_answers["scale-shear"]
    fail = pytest.fail.Exception

    # A single small perturbation of a well-conditioned vertex.
    i = int(np.argmax(m))
    perturbed = reference.copy()
    perturbed[i, 0] += 2e-5
    with pytest.raises(fail):
        assert_agrees_with_mesa(perturbed, st, m, CANDIDATE_DM_BOUND["exact"], "perturbed")

    # NaN where Mesa has an answer.
    with_nan = reference.copy()
    with_nan[i] = np.nan
    with pytest.raises(fail):
        assert_agrees_with_mesa(with_nan, st, m, CANDIDATE_DM_BOUND["exact"], "nan")

    # Classic mistakes: normals through M instead of its inverse transpose,
    # the transposed matrix, and a missing GL_NORMALIZE.
    mv = modelview.astype(np.float64)
    eye = positions @ mv[:3, :3].T + mv[:3, 3]
    no_normal_matrix = mesa_gl.reference_sphere_map(eye, normals @ mv[:3, :3].T)
    with pytest.raises(fail):
        assert_agrees_with_mesa(no_normal_matrix, st, m, CANDIDATE_DM_BOUND["exact"], "normal via M")
    transposed = np.eye(4)
    transposed[:3, :3] = mv[:3, :3].T
    transposed[:3, 3] = mv[:3, 3]
    with pytest.raises(fail):
        assert_agrees_with_mesa(
            mesa_gl.reference_sphere_map(positions, normals, transposed),
            st, m, CANDIDATE_DM_BOUND["exact"], "transposed",
        )
    ne = normals @ np.linalg.inv(mv[:3, :3])  # = (inv(M)^T n) row-wise, not renormalised
    u = eye / np.linalg.norm(eye, axis=-1, keepdims=True)
    r = u - 2 * np.sum(ne * u, axis=-1, keepdims=True) * ne
    mm = 2 * np.sqrt(r[:, 0] ** 2 + r[:, 1] ** 2 + (r[:, 2] + 1) ** 2)
    with np.errstate(all="ignore"):
        no_normalize = r[:, :2] / mm[:, None] + 0.5
    with pytest.raises(fail):
        assert_agrees_with_mesa(no_normalize, st, m, CANDIDATE_DM_BOUND["exact"], "no normalize")


# ---------------------------------------------------------------------------
# spheremap against Mesa
# ---------------------------------------------------------------------------


@pytest.mark.parametrize("precision", ["exact", "fast"])
@pytest.mark.parametrize("scene", list(SCENES))
def test_spheremap_matches_mesa(spheremap_module, mesa_answers, scene, precision, record_property):
    positions, normals, modelview, st, _, m = mesa_answers[scene]
    try:
        got = spheremap_module.sphere_texcoords(positions, normals, modelview, precision=precision)
    except ValueError as exc:
        if precision != "exact" and "precision" in str(exc):
            pytest.skip(f"spheremap has no precision={precision!r}: {exc}")
        raise
    got = np.asarray(got)
    assert got.shape == st.shape
    worst = assert_agrees_with_mesa(
        got, st, m, CANDIDATE_DM_BOUND[precision], f"sphere_texcoords(precision={precision!r}) on {scene}"
    )
    record_property("max_abs_diff_vs_mesa", worst)


@pytest.mark.parametrize("scene", list(SCENES))
def test_spheremap_reference_matches_mesa(spheremap_module, mesa_answers, scene):
    """The package's numpy oracle (stable form, float64) against Mesa."""
    reference = pytest.importorskip("spheremap.reference")
    positions, normals, modelview, st, _, m = mesa_answers[scene]
    got = reference.sphere_texcoords(positions, normals, modelview)
    assert_agrees_with_mesa(got, st, m, CANDIDATE_DM_BOUND["reference"], f"spheremap.reference on {scene}")


# ---------------------------------------------------------------------------
# The rendering helper (for later rasterizer conformance tests)
# ---------------------------------------------------------------------------


def _gradient_envmap(size=64):
    """Red grows with s (left to right), green with t (bottom to top), blue constant."""
    s = (np.arange(size) + 0.5) / size
    env = np.zeros((size, size, 3), np.uint8)
    env[..., 0] = np.rint(255 * s)[None, :]
    env[..., 1] = np.rint(255 * s[::-1])[:, None]  # row 0 is the top: t near 1
    env[..., 2] = 128
    return env


def test_render_orthographic_mirror_ball_shows_the_map(mesa):
    """A unit mirror sphere seen orthographically reproduces its sphere map.

    Texgen always takes u from the eye to the vertex, whatever the
    projection, so the sphere is put far away (distance 1000) where
    u = (0, 0, -1) to within 1e-3.  Then at the sphere point (x, y, z)
    s = (x + 1) / 2, t = (y + 1) / 2: linear on screen, so per-vertex
    interpolation is exact and the image is the map itself (inside the disk).
    """
    vertices, normals, triangles = uv_sphere(64, 128)
    env = _gradient_envmap()
    distance = 1000.0
    modelview = _affine(np.eye(3), [0.0, 0.0, -distance])
    near, far = distance - 2.0, distance + 2.0
    projection = np.array(  # glOrtho(-1, 1, -1, 1, near, far)
        [[1, 0, 0, 0], [0, 1, 0, 0],
         [0, 0, -2 / (far - near), -(far + near) / (far - near)], [0, 0, 0, 1]], np.float64
    )
    size = 96
    image = mesa_gl.render_sphere_mapped(vertices, normals, triangles, env, modelview, projection, size)
    assert image.shape == (size, size, 3) and image.dtype == np.uint8

    centre = (np.arange(size) + 0.5) / size * 2 - 1  # pixel centres in NDC
    x, y = np.meshgrid(centre, -centre)  # row 0 at the top: y = +1
    inside = x**2 + y**2 < 0.9**2
    outside = x**2 + y**2 > 1.05**2
    assert np.all(image[outside] == 0), "background must be black"
    expected_r = 255 * (x + 1) / 2
    expected_g = 255 * (y + 1) / 2
    # Measured: at most 0.83 levels off (texel interpolation, 8-bit rounding, u not
    # quite (0, 0, -1)).  A flipped or transposed image is off by up to 255.
    assert np.abs(image[..., 0][inside] - expected_r[inside]).max() <= 2
    assert np.abs(image[..., 1][inside] - expected_g[inside]).max() <= 2
    assert np.all(np.abs(image[..., 2][inside].astype(int) - 128) <= 1)


def test_render_depth_test_keeps_the_nearer_surface(mesa):
    """Two overlapping squares facing the eye, drawn far-then-near and near-then-far."""
    env = np.zeros((4, 4, 3), np.uint8)
    env[:, :2] = (255, 0, 0)  # left half red: s < 0.5
    env[:, 2:] = (0, 0, 255)  # right half blue
    # Normals tilted left or right pick a colour: tilting toward +x reflects to +x (blue).
    def square(z, tilt):
        v = np.array([[-1, -1, z], [1, -1, z], [1, 1, z], [-1, 1, z]], np.float32)
        n = np.tile(np.float32([tilt, 0, 1]), (4, 1))
        return v, n

    near_v, near_n = square(-2.0, 0.3)   # blue
    far_v, far_n = square(-4.0, -0.3)    # red
    projection = np.array(  # glFrustum(-1, 1, -1, 1, 1, 10)
        [[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, -11 / 9, -20 / 9], [0, 0, -1, 0]], np.float64
    )
    tris = np.array([[0, 1, 2], [0, 2, 3], [4, 5, 6], [4, 6, 7]])
    for order in ((far_v, far_n, near_v, near_n), (near_v, near_n, far_v, far_n)):
        v = np.concatenate([order[0], order[2]])
        n = np.concatenate([order[1], order[3]])
        image = mesa_gl.render_sphere_mapped(v, n, tris, env, np.eye(4), projection, (40, 30))
        assert image.shape == (30, 40, 3)
        middle = image[15, 20]
        assert tuple(middle) == (0, 0, 255), f"nearer (blue) square must win, got {middle}"
