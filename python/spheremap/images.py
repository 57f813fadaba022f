"""Reading and writing images and animations, with one-line errors.

PNG files are read and written by the compiled core (``spheremap._core``,
the ``png`` crate), which gives the same pixels as Pillow and needs neither
Pillow's import nor its encoder; it leaves 16-bit PNGs, and any file it
cannot read, to Pillow, whose message then names the fault. JPEG, BMP,
TIFF, WebP and the rest go through Pillow; Radiance HDR (``.hdr``, RGBE) is
read and written here, so HDR panoramas need nothing more; OpenEXR (``.exr``)
is read and written through the ASWF's ``openexr`` package, the extra
``spheremap[exr]`` (``pip install openexr``), half and float channels
alike. MP4
animations need imageio with imageio-ffmpeg. Every failure is a built-in
exception (FileNotFoundError, ValueError, ModuleNotFoundError) whose message
is one line naming the file and what was wrong.
"""

from __future__ import annotations

import importlib.util
import os
import re
import tempfile
from pathlib import Path
from typing import Sequence, Union

import numpy as np
from numpy.typing import ArrayLike, NDArray

from . import _arrays

__all__ = ["load_image", "save_image", "save_animation", "gif_frame_rate", "check_mp4_support", "to_uint8"]

PathLike = Union[str, Path]

# Pillow is a dependency of the package, so this is met by any normal install;
# it can still be missing from an environment put together by hand.
_INSTALL_PILLOW = "pip install pillow"
# The ASWF's OpenEXR bindings: wheels for Linux, macOS and Windows, unlike
# imageio's EXR routes (FreeImage is downloaded at run time; OpenCV reads EXR
# only when an environment variable is set before it is imported).
_INSTALL_OPENEXR = "pip install 'spheremap[exr]' (or: pip install openexr)"


def _pillow():
    try:
        from PIL import Image
    except ImportError:
        raise ModuleNotFoundError(f"reading and writing images needs Pillow: {_INSTALL_PILLOW}") from None
    return Image


def _reason(exc: BaseException) -> str:
    lines = str(exc).strip().splitlines()
    return lines[0] if lines else type(exc).__name__


