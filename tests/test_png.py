"""PNG files through the compiled core (``_core.png_decode``/``png_encode``)
against Pillow: the same pixels for every kind of PNG Pillow writes, Pillow
still answering for what the core declines, and the writer's files read
back by Pillow as written."""

from __future__ import annotations

import io

import numpy as np
import pytest

import spheremap
from spheremap import _core, images

PIL = pytest.importorskip("PIL")
from PIL import Image  # noqa: E402


def pillow_pixels(path):
    """What load_image returned before the core read PNGs: Pillow's path, taken directly."""
    with Image.open(path) as img:
        img.load()
        has_alpha = img.mode in ("RGBA", "LA", "PA") or (img.mode == "P" and "transparency" in img.info)
        return np.asarray(img.convert("RGBA" if has_alpha else "RGB"), dtype=np.uint8)


def rng_image(shape, seed=3):
    rng = np.random.default_rng(seed)
    a = rng.integers(0, 256, size=shape, dtype=np.uint8)
    a[: shape[0] // 3] = 77  # flat rows, so that filters and runs are exercised
    return a


def pil_images():
    """(name, PIL image, save options) for the PNG kinds Pillow writes."""
    rgb = rng_image((23, 31, 3))
    rgba = rng_image((23, 31, 4), seed=4)
    grey = rng_image((23, 31), seed=5)
    out = [
        ("rgb", Image.fromarray(rgb), {}),
        ("rgba", Image.fromarray(rgba), {}),
        ("grey", Image.fromarray(grey), {}),
        ("grey-alpha", Image.merge("LA", [Image.fromarray(grey), Image.fromarray(rgba[..., 3].copy())]), {}),
        ("1-bit", Image.fromarray(grey > 128), {}),
        ("palette", Image.fromarray(rgb).quantize(37), {}),
        ("palette-2bit", Image.fromarray(rgb).quantize(4), {"bits": 2}),
        ("palette-transparent", Image.fromarray(rgb).quantize(16), {"transparency": 3}),
        ("rgb-transparent-colour", Image.fromarray(rgb), {"transparency": (77, 77, 77)}),
        ("grey-transparent-value", Image.fromarray(grey), {"transparency": 77}),
        ("one-pixel", Image.fromarray(rgb[:1, :1]), {}),
        ("level-0", Image.fromarray(rgb), {"compress_level": 0}),
        ("level-9", Image.fromarray(rgba), {"compress_level": 9}),
    ]
    return out


@pytest.mark.parametrize("name,img,options", pil_images(), ids=lambda v: v if isinstance(v, str) else "")
def test_core_reads_what_pillow_reads(tmp_path, name, img, options):
    path = tmp_path / f"{name}.png"
    img.save(path, **options)
    decoded = _core.png_decode(path.read_bytes())
    assert decoded is not None, f"the core declined a {name} PNG"
    want = pillow_pixels(path)
    assert decoded.dtype == np.uint8 and decoded.shape == want.shape
    np.testing.assert_array_equal(decoded, want)
    np.testing.assert_array_equal(spheremap.load_image(path), want)


def test_core_reads_an_interlaced_png_as_pillow_does(tmp_path):
    # Neither Pillow nor the core writes Adam7, so the file is put together
    # here (_adam7_png); Pillow's reading of it is the reference.
    rgb = rng_image((19, 27, 3), seed=9)
    raw = _adam7_png(rgb)
    path = tmp_path / "adam7.png"
    path.write_bytes(raw)
    with Image.open(path) as img:
        assert img.info.get("interlace") == 1
    np.testing.assert_array_equal(_core.png_decode(raw), pillow_pixels(path))
    np.testing.assert_array_equal(pillow_pixels(path), rgb)


def _adam7_png(rgb):
    """A minimal interlaced (Adam7) RGB PNG, filter 0 on every row, written here."""
    import struct
    import zlib

    h, w, _ = rgb.shape
    passes = [(0, 0, 8, 8), (0, 4, 8, 8), (4, 0, 8, 4), (0, 2, 4, 4), (2, 0, 4, 2), (0, 1, 2, 2), (1, 0, 2, 1)]
    body = b""
    for y0, x0, dy, dx in passes:  # (row start, column start, row step, column step)
        sub = rgb[y0::dy, x0::dx]
        if sub.size == 0:
            continue
        body += b"".join(b"\x00" + row.tobytes() for row in sub)

    def chunk(kind, data):
        return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data) & 0xFFFFFFFF)

    ihdr = struct.pack(">IIBBBBB", w, h, 8, 2, 0, 0, 1)
    return b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", ihdr) + chunk(b"IDAT", zlib.compress(body)) + chunk(b"IEND", b"")


def test_sixteen_bit_pngs_are_left_to_pillow(tmp_path):
    grey16 = (np.arange(24 * 30, dtype=np.uint16).reshape(24, 30) * 91)
    path = tmp_path / "g16.png"
    Image.fromarray(grey16).save(path)
    assert _core.png_decode(path.read_bytes()) is None
    loaded = spheremap.load_image(path)  # Pillow's path: float32 in [0, 1]
    assert loaded.dtype == np.float32 and loaded.shape == (24, 30, 3)
    np.testing.assert_allclose(loaded[..., 0], grey16 / 65535.0, rtol=0, atol=1e-7)


