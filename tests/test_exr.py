"""OpenEXR read and written through the ASWF's openexr package."""

import sys

import numpy as np
import pytest

from spheremap import load_image, save_image

OpenEXR = pytest.importorskip("OpenEXR")


def _hdr_image(shape, rng):
    # Radiance over many stops, a sun-like value, exact zeros.
    a = np.exp2(rng.uniform(-12, 14, size=shape)).astype(np.float32)
    a[0, 0] = 0.0
    a[-1, -1, 0] = 10000.0
    return a


@pytest.mark.parametrize("channels", [3, 4])
@pytest.mark.parametrize("dtype", [np.float16, np.float32])
def test_round_trip_keeps_every_value(tmp_path, channels, dtype):
    rng = np.random.default_rng(channels)
    image = _hdr_image((7, 11, channels), rng).astype(dtype)
    if channels == 4:
        image[..., 3] = rng.uniform(0, 1, size=image.shape[:2])
    path = save_image(tmp_path / "a.exr", image)
    got = load_image(path)
    assert got.dtype == np.float32 and got.shape == image.shape
    np.testing.assert_array_equal(got, image.astype(np.float32))
    # Half stays half on disk: the file is the precision asked for.
    with OpenEXR.File(str(path), separate_channels=True) as f:
        types = {c.pixels.dtype for c in f.channels().values()}
        assert set(f.channels()) == set("RGBA"[:channels])
    assert types == {np.dtype(dtype)}


def test_uint8_images_are_written_as_fractions(tmp_path):
    image = np.arange(2 * 3 * 3, dtype=np.uint8).reshape(2, 3, 3) * 13
    got = load_image(save_image(tmp_path / "b.exr", image))
    np.testing.assert_array_equal(got, image.astype(np.float32) / np.float32(255))


def test_reads_a_file_written_by_openexr_itself(tmp_path):
    # Another tool's file: openexr's own API, interleaved RGBA in one group,
    # half pixels, PIZ compression, bottom-to-top line order.
    rng = np.random.default_rng(3)
    rgba = _hdr_image((9, 5, 4), rng).astype(np.float16)
    header = {"compression": OpenEXR.PIZ_COMPRESSION, "type": OpenEXR.scanlineimage,
              "lineOrder": OpenEXR.DECREASING_Y}
    path = tmp_path / "other.exr"
    with OpenEXR.File(header, {"RGBA": rgba}) as f:
        f.write(str(path))
    np.testing.assert_array_equal(load_image(path), rgba.astype(np.float32))
    # A luminance-only file reads as grey.
    y = rng.uniform(0, 50, size=(4, 6)).astype(np.float32)
    with OpenEXR.File({"compression": OpenEXR.NO_COMPRESSION}, {"Y": y}) as f:
        f.write(str(tmp_path / "y.exr"))
    np.testing.assert_array_equal(load_image(tmp_path / "y.exr"), np.repeat(y[..., None], 3, axis=2))


def test_bad_files_say_what_is_wrong(tmp_path):
    (tmp_path / "junk.exr").write_bytes(b"not an exr at all")
    with pytest.raises(ValueError, match="cannot read .*junk.exr"):
        load_image(tmp_path / "junk.exr")
    with OpenEXR.File({}, {"Z": np.zeros((2, 2), np.float32)}) as f:
        f.write(str(tmp_path / "depth.exr"))
    with pytest.raises(ValueError, match="no R, G, B or Y channels .*Z"):
        load_image(tmp_path / "depth.exr")


def test_a_missing_openexr_names_the_install_command(tmp_path, monkeypatch):
    save_image(tmp_path / "c.exr", np.ones((2, 2, 3), np.float32))
    monkeypatch.setitem(sys.modules, "OpenEXR", None)  # import raises ImportError
    with pytest.raises(ModuleNotFoundError, match=r"pip install 'spheremap\[exr\]'"):
        load_image(tmp_path / "c.exr")
    with pytest.raises(ModuleNotFoundError, match="pip install openexr"):
        save_image(tmp_path / "d.exr", np.ones((2, 2, 3), np.float32))