def to_uint8(image: ArrayLike) -> NDArray[np.uint8]:
    """An image as uint8: uint8 kept, floats clipped to [0, 1] and rounded from 255 times.

    Examples
    --------
    >>> from spheremap.images import to_uint8
    >>> to_uint8([[[0.0, 0.5, 2.0]]])
    array([[[  0, 128, 255]]], dtype=uint8)
    """
    a = np.asarray(image)
    if a.dtype == np.uint8:
        return a
    if a.dtype == np.uint16:
        return ((a.astype(np.uint32) * 255 + 32767) // 65535).astype(np.uint8)
    if a.dtype.kind != "f":
        raise TypeError(f"image must be uint8, uint16 or float, got dtype {a.dtype}")
    with np.errstate(invalid="ignore"):
        return np.round(np.clip(np.nan_to_num(a, nan=0.0), 0.0, 1.0) * 255.0).astype(np.uint8)


def _check_image(image: ArrayLike, *, hdr: bool = False) -> np.ndarray:
    """The image to write as (H, W, 3|4), or the error render and Texture give for the same values.

    A float image may not hold NaN or infinity, nor look like 8-bit values
    scaled 0..255 (the mistake ``env * 255`` makes, which would be written
    all white); for an 8-bit format it may hold HDR values above 1, which
    are clipped, as documented. ``hdr``: the format stores floats as they are.
    """
    _arrays.not_a_path("image", image, "an image array")
    a = np.asarray(image)
    if a.dtype.kind not in "uif" or a.dtype == np.bool_:
        raise TypeError(f"image must be uint8, uint16 or float, got dtype {a.dtype}")
    if a.ndim == 2:
        a = a[..., None]
    if a.ndim != 3 or a.shape[2] not in (1, 3, 4) or a.shape[0] == 0 or a.shape[1] == 0:
        raise ValueError(f"image must have shape (H, W), (H, W, 3) or (H, W, 4), got shape {np.shape(image)}")
    if a.dtype.kind == "f":
        if not np.isfinite(a).all():
            raise ValueError("image has a NaN or infinite value")
        if not hdr and _arrays.looks_like_255(a):
            raise ValueError(f"image as a float image must be in [0, 1] (HDR values above 1 are clipped), got "
                             f"values {float(a.min()):g}..{float(a.max()):g}: {_arrays.LOOKS_LIKE_255}")
    if a.shape[2] == 1:
        a = np.repeat(a, 3, axis=2)
    return a


def load_image(path: PathLike) -> np.ndarray:
    """Read an image file into an (H, W, 3) or (H, W, 4) array, row 0 at the top.

    8-bit images come back as uint8; grey ones as RGB, palette ones as RGB
    or RGBA. 16-bit and float images (16-bit PNG or TIFF, ``.hdr``,
    ``.exr``) come back as float32: 16-bit scaled to [0, 1], HDR as stored.

    Raises
    ------
    FileNotFoundError
        No such file.
    ValueError
        The file is not an image this can read (the message says why).
    ModuleNotFoundError
        Pillow (or, for ``.exr``, openexr) is not installed; the message
        names the command that installs it.
    """
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"no such image file: {path}")
    suffix = path.suffix.lower()
    if suffix in (".hdr", ".pic", ".rgbe"):
        return _read_rgbe(path)
    if suffix == ".exr":
        return _read_exr(path)
    decoded = _read_png(path)
    if decoded is not None:
        return decoded
    Image = _pillow()
    try:
        with Image.open(path) as img:
            img.load()
            mode = img.mode
            if mode in ("I;16", "I;16B", "I;16L", "I"):
                a = np.asarray(img, dtype=np.float32) / (65535.0 if mode.startswith("I;16") else float(2**31 - 1))
                return np.repeat(np.clip(a, 0, None)[..., None], 3, axis=2)
            if mode == "F":
                return np.repeat(np.asarray(img, dtype=np.float32)[..., None], 3, axis=2)
            has_alpha = mode in ("RGBA", "LA", "PA") or (mode == "P" and "transparency" in img.info)
            return np.asarray(img.convert("RGBA" if has_alpha else "RGB"), dtype=np.uint8).copy()
    except (OSError, ValueError, SyntaxError) as exc:
        raise ValueError(f"cannot read {path} as an image: {_reason(exc)}") from None


def check_writable(path: PathLike) -> Path:
    """``path`` if a file can be written there, else the error writing it would give, raised now.

    The folder must exist (else FileNotFoundError) and be writable, and
    ``path`` must not be a folder or a file this user cannot overwrite (else
    ValueError, as for any other failure to write). Commands call it before any
    work starts, so that a long render does not fail at its last step.
    """
    path = Path(path)
    folder = path.parent
    if not folder.is_dir():
        raise FileNotFoundError(f"cannot write {path}: no such folder {folder}")
    if path.is_dir():
        raise ValueError(f"cannot write {path}: it is a folder; give a file name")
    if path.exists() and not os.access(path, os.W_OK):
        raise ValueError(f"cannot write {path}: the file is read-only")
    try:  # the one test that holds for every reason (permissions, a read-only mount, quotas): try it
        handle, probe = tempfile.mkstemp(prefix=".spheremap-probe-", dir=folder)
    except OSError as exc:
        raise ValueError(f"cannot write {path}: the folder {folder} is not writable ({_reason(exc)})") from None
    os.close(handle)
    os.unlink(probe)
    return path


