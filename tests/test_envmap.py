"""Environment maps: geometry round trips, filtering, cube-map orientation, bad input.

The round trips encode direction as colour (``0.5 + 0.5 d``), so a map read
back anywhere says which direction it holds there. Figures quoted in the
report and in envmap.py's notes come from the printed measurements here
(``pytest -s tests/test_envmap.py``).
"""

import math

import numpy as np
import pytest

import spheremap
from spheremap import Environment, cube_directions, equirect_directions
from spheremap import reference as ref


def encode(d):
    return 0.5 + 0.5 * np.asarray(d)


def decode(c):
    d = 2.0 * np.asarray(c, dtype=np.float64) - 1.0
    return d / np.linalg.norm(d, axis=-1, keepdims=True)


def angle_deg(a, b):
    return np.degrees(np.arctan2(np.linalg.norm(np.cross(a, b), axis=-1), (a * b).sum(-1)))


def bilinear(image, st):
    """GL_LINEAR with GL_CLAMP_TO_EDGE on a sphere map (row 0 is t = 1), written out plainly."""
    h, w, _ = image.shape
    x = st[:, 0] * w - 0.5
    y = (1.0 - st[:, 1]) * h - 0.5
    x0, y0 = np.floor(x).astype(int), np.floor(y).astype(int)
    fx, fy = (x - x0)[:, None], (y - y0)[:, None]
    c = lambda a, n: np.clip(a, 0, n - 1)  # noqa: E731
    return (
        image[c(y0, h), c(x0, w)] * (1 - fx) * (1 - fy)
        + image[c(y0, h), c(x0 + 1, w)] * fx * (1 - fy)
        + image[c(y0 + 1, h), c(x0, w)] * (1 - fx) * fy
        + image[c(y0 + 1, h), c(x0 + 1, w)] * fx * fy
    )


@pytest.fixture(scope="module")
def direction_map():
    return spheremap.sphere_map_from_function(encode, size=256)


def test_sphere_map_is_equal_area():
    # The design notes' premise: solid angle per unit of disk area is 4 everywhere.
    rng = np.random.default_rng(0)
    rho = np.sqrt(rng.uniform(0.0, 0.98, 200))
    phi = rng.uniform(0, 2 * np.pi, 200)
    st = 0.5 + 0.5 * np.stack([rho * np.cos(phi), rho * np.sin(phi)], -1)
    h = 1e-6
    d = ref.sphere_directions(st)
    ds = ref.sphere_directions(st + [h, 0]) - d
    dt = ref.sphere_directions(st + [0, h]) - d
    # (s, t) is half the disk coordinate, so a unit of (s, t) area is 4 of disk area.
    jacobian = np.linalg.norm(np.cross(ds, dt), axis=-1) / h**2 / 4.0
    np.testing.assert_allclose(jacobian, 4.0, rtol=1e-4)


def test_direction_map_direction_round_trip(direction_map):
    """Surfaces -> sphere_texcoords -> GL bilinear lookup in the map -> direction, against the exact reflection."""
    rng = np.random.default_rng(1)
    n_pts = 100_000
    p = rng.normal(size=(n_pts, 3)) + [0.0, 0.0, -4.0]
    n = rng.normal(size=(n_pts, 3))
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    st = spheremap.sphere_texcoords(p, n)
    u = p / np.linalg.norm(p, axis=1, keepdims=True)
    r = u - 2.0 * (n * u).sum(1, keepdims=True) * n
    err = angle_deg(decode(bilinear(direction_map, st)), r)
    from_rim = np.degrees(np.arccos(np.clip(-r[:, 2], -1, 1)))  # angle from (0, 0, -1)
    # The map resolves a texel's own footprint: 2 delta / z radially, z the mirror normal's z.
    delta = 2.0 / direction_map.shape[0]
    z = np.sqrt(np.clip((1.0 + r[:, 2]) / 2.0, 0.0, 1.0))
    footprint = np.degrees(2.0 * delta / np.maximum(z, np.sqrt(delta)))
    bands = {}
    for lo, hi in [(0, 5), (5, 20), (20, 60), (60, 180)]:
        sel = (from_rim >= lo) & (from_rim < hi)
        bands[(lo, hi)] = (err[sel].max(), err[sel].mean())
        print(f"size 256, {lo:3d}-{hi:3d} deg from the rim direction: max {err[sel].max():.3f} mean {err[sel].mean():.4f} deg")
    assert bands[(60, 180)][0] < 0.05
    assert bands[(20, 60)][0] < 0.5
    assert bands[(5, 20)][1] < 1.5
    # GL's plain bilinear blends in the rim-extended texels outside the disk;
    # the renderer's (and Environment's) disk-aware read does not.
    print(f"worst error / footprint: GL bilinear {(err / footprint).max():.2f}")
    assert (err <= 1.6 * footprint).all()
    aware = angle_deg(decode(Environment.from_sphere_map(direction_map).sample(r)), r)
    print(f"worst error / footprint: disk-aware bilinear {(aware / footprint).max():.2f}")
    assert (aware <= 1.3 * footprint).all()


