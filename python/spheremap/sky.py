"""The built-in environment: a sky made from a formula, and its sphere maps.

Nothing here is read from a file or downloaded. The sky is a function of
direction (:func:`default_sky`), turned into sphere maps by the filtered
conversion of :mod:`spheremap.envmap` and cached per size and view. A
:class:`~spheremap.Scene` without an environment of its own uses it, so this
module sits below the scene model and imports none of it.
"""

from __future__ import annotations

import math
from collections import OrderedDict
from typing import Optional

import numpy as np
from numpy.typing import ArrayLike, NDArray

from . import _arrays
from .envmap import Environment, _rotation

__all__ = ["default_sky", "default_sky_environment", "default_environment", "SUN_DIRECTION"]

#: Unit world direction towards the sun of :func:`default_sky`: up, to the
#: right of and behind a viewer looking along -z, so that it appears in the
#: reflections of objects in front of that viewer.
SUN_DIRECTION = tuple(np.array([0.45, 0.55, 0.7]) / np.linalg.norm([0.45, 0.55, 0.7]))

# The sun's width: the standard deviation of its Gaussian profile (full width
# at half maximum 0.53 degrees, the real sun's diameter) as a chord of the unit
# sphere, 2 sin(sigma / 2). The sky's colours are the compiled core's
# (rust/src/envmap/sky.rs, with the sun's peak radiance, 10^4); the oracle
# (spheremap.reference.default_sky) writes the whole sky out again.
_SUN_SIGMA_DEGREES = 0.53 / (2 * math.sqrt(2 * math.log(2)))
_SUN_SIGMA = 2 * math.sin(math.radians(_SUN_SIGMA_DEGREES) / 2)


def default_sky(directions: ArrayLike) -> NDArray[np.float64]:
    """Linear radiance of the built-in environment in world directions (..., 3).

    A sky fading from deep blue at the zenith to pale at the horizon, a
    glow around the sun, and below the horizon a checkered floor of unit
    tiles one unit under the viewer, fading into haze with distance, all in
    [0, 1]; and an HDR sun (:data:`SUN_DIRECTION`): a Gaussian of 0.53
    degrees full width at half maximum (the real sun's size) and peak
    radiance 10^4, about 10^4 times the sky, holding
    ``2 pi sigma^2 10^4`` (0.97, radiance times steradians), a sixth of the
    sky's. ``+y`` is up. Filters keep the sun's energy wherever their samples are
    at most about sigma (0.23 degrees) apart (a 512 sphere map at 3 samples
    a side, the command line's; ``tests/test_hdr_energy.py``). Shown on an
    8-bit picture the sun is clipped to white (as the command line does
    until the rasterizer reads float texels) or tone-mapped
    (:func:`spheremap.tonemap`).
    Computed in the compiled core, step for step as the numpy code of
    :func:`spheremap.reference.default_sky` (equal to it to the bit, or
    within an ulp of ``exp`` where numpy has its own SIMD ``exp``).

    Examples
    --------
    >>> from spheremap import default_sky, SUN_DIRECTION
    >>> zenith, sun = default_sky([[0.0, 1.0, 0.0], SUN_DIRECTION])
    >>> zenith.round(2), sun.round(-2)
    (array([0.16, 0.33, 0.72]), array([10000.,  9600.,  8600.]))
    """
    d = np.asarray(directions, dtype=np.float64)
    if d.ndim < 1 or d.shape[-1] != 3:
        raise ValueError(f"directions must have shape (..., 3), got shape {d.shape}")
    from . import _core

    # Compiled, numpy's steps in numpy's order (reference.default_sky is the
    # numpy code): 45 ms of numpy for a 512x512 picture's rays, a few here.
    flat = np.ascontiguousarray(_arrays.rescaled_rows(d.reshape(-1, 3)))  # as the numpy code does
    return _core.default_sky(flat, SUN_DIRECTION, _SUN_SIGMA).reshape(d.shape)


_SKY: list = []


