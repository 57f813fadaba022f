"""Scene model: meshes and loading, camera and transform matrices, caching, render wiring, images.

``spheremap.render`` (the rasterizer) is not on this branch; the wiring of
``Scene.render`` is tested against a fake that records its arguments and
checks them against the documented contract.
"""

import numpy as np
import pytest

import spheremap
from spheremap import Camera, Environment, Mesh, Scene, Transform, fakes
from spheremap.scene import frustum, look_at, ortho, vertex_normals

# ---------------------------------------------------------------------------
# Mesh


def test_mesh_validates_and_is_read_only():
    m = Mesh([[0, 0, 0], [1, 0, 0], [0, 1, 0]], None, [[0, 1, 2]])
    assert m.vertices.dtype == np.float32 and m.triangles.dtype == np.int64
    with pytest.raises(ValueError):
        m.vertices[0, 0] = 5.0
    version = m.version
    m.vertices = [[0, 0, 0], [2, 0, 0], [0, 2, 0]]
    assert m.version > version
    with pytest.raises(IndexError, match="triangle 1"):
        Mesh([[0, 0, 0]] * 3, None, [[0, 1, 2], [0, 1, 3]])
    with pytest.raises(ValueError, match="vertices must have shape"):
        Mesh([[0, 0]], None, [[0, 0, 0]])
    with pytest.raises(TypeError, match="triangles must be an integer"):
        Mesh([[0, 0, 0]] * 3, None, [[0.0, 1.0, 2.0]])
    with pytest.raises(ValueError, match="NaN"):
        Mesh([[0, 0, np.nan]] * 3, None, [[0, 1, 2]])
    with pytest.raises(ValueError, match="normals must have the shape"):
        Mesh([[0, 0, 0]] * 3, [[0, 0, 1]], [[0, 1, 2]])


def test_area_weighted_normals():
    # A vertex shared by a large triangle facing +z and a small one facing +x leans to +z.
    v = [[0, 0, 0], [10, 0, 0], [0, 10, 0], [0, 0, -1], [0, 1, 0]]
    n = vertex_normals(v, [[0, 1, 2], [0, 3, 4]])
    big, small = 50.0, 0.5
    want = np.array([small, 0, big]) / np.hypot(small, big)
    np.testing.assert_allclose(n[0], want, atol=1e-6)


OBJ_WITH_NORMALS = """v 0 0 0
v 1 0 0
v 0 1 0
vn 0.6 0 0.8
vn 0.6 0 0.8
vn 0.6 0 0.8
f 1//1 2//2 3//3
"""

OBJ_WITHOUT_NORMALS = """v 0 0 0
v 1 0 0
v 0 1 0
v 0 0 1
f 1 3 2
f 1 2 4
f 1 4 3
f 2 3 4
"""


def test_load_obj_keeps_file_normals(tmp_path):
    path = tmp_path / "tri.obj"
    path.write_text(OBJ_WITH_NORMALS)
    m = Mesh.load(path)
    np.testing.assert_allclose(m.normals, [[0.6, 0, 0.8]] * 3, atol=1e-6)
    assert m.name == "tri.obj"


def test_load_obj_computes_area_weighted_normals(tmp_path):
    path = tmp_path / "tet.obj"
    path.write_text(OBJ_WITHOUT_NORMALS)
    m = Mesh.load(path)
    np.testing.assert_allclose(m.normals, vertex_normals(m.vertices, m.triangles), atol=1e-6)
    # outward from the tetrahedron's centroid
    centroid = m.vertices.mean(axis=0)
    assert ((m.normals * (m.vertices - centroid)).sum(axis=1) > 0).all()


@pytest.mark.parametrize("suffix", [".ply", ".stl", ".glb", ".off"])
def test_load_other_formats(tmp_path, suffix):
    trimesh = pytest.importorskip("trimesh")
    source = trimesh.creation.icosphere(subdivisions=2)
    path = tmp_path / f"ball{suffix}"
    source.export(path)
    m = Mesh.load(path)
    # STL is a triangle soup: merged back to shared vertices, so the normals are smooth.
    assert len(m) == len(source.vertices)
    assert len(m.triangles) == len(source.faces)
    radial = m.vertices / np.linalg.norm(m.vertices, axis=1, keepdims=True)
    assert (m.normals * radial).sum(axis=1).min() > 0.97


