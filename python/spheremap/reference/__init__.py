"""Pure-numpy reference implementations: the oracle the compiled code is held to.

Every function here computes in float64 numpy (the environment reads in
the float32 the compiled resampler stores), with the same conventions and
the same special-case rules as the compiled function of the same name,
written for clarity rather than speed. The tests compare the compiled code
against these within each stated bound.

The oracle shares no code with what it checks: this package imports numpy,
the standard library and its own modules, nothing compiled and no module
of :mod:`spheremap` that does (``tests/test_reference_purity.py`` walks the
import graph and runs it with the compiled core blocked). So a bug in a
kernel cannot flow into the reference meant to catch it.

* the kernels (``_kernels``): :func:`rsqrt`, :func:`normalize`,
  :func:`reflect`, the transforms, :func:`sphere_texcoords` (the stable
  form the kernels use) and :func:`sphere_texcoords_textbook` (GL's formula
  as written, to compare against), :func:`sphere_directions`;
* environment maps (``_sources``, ``_resampler``): the filtered conversions
  :func:`environment_sphere_map`, :func:`environment_equirect`,
  :func:`environment_cube` and the footprint read :func:`environment_read`,
  from an :class:`spheremap.Environment`'s own arrays;
* the built-in sky (``_sky``): :func:`default_sky`, its definition;
* colour (``_color``): :func:`tonemap` (the codes before rounding),
  :func:`linear_to_srgb`, :func:`srgb_to_linear`.
"""

from __future__ import annotations

import operator
from typing import Any, Optional

import numpy as np
from numpy.typing import ArrayLike

from . import _resampler, _sources
from ._kernels import (
    normal_matrix,
    normalize,
    reflect,
    rsqrt,
    sphere_directions,
    sphere_texcoords,
    sphere_texcoords_object,
    sphere_texcoords_textbook,
    transform_normals,
    transform_points,
)
from ._sky import default_sky
from ._color import linear_to_srgb, srgb_to_linear, tonemap

__all__ = [
    "rsqrt",
    "normalize",
    "reflect",
    "normal_matrix",
    "transform_points",
    "transform_normals",
    "sphere_texcoords",
    "sphere_texcoords_textbook",
    "sphere_texcoords_object",
    "sphere_directions",
    "environment_sphere_map",
    "environment_equirect",
    "environment_cube",
    "environment_read",
    "default_sky",
    "tonemap",
    "linear_to_srgb",
    "srgb_to_linear",
]


# Argument checks of the environment functions: the same limits and messages
# as spheremap.envmap's, written here so that nothing of it is imported.


def _count(name: str, value: object, low: int, high: int) -> int:
    try:
        n = operator.index(value)  # type: ignore[arg-type]
    except TypeError:
        raise TypeError(f"{name} must be an integer, got {type(value).__name__}") from None
    if not low <= n <= high:
        raise ValueError(f"{name} must be in {low}..{high}, got {n}")
    return n


def _size(name: str, size: object, low: int = 2) -> int:
    return _count(name, size, low, 16384)


def _samples(samples: object) -> int:
    return _count("samples", samples, 1, 16)


def _rotation(m: Optional[ArrayLike]) -> Optional[np.ndarray]:
    """eye_from_world as a 3x3 float64 orthonormal matrix, or None for identity."""
    if m is None:
        return None
    arr = np.asarray(m, dtype=np.float64)
    if arr.shape not in ((3, 3), (4, 4)):
        raise ValueError(f"eye_from_world must be a 3x3 or 4x4 matrix, got shape {arr.shape}")
    r = arr[:3, :3].copy()
    if not np.isfinite(r).all() or np.abs(r @ r.T - np.eye(3)).max() > 1e-6:
        raise ValueError("eye_from_world must be a rotation (its 3x3 part orthonormal)")
    return r


def environment_sphere_map(
    environment: Any, size: int = 512, *, eye_from_world: Optional[Any] = None, samples: int = 4
) -> np.ndarray:
    """``Environment.sphere_map`` computed by the numpy resampler instead of the compiled one.

    The filter is the one ``spheremap.envmap``'s notes describe; the tests
    hold the compiled resampler (``rust/src/envmap/``) to this.
    """
    source = _sources.from_environment(environment)
    return _resampler.sphere_map(source, _size("size", size), _samples(samples), _rotation(eye_from_world))


def environment_equirect(environment: Any, size: Any = 1024, *, samples: int = 3) -> np.ndarray:
    """``Environment.equirect`` computed by the numpy resampler instead of the compiled one."""
    source = _sources.from_environment(environment)
    if isinstance(size, (tuple, list)):
        width, height = _size("width", size[0]), _size("height", size[1], 1)
    else:
        width = _size("size", size)
        height = width // 2
    return _resampler.equirect(source, width, height, _samples(samples))


def environment_cube(environment: Any, size: int = 256, *, samples: int = 3) -> np.ndarray:
    """``Environment.cube`` computed by the numpy resampler instead of the compiled one."""
    source = _sources.from_environment(environment)
    return _resampler.cube(source, _size("size", size, 1), _samples(samples))


def environment_read(environment: Any, directions: ArrayLike, spacing: float = 0.0) -> np.ndarray:
    """The environment's colours in unit world directions (n, 3), read in numpy
    with a footprint ``spacing`` radians wide (the mip level whose texels match
    it, trilinearly), as ``Environment.view`` and ``Environment.sample`` read
    them in the compiled core. Returns (n, channels) float32.
    """
    d = np.asarray(directions, dtype=np.float64)
    if d.ndim != 2 or d.shape[1] != 3:
        raise ValueError(f"directions must have shape (n, 3), got shape {d.shape}")
    if not (np.isfinite(spacing) and spacing >= 0):
        raise ValueError(f"spacing must be finite and >= 0, got {spacing}")
    return _sources.from_environment(environment).read(d, float(spacing))
