"""The built-in sky in numpy: its constants and its formula, written out.

:func:`spheremap.default_sky` computes this formula in the compiled core,
step for step (``rust/src/envmap/sky.rs``, with the sun's direction and
size passed from :mod:`spheremap.sky`); the tests hold the compiled sky to
:func:`default_sky`, so a constant that differs between the two shows.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = ["default_sky", "SUN_DIRECTION", "SUN_SIGMA", "SUN_RADIANCE"]

#: Unit world direction towards the sun: up, to the right of and behind a
#: viewer looking along -z, so that it appears in the reflections of objects
#: in front of that viewer.
SUN_DIRECTION = tuple(np.array([0.45, 0.55, 0.7]) / np.linalg.norm([0.45, 0.55, 0.7]))

_ZENITH = np.array([0.16, 0.33, 0.72])
_HORIZON = np.array([0.78, 0.86, 0.95])
_HAZE = np.array([0.70, 0.74, 0.78])
_SUN = np.array([1.0, 0.96, 0.86])
_TILE_LIGHT = np.array([0.86, 0.83, 0.76])
_TILE_DARK = np.array([0.20, 0.23, 0.27])
#: The sun's peak radiance, in the sky's units (its horizon is about 0.9):
#: about 10^4 times the sky, as the real sun's is 10^4 to 10^5 times the
#: clear sky's.
SUN_RADIANCE = 1.0e4

#: The sun's profile is a Gaussian of the angle to its centre with a full
#: width at half maximum of 0.53 degrees (the real sun's diameter); its
#: standard deviation, 0.53 / (2 sqrt(2 ln 2)) degrees, as a chord of the unit
#: sphere ``2 sin(sigma / 2)``. A Gaussian rather than a hard disk: sampled
#: at spacings up to about sigma its integral comes out right (the trapezoid
#: rule is spectrally accurate on it), so filters keep the sun's energy,
#: ``2 pi SUN_SIGMA^2 SUN_RADIANCE`` (exactly, up to exp(-2 / SUN_SIGMA^2)).
SUN_SIGMA = 2 * math.sin(math.radians(0.53 / (2 * math.sqrt(2 * math.log(2)))) / 2)


def default_sky(directions: ArrayLike) -> NDArray[np.float64]:
    """:func:`spheremap.default_sky` in numpy: the formula the compiled sky follows step by step.

    Linear radiance of world directions (..., 3), ``+y`` up: a sky fading
    from the zenith to the horizon with a glow around the sun, and below
    the horizon a checkered floor of unit tiles one unit under the viewer
    fading into haze, all in [0, 1]; plus the sun (:data:`SUN_DIRECTION`), a
    Gaussian of 0.53 degrees full width at half maximum and peak
    :data:`SUN_RADIANCE`.
    """
    d = np.asarray(directions, dtype=np.float64)
    if d.ndim < 1 or d.shape[-1] != 3:
        raise ValueError(f"directions must have shape (..., 3), got shape {d.shape}")
    lead = d.shape[:-1]
    # Scaled by a power of two first (exact), so that 1e200s do not square to inf, nor 1e-200s to zero.
    scale = np.max(np.abs(d), axis=-1, keepdims=True) if d.size else np.ones(d.shape[:-1] + (1,))
    good = np.isfinite(scale) & (scale > 0)
    d = np.ldexp(d, np.where(good, -np.frexp(np.where(good, scale, 1.0))[1], 0).astype(np.int32))
    x, y, z = (np.ascontiguousarray(d[..., k], dtype=np.float64).reshape(-1) for k in range(3))
    length = np.sqrt(x * x + y * y + z * z)
    length[length == 0] = 1.0
    x, y, z = x / length, y / length, z / length

    up = np.sqrt(np.maximum(y, 0.0))
    # Floor at y = -1: a ray going down reaches it at distance 1 / -y.
    down = np.maximum(-y, 1e-6)
    hit_x, hit_z = x / down, z / down
    light = (np.floor(hit_x) + np.floor(hit_z)) % 2 > 0
    fog = 1.0 - np.exp(-np.sqrt(hit_x * hit_x + hit_z * hit_z + 1.0) / 12.0)
    # The angle to the sun as the chord 2 sin(angle / 2): within 1% of the
    # angle out to 30 degrees, past which the glow has faded to nothing.
    sx, sy, sz = SUN_DIRECTION
    chord_sq = np.maximum(2.0 - 2.0 * (x * sx + y * sy + z * sz), 0.0)
    chord = np.sqrt(chord_sq)
    glow = 0.6 * np.exp(-chord / 0.12)
    disk = SUN_RADIANCE * np.exp(-chord_sq / (2.0 * (SUN_SIGMA * SUN_SIGMA)))

    out = np.empty((x.shape[0], 3))
    for k in range(3):
        floor = np.where(light, _TILE_LIGHT[k], _TILE_DARK[k])
        colour = np.where(y >= 0, _HORIZON[k] + (_ZENITH[k] - _HORIZON[k]) * up, floor + (_HAZE[k] - floor) * fog)
        out[:, k] = np.clip(colour + (_SUN[k] - colour) * glow, 0.0, 1.0) + _SUN[k] * disk
    return out.reshape(lead + (3,))