def test_load_errors_are_one_line(tmp_path):
    with pytest.raises(FileNotFoundError, match="no such mesh file"):
        Mesh.load(tmp_path / "missing.obj")
    bad = tmp_path / "bad.ply"
    bad.write_bytes(b"ply\nformat nonsense\n\x00\x01")
    with pytest.raises(ValueError) as info:
        Mesh.load(bad)
    assert "\n" not in str(info.value) and "bad.ply" in str(info.value)
    empty = tmp_path / "empty.obj"
    empty.write_text("# nothing\n")
    with pytest.raises(ValueError, match="cannot read"):
        Mesh.load(empty)


# ---------------------------------------------------------------------------
# Camera and transforms


def glu_look_at(eye, center, up):
    """gluLookAt as the GLU source writes it (column-major there, numpy row-major here)."""
    f = np.subtract(center, eye, dtype=float)
    f /= np.linalg.norm(f)
    s = np.cross(f, up)
    s /= np.linalg.norm(s)
    u = np.cross(s, f)
    m = np.eye(4)
    m[0, :3], m[1, :3], m[2, :3] = s, u, -f
    t = np.eye(4)
    t[:3, 3] = -np.asarray(eye, float)
    return m @ t


def test_view_matrix_is_glu_look_at():
    eye, target, up = [1.0, 2.0, 5.0], [0.5, -0.2, 0.0], [0.0, 1.0, 0.2]
    np.testing.assert_allclose(Camera.look_at(eye, target, up).view_matrix(), glu_look_at(eye, target, up), atol=1e-12)
    v = look_at(eye, target, up)
    dist = np.linalg.norm(np.subtract(target, eye))
    np.testing.assert_allclose(v @ [*target, 1], [0, 0, -dist, 1], atol=1e-12)


def test_projection_matrices():
    cam = Camera(fovy=60, near=0.5, far=50)
    p = cam.projection_matrix(1.5)
    top = 0.5 * np.tan(np.radians(30))
    np.testing.assert_allclose(p, frustum(-1.5 * top, 1.5 * top, -top, top, 0.5, 50))
    f = 1 / np.tan(np.radians(30))  # gluPerspective's own form
    np.testing.assert_allclose(np.diag(p)[:2], [f / 1.5, f])
    for z, ndc in [(-0.5, -1.0), (-50.0, 1.0)]:
        clip = p @ [0, 0, z, 1]
        assert clip[2] / clip[3] == pytest.approx(ndc)
    cam.orthographic = True
    cam.height = 4.0
    np.testing.assert_allclose(cam.projection_matrix(2.0), ortho(-4, 4, -2, 2, 0.5, 50))


def test_camera_validation_and_versions():
    cam = Camera()
    v0 = cam.version
    cam.eye = [0, 0, 10]
    assert cam.version > v0
    with pytest.raises(ValueError, match="near must be below far"):
        cam.near = 1000
    with pytest.raises(ValueError, match="fovy"):
        cam.fovy = 180
    with pytest.raises(ValueError, match="up must not be parallel"):
        Camera([0, 5, 0], [0, 0, 0], [0, 1, 0])
    with pytest.raises(ValueError, match="eye and target must differ"):
        Camera([1, 1, 1], [1, 1, 1])
    with pytest.raises(AttributeError):
        cam.zoom = 2
    orbit = cam.orbited(90)
    np.testing.assert_allclose(orbit.eye, [10, 0, 0], atol=1e-12)


def test_transforms():
    r = Transform.rotation(90, [0, 1, 0])
    np.testing.assert_allclose(r.matrix @ [1, 0, 0, 1], [0, 0, -1, 1], atol=1e-12)  # as glRotate
    t = Transform.scaling(2).then(Transform.translation([1, 0, 0]))
    np.testing.assert_allclose(t.matrix @ [1, 1, 1, 1], [3, 2, 2, 1])
    assert (Transform.translation([1, 0, 0]) @ Transform.scaling(2)).matrix[0, 3] == 1
    with pytest.raises(ValueError, match="singular"):
        Transform.scaling([1, 0, 1])
    with pytest.raises(ValueError, match="affine"):
        Transform(np.ones((4, 4)))
    ball = spheremap.sphere_mesh(3.0, stacks=8, slices=8)
    fit = Transform.fit(ball)
    moved = spheremap.transform_points(fit.matrix, ball.vertices.astype(float))
    assert np.linalg.norm(moved, axis=1).max() == pytest.approx(1.0)


