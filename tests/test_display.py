"""Pictures in notebooks, through IPython's own display formatter."""

import io

import numpy as np
import pytest
from PIL import Image

IPython = pytest.importorskip("IPython")
from IPython.core.formatters import DisplayFormatter  # noqa: E402

import spheremap  # noqa: E402
from spheremap.display import PREVIEW_SIZE  # noqa: E402


def formatted(value):
    data, _ = DisplayFormatter().format(value)
    return data


def decode(png):
    assert png[:8] == b"\x89PNG\r\n\x1a\n"
    return np.asarray(Image.open(io.BytesIO(png)))


def test_show_displays_the_image_itself():
    rng = np.random.default_rng(3)
    image = rng.integers(0, 256, size=(17, 29, 3), dtype=np.uint8)
    data = formatted(spheremap.show(image))
    assert "image/png" in data and "text/html" in data
    np.testing.assert_array_equal(decode(data["image/png"]), image)
    assert 'width="29" height="17"' in data["text/html"]
    assert data["text/plain"] == "<Picture 29x17, RGB>"


def test_show_takes_floats_grey_and_alpha():
    grey = np.linspace(0, 1, 12).reshape(3, 4)
    shown = decode(formatted(spheremap.show(grey))["image/png"])
    assert shown.shape == (3, 4, 3)
    np.testing.assert_array_equal(shown[..., 0], np.round(grey * 255).astype(np.uint8))
    rgba = np.zeros((2, 2, 4), np.float32)
    rgba[..., 3] = 1.0
    assert decode(formatted(spheremap.show(rgba))["image/png"]).shape == (2, 2, 4)


def test_show_rejects_what_is_not_an_image():
    with pytest.raises(ValueError, match="image must have shape"):
        spheremap.show(np.zeros((2, 2, 5)))
    with pytest.raises(TypeError, match="dtype"):
        spheremap.show(np.array([["a"]]))


def test_scene_preview_is_a_small_render_of_the_scene():
    scene = spheremap.default_scene()
    shown = decode(formatted(scene)["image/png"])
    assert shown.shape == (PREVIEW_SIZE, PREVIEW_SIZE, 3)
    np.testing.assert_array_equal(shown, scene.render(PREVIEW_SIZE, supersample=1))
    # The knot is drawn: the middle differs from a picture of the sky alone.
    sky = spheremap.Scene(spheremap.sphere_mesh(0.01), scene.camera, scene.transform).render(PREVIEW_SIZE)
    assert np.abs(shown.astype(int) - sky.astype(int)).max() > 50


def test_environment_preview_is_its_sphere_map():
    env = spheremap.Environment.from_function(lambda d: 0.5 + 0.5 * d)
    shown = decode(formatted(env)["image/png"])
    assert shown.shape == (PREVIEW_SIZE, PREVIEW_SIZE, 3)
    expected = np.round(np.clip(env.sphere_map(PREVIEW_SIZE, samples=2), 0, 1) * 255)
    assert np.abs(shown.astype(int) - expected).max() <= 1
    # Centre of the map looks straight back at the eye (+z): blue high.
    centre = shown[PREVIEW_SIZE // 2, PREVIEW_SIZE // 2]
    assert centre[2] > 240 and 100 < centre[0] < 160
