"""Argument checking and array conversion shared by the public modules.

Every public function funnels its arguments through here, so that all of
them accept the same things (array-likes of any layout and real dtype) and
reject the same things with the same kind of message: the argument's name
and what was expected.
"""

from __future__ import annotations

import math
import os
import operator
from typing import Any, Optional, Tuple

import numpy as np

PRECISIONS = ("exact", "fast", "approx")


def check_precision(precision: object) -> str:
    if not isinstance(precision, str) or precision not in PRECISIONS:
        hint = " ('auto' is for sphere_texcoords and render)" if precision == "auto" else ""
        raise ValueError(f"precision must be one of 'exact', 'fast', 'approx', got {precision!r}{hint}")
    return precision


def as_real_array(name: str, a: object) -> np.ndarray:
    """An ndarray of a real numeric dtype (bool and integers allowed), or TypeError."""
    if isinstance(a, (str, bytes, os.PathLike)):
        raise TypeError(f"{name} must be a numeric array-like, got the string {os.fsdecode(a)!r}")
    try:
        arr = np.asarray(a)
    except (ValueError, TypeError) as exc:  # ragged nested lists and the like
        raise TypeError(f"{name} must be a numeric array-like, got {type(a).__name__}: {exc}") from None
    kind = arr.dtype.kind
    if kind not in "biuf":
        raise TypeError(f"{name} must have a real numeric dtype, got {arr.dtype}")
    return arr


def float_type(*arrays: np.ndarray) -> np.dtype:
    """float32 if every input fits in float32 (float32, float16, small ints), else float64.

    This is numpy's own promotion against float32: float32 in gives float32
    out, float64 or int64 in gives float64. Wider floats (``np.longdouble``)
    are computed, and returned, in float64: the kernels have no wider type.
    """
    dtype = np.result_type(np.float32, *[a.dtype for a in arrays])
    if dtype.itemsize > 8:
        return np.dtype(np.float64)
    return dtype


def kernel_array(arr: np.ndarray, dtype: Any) -> np.ndarray:
    """arr as a C-contiguous, aligned array of dtype, copying only when needed.

    ``np.ascontiguousarray`` keeps an unaligned array (a view at an odd byte
    offset of a buffer) as it is; the kernels read whole aligned elements.
    """
    return np.require(arr, dtype=dtype, requirements=["C", "A"])


def check_trailing(name: str, arr: np.ndarray, size: int) -> None:
    if arr.ndim < 1 or arr.shape[-1] != size:
        raise ValueError(f"{name} must have shape (..., {size}), got shape {arr.shape}")


def rows(arr: np.ndarray, lead: Tuple[int, ...], size: int, dtype: np.dtype) -> np.ndarray:
    """A C-contiguous (count, size) array of dtype, copying only when needed."""
    if arr.shape[:-1] != lead:
        arr = np.broadcast_to(arr, lead + (size,))
    return kernel_array(arr, dtype).reshape(-1, size)


def broadcast_lead(names: Tuple[str, ...], arrays: Tuple[np.ndarray, ...]) -> Tuple[int, ...]:
    try:
        return np.broadcast_shapes(*[a.shape[:-1] for a in arrays])
    except ValueError:
        shapes = ", ".join(f"{n} {a.shape}" for n, a in zip(names, arrays))
        raise ValueError(f"{' and '.join(names)} do not broadcast together: {shapes}") from None


def output(out: Optional[np.ndarray], shape: Tuple[int, ...], dtype: np.dtype) -> Tuple[np.ndarray, np.ndarray]:
    """(result array to return, C-contiguous buffer of the same shape the kernel writes).

    With ``out=None`` both are the same fresh array. A given ``out`` must be
    an ndarray of exactly the result's shape and dtype; when it is not
    C-contiguous the kernel writes a temporary that is copied into it.
    """
    if out is None:
        res = np.empty(shape, dtype=dtype)
        return res, res
    if not isinstance(out, np.ndarray):
        raise TypeError(f"out must be a numpy.ndarray, got {type(out).__name__}")
    if out.shape != shape:
        raise ValueError(f"out must have shape {shape}, got {out.shape}")
    if out.dtype != dtype:
        raise ValueError(f"out must have dtype {dtype}, got {out.dtype}")
    if not out.flags.writeable:
        raise ValueError("out must be writeable")
    if out.flags.c_contiguous and out.flags.aligned:
        return out, out
    return out, np.empty(shape, dtype=dtype)