# ---------------------------------------------------------------------------
# Scene caches


@pytest.fixture
def scene():
    env = Environment.from_function(lambda d: 0.5 + 0.5 * d)
    return Scene(spheremap.torus_mesh(segments=24, sides=12), Camera([0, 1, 4]), envmap=env, envmap_size=32)


def test_texcoords_cached_until_mesh_transform_or_camera_changes(scene):
    first = scene.texcoords()
    np.testing.assert_array_equal(
        first, spheremap.sphere_texcoords(scene.mesh.vertices, scene.mesh.normals, scene.modelview())
    )
    assert not first.flags.writeable
    for _ in range(3):
        assert scene.texcoords() is first
    assert scene.stats["texcoords"] == 1
    scene.material = spheremap.scene.Material()  # not a texcoord input
    scene.envmap = Environment.from_function(lambda d: np.ones_like(d))
    assert scene.texcoords() is first
    changes = [
        lambda: setattr(scene, "transform", Transform.rotation(10, [0, 1, 0])),
        lambda: setattr(scene.camera, "eye", [0, 2, 4]),
        lambda: setattr(scene, "camera", Camera([1, 1, 4])),
        lambda: setattr(scene.mesh, "normals", None),
        lambda: setattr(scene, "mesh", spheremap.sphere_mesh(stacks=4, slices=8)),
    ]
    for k, change in enumerate(changes, start=2):
        change()
        scene.texcoords()
        scene.texcoords()
        assert scene.stats["texcoords"] == k
    # Each mapping and precision has its own entry.
    scene.texcoords(mapping="matcap")
    scene.texcoords(precision="fast")
    assert scene.stats["texcoords"] == len(changes) + 3
    with pytest.raises(ValueError, match="mapping must be one of"):
        scene.texcoords(mapping="cube")


def test_world_environment_sphere_map_follows_the_camera_orientation(scene):
    a = scene.sphere_map()
    assert scene.sphere_map() is a
    scene.camera.eye = scene.camera.eye * 2  # same direction: same orientation, same map
    assert scene.sphere_map() is a and scene.stats["sphere_maps"] == 1
    scene.camera = scene.camera.orbited(40)
    b = scene.sphere_map()
    assert b is not a and scene.stats["sphere_maps"] == 2
    np.testing.assert_allclose(
        b, Environment.from_function(lambda d: 0.5 + 0.5 * d).sphere_map(32, eye_from_world=scene.camera.view_matrix())
    )
    fixed = np.zeros((8, 8, 3), np.uint8)
    scene.envmap = fixed
    assert scene.sphere_map() is not None and scene.sphere_map().shape == (8, 8, 3)
    with pytest.raises(ValueError, match="envmap must be a sphere map"):
        scene.envmap = np.zeros((8, 8))


# ---------------------------------------------------------------------------
# Render wiring, against a fake rasterizer


class FakeRender:
    """Stands in for spheremap.render: checks the contract and returns a flat image."""

    def __init__(self):
        self.calls = []

    def __call__(self, vertices, normals, triangles, envmap, *, modelview, projection, size, mode="vertex",
                 filter="bilinear", background=(0, 0, 0), **options):
        assert vertices.shape == normals.shape and vertices.shape[1] == 3
        assert triangles.shape[1] == 3 and triangles.max() < len(vertices)
        assert envmap.ndim == 3 and envmap.shape[2] in (3, 4)
        assert modelview.shape == (4, 4) and projection.shape == (4, 4)
        width, height = size
        self.calls.append(dict(vertices=vertices, normals=normals, triangles=triangles, envmap=envmap,
                               modelview=modelview, projection=projection, size=size, mode=mode,
                               filter=filter, background=background, options=options))
        return np.zeros((height, width, 3), np.uint8)


@pytest.fixture
def fake_render(monkeypatch):
    fake = FakeRender()
    monkeypatch.setattr(spheremap.scene, "_rasterizer", fake)
    return fake