def test_texel_centres_hold_their_directions(direction_map):
    size = direction_map.shape[0]
    c = (np.arange(size) + 0.5) / size
    s, t = np.meshgrid(c, 1.0 - c)  # row 0 is t = 1
    d = ref.sphere_directions(np.stack([s, t], -1))
    inner = np.isfinite(d).all(-1) & (d[..., 2] > -0.5)
    err = angle_deg(decode(direction_map[inner]), d[inner])
    assert err.max() < 0.05


def test_outside_texels_hold_the_rim_colour_of_their_radius(direction_map):
    size = direction_map.shape[0]
    c = (np.arange(size) + 0.5) * 2.0 / size - 1.0
    x, y = np.meshgrid(c, -c)
    outside = x**2 + y**2 > 1.0
    colours = direction_map[outside]
    # Every outside texel is a copy of an inside one near the rim: rim directions are near (0, 0, -1).
    assert (decode(colours)[:, 2] < -0.9).all()
    # And its neighbours across the rim agree with it roughly (no black ring).
    assert np.abs(colours - 0.5).max() <= 0.5 + 1e-6
    assert colours.min() > 0.0


def test_filtered_not_point_sampled():
    # Stripes of 0 and 1 finer than any texel: a filtered map comes out grey.
    pano = np.zeros((256, 1024, 3), np.uint8)
    pano[:, ::2] = 255
    m = spheremap.sphere_map_from_equirect(pano, size=64)
    inside = np.isfinite(ref.sphere_directions(
        np.stack(np.meshgrid((np.arange(64) + 0.5) / 64, 1 - (np.arange(64) + 0.5) / 64), -1)
    )).all(-1)
    assert abs(m[inside].mean() - 0.5) < 0.01
    assert m[inside].std() < 0.05
    # Point sampling the same panorama (one bilinear tap of the finest level) is noise.
    c = (np.arange(64) + 0.5) / 64
    st = np.stack(np.meshgrid(c, 1 - c), -1)[inside]
    d = ref.sphere_directions(st)
    point = Environment.from_equirect(pano).sample(d)
    assert point.std() > 0.2


def test_equirect_sphere_equirect_round_trip():
    """Error figures of panorama -> 512 sphere map -> panorama, by angle from the map's rim direction."""
    def smooth(d):
        x, y, z = d[:, 0], d[:, 1], d[:, 2]
        return np.stack([0.5 + 0.4 * x * y + 0.1 * z, 0.5 + 0.3 * np.sin(3 * x) * y, 0.5 + 0.45 * z * z - 0.2 * y], -1)

    d = equirect_directions(512)
    from_rim = np.degrees(np.arccos(np.clip(-d[..., 2], -1, 1)))
    results = {}
    for name, fn in [("smooth", smooth), ("sky", spheremap.default_sky)]:
        pano = Environment.from_function(fn).equirect(512)
        back = spheremap.equirect_from_sphere_map(spheremap.sphere_map_from_equirect(pano, 512), 512)
        # Errors of the [0, 1] picture (the sky's HDR sun clipped, as an 8-bit map holds it).
        pano, back = np.clip(pano, 0.0, 1.0), np.clip(back, 0.0, 1.0)
        for lo, hi in [(0, 10), (10, 30), (30, 180)]:
            sel = (from_rim >= lo) & (from_rim < hi)
            mse = float(((back - pano)[sel] ** 2).mean())
            results[name, lo] = 10 * math.log10(1.0 / mse)
            print(f"{name}: {lo:3d}-{hi:3d} deg from the rim direction: mean abs {np.abs(back - pano)[sel].mean():.4f}, "
                  f"PSNR {results[name, lo]:.1f} dB")
    assert results["smooth", 0] > 44 and results["smooth", 10] > 70 and results["smooth", 30] > 75
    assert results["sky", 0] > 22 and results["sky", 30] > 30


