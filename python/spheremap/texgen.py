"""Sphere-map texture coordinates: GL_SPHERE_MAP texgen and its inverse."""

from __future__ import annotations

import math
from typing import Iterator, Optional, Tuple, Union

import numpy as np
from numpy.typing import ArrayLike, NDArray

from . import _arrays, _core
from ._fake_texcoords import matcap_texcoords, normal_texcoords
from .precision import choose_precision

__all__ = ["sphere_texcoords", "sphere_texcoords_object", "sphere_directions"]


def _texcoords(
    positions: ArrayLike,
    normals: ArrayLike,
    precision: str,
    out: Optional[np.ndarray],
    modelview: Optional[np.ndarray],
    frame: Optional[np.ndarray],
) -> NDArray[np.floating]:
    precision = _arrays.check_precision(precision)
    p, n, lead, dtype = _arrays.vector_pair(("positions", "normals"), positions, normals)
    res, buf = _arrays.output(out, lead + (2,), dtype)
    count = math.prod(lead)
    if count > _BLOCK_ROWS and not (_kernel_ready(p, lead, dtype) and _kernel_ready(n, lead, dtype)):
        # A converted copy of a large input would be as large as the input:
        # convert and compute slab by slab instead. A vertex's result does
        # not depend on where it lies in the array, so this is bit-identical.
        p, n = np.broadcast_to(p, lead + (3,)), np.broadcast_to(n, lead + (3,))
        for index in _slabs(lead, _BLOCK_ROWS):
            _core.sphere_texcoords(
                _arrays.rows(p[index], p[index].shape[:-1], 3, dtype),
                _arrays.rows(n[index], n[index].shape[:-1], 3, dtype),
                buf[index].reshape(-1, 2), precision, modelview, frame,
            )
        return _arrays.finish(res, buf)
    _core.sphere_texcoords(
        _arrays.rows(p, lead, 3, dtype), _arrays.rows(n, lead, 3, dtype), buf, precision, modelview, frame
    )
    return _arrays.finish(res, buf)


#: Rows converted at a time when an input needs converting: 2**18 rows of
#: float64 xyz are 6 MiB, within a server's last-level cache, and give the
#: kernel's pool 16 tasks of its minimum size (``rust/src/parallel.rs``).
_BLOCK_ROWS = 1 << 18


def _kernel_ready(a: np.ndarray, lead: Tuple[int, ...], dtype: np.dtype) -> bool:
    """Whether the kernel can read ``a`` as it is (no converted copy)."""
    return a.shape[:-1] == lead and a.dtype == dtype and a.flags.c_contiguous


