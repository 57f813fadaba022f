"""Colour in float64 numpy: the formulas :mod:`spheremap.color` is held to."""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = ["linear_to_srgb", "srgb_to_linear", "tone_curve", "tonemap"]


def _encode_unit(c: np.ndarray) -> np.ndarray:
    with np.errstate(invalid="ignore"):
        return np.where(c <= 0.0031308, 12.92 * c, 1.055 * np.power(np.maximum(c, 0.0), 1 / 2.4) - 0.055)


def _decode_unit(c: np.ndarray) -> np.ndarray:
    with np.errstate(invalid="ignore"):
        return np.where(c <= 0.04045, c / 12.92, np.power((np.maximum(c, 0.0) + 0.055) / 1.055, 2.4))


def linear_to_srgb(linear: ArrayLike) -> NDArray[np.float64]:
    """IEC 61966-2-1's encode, mirrored for negatives and continued above 1, in float64."""
    c = np.asarray(linear, dtype=np.float64)
    return np.sign(c) * _encode_unit(np.abs(c))


def srgb_to_linear(encoded: ArrayLike) -> NDArray[np.float64]:
    """IEC 61966-2-1's decode (uint8 read as c / 255), extended as :func:`linear_to_srgb`, in float64."""
    a = np.asarray(encoded)
    c = a / 255.0 if a.dtype == np.uint8 else np.asarray(a, dtype=np.float64)
    return np.sign(c) * _decode_unit(np.abs(c))


def tone_curve(v: ArrayLike, tone: str) -> NDArray[np.float64]:
    """The tone curve ``tone`` at non-negative ``v`` (``+inf`` gives 1), in float64."""
    v = np.asarray(v, dtype=np.float64)
    with np.errstate(invalid="ignore", over="ignore"):
        if tone == "clip":
            y = np.minimum(v, 1.0)
        elif tone == "reinhard":
            y = v / (1.0 + v)
        elif tone == "aces":
            y = np.minimum(v * (2.51 * v + 0.03) / (v * (2.43 * v + 0.59) + 0.14), 1.0)
        else:
            raise ValueError(f"tone must be one of 'clip', 'reinhard', 'aces', got {tone!r}")
    return np.where(np.isinf(v), 1.0, y)


def tonemap(radiance: ArrayLike, *, exposure: float = 0.0, tone: str = "aces") -> NDArray[np.float64]:
    """What :func:`spheremap.tonemap` computes, in float64 and before rounding.

    Each colour channel is ``255 * srgb(curve(2**exposure * x))``. The fourth channel, if any, is alpha: ``255 * clip(a, 0, 1)``. Returns
    float64 codes (the compiled result is these rounded, within 0.5 + 1e-3).
    """
    x = np.asarray(radiance, dtype=np.float64)
    if x.ndim < 1 or x.shape[-1] not in (3, 4):
        raise ValueError(f"radiance must have shape (..., 3) or (..., 4), got shape {x.shape}")
    if np.isnan(x).any() or (x[..., :3] < 0).any():
        raise ValueError("radiance must be non-negative and not NaN")
    out = np.empty_like(x)
    scaled = x[..., :3] * np.float64(2.0) ** exposure
    out[..., :3] = 255.0 * _encode_unit(tone_curve(scaled, tone))
    if x.shape[-1] == 4:
        out[..., 3] = 255.0 * np.clip(x[..., 3], 0.0, 1.0)
    return out
