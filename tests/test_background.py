"""The world behind the model (background="environment"), and framing a model in its own units."""

import numpy as np
import pytest

import spheremap
from spheremap import Camera, Environment, Mesh, Scene, Transform
from spheremap.builtin import default_sky_environment


def smooth(d):
    return 0.5 + 0.5 * d


def test_an_orthographic_view_shows_one_direction():
    env = Environment.from_function(smooth)
    picture = env.view(np.diag([1.0, 1.0, -1.0, 1.0]), (5, 3))
    want = np.round(np.clip(env.sample([[0.0, 0.0, -1.0]])[0], 0, 1) * 255)
    assert picture.shape == (3, 5, 3) and picture.dtype == np.uint8
    assert (picture == want).all()


@pytest.mark.parametrize("aspect", [1.0, 2.0, 0.5])
def test_each_pixel_shows_its_eye_ray(aspect):
    cam = Camera([0, 0, 0], [0, 0, -1], fovy=90, near=0.1, far=10)
    width, height = int(32 * aspect), 32
    picture = Environment.from_function(smooth).view(cam.projection_matrix(width / height), (width, height))
    # the ray through pixel (i, j) of a 90-degree view: (x * aspect, y, -1) in the eye frame
    j, i = np.meshgrid(np.arange(width), np.arange(height))
    x = ((j + 0.5) / width * 2 - 1) * aspect
    y = 1 - (i + 0.5) / height * 2
    d = np.stack([x, y, -np.ones_like(x)], axis=-1)
    d /= np.linalg.norm(d, axis=-1, keepdims=True)
    want = np.round((0.5 + 0.5 * d) * 255)
    assert np.abs(picture.astype(int) - want).max() <= 1


def test_the_view_follows_the_camera_rotation():
    env = Environment.from_function(smooth)
    cam = Camera([0, 0, 0], [1, 0, 0], fovy=10, near=0.1, far=10)  # looking along +x
    picture = env.view(cam.projection_matrix(1.0), 9, eye_from_world=cam.view_matrix())
    assert np.abs(picture[4, 4].astype(int) - np.round(smooth(np.array([1.0, 0, 0])) * 255)).max() <= 2


def quad_call(**kw):
    v = np.array([[-1, -1, 0], [1, -1, 0], [1, 1, 0], [-1, 1, 0]], np.float32)
    n = np.tile(np.float32([0, 0, 1]), (4, 1))
    t = np.array([[0, 1, 2], [0, 2, 3]])
    mv = np.eye(4)
    mv[2, 3] = -3.0
    cam = Camera([0, 0, 3], [0, 0, 0], fovy=50, near=0.5, far=10)
    env = spheremap.sphere_map_from_function(smooth, 32)
    args = dict(modelview=mv, projection=cam.projection_matrix(1.0), size=(24, 24))
    args.update(kw)
    return spheremap.render(v, n, t, env, **args), env, args


@pytest.mark.parametrize("supersample", [1, 3])
def test_a_background_picture_blends_as_a_background_colour_does(supersample):
    colour = (200, 40, 90)
    plain, _, args = quad_call(background=colour, supersample=supersample)
    picture = np.empty((24, 24, 3), np.uint8)
    picture[...] = colour
    drawn, _, _ = quad_call(background=picture, supersample=supersample)
    assert np.abs(plain.astype(int) - drawn.astype(int)).max() <= 1
    inside = (plain != colour).any(axis=2)
    assert 0.1 < inside.mean() < 0.9


def test_environment_background_shows_the_map_where_nothing_is_drawn():
    image, env, args = quad_call(background="environment")
    plain, _, _ = quad_call(background=(1, 2, 3))
    behind = Environment.from_sphere_map(env).view(args["projection"], args["size"])
    empty = (plain == (1, 2, 3)).all(axis=2)
    assert empty.any() and (~empty).any()
    assert (image[empty] == behind[empty]).all()
    assert np.abs(image[~empty].astype(int) - plain[~empty].astype(int)).max() <= 1


def test_background_picture_of_the_wrong_shape_is_refused():
    with pytest.raises(ValueError, match="background as an image.*uint8.*24, 24"):
        quad_call(background=np.zeros((10, 10, 3), np.uint8))
    with pytest.raises(ValueError, match="background.*'environment'"):
        quad_call(background="sky")


def test_scene_background_is_the_world_fixed_environment():
    scene = spheremap.default_scene()
    cam = scene.camera
    want = default_sky_environment().view(cam.projection_matrix(1.5), (48, 32), eye_from_world=cam.view_matrix())
    assert (scene.background((48, 32)) == want).all()


