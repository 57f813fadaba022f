"""Prepared maps and meshes (spheremap.Texture, spheremap.PreparedMesh) and render's out=."""

from __future__ import annotations

import pickle

import numpy as np
import pytest

import spheremap
from spheremap import PreparedMesh, Texture, render

import render_scenes as rs


@pytest.fixture(scope="module")
def scene():
    v, n, t = rs.torus(1.0, 0.4, 48, 24)
    mv = rs.look_at((0.0, 1.4, 2.6), (0, 0, 0))
    pr = rs.perspective(45, 1.3, 0.5, 20)
    return dict(v=v, n=n, t=t, env=rs.sphere_map(64), mv=mv, pr=pr)


OPTIONS = [
    dict(mode="vertex"),
    dict(mode="pixel"),
    dict(mode="vertex", filter="nearest"),
    dict(mode="vertex", supersample=3, background=(10, 200, 30)),
    dict(mode="pixel", material=spheremap.Material(color=(0.2, 0.5, 0.9), reflectivity=0.4), cull=True),
    dict(mode="vertex", mapping="matcap", precision="approx"),
    dict(mode="vertex", refine=2),
]


@pytest.mark.parametrize("options", OPTIONS, ids=lambda o: ",".join(f"{k}={v}" for k, v in o.items()))
def test_prepared_objects_draw_the_same_image_as_arrays(scene, options):
    size = (90, 70)
    kw = dict(modelview=scene["mv"], projection=scene["pr"], size=size, **options)
    plain, depth = render(scene["v"], scene["n"], scene["t"], scene["env"], return_depth=True, **kw)
    mesh, tex = PreparedMesh(scene["v"], scene["n"], scene["t"]), Texture(scene["env"])
    for args in ((mesh, tex), (mesh, scene["env"]), (scene["v"], scene["n"], scene["t"], tex)):
        image, d = render(*args, return_depth=True, **kw)
        np.testing.assert_array_equal(image, plain)
        np.testing.assert_array_equal(d, depth)
    assert (plain != plain[0, 0]).any()  # something was drawn


def test_a_float_map_prepared_is_the_map_rounded_once(scene):
    env = scene["env"].astype(np.float32) / 255.0
    kw = dict(modelview=scene["mv"], projection=scene["pr"], size=40)
    np.testing.assert_array_equal(render(scene["v"], scene["n"], scene["t"], Texture(env), **kw),
                                  render(scene["v"], scene["n"], scene["t"], env, **kw))


def test_prepared_objects_are_immutable_copies_with_a_repr(scene):
    env = scene["env"].copy()
    tex = Texture(env)
    env[...] = 0  # the texture copied the map
    assert tex.image.max() > 0 and not tex.image.flags.writeable
    assert repr(tex) == "<Texture 64x64 uint8>" and tex.size == 64 and tex.shape == (64, 64, 3)
    with pytest.raises(AttributeError):
        tex.image = env  # type: ignore[misc]
    with pytest.raises(AttributeError):
        tex.anything = 1
    mesh = PreparedMesh(scene["v"], scene["n"], scene["t"])
    assert repr(mesh) == f"<PreparedMesh: {len(scene['v'])} vertices, {len(scene['t'])} triangles>"
    with pytest.raises(AttributeError):
        mesh.vertex_count = 3  # type: ignore[misc]
    v, n, t = mesh.arrays()
    np.testing.assert_array_equal(v, scene["v"])
    np.testing.assert_array_equal(t, scene["t"])
    v[...] = 0  # a copy
    assert mesh.arrays()[0].any()


def test_prepared_objects_pickle(scene):
    kw = dict(modelview=scene["mv"], projection=scene["pr"], size=48)
    mesh, tex = PreparedMesh(scene["v"], scene["n"], scene["t"]), Texture(scene["env"])
    mesh2, tex2 = pickle.loads(pickle.dumps((mesh, tex)))
    np.testing.assert_array_equal(render(mesh2, tex2, **kw), render(mesh, tex, **kw))


@pytest.mark.parametrize(
    "make, error, match",
    [
        (lambda s: PreparedMesh(s["v"], s["n"], s["t"] + len(s["v"])), IndexError, "triangle 0 has vertex index"),
        (lambda s: PreparedMesh(s["v"], s["n"][:-1], s["t"]), ValueError, "same shape"),
        (lambda s: PreparedMesh(s["v"], s["n"], s["t"].astype(float)), TypeError, "integer"),
        (lambda s: Texture(s["env"][:, :, 0]), ValueError, r"\(H, W, 3\)"),
        (lambda s: Texture(np.zeros((8, 16, 3), np.uint8)), ValueError, "panorama"),
        (lambda s: Texture(s["env"].astype(np.float32)), ValueError, "envmap"),
        (lambda s: Texture("sky.png"), TypeError, "envmap"),
    ],
)
def test_bad_prepared_input_is_refused_when_made(scene, make, error, match):
    with pytest.raises(error, match=match):
        make(scene)


def test_render_with_a_prepared_mesh_takes_only_the_map(scene):
    mesh, tex = PreparedMesh(scene["v"], scene["n"], scene["t"]), Texture(scene["env"])
    kw = dict(modelview=scene["mv"], projection=scene["pr"], size=16)
    with pytest.raises(TypeError, match="PreparedMesh"):
        render(mesh, scene["n"], scene["t"], tex, **kw)
    with pytest.raises(TypeError, match="needs the envmap"):
        render(mesh, **kw)
    with pytest.raises(TypeError, match="needs vertices, normals, triangles"):
        render(scene["v"], scene["n"], envmap=tex, **kw)
    np.testing.assert_array_equal(render(mesh, envmap=tex, **kw), render(mesh, tex, **kw))