def finish(res: np.ndarray, buf: np.ndarray) -> np.ndarray:
    """Copy the kernel's buffer into res when they are different arrays."""
    if buf is not res:
        res[...] = buf
    return res


def matrix(name: str, m: object, shapes: Tuple[Tuple[int, int], ...] = ((4, 4),)) -> np.ndarray:
    """A finite float64 matrix of one of the given shapes, C-contiguous."""
    arr = as_real_array(name, m)
    if arr.shape not in shapes:
        want = " or ".join(f"{a}x{b}" for a, b in shapes)
        raise ValueError(f"{name} must be a {want} matrix, got shape {arr.shape}")
    arr = np.ascontiguousarray(arr, dtype=np.float64)
    if not np.isfinite(arr).all():
        raise ValueError(f"{name} has a NaN or infinite entry")
    return arr


def index(name: str, n: Any) -> int:
    try:
        return operator.index(n)
    except TypeError:
        raise TypeError(f"{name} must be an integer, got {type(n).__name__}") from None


def positive(name: str, value: object) -> float:
    """A positive, finite number as float, or TypeError/ValueError naming it."""
    try:
        x = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise TypeError(f"{name} must be a number, got {type(value).__name__}") from None
    if not (math.isfinite(x) and x > 0):
        raise ValueError(f"{name} must be positive and finite, got {value!r}")
    return x


def not_a_path(name: str, value: object, expected: str) -> None:
    """TypeError when a file name is given where an array is expected, pointing to the loader."""
    if isinstance(value, (str, bytes, os.PathLike)):
        raise TypeError(
            f"{name} must be {expected}, got the path {os.fsdecode(value)!r}: "
            f"read the file first, e.g. spheremap.load_image({os.fsdecode(value)!r})"
        )


def unit_range(name: str, image: np.ndarray) -> None:
    """ValueError when a float image is not in [0, 1], saying what it looks like and the fix."""
    if image.size == 0:
        return
    if not np.isfinite(image).all():
        raise ValueError(f"{name} has a NaN or infinite value")
    low, high = float(image.min()), float(image.max())
    if low >= 0.0 and high <= 1.0:
        return
    if high > 1.0 and low >= 0.0 and high <= 255.0 and np.median(image) > 1.0:
        hint = "looks like 0..255: divide by 255 (or pass uint8)"
    elif high > 1.0:
        hint = "HDR values: tone-map or clip them to [0, 1] first"
    else:
        hint = "negative values: clip them to [0, 1]"
    raise ValueError(f"{name} as a float image must be in [0, 1], got values {low:g}..{high:g}: {hint}")


def colour255(name: str, value: object) -> Tuple[int, int, int]:
    """An (r, g, b) colour in 0..255 as ints; floats all in [0, 1] (except black) are refused."""
    try:
        items = list(value)  # type: ignore[call-overload]
        values = tuple(float(c) for c in items)
    except (TypeError, ValueError):
        raise TypeError(f"{name} must be (r, g, b) in 0..255, got {value!r}") from None
    if len(values) != 3 or not all(0 <= c <= 255 for c in values):
        raise ValueError(f"{name} must be three values in 0..255, got {value!r}")
    floats = all(isinstance(c, (float, np.floating)) for c in items)
    if floats and max(values) <= 1.0 and max(values) > 0.0:
        scaled = tuple(int(round(c * 255)) for c in values)
        raise ValueError(f"{name}={tuple(values)} looks like a colour in [0, 1]; colours are 0..255: give {scaled}")
    return tuple(int(round(c)) for c in values)  # type: ignore[return-value]
