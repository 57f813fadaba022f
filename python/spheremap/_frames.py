"""Numbered frame files written whole or not at all, and how to tell a complete one.

Shared by :func:`spheremap.dask.render_frames` and the command line; it
needs Pillow only, not dask.

A frame is written to a temporary name in its own folder (``.NAME.TOKEN.tmp``,
hidden, so that a glob for the frames never sees it), flushed to the disk with
``fsync``, and renamed over the final name, which POSIX makes atomic within
one file system; the folder is then synced so that the rename itself
survives a crash. A reader therefore sees either no file or a whole one.
"""

from __future__ import annotations

import errno
import os
import uuid
from pathlib import Path
from typing import Iterator, Tuple, Union

import numpy as np

PathLike = Union[str, "os.PathLike[str]"]

TEMP_SUFFIX = ".tmp"


def temp_name(final: Path, token: str) -> Path:
    """The temporary name ``final`` is written under: hidden, in the same folder."""
    return final.with_name(f".{final.name}.{token}{TEMP_SUFFIX}")


def temp_files(final: Path) -> Iterator[Path]:
    """Temporary files left for ``final`` by writers that did not finish (any token)."""
    prefix = f".{final.name}."
    try:
        entries = list(os.scandir(final.parent))
    except FileNotFoundError:
        return
    for entry in entries:
        if entry.name.startswith(prefix) and entry.name.endswith(TEMP_SUFFIX):
            yield Path(entry.path)


def _format(path: Path) -> str:
    from PIL import Image

    suffix = path.suffix.lower()
    formats = Image.registered_extensions()
    if suffix not in formats:
        raise ValueError(f"cannot write frames named {path.name}: Pillow knows no format for {suffix or 'no extension'!r}")
    return formats[suffix]


def check_name(path: Path) -> None:
    """Raise ValueError unless Pillow can write an image under ``path``'s extension."""
    _format(path)


def write_atomic(path: PathLike, image: np.ndarray) -> Path:
    """Write the uint8 image ``image`` to ``path`` completely or not at all.

    Raises OSError naming ``path`` and the reason (a full disk, a folder
    that cannot be written); the temporary file is removed then, and an
    older file at ``path`` is left as it was.
    """
    from PIL import Image

    final = Path(path)
    fmt = _format(final)
    data = np.ascontiguousarray(image)
    if data.dtype != np.uint8 or data.ndim != 3 or data.shape[2] not in (3, 4):
        raise ValueError(f"a frame must be an (H, W, 3|4) uint8 image, got {data.dtype} {data.shape}")
    temp = temp_name(final, uuid.uuid4().hex)
    try:
        with open(temp, "xb") as f:
            Image.fromarray(data).save(f, format=fmt)
            f.flush()
            os.fsync(f.fileno())
        os.replace(temp, final)
    except OSError as exc:
        _remove(temp)
        code = exc.errno or errno.EIO
        raise OSError(code, f"cannot write {final}: {os.strerror(code)}") from None
    except BaseException:
        _remove(temp)
        raise
    _sync_folder(final.parent)
    return final


def _remove(path: Path) -> None:
    try:
        os.unlink(path)
    except OSError:
        pass


def _sync_folder(folder: Path) -> None:
    try:
        fd = os.open(folder, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:  # some file systems cannot sync a folder; the rename is done regardless
        pass
    finally:
        os.close(fd)


def is_complete(path: PathLike, size: Tuple[int, int]) -> bool:
    """Whether ``path`` holds an image of ``size`` (width, height) that decodes to its end."""
    from PIL import Image

    try:
        with Image.open(path) as img:
            if img.size != tuple(size):
                return False
            img.load()  # reads every row: a truncated file fails here
    except (OSError, ValueError, SyntaxError):
        return False
    return True


def probe_folder(folder: Path) -> None:
    """Raise OSError naming ``folder`` unless a file can be created in it."""
    probe = folder / f".spheremap-probe.{uuid.uuid4().hex}{TEMP_SUFFIX}"
    try:
        with open(probe, "xb") as f:
            f.write(b"0")
            f.flush()
            os.fsync(f.fileno())
    except OSError as exc:
        _remove(probe)
        code = exc.errno or errno.EIO
        raise OSError(code, f"cannot write frames to {folder}: {os.strerror(code)}") from None
    _remove(probe)