@pytest.mark.parametrize("cut", [8, 20, 40, -20, -5])
def test_truncated_pngs_are_declined_or_read_whole(tmp_path, cut):
    rgb = rng_image((32, 32, 3))
    good = tmp_path / "good.png"
    Image.fromarray(rgb).save(good)
    data = good.read_bytes()[:cut]
    bad = tmp_path / "bad.png"
    bad.write_bytes(data)
    decoded = _core.png_decode(data)
    if decoded is not None:
        # only the end chunk was cut: every row was there
        assert cut == -5
        np.testing.assert_array_equal(decoded, rgb)
        return
    try:
        loaded = spheremap.load_image(bad)  # Pillow's turn
    except ValueError as exc:
        assert str(exc).startswith(f"cannot read {bad} as an image:")
        assert "\n" not in str(exc)
    else:
        np.testing.assert_array_equal(loaded, rgb)


def test_a_png_named_otherwise_is_still_read_and_a_jpeg_named_png_goes_to_pillow(tmp_path):
    rgb = rng_image((12, 9, 3))
    odd = tmp_path / "picture.dat"
    Image.fromarray(rgb).save(odd, format="PNG")
    np.testing.assert_array_equal(spheremap.load_image(odd), rgb)
    jpeg = tmp_path / "photo.png"
    Image.fromarray(rgb).save(jpeg, format="JPEG")
    assert spheremap.load_image(jpeg).shape == (12, 9, 3)


@pytest.mark.parametrize("channels", [1, 3, 4])
@pytest.mark.parametrize("level", range(10))
def test_written_pngs_read_back_by_pillow_as_written(tmp_path, channels, level):
    image = rng_image((17, 29, channels) if channels > 1 else (17, 29), seed=level)
    path = spheremap.save_image(tmp_path / "w.png", image, png_compression=level)
    with Image.open(path) as img:
        assert img.mode == ("RGBA" if channels == 4 else "RGB")
        back = np.asarray(img)
    want = np.repeat(image[..., None], 3, axis=2) if channels == 1 else image
    np.testing.assert_array_equal(back, want)


def test_float_images_are_quantised_as_to_uint8(tmp_path):
    rng = np.random.default_rng(11)
    values = rng.uniform(-0.2, 1.2, size=(31, 33, 3)).astype(np.float32)
    values[0, :8, 0] = [0.25, 2.0, -1.0, 0.5, 1.0, 0.0, 127.5 / 255, 0.5 / 255]
    for bad in (np.nan, np.inf, -np.inf):  # refused, as render and Texture refuse them (issue #27)
        spoilt = values.copy()
        spoilt[0, 0, 0] = bad
        with pytest.raises(ValueError, match="NaN or infinite"):
            spheremap.save_image(tmp_path / "bad.png", spoilt)
    grid = (np.arange(256 * 8, dtype=np.float32) / (255.0 * 8)).reshape(8, 256)
    values[1:9, :33, 1] = grid[:, :33]
    for dtype in (np.float32, np.float64, np.float16):
        a = values.astype(dtype)
        path = spheremap.save_image(tmp_path / f"f-{np.dtype(dtype).name}.png", a)
        with np.errstate(invalid="ignore"):
            want = images.to_uint8(a)
        np.testing.assert_array_equal(pillow_pixels(path), want)
    # the whole quantisation grid, half-way points included, in float32
    fine = ((np.arange(255 * 16 + 1, dtype=np.float32) / (255 * 16)).reshape(1, -1, 1) * np.ones((1, 1, 3), np.float32))
    path = spheremap.save_image(tmp_path / "grid.png", fine)
    np.testing.assert_array_equal(pillow_pixels(path), images.to_uint8(fine))


def test_png_encode_refuses_bad_arrays_by_name():
    with pytest.raises(ValueError, match=r"image must have shape \(h, w, 3\) or \(h, w, 4\)"):
        _core.png_encode(np.zeros((4, 4), np.uint8), 1)
    with pytest.raises(ValueError, match="3 or 4 channels"):
        _core.png_encode(np.zeros((4, 4, 2), np.uint8), 1)
    with pytest.raises(TypeError, match="uint8 or float32"):
        _core.png_encode(np.zeros((4, 4, 3), np.int32), 1)
    with pytest.raises(ValueError, match="C-contiguous"):
        _core.png_encode(np.zeros((4, 8, 3), np.uint8)[:, ::2], 1)
    with pytest.raises(ValueError, match="0..9"):
        _core.png_encode(np.zeros((4, 4, 3), np.uint8), 12)


def test_writing_a_png_where_a_folder_is_says_so(tmp_path):
    (tmp_path / "d.png").mkdir()
    with pytest.raises(ValueError, match=r"cannot write .*d\.png"):
        spheremap.save_image(tmp_path / "d.png", np.zeros((4, 4, 3), np.uint8))


def test_reading_and_writing_a_png_does_not_import_pillow():
    import subprocess
    import sys

    code = (
        "import sys, tempfile, os, numpy as np, spheremap\n"
        "d = tempfile.mkdtemp()\n"
        "p = spheremap.save_image(os.path.join(d, 'a.png'), np.zeros((8, 8, 3), np.float32))\n"
        "spheremap.load_image(p)\n"
        "print('PIL' in sys.modules)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"


def test_pillow_own_bytes_compare():
    # One image, the core's file and Pillow's file of it: the same pixels.
    rgb = rng_image((40, 50, 3), seed=21)
    core_file = _core.png_encode(np.ascontiguousarray(rgb), 6)
    buf = io.BytesIO()
    Image.fromarray(rgb).save(buf, format="PNG")
    np.testing.assert_array_equal(_core.png_decode(core_file), _core.png_decode(buf.getvalue()))
