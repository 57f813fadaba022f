"""Colour: exposure and tone curves from linear radiance to an 8-bit sRGB
picture, and the sRGB transfer function on arrays.

HDR maps (``.hdr``, ``.exr``, and the built-in sky with its sun) hold linear
radiance, with light sources hundreds to thousands of times brighter than
the sky. :func:`tonemap` turns such values into the picture a display shows,
as Blender and three.js do: a factor ``2**exposure`` (exposure in stops),
then a tone curve into [0, 1], then the sRGB encode to 8 bits.

The curves (each applied per colour channel; alpha is left linear):

* ``"clip"``: ``min(v, 1)``; values above 1 all become white.
* ``"reinhard"``: ``v / (1 + v)``, the simple global operator of Reinhard,
  Stark, Shirley and Ferwerda, "Photographic tone reproduction for digital
  images", SIGGRAPH 2002 (eq. 3). It never reaches white.
* ``"aces"`` (the default): ``min(v (2.51 v + 0.03) / (v (2.43 v + 0.59) +
  0.14), 1)``, Krzysztof Narkowicz's fit of the ACES filmic reference
  rendering and output transforms ("ACES Filmic Tone Mapping Curve", 2015),
  the curve three.js and game engines call ACES filmic. White from
  ``v = 7.24``.

The sRGB transfer function is IEC 61966-2-1's: encode ``12.92 c`` up to
0.0031308 and ``1.055 c^(1/2.4) - 0.055`` above; decode its inverse
(``c / 12.92`` up to 0.04045).

:mod:`spheremap.reference` has the float64 numpy formulas these are held to
(``reference.tonemap``, ``reference.linear_to_srgb``,
``reference.srgb_to_linear``).
"""

from __future__ import annotations

import math
import numbers

import numpy as np
from numpy.typing import ArrayLike, NDArray

from . import _core

__all__ = ["tonemap", "linear_to_srgb", "srgb_to_linear", "TONE_CURVES"]

#: The tone curves :func:`tonemap` knows, by name.
TONE_CURVES = ("clip", "reinhard", "aces")

#: The largest exposure magnitude accepted, in stops: 2^64 keeps every
#: finite float32 radiance's product finite or a clean infinity.
MAX_EXPOSURE = 64.0


def _exposure_scale(exposure: object) -> float:
    if isinstance(exposure, bool) or not isinstance(exposure, numbers.Real):
        raise TypeError(f"exposure must be a number of stops, got {type(exposure).__name__}")
    ev = float(exposure)
    if not (math.isfinite(ev) and abs(ev) <= MAX_EXPOSURE):
        raise ValueError(f"exposure must be finite and within ±{MAX_EXPOSURE:g} stops, got {exposure!r}")
    return 2.0**ev


def _tone_name(tone: object) -> str:
    if not isinstance(tone, str) or tone not in TONE_CURVES:
        raise ValueError(f"tone must be one of {', '.join(repr(t) for t in TONE_CURVES)}, got {tone!r}")
    return tone


