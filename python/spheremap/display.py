"""Pictures in notebooks: ``show(image)`` and the previews of scenes and environments.

Render results are plain numpy arrays, which Jupyter prints as numbers.
:func:`show` wraps one in a :class:`Picture`, which IPython's display
machinery shows as the picture (``_repr_png_``, and ``_repr_html_`` for
front ends that prefer HTML). :class:`~spheremap.Scene` and
:class:`~spheremap.Environment` show themselves too: a scene as a
128x128 render (no supersampling), an environment as its 128x128 sphere
map (2x2 samples a texel). Measured on a loaded 2-core AMD EPYC (Zen 3,
AVX2, two threads): a scene's preview takes 3-14 ms once the scene has its
sphere map; the first one makes that map (the built-in scene's 512x512 sky
map: about 1 s), which its later renders use too. An environment's
preview took 20-30 ms from a function, 2-40 ms from a 2048x1024 panorama.
PNGs are encoded by the compiled core, as :func:`spheremap.save_image`
writes them.
"""

from __future__ import annotations

import base64
import numpy as np
from numpy.typing import ArrayLike, NDArray

from .images import _check_image, to_uint8

__all__ = ["show", "Picture", "PREVIEW_SIZE"]

PREVIEW_SIZE = 128
"""Side in pixels of a Scene's or an Environment's preview."""


def png_bytes(image: ArrayLike) -> bytes:
    """An image (as :func:`spheremap.save_image` takes it) encoded as PNG bytes."""
    from . import _core

    a = _check_image(image)
    pixels = a if a.dtype in (np.uint8, np.float32) else to_uint8(a)
    return bytes(_core.png_encode(np.ascontiguousarray(pixels), 1))


class Picture:
    """An image that notebooks show as a picture; made by :func:`show`.

    Attributes
    ----------
    image : ndarray of uint8, shape (H, W, 3) or (H, W, 4)
        The pixels shown (floats clipped to [0, 1] and quantised).
    """

    def __init__(self, image: ArrayLike) -> None:
        self.image: NDArray[np.uint8] = to_uint8(_check_image(image))

    def __repr__(self) -> str:
        h, w, c = self.image.shape
        return f"<Picture {w}x{h}, {'RGBA' if c == 4 else 'RGB'}>"

    def _repr_png_(self) -> bytes:
        return png_bytes(self.image)

    def _repr_html_(self) -> str:
        h, w = self.image.shape[:2]
        data = base64.b64encode(self._repr_png_()).decode("ascii")
        return f'<img src="data:image/png;base64,{data}" width="{w}" height="{h}" alt="{self!r}"/>'


def show(image: ArrayLike) -> Picture:
    """Show an image in a notebook: an object that IPython displays as the picture.

    Parameters
    ----------
    image : array_like, shape (H, W), (H, W, 3) or (H, W, 4)
        uint8, uint16 or float (clipped to [0, 1]), as
        :func:`spheremap.save_image` takes it: a render's result, a sphere
        map, a panorama.

    Returns
    -------
    Picture
        Displayed as a PNG by IPython and Jupyter (its ``_repr_png_``); left
        as the last value of a cell, it shows the picture.

    Raises
    ------
    ValueError, TypeError
        An array that is not an image, as :func:`spheremap.save_image`
        says.

    Examples
    --------
    >>> import numpy as np, spheremap
    >>> picture = spheremap.show(np.zeros((4, 6, 3), np.uint8))
    >>> picture
    <Picture 6x4, RGB>
    >>> picture._repr_png_()[:8]
    b'\\x89PNG\\r\\n\\x1a\\n'
    """
    return Picture(image)