def save_image(path: PathLike, image: ArrayLike, *, png_compression: int = 1) -> Path:
    """Write an (H, W[, 3|4]) image; the file name's extension picks the format.

    uint8 images are written as they are; float ones are clipped to [0, 1]
    for 8-bit formats and written as stored to ``.hdr`` and ``.exr`` (uint8
    ones there as ``c / 255``). An ``.exr`` gets half channels from a
    float16 image, float channels otherwise, R, G, B (and A), ZIP-compressed
    (needs ``openexr``: ``pip install 'spheremap[exr]'``). The folder must
    exist. Returns the path written.

    ``png_compression`` is the PNG's compression level, 0 (stored) to 9,
    zlib's scale: 1, the default, is the fastest compressor (fdeflate), 2
    to 9 are zlib's levels. PNGs are written by the compiled core; on a
    1024² sphere map (float32, quantised there) level 1 wrote 326 kB in
    13 ms and level 6 181 kB in 67 ms, where Pillow with ``to_uint8`` had
    taken 51 ms at its level 1 (284 kB) and 90 ms at 6 (183 kB).
    """
    path = Path(path)
    if isinstance(png_compression, bool) or not isinstance(png_compression, (int, np.integer)) or not 0 <= png_compression <= 9:
        raise ValueError(f"png_compression must be an integer in 0..9, got {png_compression!r}")
    suffix = path.suffix.lower()
    a = _check_image(image, hdr=suffix in (".hdr", ".pic", ".rgbe"))
    check_writable(path)
    if suffix in (".hdr", ".pic", ".rgbe"):
        values = a.astype(np.float32) / (255.0 if a.dtype == np.uint8 else 1.0)
        _write_rgbe(path, values[..., :3])
        return path
    if suffix == ".exr":
        _write_exr(path, a)
        return path
    if suffix == ".png":
        from . import _core

        pixels = a if a.dtype in (np.uint8, np.float32) else to_uint8(a)
        encoded = _core.png_encode(np.ascontiguousarray(pixels), int(png_compression))
        try:
            path.write_bytes(encoded)
        except OSError as exc:
            raise ValueError(f"cannot write {path}: {_reason(exc)}") from None
        return path
    Image = _pillow()
    if not suffix:
        raise ValueError(f"cannot write {path}: give the file an extension such as .png")
    data = to_uint8(a)
    if suffix in (".jpg", ".jpeg") and data.shape[2] == 4:
        data = data[..., :3]
    try:
        Image.fromarray(np.ascontiguousarray(data)).save(path)
    except KeyError:
        raise ValueError(f"cannot write {path}: Pillow does not know the format {suffix!r}") from None
    except (OSError, ValueError) as exc:
        raise ValueError(f"cannot write {path}: {_reason(exc)}") from None
    return path


_PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"


def _read_png(path: Path) -> "np.ndarray | None":
    """A PNG file decoded by the compiled core, or None: not a PNG, or one
    the core leaves to Pillow (16-bit samples, a file it cannot read)."""
    try:
        with open(path, "rb") as f:
            if f.read(len(_PNG_SIGNATURE)) != _PNG_SIGNATURE:
                return None
            f.seek(0)
            data = f.read()
    except OSError:
        return None  # Pillow reports it, in the usual words
    from . import _core

    return _core.png_decode(data)


def save_animation(path: PathLike, frames: Sequence[ArrayLike], fps: float = 24.0) -> Path:
    """Write frames (each (H, W, 3)) as an animated GIF (Pillow) or an MP4 (imageio-ffmpeg).

    The GIF loops forever; each frame gets its own 256-colour palette. A
    GIF holds frame times in 1/100 s, from 2 up: the rate it plays at is
    :func:`gif_frame_rate` of ``fps``.
    """
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in (".gif", ".mp4"):
        raise ValueError(f"cannot write {path}: an animation must be .gif or .mp4")
    check_writable(path)
    if not frames:
        raise ValueError("no frames to write")
    if suffix == ".mp4":
        check_mp4_support()
        import imageio.v2 as imageio

        try:
            with imageio.get_writer(str(path), fps=fps, codec="libx264", quality=8, macro_block_size=1) as writer:
                for f in frames:
                    writer.append_data(to_uint8(_check_image(f))[..., :3])  # type: ignore[attr-defined]
        except Exception as exc:
            raise ValueError(f"cannot write {path}: {_reason(exc)}") from None
        return path
    Image = _pillow()
    images = [Image.fromarray(np.ascontiguousarray(to_uint8(_check_image(f))[..., :3])) for f in frames]
    duration = 10 * _gif_centiseconds(fps)
    try:
        images[0].save(path, save_all=True, append_images=images[1:], duration=duration, loop=0, optimize=False)
    except (OSError, ValueError) as exc:
        raise ValueError(f"cannot write {path}: {_reason(exc)}") from None
    return path