def tonemap(radiance: ArrayLike, *, exposure: float = 0.0, tone: str = "aces") -> NDArray[np.uint8]:
    """An 8-bit sRGB picture of linear radiance: ``2**exposure``, a tone curve, the sRGB encode.

    Parameters
    ----------
    radiance : array_like, shape (..., 3) or (..., 4)
        Linear RGB radiance (float; computed in float32), any non-negative
        range; a fourth channel is alpha in [0, 1], written ``round(255 a)``
        with no exposure, curve or encode (values outside [0, 1] are clipped).
    exposure : float, keyword-only
        Stops: the radiance is multiplied by ``2**exposure`` first. At most
        64 stops either way.
    tone : {"aces", "reinhard", "clip"}, keyword-only
        The curve (see the module notes); ``"aces"`` is the default, as in
        Blender-like filmic pipelines and three.js's ACES filmic mapping.

    Returns
    -------
    numpy.ndarray of uint8, the shape of ``radiance``.

    Notes
    -----
    Accuracy: each code is within 0.5 + 1e-3 of ``255 * srgb(curve(2**exposure * x))``
    computed in float64 (the curve runs in float32, the 8-bit encode is exact on
    its input). Every curve is non-decreasing, maps 0 to code 0, and ``+inf`` to
    255; clip maps 1 to 255.

    The domain rule: radiance is non-negative. ``+inf`` is the limit of each
    curve (255). A NaN or a negative value (``-0.0`` is zero) raises
    ValueError naming the pixel, rather than being drawn as some colour: a
    map with them is broken upstream (a float map holding 0..255 data is
    not an error here, it is just very bright). NaN alpha raises too.

    Runs on the thread pool for large images and can be interrupted with
    Ctrl-C.

    Examples
    --------
    >>> import numpy as np
    >>> from spheremap import tonemap
    >>> tonemap([[0.0, 0.18, 1.0]], tone="clip")
    array([[  0, 118, 255]], dtype=uint8)
    >>> tonemap([[0.0, 0.18, 1.0]], exposure=1.0, tone="reinhard")
    array([[  0, 141, 213]], dtype=uint8)
    """
    scale = _exposure_scale(exposure)
    name = _tone_name(tone)
    a = np.asarray(radiance)
    if a.dtype.kind not in "fiu" or a.dtype == np.bool_:
        raise TypeError(f"radiance must be a float array, got dtype {a.dtype}")
    if a.ndim < 1 or a.shape[-1] not in (3, 4):
        raise ValueError(f"radiance must have shape (..., 3) or (..., 4), got shape {a.shape}")
    x = np.ascontiguousarray(a, dtype=np.float32)
    out = np.empty(x.shape, dtype=np.uint8)
    _core.tonemap_into(x.reshape(-1), out.reshape(-1), int(x.shape[-1]), float(scale), name)
    return out


def _float32(x: ArrayLike, name: str) -> np.ndarray:
    a = np.asarray(x)
    if a.dtype.kind not in "fiu" or a.dtype == np.bool_:
        raise TypeError(f"{name} must be a float array (or uint8 for srgb_to_linear), got dtype {a.dtype}")
    return np.asarray(a, dtype=np.float32, order="C")


def linear_to_srgb(linear: ArrayLike) -> NDArray[np.float32]:
    """The sRGB encode (IEC 61966-2-1) of linear values, as float32.

    In [0, 1] the standard's curve; above 1 the same power law continued,
    and negatives mirrored (``f(-c) = -f(c)``), the extended-range rule of
    scRGB; NaN stays NaN, infinities stay infinite. Each value is within one
    float32 ulp of the float64 formula (computed in float64, rounded once).

    Examples
    --------
    >>> from spheremap import linear_to_srgb
    >>> linear_to_srgb([0.0, 0.0031308, 0.18, 1.0]).round(6)
    array([0.      , 0.04045 , 0.461356, 1.      ], dtype=float32)
    """
    x = _float32(linear, "linear")
    out = np.empty_like(x)
    _core.srgb_transfer_into(x.reshape(-1), out.reshape(-1), False)
    return out


def srgb_to_linear(encoded: ArrayLike) -> NDArray[np.float32]:
    """The sRGB decode (IEC 61966-2-1) of encoded values, as float32 linear light.

    A uint8 array is read as 8-bit codes (``c / 255`` decoded, as a GPU
    reads a ``GL_SRGB8_ALPHA8`` texture's colour); a float array as values
    with 1 for white. Out of [0, 1], NaN and infinities: the rule of
    :func:`linear_to_srgb`. Within one float32 ulp of the float64 formula.

    Examples
    --------
    >>> import numpy as np
    >>> from spheremap import srgb_to_linear
    >>> srgb_to_linear(np.array([0, 128, 255], dtype=np.uint8)).round(4)
    array([0.    , 0.2159, 1.    ], dtype=float32)
    """
    a = np.asarray(encoded)
    x = np.asarray(a, order="C") if a.dtype == np.uint8 else _float32(a, "encoded")
    out = np.empty(x.shape, dtype=np.float32)
    _core.srgb_transfer_into(x.reshape(-1), out.reshape(-1), True)
    return out
