"""Choosing a precision mode from the map the coordinates will index.

A texture coordinate needs to be no more exact than the texture can show.
Each precision mode has a proven worst-case error in (s, t) on float32 input
(``docs/accuracy.md``; the tests check it on every instruction set), and a
map of ``W`` texels a side turns an error ``e`` into ``e * W`` texels.
:func:`choose_precision` picks the cheapest mode whose bound, on the
instruction set in use, stays within a tolerance in texels; ``"auto"`` in
:func:`spheremap.sphere_texcoords` (with ``map_size``) and
:func:`spheremap.render` (with the map's own size) means that choice.

The default tolerance, 1/256 texel
----------------------------------
An error of ``d`` texels moves a bilinear lookup by ``d`` times the step
between neighbouring texels, and maps have sharp steps (the built-in sky's
sun and horizon: 150 of 255 levels between neighbours). Measured on the
built-in scene (its 12288 vertices' own coordinates, every one moved by the
tolerance in the worst of eight directions, 256- to 1024-texel maps;
``tests/test_precision.py`` keeps the check):

=============  ===========================  ===========================
moved by       lookups changed by >= 1/2    lookups changed by >= 1
               of an 8-bit level            8-bit level
=============  ===========================  ===========================
1/8 texel      19-40 %                      15-31 %
1/64 texel     7-15 %                       3-7 %
1/256 texel    0.07-0.26 %                  0.01-0.02 %
=============  ===========================  ===========================

1/256 texel is the step of an 8-bit bilinear weight, the resolution texture
units commonly filter with, and the first of these at which a worst-case
error is invisible in an 8-bit image (a level changes for one lookup in
5000, by rounding). So "auto" allows 1/256 texel: a 512-texel map gets
fast, a 1024-texel map exact, an 8-texel one approx (a 32-texel one gets
approx only on AVX-512 and NEON, whose estimates are finer, and fast on SSE2 and
AVX2: 4.2e-4 is 0.013 of its texels). The bounds are worst
cases: on the built-in scene, fast and approx render images within one
level of exact in under 1 % of the pixels even where "auto" would not pick
them. A caller who accepts more asks for a larger ``tolerance_texels``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Optional

from . import _arrays, _core

__all__ = ["choose_precision", "PrecisionChoice", "texcoord_bound", "DEFAULT_TOLERANCE_TEXELS"]

DEFAULT_TOLERANCE_TEXELS = 1.0 / 256.0

# The documented worst-case error in s or t on float32 input, by mode
# (spheremap.sphere_texcoords' docstring, docs/accuracy.md). approx depends
# on the hardware estimate: 1.5 * 2^-12 for SSE2 and AVX2's rsqrtps,
# 2^-14 for AVX-512's rsqrt14, 1.7e-5 for NEON's vrsqrte refined by one
# vrsqrts step; the portable path computes 1 / sqrt exactly and is held to
# the larger bound.
_BOUNDS = {"exact": 4e-7, "fast": 5e-6, "approx": 4.2e-4}
_APPROX_BY_ISA = {"avx512": 1.2e-4, "neon": 6.8e-5}
# Cheapest first.
_LADDER = ("approx", "fast", "exact")


def texcoord_bound(precision: str, isa: Optional[str] = None) -> float:
    """The proven worst-case error in s or t of ``precision`` on float32 input.

    Parameters
    ----------
    precision : {"exact", "fast", "approx"}
    isa : str, optional
        The instruction set (``spheremap.isa()``, the default, or one of
        ``spheremap.supported_isas()``); only approx depends on it.

    Notes
    -----
    Within 1e-7 radians of the singular reflection direction the float64
    rounding of the reflection adds up to ``3.3e-16 / angle`` to every
    mode's bound (``spheremap.sphere_texcoords``).
    """
    precision = _arrays.check_precision(precision)
    isa = _isa(isa)
    if precision == "approx":
        return _APPROX_BY_ISA.get(isa, _BOUNDS["approx"])
    return _BOUNDS[precision]


@dataclass(frozen=True)
class PrecisionChoice:
    """What :func:`choose_precision` chose, and why.

    Attributes
    ----------
    precision : str
        The chosen mode, to pass as ``precision=``.
    bound : float
        Its worst-case error in s or t on the instruction set ``isa``.
    tolerance : float
        The error allowed, in units of s and t: ``tolerance_texels /
        map_size`` (0 when there is no map size).
    map_size, tolerance_texels, isa
        What the choice was made from.
    reason : str
        One sentence a person can read; also ``str(choice)``.
    """

    precision: str
    bound: float
    tolerance: float
    map_size: Optional[int]
    tolerance_texels: float
    isa: str
    reason: str

    def __str__(self) -> str:
        return self.reason


def _isa(isa: Optional[str]) -> str:
    if isa is None:
        return _core.isa()
    if not isinstance(isa, str) or isa not in _core.supported_isas():
        raise ValueError(f"isa must be one of {', '.join(map(repr, _core.supported_isas()))}, got {isa!r}")
    return isa


def choose_precision(
    map_size: Optional[int],
    *,
    tolerance_texels: float = DEFAULT_TOLERANCE_TEXELS,
    isa: Optional[str] = None,
) -> PrecisionChoice:
    """The cheapest precision mode whose error stays within a fraction of a texel.

    Parameters
    ----------
    map_size : int or None
        Texels along a side of the sphere map the coordinates index (the
        larger side, if it is not square). ``None``: no map is known, and
        the choice is ``"exact"``.
    tolerance_texels : float, default 1/256
        The largest error allowed, in texels of that map (the module's notes
        justify the default).
    isa : str, optional
        The instruction set the kernels will run on; default the active one
        (``spheremap.isa()``).

    Returns
    -------
    PrecisionChoice
        ``.precision`` to use, with its bound and the reason.

    Raises
    ------
    ValueError
        A map size that is not a positive integer, a tolerance that is not
        positive and finite, an unknown instruction set.

    Examples
    --------
    >>> import spheremap
    >>> choice = spheremap.choose_precision(512, isa="sse2")
    >>> choice.precision
    'fast'
    >>> print(choice)  # doctest: +NORMALIZE_WHITESPACE
    fast: its worst-case error 5e-06 is 0.0026 texels of a 512-texel map, within the 0.00391 allowed
    (approx's 0.00042 would be 0.22 texels) on sse2
    >>> spheremap.choose_precision(None).precision
    'exact'
    """
    isa = _isa(isa)
    tol = _arrays.positive("tolerance_texels", tolerance_texels)
    if map_size is None:
        bound = texcoord_bound("exact", isa)
        return PrecisionChoice("exact", bound, 0.0, None, tol, isa,
                               "exact: no map size was given, so there is no texel to measure the error in")
    size = _arrays.index("map_size", map_size)
    if size <= 0:
        raise ValueError(f"map_size must be a positive number of texels, got {map_size!r}")
    tolerance = tol / size
    cheaper = None
    for mode in _LADDER:
        bound = texcoord_bound(mode, isa)
        if bound <= tolerance:
            reason = (f"{mode}: its worst-case error {bound:.2g} is {bound * size:.2g} texels of a "
                      f"{size}-texel map, within the {tol:.3g} allowed")
            if cheaper is not None:
                reason += f" ({cheaper[0]}'s {cheaper[1]:.2g} would be {cheaper[1] * size:.2g} texels)"
            return PrecisionChoice(mode, bound, tolerance, size, tol, isa, reason + f" on {isa}")
        if cheaper is None:
            cheaper = (mode, bound)
    bound = texcoord_bound("exact", isa)
    return PrecisionChoice(
        "exact", bound, tolerance, size, tol, isa,
        f"exact: no mode is within {tol:.3g} texels of a {size}-texel map; exact's worst case "
        f"{bound:.2g} is {bound * size:.2g} texels, the best there is, on {isa}",
    )