def _gif_centiseconds(fps: float) -> int:
    rate = _arrays.number("fps", fps)
    if not (np.isfinite(rate) and rate > 0):
        raise ValueError(f"fps must be positive and finite, got {fps!r}")
    # GIF stores frame delays in 1/100 s; browsers show delays under 2/100 s as 10/100 s.
    return max(2, int(round(100.0 / rate)))


def gif_frame_rate(fps: float) -> float:
    """The frame rate an animated GIF holds when asked for ``fps``: 100 / a whole number of 1/100 s, at most 50.

    Examples
    --------
    >>> from spheremap.images import gif_frame_rate
    >>> gif_frame_rate(25), gif_frame_rate(20), gif_frame_rate(1000)
    (25.0, 20.0, 50.0)
    """
    return 100.0 / _gif_centiseconds(fps)


def check_mp4_support() -> None:
    """Raise ModuleNotFoundError, in one line, unless MP4 files can be written."""
    if importlib.util.find_spec("imageio") is None or importlib.util.find_spec("imageio_ffmpeg") is None:
        raise ModuleNotFoundError("writing MP4 needs imageio and imageio-ffmpeg: pip install imageio imageio-ffmpeg")


def _openexr():
    try:
        import OpenEXR  # type: ignore[import-not-found, unused-ignore]
    except ImportError:
        raise ModuleNotFoundError(f"reading and writing .exr files needs openexr: {_INSTALL_OPENEXR}") from None
    return OpenEXR


def _read_exr(path: Path) -> np.ndarray:
    OpenEXR = _openexr()
    bad = f"cannot read {path} as an image: "
    try:
        with OpenEXR.File(str(path), separate_channels=True) as f:
            channels = {name: np.asarray(c.pixels) for name, c in f.channels().items()}
    except Exception as exc:  # the bindings raise RuntimeError with the library's text
        raise ValueError(bad + _reason(exc)) from None
    if all(k in channels for k in "RGB"):
        names = ["R", "G", "B"] + (["A"] if "A" in channels else [])
    elif "Y" in channels:
        names = ["Y", "Y", "Y"] + (["A"] if "A" in channels else [])
    else:
        raise ValueError(bad + f"no R, G, B or Y channels (it has {', '.join(sorted(channels)) or 'none'})")
    shapes = {channels[n].shape for n in names}
    if len(shapes) != 1 or len(next(iter(shapes))) != 2:
        raise ValueError(bad + "its colour channels are subsampled or differ in size, which is not supported")
    return np.stack([channels[n].astype(np.float32) for n in names], axis=2)


def _write_exr(path: Path, image: np.ndarray) -> None:
    OpenEXR = _openexr()
    if image.dtype == np.float16:
        values = image
    elif image.dtype == np.uint8:
        values = image.astype(np.float32) / np.float32(255.0)
    else:
        values = image.astype(np.float32)
    names = "RGBA"[: values.shape[2]]
    channels = {n: np.ascontiguousarray(values[..., k]) for k, n in enumerate(names)}
    header = {"compression": OpenEXR.ZIP_COMPRESSION, "type": OpenEXR.scanlineimage}
    try:
        with OpenEXR.File(header, channels) as f:
            f.write(str(path))
    except Exception as exc:
        raise ValueError(f"cannot write {path}: {_reason(exc)}") from None