def test_scene_render_defaults_match_the_command_line(monkeypatch):
    seen = {}

    def fake(*args, **kwargs):
        seen.update(kwargs)
        w, h = kwargs["size"]
        return np.zeros((h, w, 3), np.uint8)

    monkeypatch.setattr(spheremap.scene, "_rasterizer", fake)
    scene = Scene(spheremap.sphere_mesh(stacks=6, slices=8), Camera([0, 0, 4]), envmap=None, envmap_size=16)
    scene.render((16, 8))
    assert seen["supersample"] == 2
    assert isinstance(seen["background"], np.ndarray) and seen["background"].shape == (8, 16, 3)


@pytest.mark.parametrize("seed", range(6))
def test_framing_puts_every_point_in_view_and_fills_it(seed):
    rng = np.random.default_rng(seed)
    points = rng.normal(size=(200, 3)) * rng.uniform(0.01, 100, 3) + rng.uniform(-1000, 1000, 3)
    direction = rng.normal(size=3)
    aspect = float(rng.uniform(0.3, 3))
    fovy = float(rng.uniform(10, 120))
    cam = Camera.framing(points, direction=direction, up=np.cross(direction, [1.0, 0.3, 0.1]), aspect=aspect,
                         fovy=fovy)
    clip = np.c_[points, np.ones(len(points))] @ (cam.projection_matrix(aspect) @ cam.view_matrix()).T
    ndc = clip[:, :3] / clip[:, 3:]
    assert (np.abs(ndc) <= 1).all()  # in the picture, and between near and far
    assert np.abs(ndc[:, :2]).max() > 0.3  # and not lost in the middle of it


def test_framing_an_orthographic_view():
    points = np.array([[0, 0, 0], [10, 2, 1]], float)
    cam = Camera.framing(points, orthographic=True, aspect=2.0)
    clip = np.c_[points, np.ones(2)] @ (cam.projection_matrix(2.0) @ cam.view_matrix()).T
    assert (np.abs(clip[:, :3]) <= 1).all()


def test_in_view():
    mesh = spheremap.sphere_mesh(stacks=6, slices=8)
    scene = Scene(mesh, Camera([0, 0, 5]), envmap=None)
    assert scene.in_view(32)
    scene.transform = Transform.translation([0, 0, 20])  # behind the camera
    assert not scene.in_view(32)
    scene.transform = Transform.translation([50, 0, 0])  # off to the side
    assert not scene.in_view(32)
    scene.mesh = Mesh(mesh.vertices, mesh.normals, np.zeros((0, 3), int))
    assert not scene.in_view(32)


@pytest.mark.parametrize("size", [(1, 1), (4, 2), (1, 5), (5, 1), (2, 2)])
def test_views_of_tiny_pictures(size):
    cam = Camera([0, 0, 0], [0, 0, -1], fovy=60)
    picture = Environment.from_function(smooth).view(cam.projection_matrix(size[0] / size[1]), size)
    assert picture.shape == (size[1], size[0], 3)


def test_replacing_the_environment_replaces_the_scene_background():
    # The background cache keys the environment by id(); a replaced one can be
    # freed and its id handed to the next, so assigning envmap must drop it.
    red = Environment.from_function(lambda d: np.tile([1.0, 0.0, 0.0], (len(d), 1)))
    scene = Scene(spheremap.sphere_mesh(stacks=6, slices=8), Camera([0, 0, 4]), envmap=red, envmap_size=16)
    first = scene.background((16, 8))
    assert (first[..., 0] > 200).all() and (first[..., 2] < 50).all()
    # The cache's key as it stood; the next environment is given the same id,
    # as CPython may do once the first is freed.
    key = scene._background_cache[0]
    blue = Environment.from_function(lambda d: np.tile([0.0, 0.0, 1.0], (len(d), 1)))
    scene.envmap = blue
    if scene._background_cache is not None:  # a cache that outlived the assignment
        scene._background_cache = ((id(blue),) + key[1:], scene._background_cache[1])
    second = scene.background((16, 8))
    assert (second[..., 2] > 200).all() and (second[..., 0] < 50).all()


