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
from numpy.typing import ArrayLike

from . import _core

PRECISIONS = _core.PRECISIONS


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


def vector_pair(
    names: Tuple[str, str], a: object, b: object, size: int = 3
) -> Tuple[np.ndarray, np.ndarray, Tuple[int, ...], np.dtype]:
    """Two array-likes of vectors, shape (..., size), whose leading shapes broadcast together.

    Returns both as real arrays (not yet converted), the broadcast leading
    shape and the result's dtype (:func:`float_type`): what a kernel taking
    positions and normals, or incident and normal vectors, checks first.
    """
    x = as_real_array(names[0], a)
    y = as_real_array(names[1], b)
    check_trailing(names[0], x, size)
    check_trailing(names[1], y, size)
    return x, y, broadcast_lead(names, (x, y)), float_type(x, y)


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
    """An integer argument as int: Python and numpy integers, never a bool (``True`` is not a count)."""
    if isinstance(n, (bool, np.bool_)):
        raise TypeError(f"{name} must be an integer, got the bool {n!r}")
    try:
        return operator.index(n)
    except TypeError:
        raise TypeError(f"{name} must be an integer, got {type(n).__name__}") from None


def number(name: str, value: object) -> float:
    """A real number argument as float: ints, floats and numpy scalars (or 0-d arrays) of them.

    Strings (``"1"``), bools and anything else ``float()`` would coerce are
    refused with a TypeError naming the argument: a number given as text is
    a mistake to report, not to guess at.
    """
    if isinstance(value, (bool, np.bool_)):
        raise TypeError(f"{name} must be a number, got the bool {value!r}")
    if isinstance(value, np.ndarray) and value.ndim == 0:
        value = value[()]
    if not isinstance(value, (int, float, np.integer, np.floating)):
        raise TypeError(f"{name} must be a number, got {type(value).__name__} {value!r}")
    return float(value)


def positive(name: str, value: object) -> float:
    """A positive, finite number as float, or TypeError/ValueError naming it."""
    x = number(name, value)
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


LOOKS_LIKE_255 = "looks like 0..255: divide by 255 (or pass uint8)"


def looks_like_255(image: np.ndarray) -> bool:
    """True for a finite float image whose values look like 8-bit ones scaled 0..255, not [0, 1] or HDR."""
    if image.size == 0:
        return False
    low, high = float(image.min()), float(image.max())
    if not (high > 1.0 and low >= 0.0 and high <= 255.0 and float(np.median(image)) > 1.0):
        return False
    # An HDR picture's values sit above 1 too (a bright sky); 8-bit ones scaled reach past 16, where a
    # tone-mapped picture's whites seldom go, or are whole numbers.
    return high > 16.0 or bool(np.all(image == np.round(image)))


def unit_range(name: str, image: np.ndarray) -> None:
    """ValueError when a float image is not in [0, 1], saying what it looks like and the fix."""
    if image.size == 0:
        return
    if not np.isfinite(image).all():
        raise ValueError(f"{name} has a NaN or infinite value")
    low, high = float(image.min()), float(image.max())
    if low >= 0.0 and high <= 1.0:
        return
    if looks_like_255(image):
        hint = LOOKS_LIKE_255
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


def unit_rows(v: np.ndarray, fallback: Any = 0.0) -> np.ndarray:
    """Each vector along the last axis of ``v`` divided by its length; a zero vector becomes ``fallback``.

    ``fallback`` is a scalar or a vector broadcast against ``v`` (a
    direction to use where there is none, say). The division is guarded, so
    a zero vector raises no warning and makes no NaN. A vector whose length
    is NaN compares false with zero and takes ``fallback`` too.
    """
    v = np.asarray(v)
    if v.dtype.kind != "f":
        v = v.astype(np.float64)
    w = _rescaled(v)
    with np.errstate(invalid="ignore", over="ignore"):  # an infinite component: NaN, as before, not a warning
        length = np.linalg.norm(w, axis=-1, keepdims=True)
        return np.where(length > 0, w / np.where(length > 0, length, 1.0), fallback)


