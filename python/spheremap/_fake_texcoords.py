"""The normal-only and matcap lookups: texture coordinates from the eye-space normal.

What they are and what they cost in accuracy is :mod:`spheremap.fakes`'s
topic (its notes, and ``mapping_error``), where both are importable. They
live here, below :mod:`spheremap.texgen`, because
``sphere_texcoords(mapping=...)`` computes them, while ``mapping_error``
measures them against ``sphere_texcoords``: this way imports run one way.

Both are compiled (``rust/src/kernels/fakes.rs``: one body over the SIMD
backends, threaded) and held to the numpy oracles
:func:`spheremap.reference.normal_texcoords` and
:func:`spheremap.reference.matcap_texcoords`: within 3e-7 for float32
results and 1e-15 for float64 (``tests/test_fakes_compiled.py``, over
hard cases too: zero, NaN, infinite, huge and tiny vectors).
"""

from __future__ import annotations

from typing import Optional

import numpy as np
from numpy.typing import ArrayLike, NDArray

from . import _arrays, _core
from .transforms import transform_normals, transform_points

__all__ = ["normal_texcoords", "matcap_texcoords", "eye_space"]


def eye_space(positions: ArrayLike, normals: ArrayLike, modelview: Optional[ArrayLike]):
    """Float64 eye-space positions and unit normals, broadcast; plus the result dtype and shape."""
    p, n, lead, dtype = _arrays.vector_pair(("positions", "normals"), positions, normals)
    p64: np.ndarray = np.broadcast_to(p, lead + (3,)).reshape(-1, 3).astype(np.float64)
    n64: np.ndarray = np.broadcast_to(n, lead + (3,)).reshape(-1, 3).astype(np.float64)
    if modelview is not None:
        mv = _arrays.matrix("modelview", modelview)
        p64 = transform_points(mv, p64)
        n64 = transform_normals(mv, n64)
    else:
        n64 = _arrays.unit_rows(n64)
    return p64, n64, dtype, lead


def _compiled(
    mapping: str,
    positions: ArrayLike,
    normals: ArrayLike,
    modelview: Optional[ArrayLike],
    scale: float,
    out: Optional[np.ndarray],
) -> np.ndarray:
    """The compiled lookup: inputs broadcast to rows of the result dtype,
    taken to eye space through ``modelview`` (float64, rounded once), then
    ``_core.fake_texcoords_into``."""
    p, n, lead, dtype = _arrays.vector_pair(("positions", "normals"), positions, normals)
    nr = _arrays.rows(n, lead, 3, dtype)
    # The normal-only lookup reads no position: its normals stand in.
    pr = _arrays.rows(p, lead, 3, dtype) if mapping == "matcap" else nr
    if modelview is not None:
        mv = _arrays.matrix("modelview", modelview)
        if mapping == "matcap":
            pr = transform_points(mv, pr)
        nr = transform_normals(mv, nr, normalize=False)
        if mapping != "matcap":
            pr = nr
    res, buf = _arrays.output(out, lead + (2,), dtype)
    _core.fake_texcoords_into(mapping, pr, nr, buf.reshape(-1, 2), scale)
    return _arrays.finish(res, buf)


def normal_texcoords(
    positions: ArrayLike,
    normals: ArrayLike,
    modelview: Optional[ArrayLike] = None,
    *,
    out: Optional[np.ndarray] = None,
) -> NDArray[np.floating]:
    """Normal-only sphere-map coordinates: ``(s, t) = 1/2 + n_xy / 2``.

    ``n`` is the unit eye-space normal; the vertex position is not used
    (it is accepted, and broadcast, so that the call matches
    :func:`spheremap.sphere_texcoords`). Exact for an orthographic view;
    under perspective the looked-up direction is off by the eye ray's angle
    from the view axis where ``n_z >= 0`` (module notes; measured on the built-in
    scene: 8.9 degrees mean, 31.7 max).

    Parameters
    ----------
    positions, normals : array_like, shape (..., 3)
        As for :func:`spheremap.sphere_texcoords`; leading shapes broadcast.
    modelview : array_like, shape (4, 4), optional
        Object-to-eye matrix; normals go through its normal matrix and are
        renormalised. ``None``: inputs are in eye space.
    out : ndarray, shape (..., 2), optional

    Returns
    -------
    ndarray, shape (..., 2)
        float32 for float32 input, float64 for float64 or integer input,
        in [0, 1]. A zero normal gives the map's centre, an infinite one
        its limiting direction's coordinates, a NaN component NaN.

    Examples
    --------
    >>> from spheremap import normal_texcoords
    >>> normal_texcoords([[0, 0, -5], [3, 0, -5]], [[0, 0, 1], [1, 0, 0]])
    array([[0.5, 0.5],
           [1. , 0.5]])
    """
    return _compiled("normal", positions, normals, modelview, 0.5, out)


def matcap_texcoords(
    positions: ArrayLike,
    normals: ArrayLike,
    modelview: Optional[ArrayLike] = None,
    *,
    scale: float = 0.5,
    out: Optional[np.ndarray] = None,
) -> NDArray[np.floating]:
    """View-corrected matcap coordinates, as three.js's MeshMatcapMaterial computes them.

    With ``v`` the unit vector from the vertex to the eye, the basis
    ``x = normalize(v_z, 0, -v_x)``, ``y = v × x`` and
    ``(s, t) = 1/2 + scale * (x . n, y . n)`` for the unit eye-space normal
    ``n``. Where ``v`` is vertical (``v_x = v_z = 0``), ``x = (1, 0, 0)``; a
    vertex at the eye is taken to lie straight ahead. Measured against the
    exact reflection on the built-in scene: 7.6 degrees mean, 15.3 max
    (module notes).

    Parameters
    ----------
    positions, normals : array_like, shape (..., 3)
    modelview : array_like, shape (4, 4), optional
    scale : float
        Radius of the disk used, in (s, t) units. three.js uses 0.495 to
        stay clear of the edge of matcap images whose disk is a little
        small; 0.5 (default) uses the whole disk, as GL_SPHERE_MAP does.
    out : ndarray, shape (..., 2), optional

    Returns
    -------
    ndarray, shape (..., 2)
        As :func:`normal_texcoords`, clamped to [0, 1]; a NaN in a position
        or a normal gives NaN.

    Examples
    --------
    >>> import numpy as np
    >>> from spheremap import matcap_texcoords
    >>> # straight ahead it agrees with the normal-only lookup ...
    >>> matcap_texcoords([[0, 0, -5]], [[0.6, 0, 0.8]])
    array([[0.8, 0.5]])
    >>> # ... and at any silhouette it reaches the rim, off axis too
    >>> st = matcap_texcoords([[3, 0, -4]], [[0.8, 0, 0.6]])
    >>> float(np.hypot(*(st[0] - 0.5)).round(12))
    0.5
    """
    k = _arrays.positive("scale", scale)
    return _compiled("matcap", positions, normals, modelview, float(k), out)
