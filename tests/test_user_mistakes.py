"""Common numpy mistakes a new user makes, each refused with one message naming the argument and the fix."""

import os
import subprocess
import sys
import warnings

import numpy as np
import pytest

import spheremap
from spheremap import Environment, Transform

QUAD_V = np.array([[-1, -1, 0], [1, -1, 0], [1, 1, 0], [-1, 1, 0]], np.float32)
QUAD_N = np.tile(np.float32([0, 0, 1]), (4, 1))
QUAD_T = np.array([[0, 1, 2], [0, 2, 3]])


def projection(n=1.0, f=10.0):
    return np.array([[n, 0, 0, 0], [0, n, 0, 0], [0, 0, -(f + n) / (f - n), -2 * f * n / (f - n)], [0, 0, -1, 0]])


def call(**override):
    mv = np.eye(4)
    mv[2, 3] = -3.0
    kw = dict(vertices=QUAD_V, normals=QUAD_N, triangles=QUAD_T, envmap=np.full((8, 8, 3), 100, np.uint8),
              modelview=mv, projection=projection(), size=(16, 16))
    kw.update(override)
    return spheremap.render(kw.pop("vertices"), kw.pop("normals"), kw.pop("triangles"), kw.pop("envmap"), **kw)


def test_float_map_in_0_255_says_divide_by_255():
    env = np.full((8, 8, 3), 128.0, np.float32)
    with pytest.raises(ValueError, match=r"envmap.*looks like 0\.\.255: divide by 255"):
        call(envmap=env)
    call(envmap=env / 255)  # the fix works


@pytest.mark.parametrize("value, words", [(4.0, "HDR"), (-0.5, "negative")])
def test_float_map_out_of_range_names_the_problem(value, words):
    env = np.full((8, 8, 3), 0.5, np.float32)
    env[0, 0] = value
    with pytest.raises(ValueError, match=f"envmap.*{words}"):
        call(envmap=env)


def test_float_map_at_the_ends_of_the_range_is_accepted():
    env = np.zeros((8, 8, 3), np.float32)
    env[:4] = 1.0
    assert call(envmap=env).shape == (16, 16, 3)


def test_panorama_passed_as_a_sphere_map_points_to_the_conversion():
    with pytest.raises(ValueError, match="envmap.*2:1.*equirectangular.*sphere_map_from_equirect"):
        call(envmap=np.zeros((8, 16, 3), np.uint8))


@pytest.mark.parametrize("path", ["pano.jpg", b"pano.jpg"])
def test_paths_where_arrays_belong_point_to_load_image(path):
    with pytest.raises(TypeError, match="envmap.*path.*load_image"):
        call(envmap=path)
    with pytest.raises(TypeError, match="panorama.*path 'pano.jpg'.*load_image"):
        Environment.from_equirect(path)
    with pytest.raises(TypeError, match="sphere_map.*load_image"):
        Environment.from_sphere_map(path)
    with pytest.raises(TypeError, match=r"faces\[0\].*load_image"):
        Environment.from_cube([path] * 6)


def test_pathlib_paths_too(tmp_path):
    with pytest.raises(TypeError, match="panorama.*load_image"):
        spheremap.sphere_map_from_equirect(tmp_path / "pano.png")


def test_strings_where_numbers_belong_say_string():
    with pytest.raises(TypeError, match="positions.*string"):
        spheremap.sphere_texcoords("mesh.obj", [[0, 0, 1]])


@pytest.mark.parametrize("colour", [(1.0, 1.0, 1.0), (0.5, 0.2, 0.0), np.array([1.0, 0.5, 0.25])])
def test_background_in_0_1_floats_is_refused_with_the_0_255_value(colour):
    with pytest.raises(ValueError, match=r"background.*\[0, 1\].*0\.\.255.*give \("):
        call(background=colour)


@pytest.mark.parametrize("colour, want", [((0.0, 0.0, 0.0), [0, 0, 0]), ((1, 1, 1), [1, 1, 1]),
                                          ((255.0, 128.0, 0.0), [255, 128, 0])])
def test_background_colours_that_are_meant_in_0_255(colour, want):
    image = call(background=colour)
    assert image[0, 0].tolist() == want


def test_column_major_modelview_gets_a_transpose_hint():
    mv = np.eye(4)
    mv[2, 3] = -3.0
    with pytest.raises(ValueError, match="modelview.*not affine.*transpose"):
        call(modelview=mv.T)
    with pytest.raises(ValueError, match="affine.*column-major.*transpose"):
        Transform(mv.T)


def test_out_of_range_index_message_gives_the_last_valid_index():
    with pytest.raises(IndexError, match=r"outside 0\.\.3\b"):
        call(triangles=np.array([[0, 1, 4]]))


def _import_with(env):
    code = "import warnings, sys; warnings.simplefilter('always'); import spheremap; print(spheremap.isa())"
    full = {k: v for k, v in os.environ.items() if not k.startswith("SPHEREMAP_")}
    full.update(env)
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=full, timeout=60)


@pytest.mark.parametrize("env, words", [
    ({"SPHEREMAP_NUM_THREADS": "abc"}, ["SPHEREMAP_NUM_THREADS='abc'", "ignored"]),
    ({"SPHEREMAP_NUM_THREADS": "-2"}, ["SPHEREMAP_NUM_THREADS='-2'", "ignored"]),
    ({"SPHEREMAP_ISA": "avx9000"}, ["SPHEREMAP_ISA='avx9000'", "not an instruction set", "sse2"]),
])
def test_unusable_environment_variables_are_warned_about(env, words):
    done = _import_with(env)
    assert done.returncode == 0, done.stderr
    assert "RuntimeWarning" in done.stderr
    for w in words:
        assert w in done.stderr


@pytest.mark.parametrize("env", [{}, {"SPHEREMAP_NUM_THREADS": "1"}, {"SPHEREMAP_ISA": "sse2"}])
def test_usable_environment_variables_are_not_warned_about(env):
    done = _import_with(env)
    assert done.returncode == 0 and "Warning" not in done.stderr, done.stderr
    if env.get("SPHEREMAP_ISA"):
        assert done.stdout.strip() == "sse2"


def test_gif_frame_rate_is_what_the_file_holds(tmp_path):
    from PIL import Image

    frames = [np.full((4, 4, 3), k * 40, np.uint8) for k in range(3)]
    for fps in (10, 18, 25, 1000):
        spheremap.save_animation(tmp_path / "a.gif", frames, fps=fps)
        with Image.open(tmp_path / "a.gif") as gif:
            held = 1000.0 / gif.info["duration"]
        assert held == pytest.approx(spheremap.images.gif_frame_rate(fps))
    assert spheremap.images.gif_frame_rate(1000) == 50.0
