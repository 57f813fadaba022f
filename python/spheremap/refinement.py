"""Curved refinement of coarse meshes, so that their reflections converge.

A reflection shows a surface's shape more than any shading does, and a
coarse mesh's flat facets and straight silhouettes show in it. Per-pixel
reflection of interpolated normals does not cure this: the flat facet lies
inside the surface, and the eye ray meets it where the interpolated normal
belongs to another point. :func:`refine` replaces each triangle by a
curved patch through its corners (PN triangles: cubic positions, quadratic
normals) cut into small triangles, either to one level or by each edge's
length on screen. The work is done in the compiled core
(``rust/src/refine/``), on its thread pool.

The result is watertight:

* an edge's level and its curve depend on the edge's two ends alone, and
  its points are evaluated in an order fixed by their data, so the two
  triangles sharing the edge get bitwise the same points;
* at a hard edge (one position carrying two normals), or at a vertex whose
  normal is zero or not finite, the edge is kept straight, since the PN
  curves of its two sides differ there.

Positions are welded by their exact bits to find hard edges; two vertices a
rounding error apart count as different positions.
"""

from __future__ import annotations

from typing import Any, Optional, Sequence, Tuple, Union

import numpy as np
from numpy.typing import ArrayLike, NDArray

from . import _arrays, _core
from .render import AUTO_EDGE_PIXELS, MAX_REFINE_LEVEL

__all__ = ["refine", "AUTO_EDGE_PIXELS", "MAX_REFINE_LEVEL"]


def _level(level: Any) -> int:
    if isinstance(level, (bool, np.bool_)):
        raise TypeError(f"level must be an integer, got {type(level).__name__}")
    value = _arrays.index("level", level)
    if not 1 <= value <= MAX_REFINE_LEVEL:
        raise ValueError(f"level must be in 1..{MAX_REFINE_LEVEL}, got {value}")
    return value


def refine(
    vertices: ArrayLike,
    normals: ArrayLike,
    triangles: ArrayLike,
    *,
    level: Optional[int] = None,
    max_edge_pixels: Optional[float] = None,
    modelview: Optional[ArrayLike] = None,
    projection: Optional[ArrayLike] = None,
    size: Union[None, int, Sequence[int]] = None,
) -> Tuple[NDArray[np.float32], NDArray[np.float32], NDArray[np.int64]]:
    """Refine a triangle mesh into PN-triangle patches cut into small triangles.

    Parameters
    ----------
    vertices, normals : array_like, shape (N, 3)
        Positions and normals (any real dtype, used as float32). Normals
        need not be unit length.
    triangles : array_like of int, shape (M, 3)
        Vertex indices, counter-clockwise as the renderer takes them.
    level : int in 1..64, optional
        Cut every edge into ``level`` pieces (each triangle into
        ``level**2``). Excludes the view arguments.
    max_edge_pixels : float, optional
        Cut each edge so that its pieces are at most about this many pixels
        long on screen (default ``AUTO_EDGE_PIXELS`` when a view is given),
        at most 64 pieces. An edge the frame cannot show keeps one piece.
    modelview, projection : array_like, shape (4, 4), optional
        The view, as :func:`spheremap.render` takes it; needed with
        ``max_edge_pixels``.
    size : int or (width, height), optional
        The image size in pixels; needed with ``max_edge_pixels``.

    Returns
    -------
    vertices : ndarray of float32, shape (K, 3)
        The input vertices first (row for row), then the new ones.
    normals : ndarray of float32, shape (K, 3)
        Unit normals (an input normal that is zero or not finite is kept as
        it was).
    triangles : ndarray of int64, shape (T, 3)
        Counter-clockwise as the input. A triangle with a NaN or infinite
        corner is passed through as it was; so is every triangle whose
        edges all keep one piece. When no edge is cut, the input comes back
        (converted).

    Raises
    ------
    ValueError
        Wrong shapes, a level out of range, both or neither of ``level`` and
        a view, a view without ``size``, a non-positive ``max_edge_pixels``,
        a matrix that is not 4x4, finite and (modelview) affine, or an
        output beyond 2**26 triangles.
    IndexError
        A triangle names a vertex that does not exist.
    TypeError
        Non-integer triangles or level.

    Notes
    -----
    An edge's length on screen is taken as the larger of its chord's
    projected length and half its eye-space length times the most pixels a
    unit covers at either end (so edges seen end-on near a silhouette, whose
    curve bulges sideways, are cut too). Each triangle is cut as a grid of
    its longest edge's level, and the grid points on coarser edges are moved
    onto those edges' own points, so neighbours meet without T-junctions.

    Examples
    --------
    >>> import numpy as np
    >>> from spheremap import refine, sphere_mesh
    >>> m = sphere_mesh(stacks=6, slices=12)
    >>> v, n, t = refine(m.vertices, m.normals, m.triangles, level=4)
    >>> len(t) == 16 * len(m.triangles), bool(np.allclose(np.linalg.norm(n, axis=1), 1))
    (True, True)
    >>> r = np.linalg.norm(v, axis=1)  # the patches hug the unit sphere
    >>> bool(r.min() > 0.99 and r.max() < 1.01)
    True
    """
    v, n, t = _arrays.mesh_arrays(vertices, normals, triangles)
    view_given = modelview is not None or projection is not None or size is not None
    if level is not None:
        if max_edge_pixels is not None or view_given:
            raise ValueError("level refines uniformly; it excludes max_edge_pixels, modelview, projection and size")
        result = _core.refine(v, n, t, level=_level(level))
    else:
        if modelview is None or projection is None or size is None:
            raise ValueError("refine needs either level, or modelview, projection and size (with max_edge_pixels)")
        target = AUTO_EDGE_PIXELS if max_edge_pixels is None else _arrays.positive("max_edge_pixels", max_edge_pixels)
        width, height = _arrays.image_size(size)
        mv = _arrays.matrix("modelview", modelview)
        pr = _arrays.matrix("projection", projection)
        result = _core.refine(
            v, n, t, max_edge_pixels=target, modelview=mv, projection=pr, width=width, height=height
        )
    if result is None:
        length = np.linalg.norm(n, axis=1, keepdims=True)
        usable = np.isfinite(length) & (length > 0)
        unit = np.where(usable, n / np.where(usable, length, 1), n).astype(np.float32)
        return v.copy(), unit, t.copy()
    return result