def test_render_passes_the_scene(scene, fake_render):
    image = scene.render((40, 20), mode="pixel", filter="nearest", background=(1, 2, 3), supersample=2)
    assert image.shape == (20, 40, 3)
    call = fake_render.calls[-1]
    assert call["size"] == (40, 20) and call["mode"] == "pixel" and call["filter"] == "nearest"
    assert call["background"] == (1, 2, 3) and call["options"] == {"supersample": 2}
    np.testing.assert_array_equal(call["vertices"], scene.mesh.vertices)
    np.testing.assert_array_equal(call["normals"], scene.mesh.normals)
    np.testing.assert_allclose(call["modelview"], scene.camera.view_matrix())
    np.testing.assert_allclose(call["projection"], scene.camera.projection_matrix(2.0))
    assert call["envmap"] is scene.sphere_map()
    scene.material = spheremap.scene.Material(reflectivity=0.7)
    scene.render(8)
    assert fake_render.calls[-1]["options"]["material"] is scene.material


@pytest.mark.parametrize("mapping", ["normal", "matcap"])
@pytest.mark.parametrize("mode", ["vertex", "pixel"])
def test_fake_mappings_are_passed_to_render(scene, fake_render, mapping, mode):
    scene.render(16, mapping=mapping, mode=mode)
    call = fake_render.calls[-1]
    assert call["options"]["mapping"] == mapping and call["mode"] == mode
    np.testing.assert_array_equal(call["normals"], scene.mesh.normals)


@pytest.mark.parametrize("mapping", ["normal", "matcap"])
def test_render_normals_make_gl_texgen_produce_the_fake(scene, mapping):
    scene.transform = Transform.rotation(25, [1, 1, 0]).then(Transform.scaling([1.0, 1.5, 0.8]))
    # What GL_SPHERE_MAP texgen makes of these normals is the fake's (s, t).
    st = spheremap.sphere_texcoords(scene.mesh.vertices, scene.render_normals(mapping), scene.modelview())
    np.testing.assert_allclose(st, scene.texcoords(mapping=mapping), atol=2e-5)


def test_default_scene_renders_with_the_builtin_environment(fake_render):
    scene = spheremap.default_scene()
    scene.envmap_size = 64
    scene.render(32)
    env = fake_render.calls[-1]["envmap"]
    np.testing.assert_array_equal(
        env, spheremap.default_environment(64, eye_from_world=scene.camera.view_matrix())
    )


# ---------------------------------------------------------------------------
# Images


def test_image_round_trips(tmp_path):
    rng = np.random.default_rng(0)
    rgb = rng.integers(0, 256, (5, 7, 3), dtype=np.uint8)
    spheremap.save_image(tmp_path / "a.png", rgb)
    np.testing.assert_array_equal(spheremap.load_image(tmp_path / "a.png"), rgb)
    rgba = rng.integers(0, 256, (5, 7, 4), dtype=np.uint8)
    spheremap.save_image(tmp_path / "b.png", rgba)
    np.testing.assert_array_equal(spheremap.load_image(tmp_path / "b.png"), rgba)
    grey = rng.integers(0, 256, (5, 7), dtype=np.uint8)
    spheremap.save_image(tmp_path / "c.png", grey)
    assert spheremap.load_image(tmp_path / "c.png").shape == (5, 7, 3)
    spheremap.save_image(tmp_path / "d.png", np.full((2, 2, 3), 0.5))
    assert (spheremap.load_image(tmp_path / "d.png") == 128).all()


def test_hdr_round_trip(tmp_path):
    rng = np.random.default_rng(1)
    hdr = (rng.random((6, 40, 3)) * 50).astype(np.float32)
    hdr[0, 0] = 0
    spheremap.save_image(tmp_path / "a.hdr", hdr)
    back = spheremap.load_image(tmp_path / "a.hdr")
    assert back.dtype == np.float32 and back.shape == hdr.shape
    # 8-bit mantissas sharing the largest channel's exponent: within 1/128 of that channel.
    assert (np.abs(back - hdr) <= hdr.max(axis=2, keepdims=True) / 128 + 1e-6).all()


