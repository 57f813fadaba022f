"""Matrices: the normal matrix, and points and normals through a modelview."""

from __future__ import annotations

from typing import Optional

import numpy as np
from numpy.typing import ArrayLike, NDArray

from . import _arrays, _core

__all__ = ["normal_matrix", "transform_points", "transform_normals"]


def normal_matrix(m: ArrayLike) -> NDArray[np.float64]:
    """The normal matrix: inverse transpose of the upper 3x3 of ``m``.

    It keeps transformed normals perpendicular to transformed tangents
    under any invertible linear map, non-uniform scale and shear included,
    but not their length: renormalise afterwards (``transform_normals``
    does).

    Parameters
    ----------
    m : array_like, shape (4, 4) or (3, 3)
        A modelview in numpy's convention (column vectors).

    Returns
    -------
    ndarray, shape (3, 3), float64

    Raises
    ------
    ValueError
        If ``m`` is singular: its determinant is zero or below ``1e-14``
        times the product of its row lengths. Also for NaN or infinite
        entries and for any other shape.

    Examples
    --------
    >>> import numpy as np
    >>> from spheremap import normal_matrix
    >>> normal_matrix(np.diag([2.0, 4.0, 1.0, 1.0]))
    array([[0.5 , 0.  , 0.  ],
           [0.  , 0.25, 0.  ],
           [0.  , 0.  , 1.  ]])
    """
    a = _arrays.matrix("m", m, ((4, 4), (3, 3)))
    if a.shape == (3, 3):
        a4 = np.eye(4)
        a4[:3, :3] = a
        a = a4
    return np.array(_core.normal_matrix(a), dtype=np.float64)


def transform_points(m: ArrayLike, p: ArrayLike, *, out: Optional[np.ndarray] = None) -> NDArray[np.floating]:
    """Points through an affine 4x4 matrix: ``(M @ [x, y, z, 1])[:3]``.

    Parameters
    ----------
    m : array_like, shape (4, 4)
        Affine (last row 0, 0, 0, 1), numpy convention (column vectors).
    p : array_like, shape (..., 3)
    out : ndarray, shape (..., 3), optional

    Returns
    -------
    ndarray, shape (..., 3)
        Computed in float64 and rounded once to the result dtype.

    Examples
    --------
    >>> import numpy as np
    >>> from spheremap import transform_points
    >>> m = np.eye(4); m[:3, 3] = [0.0, 0.0, -5.0]
    >>> transform_points(m, [[1.0, 2.0, 3.0]])
    array([[ 1.,  2., -2.]])
    """
    mat = _arrays.matrix("m", m)
    a = _arrays.as_real_array("p", p)
    _arrays.check_trailing("p", a, 3)
    dtype = _arrays.float_type(a)
    res, buf = _arrays.output(out, a.shape, dtype)
    _core.transform_points_into(mat, _arrays.rows(a, a.shape[:-1], 3, dtype), buf)
    return _arrays.finish(res, buf)


def transform_normals(
    m: ArrayLike, n: ArrayLike, *, normalize: bool = True, out: Optional[np.ndarray] = None
) -> NDArray[np.floating]:
    """Normals through the normal matrix of ``m``, renormalised by default.

    Parameters
    ----------
    m : array_like, shape (4, 4)
        The modelview (numpy convention); see :func:`normal_matrix`.
    n : array_like, shape (..., 3)
    normalize : bool
        Return unit normals, as GL_NORMALIZE does (default), or the raw
        product.
    out : ndarray, shape (..., 3), optional

    Returns
    -------
    ndarray, shape (..., 3)
        Computed in float64 and rounded once to the result dtype. Zero
        normals stay zero.

    Examples
    --------
    >>> import numpy as np
    >>> from spheremap import transform_normals
    >>> transform_normals(np.diag([2.0, 1.0, 1.0, 1.0]), [[1.0, 1.0, 0.0]]).round(4)
    array([[0.4472, 0.8944, 0.    ]])
    """
    mat = _arrays.matrix("m", m)
    a = _arrays.as_real_array("n", n)
    _arrays.check_trailing("n", a, 3)
    if not isinstance(normalize, (bool, np.bool_)):
        raise TypeError(f"normalize must be a bool, got {type(normalize).__name__}")
    dtype = _arrays.float_type(a)
    res, buf = _arrays.output(out, a.shape, dtype)
    _core.transform_normals_into(mat, _arrays.rows(a, a.shape[:-1], 3, dtype), buf, bool(normalize))
    return _arrays.finish(res, buf)