def _slabs(lead: Tuple[int, ...], rows: int) -> Iterator[Tuple[Union[int, slice], ...]]:
    """Indices into an array of leading shape ``lead`` that cover it in C order.

    Each index is some integers followed by one slice, so that the slab it
    picks from a C-contiguous array is itself contiguous. A slab holds at
    most ``rows`` items.
    """
    inner = math.prod(lead[1:])
    if inner <= rows:
        step = max(1, rows // max(inner, 1))
        for start in range(0, lead[0], step):
            yield (slice(start, min(start + step, lead[0])),)
        return
    for i in range(lead[0]):
        for rest in _slabs(lead[1:], rows):
            yield (i,) + rest


def sphere_texcoords(
    positions: ArrayLike,
    normals: ArrayLike,
    modelview: Optional[ArrayLike] = None,
    *,
    precision: str = "exact",
    out: Optional[np.ndarray] = None,
    mapping: str = "sphere",
    map_size: Optional[int] = None,
) -> NDArray[np.floating]:
    """GL_SPHERE_MAP texture coordinates (s, t) of vertices.

    For each vertex, as OpenGL defines it in eye space: ``u`` is the unit
    vector from the eye (the origin) to the vertex, ``n`` the unit normal,
    ``r = u - 2 (n . u) n`` the reflection, and
    ``s = rx / m + 1/2``, ``t = ry / m + 1/2`` with
    ``m = 2 sqrt(rx^2 + ry^2 + (rz + 1)^2)``. ``t = 0`` is the bottom of the
    sphere-map image. The kernels evaluate an algebraically equal form that
    does not lose accuracy near the rim of the map (``docs/accuracy.md``).

    Parameters
    ----------
    positions, normals : array_like, shape (..., 3)
        Vertex positions and normals; leading shapes broadcast. Any layout
        and any real dtype. Normals need not be unit length.
    modelview : array_like, shape (4, 4), optional
        Object-to-eye matrix in numpy's convention (column vectors,
        ``eye = M @ [x, y, z, 1]``); it must be affine (last row 0, 0, 0, 1)
        with an invertible upper 3x3. Positions go through it, normals
        through the inverse transpose of its upper 3x3 and are renormalised,
        as GL does with GL_NORMALIZE. ``None`` means the inputs are in eye
        space.
    precision : {"exact", "fast", "approx", "auto"}
        How square roots are taken: IEEE ``sqrt`` and division; the hardware
        reciprocal-square-root estimate with one Newton step; or the
        estimate alone. ``"auto"``: the cheapest of them whose bound stays
        within 1/256 texel of a map of ``map_size`` texels
        (:func:`spheremap.choose_precision` says which and why); without
        ``map_size``, exact.
    out : ndarray, shape (..., 2), optional
        Filled with the result and returned. Must have the result's shape
        and dtype.
    mapping : {"sphere", "normal", "matcap"}
        ``"sphere"`` (default): GL_SPHERE_MAP. ``"normal"`` and ``"matcap"``:
        the cheaper lookups it is compared with, as
        :func:`spheremap.normal_texcoords` and
        :func:`spheremap.matcap_texcoords` compute them (in float64 numpy;
        ``precision`` does not apply), whose docstrings give their measured
        error against GL_SPHERE_MAP.
    map_size : int, optional
        Texels along a side of the map the coordinates will index; only
        read by ``precision="auto"``.

    Returns
    -------
    ndarray, shape (..., 2)
        (s, t) per vertex, computed in the dtype numpy's promotion of the
        inputs with float32 gives: float32 for float32, float16, bool and
        8- or 16-bit integers; float64 for float64 and 32- or 64-bit
        integers. Each coordinate is clamped to [0, 1] (rounding at the
        rim could step past it by up to the mode's bound); NaN input gives
        NaN.

    Notes
    -----
    Accuracy: the largest error in s or t against the exact result, over all
    finite float32 inputs, the rim included (``docs/accuracy.md`` derives
    the bounds; the tests check them on random, silhouette, near-rim and
    extreme-magnitude data against a float64 and a 50-digit reference, on
    every instruction set):

    * ``"exact"``: 4e-7
    * ``"fast"``: 5e-6
    * ``"approx"``: 4.2e-4 with the SSE2 and AVX2 estimate, under half a
      texel of a 1024-texel map (4.9e-4); 1.2e-4 with AVX-512's; 6.8e-5
      with NEON's (its 8-bit estimate refined by one Newton step)

    Within 1e-7 radians of the singular direction (see below) the float64
    rounding of the reflection adds up to ``3.3e-16 / angle`` to each.

    In exact mode the reflection is formed in float64 (from the float32
    inputs, exactly converted), and so is the modelview transform. The fast
    and approx modes form an eye-space reflection in float32, and redo in
    float64 the vertices whose reflection is close enough to the singular
    direction for float32 rounding to matter (within 5.1 degrees for fast,
    7.2 on SSE2, which has no fused multiply-add, and 0.45 for approx); with
    a modelview they form it in float64 like exact.
    The bounds hold either way. float64 input is computed in float64 with IEEE
    arithmetic in every mode: within 1e-14, except that within 1e-2
    radians of the singular direction the error grows as
    ``4e-16 / angle``.

    Special cases, the same in every mode:

    * the rim singularity (``r = (0, 0, -1)``, reached at silhouettes):
      the rim point in the direction of the eye-space normal's (x, y), the
      limit as the surface turns toward the viewer, never NaN or the centre;
    * a zero normal reflects nothing: ``r = u``;
    * a vertex at the eye is taken to lie straight ahead, ``u = (0, 0, -1)``;
    * a vector with an infinite component is replaced by its limiting
      direction (infinite components become +-1, finite ones 0);
    * a finite position whose product with the modelview would overflow
      (float64 values near 1.8e308 under a rotation) is moved scaled by a
      power of two, which keeps its direction: finite, never NaN;
    * NaN in a vertex's position or normal gives NaN in that vertex only.

    Examples
    --------
    >>> import numpy as np
    >>> from spheremap import sphere_texcoords
    >>> p = np.array([[0.0, 0.0, -5.0], [0.0, 0.0, -5.0]], dtype=np.float32)
    >>> n = np.array([[0.0, 0.0, 1.0], [1.0, 0.0, 0.0]], dtype=np.float32)
    >>> sphere_texcoords(p, n)  # facing the viewer: centre; silhouette: rim, along n
    array([[0.5, 0.5],
           [1. , 0.5]], dtype=float32)
    """
    # Fast path for what the kernel takes as it is: (N, 3) C-contiguous
    # arrays of one native float dtype, eye space. A 1e4-vertex call takes
    # about 20 us, so the checks are made in Rust (_core's
    # sphere_texcoords_plain: exact ndarray types, shapes, dtypes compared
    # by identity, out None or of the result's shape and dtype); in Python
    # they took about 0.7 us. It returns None for anything else, and where
    # the kernel refuses an input with a ValueError (not C-contiguous, not
    # aligned, out overlapping an input or not writeable): the general path
    # below then decides (it copies an input that is not contiguous, or
    # raises the error that names the argument).
    if modelview is None and mapping == "sphere":
        res = _core.sphere_texcoords_plain(positions, normals, out, precision)
        if res is not None:
            return res
    if precision == "auto":
        precision = choose_precision(map_size).precision
    if mapping != "sphere":
        return _fake(mapping, positions, normals, modelview, precision, out)
    return _texcoords(positions, normals, precision, out, _modelview(modelview), None)


def _fake(
    mapping: object,
    positions: ArrayLike,
    normals: ArrayLike,
    modelview: Optional[ArrayLike],
    precision: str,
    out: Optional[np.ndarray],
) -> NDArray[np.floating]:
    _arrays.check_precision(precision)
    if mapping == "normal":
        return normal_texcoords(positions, normals, modelview, out=out)
    if mapping == "matcap":
        return matcap_texcoords(positions, normals, modelview, out=out)
    raise ValueError(f"mapping must be one of 'sphere', 'normal', 'matcap', got {mapping!r}")


def _modelview(modelview: Optional[ArrayLike]) -> Optional[np.ndarray]:
    return None if modelview is None else _arrays.matrix("modelview", modelview)


def sphere_texcoords_object(
    positions: ArrayLike,
    normals: ArrayLike,
    eye: ArrayLike,
    frame: Optional[ArrayLike] = None,
    *,
    precision: str = "exact",
    out: Optional[np.ndarray] = None,
) -> NDArray[np.floating]:
    """Sphere-map coordinates computed in object space, as the seed engine does.

    The view vector runs from ``eye`` (the eye's position in object space)
    to each vertex; the reflection is formed there and multiplied by
    ``frame`` before the sphere-map index. For a modelview ``M = [R | t]``
    with orthonormal ``R``, ``eye = -R.T @ t`` and ``frame = R`` give the
    same result as ``sphere_texcoords(positions, normals, M)`` (a rotation
    commutes with reflection). A ``frame`` with scale or shear is applied to
    the reflected vector, as the seed does, which is not GL's result.

    Parameters
    ----------
    positions, normals : array_like, shape (..., 3)
        Object-space vertices and normals (normals need not be unit length).
    eye : array_like, shape (3,) or broadcastable to positions
        The eye point in object space.
    frame : array_like, shape (3, 3) or (4, 4), optional
        Rotation into the viewing frame applied to the reflection (the
        upper 3x3 of a 4x4 is used). Default: identity.
    precision, out
        As for :func:`sphere_texcoords`, with the same bounds.

    Returns
    -------
    ndarray, shape (..., 2)

    Examples
    --------
    >>> import numpy as np
    >>> from spheremap import sphere_texcoords_object
    >>> sphere_texcoords_object([[0.0, 0.0, 0.0]], [[0.0, 0.0, 1.0]], eye=[0.0, 0.0, 5.0])
    array([[0.5, 0.5]])
    """
    e = _arrays.as_real_array("eye", eye)
    _arrays.check_trailing("eye", e, 3)
    p = _arrays.as_real_array("positions", positions)
    _arrays.check_trailing("positions", p, 3)
    _arrays.broadcast_lead(("positions", "eye"), (p, e))
    f = None
    if frame is not None:
        f = _arrays.matrix("frame", frame, ((3, 3), (4, 4)))[:3, :3].copy()
    dtype = _arrays.float_type(p, _arrays.as_real_array("normals", normals))
    # The subtraction is done in float64 and rounded once, so the view
    # vector is as accurate as the input type allows.
    moved = (p.astype(np.float64) - e.astype(np.float64)).astype(dtype)
    return _texcoords(moved, normals, precision, out, None, f)


def sphere_directions(st: ArrayLike, *, out: Optional[np.ndarray] = None) -> NDArray[np.floating]:
    """Unit reflection directions of sphere-map coordinates: the inverse map.

    With ``x = 2s - 1`` and ``y = 2t - 1`` inside the unit disk,
    ``z = sqrt(1 - x^2 - y^2)`` is the mirror sphere's normal and the
    direction is ``(2zx, 2zy, 1 - 2(x^2 + y^2))``, so that
    ``sphere_texcoords`` of a surface reflecting along it returns (s, t)
    again. Points outside the disk, and NaN, give NaN. Computed in float64
    and rounded once: within 1 ulp per component, plus the conditioning of
    the map itself near the rim.

    Parameters
    ----------
    st : array_like, shape (..., 2)
        Texture coordinates.
    out : ndarray, shape (..., 3), optional
        Filled with the result and returned.

    Returns
    -------
    ndarray, shape (..., 3)

    Examples
    --------
    >>> from spheremap import sphere_directions
    >>> sphere_directions([[0.5, 0.5], [1.0, 0.5]])
    array([[ 0.,  0.,  1.],
           [ 0.,  0., -1.]])
    """
    a = _arrays.as_real_array("st", st)
    _arrays.check_trailing("st", a, 2)
    dtype = _arrays.float_type(a)
    lead = a.shape[:-1]
    res, buf = _arrays.output(out, lead + (3,), dtype)
    _core.sphere_directions_into(_arrays.rows(a, lead, 2, dtype), buf)
    return _arrays.finish(res, buf)
