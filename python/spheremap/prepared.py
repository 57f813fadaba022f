"""A sphere map and a mesh prepared once for many renders, as a GL program uploads them.

:func:`spheremap.render` given plain arrays converts and checks them on
every call: the map becomes 8-bit texels in GL's row order with the disk
mask (``rust/src/raster/texture.rs``), the positions and normals float32,
the triangles int64 with every index checked. A :class:`Texture` and a
:class:`PreparedMesh` do that once and keep the result in the compiled core;
a render from them starts at the vertex stage. Frames of an animation
(``Scene.render``, the turntable, ``spheremap.dask.render_frames``) reuse
them from frame to frame.

Both are immutable (a changed map or mesh is a new object), validated when
made (the errors ``render`` would raise, raised there), and pickle as their
arrays (the compiled copy is rebuilt where they are unpickled).
"""

from __future__ import annotations

from typing import Any, Tuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

from . import _arrays, _core

__all__ = ["Texture", "PreparedMesh"]


class Texture:
    """A sphere map uploaded once: 8-bit texels with the disk mask.

    Parameters
    ----------
    envmap : array_like, shape (H, W, 3) or (H, W, 4)
        As :func:`spheremap.render` takes it: uint8, or float in [0, 1]
        (rounded to 8 bits once, here, as ``glTexImage2D`` into GL_RGB8
        rounds it). The array is copied, so changing it later changes
        nothing here.

    Notes
    -----
    The renderer samples without mip levels (``GL_LINEAR`` or
    ``GL_NEAREST``, as GL does without mipmaps), so there are none to build;
    what is kept is the map as texels with its disk mask, and the map itself
    (``image``), for ``background="environment"`` and for pickling.

    Examples
    --------
    >>> import numpy as np, spheremap
    >>> tex = spheremap.Texture(np.full((8, 8, 3), 200, np.uint8))
    >>> tex
    <Texture 8x8 uint8>
    >>> tex.image.flags.writeable
    False
    """

    __slots__ = ("_core", "_image")
    _core: Any
    _image: np.ndarray

    def __init__(self, envmap: ArrayLike) -> None:
        if isinstance(envmap, Texture):
            image = envmap.image
        else:
            image = _arrays.readonly(_arrays.sphere_map("envmap", envmap))  # the texels the renders read
        object.__setattr__(self, "_image", image)
        object.__setattr__(self, "_core", envmap._core if isinstance(envmap, Texture) else _core.Texture(image))

    def __setattr__(self, name: str, value: Any) -> None:
        raise AttributeError("a Texture is immutable: make a new one for another map")

    def __delattr__(self, name: str) -> None:
        raise AttributeError("a Texture is immutable")

    @property
    def image(self) -> np.ndarray:
        """The map as given (uint8 or float32), read-only: a view of memory nobody can write, so a pickled
        copy and ``background="environment"`` read the texels the renders read."""
        return self._image

    @property
    def shape(self) -> Tuple[int, ...]:
        return tuple(self._image.shape)

    @property
    def size(self) -> int:
        """The larger side in texels (what ``precision="auto"`` reads)."""
        return max(self._image.shape[0], self._image.shape[1])

    def __repr__(self) -> str:
        h, w = self._image.shape[:2]
        return f"<Texture {w}x{h} {self._image.dtype}>"

    def __reduce__(self) -> Tuple[Any, Tuple[np.ndarray]]:
        return (Texture, (self._image,))


class PreparedMesh:
    """A triangle mesh checked and laid out once for many renders.

    Parameters
    ----------
    vertices, normals : array_like, shape (N, 3)
        Object-space positions and normals, as :func:`spheremap.render`
        takes them (stored as float32; normals need not be unit length).
    triangles : array_like of int, shape (M, 3)
        Vertex indices, every one checked here (IndexError naming the
        triangle), so that no render from this mesh checks them again.

    The arrays are copied into the compiled core; :meth:`arrays` gives
    copies back.

    Examples
    --------
    >>> import spheremap
    >>> m = spheremap.PreparedMesh([[0, 0, 0], [1, 0, 0], [0, 1, 0]], [[0, 0, 1]] * 3, [[0, 1, 2]])
    >>> m
    <PreparedMesh: 3 vertices, 1 triangles>
    >>> spheremap.PreparedMesh([[0, 0, 0]], [[0, 0, 1]], [[0, 0, 1]])
    Traceback (most recent call last):
    ...
    IndexError: triangle 0 has vertex index 1, outside 0..0
    """

    __slots__ = ("_core",)
    _core: Any

    def __init__(self, vertices: ArrayLike, normals: ArrayLike, triangles: ArrayLike) -> None:
        v, n, t = _arrays.mesh_arrays(vertices, normals, triangles)
        object.__setattr__(self, "_core", _core.PreparedMesh(v, n, t))

    def __setattr__(self, name: str, value: Any) -> None:
        raise AttributeError("a PreparedMesh is immutable: make a new one for another mesh")

    def __delattr__(self, name: str) -> None:
        raise AttributeError("a PreparedMesh is immutable")

    @property
    def vertex_count(self) -> int:
        return int(self._core.counts[0])

    @property
    def triangle_count(self) -> int:
        return int(self._core.counts[1])

    def arrays(self) -> Tuple[NDArray[np.float32], NDArray[np.float32], NDArray[np.int64]]:
        """Copies of (vertices, normals, triangles)."""
        return self._core.arrays()  # type: ignore[no-any-return]

    def __repr__(self) -> str:
        return f"<PreparedMesh: {self.vertex_count} vertices, {self.triangle_count} triangles>"

    def __reduce__(self) -> Tuple[Any, Tuple[np.ndarray, np.ndarray, np.ndarray]]:
        return (PreparedMesh, self.arrays())