def _numpy_pixel_directions(projection, width, height):
    """The eye rays as numpy made them before the compiled pass: (W H, 3) unit rows, and the
    angle between the centre pixel's ray and its right and lower neighbours' (the larger)."""
    inverse = np.linalg.inv(projection)
    x = (np.arange(width) + 0.5) * (2.0 / width) - 1.0
    y = 1.0 - (np.arange(height) + 0.5) * (2.0 / height)
    ends = []
    for z in (-1.0, 1.0):
        eye = [(y * inverse[k, 1] + (z * inverse[k, 2] + inverse[k, 3]))[:, None] + (x * inverse[k, 0])[None, :]
               for k in range(4)]
        ends.append([eye[k] / eye[3] for k in range(3)])
    d = np.stack([ends[1][k] - ends[0][k] for k in range(3)], axis=-1).reshape(-1, 3)
    d = d / np.linalg.norm(d, axis=1, keepdims=True)
    ci, cj = height // 2, width // 2
    centre = ci * width + cj
    neighbours = []
    if width > 1:
        neighbours.append(centre + 1 if cj + 1 < width else centre - 1)
    if height > 1:
        neighbours.append(centre + width if ci + 1 < height else centre - width)
    step = max([float(np.arccos(np.clip(d[centre] @ d[n], -1.0, 1.0))) for n in neighbours], default=0.0)
    return d, step


@pytest.mark.parametrize("size", [(1, 1), (2, 1), (1, 7), (101, 33), (64, 64)])
@pytest.mark.parametrize("kind", ["perspective", "wide", "orthographic"])
def test_the_compiled_eye_rays_are_numpys_to_an_ulp(size, kind):
    from spheremap import _core

    width, height = size
    if kind == "orthographic":
        projection = np.diag([0.5, 2.0, -0.1, 1.0])
    else:
        projection = Camera([3, 1, 2], [0, 0, 0], fovy=40 if kind == "perspective" else 150).projection_matrix(width / height)
    want, want_step = _numpy_pixel_directions(projection, width, height)
    turn = Camera([3, 1, 2], [0.5, -1, 0]).view_matrix()[:3, :3].copy()
    for rotation in (None, turn):
        got, step = _core.envmap_pixel_directions(np.linalg.inv(projection), width, height, rotation)
        expected = want if rotation is None else want @ rotation  # world = eye_from_world.T @ eye
        assert got.shape == (width * height, 3) and got.dtype == np.float64
        assert np.abs(got - expected).max() <= 4.5e-16
        assert step == pytest.approx(want_step, abs=1e-12) if kind != "orthographic" else step == 0.0


def test_the_eye_rays_refuse_bad_arguments():
    from spheremap import _core

    with pytest.raises(ValueError, match="inverse has a NaN"):
        _core.envmap_pixel_directions(np.full((4, 4), np.nan), 4, 4)
    with pytest.raises(ValueError, match="width and height must be positive"):
        _core.envmap_pixel_directions(np.eye(4), 0, 4)
    with pytest.raises(ValueError, match="4x4"):
        _core.envmap_pixel_directions(np.eye(3), 4, 4)


def test_the_compiled_sky_is_numpys():
    # spheremap.default_sky runs numpy's steps in the core; reference.default_sky
    # is the numpy code. The steps are the same; exp may differ by an ulp
    # where numpy has a SIMD loop of its own for it.
    from spheremap import SUN_DIRECTION, default_sky, reference

    rng = np.random.default_rng(11)
    d = rng.normal(size=(200_000, 3))
    d[:6] = [[0, 1, 0], [0, -1, 0], [1, 0, 0], [0, 0, 0], SUN_DIRECTION, [0, -1e-12, 1]]
    d[6:2000, 1] = 0.0  # the horizon
    d[2000:4000] *= 1e-300  # tiny, nonzero
    d[4000:6000, 1] = -np.abs(d[4000:6000, 1]) * 1e-7  # grazing the floor: far tiles
    hits = rng.integers(-50, 50, size=(2000, 2)).astype(np.float64)
    d[6000:8000] = np.stack([hits[:, 0], -np.ones(2000), hits[:, 1]], axis=1)  # on tile edges
    got, want = default_sky(d), reference.default_sky(d)
    assert got.shape == want.shape == d.shape and got.dtype == np.float64
    # Relative to the value where it is above 1 (the sun, up to 10^4).
    assert (np.abs(got - want) <= 4.5e-16 * np.maximum(1.0, np.abs(want))).all()
    # The tile and sun decisions take no exp: exactly numpy's.
    light = got[6000:8000, 0] > 0.5
    np.testing.assert_array_equal(light, want[6000:8000, 0] > 0.5)
    # Any leading shape, NaN kept.
    grid = d[:24].reshape(2, 3, 4, 3)
    np.testing.assert_allclose(default_sky(grid), reference.default_sky(grid), atol=4.5e-16, rtol=4.5e-16)
    bad = [[np.nan, 1.0, 0.0], [0.0, np.inf, 0.0]]
    np.testing.assert_array_equal(np.isnan(default_sky(bad)), np.isnan(reference.default_sky(bad)))
    with pytest.raises(ValueError, match="shape"):
        default_sky(np.zeros((4, 2)))