def test_eye_from_world_turns_the_environment():
    r = spheremap.Transform.rotation(30, [1, 2, 0]).matrix[:3, :3]
    turned = spheremap.sphere_map_from_function(encode, 32, eye_from_world=r)
    # world = r.T @ eye, i.e. rows d_eye @ r. Evaluated at every sample (numpy) the two agree to rounding;
    turned_np = ref.environment_sphere_map(Environment.from_function(encode), 32, eye_from_world=r)
    same_np = ref.environment_sphere_map(Environment.from_function(lambda d: encode(d @ r)), 32)
    np.testing.assert_allclose(turned_np, same_np, atol=1e-6)
    # compiled, from each function's own world-fixed grid, to the grids' interpolation (measured 2.1e-3).
    same = spheremap.sphere_map_from_function(lambda d: encode(d @ r), 32)
    np.testing.assert_allclose(turned, same, atol=4e-3)
    # A sphere map made for a view reads back the world directions.
    env = Environment.from_sphere_map(turned, eye_from_world=r)
    eye = np.array([[0.0, 0.0, 1.0], [0.3, 0.6, 0.5], [-0.7, 0.1, 0.2]])
    eye /= np.linalg.norm(eye, axis=1, keepdims=True)
    world = eye @ r
    assert angle_deg(decode(env.sample(world)), world).max() < 1.5


# ---------------------------------------------------------------------------
# Cube maps


def labelled_faces(size=8):
    """Faces whose texels encode their own direction, and so their face and position."""
    return encode(cube_directions(size)).astype(np.float32)


def test_cube_directions_follow_the_gl_table():
    # OpenGL 4.6 table 8.19: face by major axis, then (sc, tc, ma).
    d = cube_directions(4)
    # +x face, texel row 0 column 3: s = 7/8, t = 1/8: sc = 0.75 = -rz, tc = -0.75 = -ry.
    np.testing.assert_allclose(d[0, 0, 3] / d[0, 0, 3, 0], [1, 0.75, -0.75])
    # -x: sc = +rz, tc = -ry
    np.testing.assert_allclose(d[1, 0, 3] / -d[1, 0, 3, 0], [-1, 0.75, 0.75])
    # +y: sc = +rx, tc = +rz (row 0 borders -z)
    np.testing.assert_allclose(d[2, 0, 3] / d[2, 0, 3, 1], [0.75, 1, -0.75])
    # -y: sc = +rx, tc = -rz (row 0 borders +z)
    np.testing.assert_allclose(d[3, 0, 3] / -d[3, 0, 3, 1], [0.75, -1, 0.75])
    # +z: sc = +rx, tc = -ry
    np.testing.assert_allclose(d[4, 0, 3] / d[4, 0, 3, 2], [0.75, 0.75, 1])
    # -z: sc = -rx, tc = -ry
    np.testing.assert_allclose(d[5, 0, 3] / -d[5, 0, 3, 2], [-0.75, 0.75, -1])


def test_cube_faces_read_back_at_their_texel_centres():
    faces = labelled_faces(8)
    env = Environment.from_cube(faces)
    d = cube_directions(8)
    np.testing.assert_allclose(env.sample(d.reshape(-1, 3)).reshape(faces.shape), faces, atol=1e-6)
    # A list of six images works the same, and the faces come back from env.cube().
    again = Environment.from_cube(list(faces)).cube(8, samples=1)
    np.testing.assert_allclose(again, faces, atol=2e-3)