# ---------------------------------------------------------------------------
# Radiance RGBE (.hdr): Greg Ward's format, flat and run-length-encoded scanlines


def _read_rgbe(path: Path) -> np.ndarray:
    data = path.read_bytes()
    bad = f"cannot read {path} as an image: "
    if not data.startswith(b"#?"):
        raise ValueError(bad + "not a Radiance HDR file (no #? signature)")
    pos = 0
    fmt = None
    while True:
        end = data.find(b"\n", pos)
        if end < 0:
            raise ValueError(bad + "the header does not end")
        line = data[pos:end].strip()
        pos = end + 1
        if not line:
            break
        if line.startswith(b"FORMAT="):
            fmt = line[7:].decode("ascii", "replace")
    if fmt not in (None, "32-bit_rle_rgbe"):
        raise ValueError(bad + f"unsupported pixel format {fmt!r} (only 32-bit_rle_rgbe)")
    end = data.find(b"\n", pos)
    m = re.fullmatch(rb"-Y (\d+) \+X (\d+)", data[pos:end].strip())
    if not m:
        raise ValueError(bad + "only the standard -Y H +X W orientation is supported")
    height, width = int(m.group(1)), int(m.group(2))
    pos = end + 1
    buf = np.frombuffer(data, dtype=np.uint8, offset=pos)
    out = np.empty((height, width, 4), dtype=np.uint8)
    i = 0
    try:
        for row in range(height):
            if 8 <= width < 32768 and buf[i] == 2 and buf[i + 1] == 2 and (int(buf[i + 2]) << 8 | int(buf[i + 3])) == width:
                i += 4
                for c in range(4):
                    x = 0
                    while x < width:
                        count = int(buf[i])
                        run = count > 128
                        count = count - 128 if run else count
                        if count == 0 or x + count > width:
                            raise ValueError("bad run length")
                        if run:
                            out[row, x:x + count, c] = buf[i + 1]
                            i += 2
                        else:
                            out[row, x:x + count, c] = buf[i + 1:i + 1 + count]
                            i += 1 + count
                        x += count
            else:
                out[row] = buf[i:i + 4 * width].reshape(width, 4)
                i += 4 * width
    except (IndexError, ValueError) as exc:
        raise ValueError(bad + f"truncated or corrupt pixel data at row {row} ({_reason(exc)})") from None
    exponent = out[..., 3].astype(np.int32)
    scale = np.where(exponent > 0, np.ldexp(1.0, exponent - 136), 0.0).astype(np.float32)
    return (out[..., :3].astype(np.float32) + 0.5) * scale[..., None] * (exponent > 0)[..., None]


def _write_rgbe(path: Path, image: np.ndarray) -> None:
    v = np.clip(np.nan_to_num(image.astype(np.float64)), 0.0, None)
    big = v.max(axis=2)
    mantissa, exponent = np.frexp(big)
    ok = big > 1e-32
    scale = np.where(ok, mantissa * 256.0 / np.where(ok, big, 1.0), 0.0)
    rgbe = np.zeros(v.shape[:2] + (4,), dtype=np.uint8)
    rgbe[..., :3] = np.clip(np.floor(v * scale[..., None]), 0, 255).astype(np.uint8)
    rgbe[..., 3] = np.where(ok, exponent + 128, 0).astype(np.uint8)
    header = f"#?RADIANCE\nFORMAT=32-bit_rle_rgbe\nSOFTWARE=spheremap\n\n-Y {v.shape[0]} +X {v.shape[1]}\n"
    try:
        path.write_bytes(header.encode("ascii") + rgbe.tobytes())
    except OSError as exc:
        raise ValueError(f"cannot write {path}: {_reason(exc)}") from None