def _sky() -> Environment:
    if not _SKY:
        _SKY.append(Environment.from_function(default_sky))
    return _SKY[0]


def default_sky_environment() -> Environment:
    """The built-in environment as an :class:`~spheremap.Environment` (one shared instance)."""
    return _sky()


# The last few default sphere maps made, by (size, view rotation, samples), oldest first.
_MAPS: "OrderedDict[tuple, np.ndarray]" = OrderedDict()
_KEEP = 8

# The sky baked into a panorama, by height: the last one made.
_BAKED: list = []


def _baked_sky(size: int) -> Environment:
    """The built-in sky as a panorama for ``size`` sphere maps, made once.

    A turntable's orbit, or any Scene whose camera turns, needs a sphere
    map of the world-fixed sky for every view. Made from the sky function,
    each map evaluates it at all its samples (2.7 million for a 512 map at
    3 samples, 0.3 s); made from this panorama, the sky is evaluated once at
    pixel centres half a central map texel apart (805 rows for a 512 map, at
    most 2048) and every view's map resamples it (0.02 s; 0.01 s for an
    orbit's later views, which reuse their sample coordinates).
    """
    height = min(2048, max(16, math.ceil(math.pi * size / 2)))
    if not _BAKED or _BAKED[0][0] != height:
        panorama = _sky().equirect((2 * height, height), samples=1)
        _BAKED[:] = [(height, Environment.from_equirect(panorama))]
    return _BAKED[0][1]


def _default_environment(size: int, rotation: Optional[bytes], samples: int) -> np.ndarray:
    key = (size, rotation, samples)
    if key in _MAPS:
        _MAPS.move_to_end(key)
        return _MAPS[key]
    eye_from_world = None if rotation is None else np.frombuffer(rotation).reshape(3, 3)
    # Clipped to [0, 1]: the map as an 8-bit texture holds it, which is what
    # the renderer reads until it reads float texels (the sun becomes white).
    image = np.clip(_baked_sky(size).sphere_map(size, eye_from_world=eye_from_world, samples=samples), 0.0, 1.0)
    image = _arrays.readonly(image)  # shared by every caller: nobody may write into it
    _MAPS[key] = image
    while len(_MAPS) > _KEEP:
        _MAPS.popitem(last=False)
    return image


def default_environment(
    size: int = 512, *, eye_from_world: Optional[ArrayLike] = None, samples: int = 3
) -> NDArray[np.float32]:
    """The built-in environment as a sphere map ready to render, computed once per size and view.

    Its values are clipped to [0, 1], as an 8-bit texture holds them (the
    renderer reads 8-bit texels for now): the HDR sun becomes a white spot.
    For the sky's radiance, sun included, convert
    :func:`default_sky_environment` (or ``sky._baked_sky(size)``) yourself.

    The map is resampled from the sky baked once into a panorama whose
    pixels are half a central texel apart (at most 4096x2048), so that the
    maps of many views (an orbit) cost a resample each; the sky's finer
    detail than that panorama (its sun's edge, the floor's far tiles) is
    filtered by it. ``default_sky_environment().sphere_map(...)`` evaluates
    the sky at every sample instead, as for any function.

    Parameters
    ----------
    size : int
        Side of the square map.
    eye_from_world : array_like, shape (3, 3) or (4, 4), optional
        The view's rotation; default identity (eye looking along world -z).
    samples : int
        Samples per texel side (see :func:`spheremap.sphere_map_from_function`).

    Returns
    -------
    ndarray of float32, shape (size, size, 3)
        Read-only, shared between calls with the same arguments (the last
        eight are kept); copy it to change it.

    Examples
    --------
    >>> from spheremap import default_environment
    >>> env = default_environment(64)
    >>> env.shape, env.dtype, env.flags.writeable
    ((64, 64, 3), dtype('float32'), False)
    """
    rotation = _rotation(eye_from_world)
    key = None if rotation is None else np.ascontiguousarray(rotation.round(12)).tobytes()
    return _default_environment(_arrays.index("size", size), key, _arrays.index("samples", samples))