def test_cube_to_sphere_map_orientation():
    faces = np.zeros((6, 16, 16, 3), np.uint8)
    colours = [(255, 0, 0), (0, 255, 255), (0, 255, 0), (255, 0, 255), (0, 0, 255), (255, 255, 0)]
    for k, c in enumerate(colours):
        faces[k] = c
    faces[4, :8] = (255, 255, 255)  # top half of +z, as GL samples it, is white
    m = spheremap.sphere_map_from_cube(faces, size=64)
    # Map centre: eye +z (the +z face); up from it: still +z, upper half -> white.
    np.testing.assert_allclose(m[34, 32], [0, 0, 1], atol=1e-6)
    np.testing.assert_allclose(m[29, 32], [1, 1, 1], atol=1e-6)
    # Right of centre at 60 degrees from +z: +x face (red); left: -x (cyan); top: +y (green); bottom: -y.
    for (row, col), want in [((32, 58), colours[0]), ((32, 5), colours[1]), ((5, 32), colours[2]), ((58, 32), colours[3])]:
        np.testing.assert_allclose(m[row, col] * 255, want, atol=1e-3)


def test_rgba_is_kept():
    pano = np.zeros((16, 32, 4), np.float32)
    pano[..., 3] = 0.25
    m = spheremap.sphere_map_from_equirect(pano, 16)
    assert m.shape == (16, 16, 4)
    np.testing.assert_allclose(m[..., 3], 0.25, atol=1e-6)


def test_hdr_values_survive():
    pano = np.full((16, 32, 3), 7.5, np.float32)
    np.testing.assert_allclose(spheremap.sphere_map_from_equirect(pano, 16), 7.5, rtol=1e-6)


# ---------------------------------------------------------------------------
# Bad input


@pytest.mark.parametrize(
    "call, error, words",
    [
        (lambda: spheremap.sphere_map_from_equirect(np.zeros((4, 8)), 8), ValueError, "panorama must have shape"),
        (lambda: spheremap.sphere_map_from_equirect(np.zeros((4, 8, 3), bool), 8), TypeError, "panorama"),
        (lambda: spheremap.sphere_map_from_equirect(np.full((4, 8, 3), np.nan), 8), ValueError, "NaN"),
        (lambda: spheremap.sphere_map_from_equirect(np.zeros((4, 8, 3)), 1), ValueError, "size must be in"),
        (lambda: spheremap.sphere_map_from_equirect(np.zeros((4, 8, 3)), 8, samples=0), ValueError, "samples"),
        (lambda: spheremap.sphere_map_from_equirect(np.zeros((4, 8, 3)), 8.5), TypeError, "size must be an integer"),
        (lambda: spheremap.sphere_map_from_cube(np.zeros((5, 4, 4, 3)), 8), ValueError, "six images"),
        (lambda: spheremap.sphere_map_from_cube([np.zeros((4, 4, 3))] * 5, 8), ValueError, "six images"),
        (lambda: spheremap.sphere_map_from_cube([np.zeros((4, 5, 3))] * 6, 8), ValueError, "square"),
        (lambda: spheremap.sphere_map_from_function(42, 8), TypeError, "fn must be callable"),
        (lambda: spheremap.sphere_map_from_function(lambda d: d[:, :2], 8), ValueError, "fn must map"),
        (lambda: spheremap.sphere_map_from_function(lambda d: d * np.nan, 8), ValueError, "NaN"),
        (lambda: spheremap.sphere_map_from_function(encode, 8, eye_from_world=np.diag([2, 1, 1])), ValueError, "rotation"),
        (lambda: spheremap.equirect_from_sphere_map(np.zeros((8, 8, 2)), 16), ValueError, "sphere_map"),
    ],
)
def test_bad_input_names_the_argument(call, error, words):
    with pytest.raises(error, match=words):
        call()