def test_hdr_reads_run_length_encoded_scanlines(tmp_path):
    # A 2x8 image, each scanline in the new RLE form: a run for R, literals for G, runs for B and E.
    header = b"#?RADIANCE\nFORMAT=32-bit_rle_rgbe\n\n-Y 2 +X 8\n"
    line = bytes([2, 2, 0, 8]) + bytes([128 + 8, 128]) + bytes([8, 0, 16, 32, 48, 64, 80, 96, 112]) \
        + bytes([128 + 8, 0]) + bytes([128 + 8, 129])
    (tmp_path / "rle.hdr").write_bytes(header + line + line)
    img = spheremap.load_image(tmp_path / "rle.hdr")
    np.testing.assert_allclose(img[0, :, 0], (128 + 0.5) / 128.0)
    np.testing.assert_allclose(img[1, :, 1], (np.arange(8) * 16 + 0.5) / 128.0)
    np.testing.assert_allclose(img[..., 2], 0.5 / 128.0)


def test_image_errors_are_one_line(tmp_path):
    with pytest.raises(FileNotFoundError, match="no such image file"):
        spheremap.load_image(tmp_path / "none.png")
    (tmp_path / "junk.png").write_bytes(b"not a png")
    with pytest.raises(ValueError, match="cannot read .*junk.png as an image") as info:
        spheremap.load_image(tmp_path / "junk.png")
    assert "\n" not in str(info.value)
    (tmp_path / "junk.hdr").write_bytes(b"#?RADIANCE\n\n-Y 4 +X 4\n\x01")
    with pytest.raises(ValueError, match="truncated"):
        spheremap.load_image(tmp_path / "junk.hdr")
    with pytest.raises(FileNotFoundError, match="no such folder"):
        spheremap.save_image(tmp_path / "nowhere" / "a.png", np.zeros((2, 2, 3), np.uint8))
    with pytest.raises(ValueError, match="unknown file extension"):
        spheremap.save_image(tmp_path / "a.xyz", np.zeros((2, 2, 3), np.uint8))


def test_gif_animation(tmp_path):
    frames = [np.full((8, 8, 3), k * 60, np.uint8) for k in range(4)]
    path = spheremap.save_animation(tmp_path / "a.gif", frames, fps=10)
    from PIL import Image

    with Image.open(path) as gif:
        assert gif.n_frames == 4
        assert gif.info["duration"] == 100


def test_mp4_animation_when_imageio_ffmpeg_is_installed(tmp_path):
    pytest.importorskip("imageio_ffmpeg")
    import imageio.v3 as iio

    frames = [np.full((16, 16, 3), k * 60, np.uint8) for k in range(4)]
    spheremap.save_animation(tmp_path / "a.mp4", frames, fps=8)
    assert iio.imread(tmp_path / "a.mp4").shape == (4, 16, 16, 3)


def test_mp4_without_imageio_ffmpeg_says_how_to_install(tmp_path, monkeypatch):
    import importlib.util

    real = importlib.util.find_spec
    monkeypatch.setattr(importlib.util, "find_spec", lambda name, *a: None if name == "imageio_ffmpeg" else real(name, *a))
    with pytest.raises(ModuleNotFoundError, match="pip install imageio imageio-ffmpeg"):
        spheremap.save_animation(tmp_path / "a.mp4", [np.zeros((4, 4, 3), np.uint8)])


@pytest.mark.parametrize("level", [0, 1, 9])
def test_save_image_writes_the_same_pixels_at_every_png_compression(tmp_path, level):
    rng = np.random.default_rng(7)
    image = (rng.random((40, 56, 3)) * 255).astype(np.uint8)
    image[:, :20] = 90  # a flat part, so that the levels' sizes differ
    path = spheremap.save_image(tmp_path / f"x{level}.png", image, png_compression=level)
    np.testing.assert_array_equal(spheremap.load_image(path), image)


def test_higher_png_compression_writes_smaller_files(tmp_path):
    image = np.tile(np.arange(256, dtype=np.uint8)[None, :, None], (64, 1, 3)) // 3
    sizes = [spheremap.save_image(tmp_path / f"x{k}.png", image, png_compression=k).stat().st_size for k in (0, 1, 9)]
    assert sizes[0] > sizes[1] >= sizes[2]


@pytest.mark.parametrize("level", [-1, 10, 2.5, True, "1"])
def test_png_compression_outside_0_to_9_is_refused(tmp_path, level):
    with pytest.raises(ValueError, match="png_compression must be an integer in 0..9"):
        spheremap.save_image(tmp_path / "x.png", np.zeros((4, 4, 3), np.uint8), png_compression=level)