def _rescaled(v: np.ndarray) -> np.ndarray:
    """Each finite, non-zero vector along the last axis scaled by a power of two to a largest magnitude in [0.5, 1).

    Normalising ``[1e200, 1e200, 0]`` directly squares 1e200 to infinity
    (and ``[1e-200, 1e-200, 0]`` to zero), so the direction is lost; the
    kernels rescale first, and so does every numpy normalisation here. A
    power of two scales exactly, so a vector of ordinary size normalises to
    the same bits as before. Other vectors (zero, NaN, inf) are returned as
    they are.
    """
    if v.size == 0:
        return v
    if v.ndim >= 2 and v.shape[0] > _RESCALE_ROWS:
        # Leading rows a block at a time, so that Ctrl-C is seen between
        # blocks: numpy looks at signals only between operations, and six
        # passes over tens of millions of rows took seconds (issue 27).
        return np.concatenate([_rescaled(v[i : i + _RESCALE_ROWS]) for i in range(0, v.shape[0], _RESCALE_ROWS)])
    scale = np.max(np.abs(v), axis=-1, keepdims=True)
    good = np.isfinite(scale) & (scale > 0)
    _, exponent = np.frexp(np.where(good, scale, 1.0))
    return np.ldexp(v, np.where(good, -exponent, 0).astype(np.int32))


# Rows :func:`_rescaled` takes at once (a few milliseconds of numpy).
_RESCALE_ROWS = 1 << 16


def rescaled_rows(v: ArrayLike) -> np.ndarray:
    """float64 rows of ``v`` (..., 3) scaled exactly by powers of two so that squaring them neither
    overflows nor underflows: what a normalisation on user input calls first (the sky's, say)."""
    return _rescaled(np.asarray(v, dtype=np.float64))


def length(v: np.ndarray) -> float:
    """The length of one vector, without overflow or underflow on the way (inf only if it is that long)."""
    v = np.asarray(v, dtype=np.float64)
    scale = float(np.max(np.abs(v))) if v.size else 0.0
    if not (math.isfinite(scale) and scale > 0):
        return scale
    return scale * float(np.linalg.norm(v / scale))


def unit_vector(name: str, v: np.ndarray) -> np.ndarray:
    """A finite, non-zero float64 vector divided by its length, or ValueError '``name`` must not be zero'.

    The length is taken after rescaling (:func:`unit_rows`), so a vector of
    1e300s or of 1e-300s keeps its direction.
    """
    v = np.asarray(v, dtype=np.float64)
    if not np.isfinite(v).all():
        raise ValueError(f"{name} is too large: its components overflow to infinity")
    unit = unit_rows(v)
    if not np.any(unit):
        raise ValueError(f"{name} must not be zero")
    return unit


def readonly(a: np.ndarray) -> np.ndarray:
    """A copy of ``a`` that no one can make writeable: its memory is a ``bytes`` object.

    ``a.flags.writeable = False`` alone is undone by ``flags.writeable =
    True`` on an array that owns its data; the arrays an object holds (a
    Mesh's, a Texture's map, a Scene's caches) change only by assignment,
    which gives the object a new version, so nothing may write into them.
    """
    a = np.ascontiguousarray(a)
    return np.frombuffer(a.tobytes(), dtype=a.dtype).reshape(a.shape)


def loaded(a: Any, dtype: Any) -> np.ndarray:
    """An unpickled array as the kernels read it: C-contiguous and aligned.

    An array that came over a network (dask's, say) can lie at any byte
    offset of its message; it is copied then, and only then.
    """
    return np.require(a, dtype=dtype, requirements=["C", "A"])


def image_size(size: Any) -> Tuple[int, int]:
    """A picture's (width, height) from an int (square) or a pair, each in 1..2**20."""
    if np.isscalar(size):
        width = height = index("size", size)
    else:
        try:
            width, height = (index("size", s) for s in size)
        except (TypeError, ValueError):
            raise TypeError(f"size must be (width, height) integers, got {size!r}") from None
    if width <= 0 or height <= 0:
        raise ValueError(f"size must be positive, got {width}x{height}")
    if width > 1 << 20 or height > 1 << 20:
        raise ValueError(f"size {width}x{height} is too large (at most {_core.MAX_SIDE} samples a side)")
    return width, height


# ---------------------------------------------------------------------------
# Meshes and maps: the one check of each, shared by render, PreparedMesh,
# Texture, refine, Mesh and Scene.


