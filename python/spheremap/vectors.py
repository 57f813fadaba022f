"""Reciprocal square roots, normalisation and reflection of vector arrays."""

from __future__ import annotations

from typing import Optional

import numpy as np
from numpy.typing import ArrayLike, NDArray

from . import _arrays, _core

__all__ = ["rsqrt", "normalize", "reflect"]


def rsqrt(x: ArrayLike, *, precision: str = "exact", out: Optional[np.ndarray] = None) -> NDArray[np.floating]:
    """Reciprocal square root ``1 / sqrt(x)`` of every element.

    Parameters
    ----------
    x : array_like
        Any shape, any real dtype.
    precision : {"exact", "fast", "approx"}
        ``"exact"``: IEEE ``sqrt`` then division. ``"fast"``: the hardware
        estimate refined by one Newton step. ``"approx"``: the hardware
        estimate alone.
    out : ndarray, optional
        Filled with the result and returned.

    Returns
    -------
    ndarray
        In the dtype numpy's promotion of the input with float32 gives:
        float32 for float32, float16, bool and 8- or 16-bit integers; float64
        for float64 and 32- or 64-bit integers.

    Notes
    -----
    Largest relative error for float32, over all positive floats (the tests
    sweep every binade, subnormals included):

    * ``"exact"``: 1.2e-7 (two roundings)
    * ``"fast"``: 5e-7
    * ``"approx"``: 3.7e-4 (SSE2 and AVX2 estimates, ``1.5 * 2**-12``);
      6.2e-5 on AVX-512 (``2**-14``); 1.8e-5 on NEON (its 8-bit estimate
      refined by one Newton step, 1.7e-5)

    float64 input uses IEEE arithmetic in every mode (within 1.2e-16).
    Special values are the same in every mode: ``rsqrt(0) = inf``,
    ``rsqrt(inf) = 0``, negative numbers and NaN give NaN, and subnormals
    get their true, finite result (the hardware estimate alone would
    treat them as zero).

    Examples
    --------
    >>> from spheremap import rsqrt
    >>> rsqrt([4.0, 0.0, float("inf")])
    array([0.5, inf, 0. ])
    """
    precision = _arrays.check_precision(precision)
    a = _arrays.as_real_array("x", x)
    dtype = _arrays.float_type(a)
    res, buf = _arrays.output(out, a.shape, dtype)
    _core.rsqrt_into(_arrays.kernel_array(a, dtype), buf, precision)
    return _arrays.finish(res, buf)


def normalize(v: ArrayLike, *, precision: str = "exact", out: Optional[np.ndarray] = None) -> NDArray[np.floating]:
    """Unit vectors along v.

    Parameters
    ----------
    v : array_like, shape (..., 3)
    precision : {"exact", "fast", "approx"}
        As for :func:`rsqrt`; ``"exact"`` divides each component by the
        IEEE square root of the squared length.
    out : ndarray, shape (..., 3), optional

    Returns
    -------
    ndarray, shape (..., 3)

    Notes
    -----
    Largest error of each component, float32, over all finite inputs:
    ``"exact"`` 2.4e-7, ``"fast"`` 6e-7, ``"approx"`` 3.7e-4 (6.2e-5 on
    AVX-512, 1.8e-5 on NEON). Vectors of any magnitude are handled, from subnormal to the
    largest float, without overflow. A zero vector stays zero; a vector with
    an infinite component becomes its limiting direction (infinite
    components become +-1, finite ones 0, then normalised); a NaN component
    makes the whole vector NaN.

    Examples
    --------
    >>> from spheremap import normalize
    >>> normalize([[3.0, 0.0, 4.0], [0.0, 0.0, 0.0]])
    array([[0.6, 0. , 0.8],
           [0. , 0. , 0. ]])
    """
    precision = _arrays.check_precision(precision)
    a = _arrays.as_real_array("v", v)
    _arrays.check_trailing("v", a, 3)
    dtype = _arrays.float_type(a)
    res, buf = _arrays.output(out, a.shape, dtype)
    _core.normalize_into(_arrays.rows(a, a.shape[:-1], 3, dtype), buf, precision)
    return _arrays.finish(res, buf)


def reflect(incident: ArrayLike, normal: ArrayLike, *, out: Optional[np.ndarray] = None) -> NDArray[np.floating]:
    """Reflection of ``incident`` about the plane with normal ``normal``.

    ``r = i - 2 (n . i) / (n . n) n``: the normal need not be unit length
    (for unit normals this is GLSL's ``reflect(i, n)``), and a zero normal
    reflects nothing (``r = i``). The result has the length of ``i``. A NaN
    in either vector makes the result NaN; an infinite normal is replaced by
    its limiting direction.

    Parameters
    ----------
    incident, normal : array_like, shape (..., 3)
        Leading shapes broadcast.
    out : ndarray, shape (..., 3), optional

    Returns
    -------
    ndarray, shape (..., 3)

    Notes
    -----
    IEEE arithmetic; each component is within ``4 eps |i|`` of the exact
    reflection (eps = 2**-24 for float32, 2**-53 for float64). Normals of
    any magnitude are handled without overflow.

    Examples
    --------
    >>> from spheremap import reflect
    >>> reflect([[1.0, -1.0, 0.0]], [[0.0, 2.0, 0.0]])
    array([[1., 1., 0.]])
    """
    i, n, lead, dtype = _arrays.vector_pair(("incident", "normal"), incident, normal)
    res, buf = _arrays.output(out, lead + (3,), dtype)
    _core.reflect_into(_arrays.rows(i, lead, 3, dtype), _arrays.rows(n, lead, 3, dtype), buf)
    return _arrays.finish(res, buf)