@pytest.mark.parametrize("supersample", [1, 2])
@pytest.mark.parametrize("background", [(0, 0, 0), "image"])
def test_out_receives_the_image_and_depth(scene, supersample, background):
    size = (50, 30)
    if background == "image":
        background = np.random.default_rng(1).integers(0, 256, (30, 50, 3), dtype=np.uint8)
    kw = dict(modelview=scene["mv"], projection=scene["pr"], size=size, supersample=supersample,
              background=background)
    want, want_depth = render(scene["v"], scene["n"], scene["t"], scene["env"], return_depth=True, **kw)
    image = np.full((30, 50, 3), 7, np.uint8)
    depth = np.full((30, 50), 7, np.float32)
    got = render(scene["v"], scene["n"], scene["t"], scene["env"], return_depth=True, out=(image, depth), **kw)
    assert got[0] is image and got[1] is depth
    np.testing.assert_array_equal(image, want)
    np.testing.assert_array_equal(depth, want_depth)
    image2 = np.zeros_like(image)
    assert render(scene["v"], scene["n"], scene["t"], scene["env"], out=image2, **kw) is image2
    np.testing.assert_array_equal(image2, want)


def test_out_is_checked_as_the_kernels_out_is(scene):
    kw = dict(modelview=scene["mv"], projection=scene["pr"], size=(20, 10))
    args = (scene["v"], scene["n"], scene["t"], scene["env"])
    with pytest.raises(ValueError, match=r"out must be uint8 of shape \(10, 20, 3\)"):
        render(*args, out=np.zeros((10, 20, 3), np.float32), **kw)
    with pytest.raises(ValueError, match=r"out must be uint8 of shape"):
        render(*args, out=np.zeros((20, 10, 3), np.uint8), **kw)
    with pytest.raises(ValueError, match="C-contiguous"):
        render(*args, out=np.zeros((10, 40, 3), np.uint8)[:, ::2], **kw)
    readonly = np.zeros((10, 20, 3), np.uint8)
    readonly.flags.writeable = False
    with pytest.raises(ValueError, match="writeable"):
        render(*args, out=readonly, **kw)
    with pytest.raises(TypeError, match="numpy array"):
        render(*args, out=[[0]], **kw)
    with pytest.raises(TypeError, match="tuple"):
        render(*args, out=np.zeros((10, 20, 3), np.uint8), return_depth=True, **kw)
    with pytest.raises(TypeError, match="only with return_depth"):
        render(*args, out=(np.zeros((10, 20, 3), np.uint8), np.zeros((10, 20), np.float32)), **kw)
    with pytest.raises(ValueError, match=r"depth out must be float32 of shape \(10, 20\)"):
        render(*args, out=(np.zeros((10, 20, 3), np.uint8), np.zeros((10, 20), np.float64)), return_depth=True, **kw)


def test_out_must_not_share_memory_with_an_input(scene):
    kw = dict(modelview=scene["mv"], projection=scene["pr"], size=(8, 8))
    env = np.zeros((8, 8, 3), np.uint8)
    env[...] = 128
    with pytest.raises(ValueError, match="shares memory with envmap"):
        render(scene["v"], scene["n"], scene["t"], env, out=env, **kw)
    background = np.zeros((8, 8, 3), np.uint8)
    with pytest.raises(ValueError, match="shares memory with background"):
        render(scene["v"], scene["n"], scene["t"], scene["env"], background=background, out=background, **kw)
    buf = np.zeros(8 * 8 * 3 + 8 * 8 * 4, np.uint8)
    image = buf[: 8 * 8 * 3].reshape(8, 8, 3)
    depth = buf[8 * 8 * 3 - 4:-4].view(np.float32).reshape(8, 8)  # overlaps the image's last pixel
    with pytest.raises(ValueError, match="depth out must not overlap"):
        render(scene["v"], scene["n"], scene["t"], scene["env"], out=(image, depth), return_depth=True, **kw)


def test_scene_frames_reuse_the_prepared_mesh_and_map():
    scene = spheremap.Scene(spheremap.sphere_mesh(stacks=8, slices=16), spheremap.Camera([0, 0, 4]),
                            envmap=rs.sphere_map(32))
    scene.envmap.flags.writeable = False
    first = scene.render(24, background=(0, 0, 0))
    mesh, tex = scene.mesh.prepared(), scene.texture()
    second = scene.render(24, background=(0, 0, 0))
    np.testing.assert_array_equal(first, second)
    assert scene.mesh.prepared() is mesh and scene.texture() is tex
    scene.mesh.vertices = scene.mesh.vertices * 0.5  # a new version: prepared again
    assert scene.mesh.prepared() is not mesh
    want = render(scene.mesh.vertices, scene.mesh.normals, scene.mesh.triangles, scene.envmap,
                  modelview=scene.modelview(), projection=scene.camera.projection_matrix(1.0), size=24,
                  supersample=2)
    np.testing.assert_array_equal(scene.render(24, background=(0, 0, 0)), want)


def test_a_scene_takes_a_texture_and_pickles_it():
    tex = Texture(rs.sphere_map(32))
    scene = spheremap.Scene(spheremap.sphere_mesh(stacks=8, slices=16), spheremap.Camera([0, 0, 4]), envmap=tex)
    assert scene.texture() is tex and scene.sphere_map() is tex.image
    again = pickle.loads(pickle.dumps(scene))
    np.testing.assert_array_equal(again.render(20), scene.render(20))