def vertex_array(name: str, a: object, *, finite: bool = False, copy: bool = False) -> np.ndarray:
    """(N, 3) positions or normals as C-contiguous float32.

    ``finite`` refuses NaN and infinite values (a Mesh keeps none; render
    drops the triangles that use one). ``copy`` makes the result an array of
    its own even when ``a`` is already float32 (a Mesh makes it read-only).
    """
    arr = as_real_array(name, a)
    if arr.ndim != 2 or arr.shape[1] != 3:
        raise ValueError(f"{name} must have shape (N, 3), got shape {arr.shape}")
    if finite and not np.isfinite(arr).all():
        raise ValueError(f"{name} has a NaN or infinite value")
    return np.array(arr, dtype=np.float32, order="C") if copy else kernel_array(arr, np.float32)


def triangle_array(t: object, vertex_count: int, *, check_indices: bool = False, copy: bool = False) -> np.ndarray:
    """(M, 3) vertex indices as C-contiguous int64.

    Every index that does not fit int64 is refused here; with
    ``check_indices`` every one outside ``0..vertex_count - 1`` too
    (otherwise the compiled core checks them, with the same kind of
    message). ``copy`` as for :func:`vertex_array`.
    """
    arr = np.asarray(t)
    if arr.dtype.kind not in "iu":
        raise TypeError(f"triangles must be an integer array, got dtype {arr.dtype}")
    if arr.ndim != 2 or arr.shape[1] != 3:
        raise ValueError(f"triangles must have shape (M, 3), got shape {arr.shape}")
    if check_indices and arr.size and (arr.min() < 0 or arr.max() >= vertex_count):
        bad = int(np.argmax(((arr < 0) | (arr >= vertex_count)).any(axis=1)))
        raise IndexError(f"triangle {bad} has a vertex index outside 0..{vertex_count - 1}: {arr[bad].tolist()}")
    if arr.dtype.kind == "u" and arr.dtype.itemsize >= 8 and arr.size and arr.max() > np.iinfo(np.int64).max:
        bad = int(np.argmax((arr > np.iinfo(np.int64).max).any(axis=1)))
        raise IndexError(f"triangle {bad} has vertex index {int(arr[bad].max())}, outside 0..{vertex_count - 1}")
    return np.array(arr, dtype=np.int64, order="C") if copy else kernel_array(arr, np.int64)


def mesh_arrays(vertices: object, normals: object, triangles: object) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(vertices, normals, triangles) as render and PreparedMesh take them: float32, float32, int64."""
    v = vertex_array("vertices", vertices)
    n = vertex_array("normals", normals)
    if v.shape != n.shape:
        raise ValueError(f"vertices and normals must have the same shape, got {v.shape} and {n.shape}")
    return v, n, triangle_array(triangles, v.shape[0])


def sphere_map(name: str, e: object, *, expected: str = "have shape (H, W, 3) or (H, W, 4)") -> np.ndarray:
    """A sphere map as the rasterizer reads it: uint8, or float32 in [0, 1]; (H, W, 3|4), not empty, not 2:1.

    ``expected`` completes the shape error "``name`` must ...", for a caller
    that takes other things too (a Scene takes an Environment).
    """
    not_a_path(name, e, "a sphere map array")
    arr = np.asarray(e)
    if arr.dtype.kind not in "uif" or arr.dtype == np.bool_:
        raise TypeError(f"{name} must be a uint8 or float array, got dtype {arr.dtype}")
    if arr.ndim != 3 or arr.shape[2] not in (3, 4):
        raise ValueError(f"{name} must {expected}, got shape {arr.shape}")
    if arr.shape[0] == 0 or arr.shape[1] == 0:
        raise ValueError(f"{name} must not be empty, got shape {arr.shape}")
    h, w = arr.shape[:2]
    if w == 2 * h:
        raise ValueError(
            f"{name} is {w}x{h}, a 2:1 image: that is an equirectangular panorama, not a sphere map; "
            "make one with spheremap.sphere_map_from_equirect(panorama)"
        )
    if arr.dtype == np.uint8:
        return kernel_array(arr, np.uint8)
    if arr.dtype.kind == "f":
        out = kernel_array(arr, np.float32)
        unit_range(name, out)
        return out
    raise TypeError(f"{name} must be uint8 or float in [0, 1], got dtype {arr.dtype}")
