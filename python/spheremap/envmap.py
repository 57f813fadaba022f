"""Environment maps: sphere maps from panoramas, cube maps and functions, and back.

Design notes
------------
**Directions.** An environment is a colour for every direction of a world
frame with ``+y`` up and ``-z`` forward (where an OpenGL camera with an
identity view looks). A sphere map is that environment as seen from an eye
frame: ``eye_from_world`` (a rotation; default identity) turns world
directions into the eye-space reflection directions that
:func:`spheremap.sphere_texcoords` indexes. The map's centre shows ``+z``
of the eye (behind the viewer), its rim ``-z`` (behind the object).

**Image convention.** Every image is an (H, W, 3) or (H, W, 4) array with
row 0 at the top, uint8 (0..255), uint16 (0..65535) or float (used as
given, so HDR values above 1 survive). Results are float32, not clipped:
one dtype whatever went in, so that conversions can be chained without
rounding to 8 bits at each step. In a sphere map row 0 is ``t = 1`` and
column 0 is ``s = 0``; texel centres are at half-integers, as GL samples
them.

**Colour spaces.** Filters average, and averages are right only in linear
light. ``colorspace="linear"`` (the default) takes the stored values as
they are, as GL's own filtering of a non-sRGB texture does: right for HDR
radiance (``.hdr``, ``.exr``, float arrays) and what an 8-bit texture
uploaded as ``GL_RGB8`` gets. ``colorspace="srgb"`` says the image is
sRGB-encoded (8-bit PNG and JPEG are): every value is decoded to linear
light (IEC 61966-2-1, :func:`spheremap.srgb_to_linear`) when the
environment is made, so every filter, mip level and result is in linear
light; encode a result once at the end (:func:`spheremap.linear_to_srgb`,
or :func:`spheremap.tonemap` for 8 bits), as a GPU does with
``GL_SRGB8_ALPHA8`` textures and ``GL_FRAMEBUFFER_SRGB``. Alpha is never
decoded. The conversions are coverage-weighted averages of linear values,
so they keep radiance integrated over solid angle: a sphere map made from
an HDR panorama holds a smooth sky's energy within 0.05% (measured 5e-5),
and a sun of 0.53 degrees at 10^4 times the sky within 0.5% (1% at the
map's rim) where the map's texels resolve it (512 and up).
A source smaller than the map's texels is not integrated but point-sampled
by the trilinear reads: at 256 its energy is off by up to 5%, at 64 by up
to 25% (``tests/test_hdr_energy.py``).

**Filtering.** The sphere map is an equal-area projection: the map from the
disk ``(x, y) = (2s - 1, 2t - 1)`` to directions has Jacobian 4, so every
texel covers the same solid angle, ``16 / size**2`` steradians. It is not
conformal: a texel at disk radius ``rho`` (``z = sqrt(1 - rho**2)``) covers
a sliver ``2 / z`` times the texel's size along the radius and ``2 z``
across it, about 20 degrees by a few arc minutes at the rim of a 512-texel
map. Point sampling there picks one arbitrary point of that sliver. So each
output texel averages its own footprint: a texel-sized square centred on it
and turned to the radial direction, sampled on an ``n_radial x
n_tangential`` grid with both counts chosen so that neighbouring samples are
``1 / samples`` of a central texel apart in angle (up to ``16 * samples``
radially at the rim, one tangentially). Equal areas in the disk are equal
solid angles, so every sample weighs the same. A panorama or cube face is
read at the mip level whose pixels match that sample spacing, trilinearly,
so a source of any resolution is averaged, not aliased; a function is
evaluated at every sample.

**Compiled.** Every conversion runs in ``rust/src/envmap/``: the same
filter (footprints, sample grids, mip levels, trilinear reads) compiled,
threaded and in float32 lanes, the mip levels made there too. The same
filter in numpy is the reference (``spheremap.reference.environment_sphere_map``,
``environment_equirect``, ``environment_cube`` and ``environment_read``,
which share no code with this module); from image sources the
two agree to rounding (the tests hold them to 80 dB and 2e-3 everywhere,
poles, seams, face edges and the disk's rim included; measured 130 dB).
A function source is evaluated at every sample, as here: the compiled
resampler lays out numpy's own sample points (in float64, in numpy's order)
and calls the function on each row's batch, so its maps are numpy's to the
last bit (the tests allow 1e-6, the float32 averaging), also where the
function's edges run exactly through sample points (the built-in sky's
horizon in an unrotated map). Its cost is the function's: the built-in sky
takes about 0.3 s for a 512² map at 3 samples, 2.7 million directions. Many
views of one function (a turntable's orbit) are cheaper from a panorama of it
made once, ``Environment.from_equirect(env.equirect(width, samples=1))``,
which is how the built-in sky's maps (``spheremap.default_environment``,
what a Scene and the command line render with) are made.
:meth:`Environment.sample` and :meth:`Environment.view` evaluate the
function itself at every direction.

**Outside the disk.** A sphere map's texels whose centres lie outside the
unit disk hold no direction. They are filled with the value of the nearest
inside texel along the same radius (the rim colour extended outwards), so
that a bilinear lookup at the rim, by a GL driver or any renderer that
blends them in, sees rim colours rather than black. ``spheremap.render``
never uses them at all (its bilinear weights are renormalised over inside
texels); reading a sphere map here does the same.
"""

from __future__ import annotations

import math
from typing import Any, Callable, Dict, List, Optional, Sequence, Tuple, Union

import numpy as np
from numpy.typing import ArrayLike, NDArray

from . import _arrays

__all__ = [
    "Environment",
    "sphere_map_from_equirect",
    "sphere_map_from_cube",
    "sphere_map_from_function",
    "equirect_from_sphere_map",
    "equirect_directions",
    "cube_directions",
    "CUBE_FACES",
]

#: Face order of cube maps, OpenGL's GL_TEXTURE_CUBE_MAP_POSITIVE_X onwards.
CUBE_FACES = ("+x", "-x", "+y", "-y", "+z", "-z")

# Directions per call of a function source read by Environment.sample/view.
_CHUNK = 1 << 19

DirectionFunction = Callable[[np.ndarray], ArrayLike]


# ---------------------------------------------------------------------------
# Argument checking


COLORSPACES = ("linear", "srgb")


def _colorspace(colorspace: object) -> str:
    if not isinstance(colorspace, str) or colorspace not in COLORSPACES:
        raise ValueError(f"colorspace must be 'linear' or 'srgb', got {colorspace!r}")
    return colorspace


def _image(name: str, a: ArrayLike, colorspace: str = "linear") -> np.ndarray:
    """An (H, W, 3|4) image as float32 values (uint8 and uint16 scaled to [0, 1]),
    its colour channels decoded from sRGB to linear light for ``colorspace="srgb"``."""
    image = _stored(name, a)
    if _colorspace(colorspace) == "srgb":
        from .color import srgb_to_linear

        arr = np.asarray(a)
        colour = arr[..., :3] if arr.dtype == np.uint8 else image[..., :3]
        image[..., :3] = srgb_to_linear(colour)  # uint8 from the codes themselves, to the last bit
    return image


def _stored(name: str, a: ArrayLike) -> np.ndarray:
    """An (H, W, 3|4) image as float32 values (uint8 and uint16 scaled to [0, 1])."""
    _arrays.not_a_path(name, a, "an image array (H, W, 3|4)")
    arr = np.asarray(a)
    if arr.dtype == np.bool_ or arr.dtype.kind not in "uif":
        raise TypeError(f"{name} must be a uint8, uint16 or float image, got dtype {arr.dtype}")
    if arr.ndim != 3 or arr.shape[2] not in (3, 4):
        raise ValueError(f"{name} must have shape (H, W, 3) or (H, W, 4), got shape {arr.shape}")
    if arr.shape[0] < 1 or arr.shape[1] < 1:
        raise ValueError(f"{name} must not be empty, got shape {arr.shape}")
    if arr.dtype == np.uint8:
        return arr.astype(np.float32) / np.float32(255.0)
    if arr.dtype == np.uint16:
        return arr.astype(np.float32) / np.float32(65535.0)
    if arr.dtype.kind in "iu":
        raise TypeError(f"{name} must be a uint8, uint16 or float image, got dtype {arr.dtype}")
    # A copy even of a float32 image: an environment keeps its image and the
    # levels made from it, so a later change to the caller's array must not
    # reach one and not the other.
    out = np.array(arr, dtype=np.float32, order="C", copy=True)
    if not np.isfinite(out).all():
        raise ValueError(f"{name} has a NaN or infinite value")
    return out


def _rotation(m: Optional[ArrayLike]) -> Optional[np.ndarray]:
    """eye_from_world as a 3x3 float64 orthonormal matrix, or None for identity."""
    if m is None:
        return None
    r = _arrays.matrix("eye_from_world", m, ((3, 3), (4, 4)))[:3, :3].copy()
    if np.abs(r @ r.T - np.eye(3)).max() > 1e-6:
        raise ValueError("eye_from_world must be a rotation (its 3x3 part orthonormal)")
    return r


def _size(name: str, size: object, low: int = 2, high: int = 16384) -> int:
    n = _arrays.index(name, size)
    if not low <= n <= high:
        raise ValueError(f"{name} must be in {low}..{high}, got {n}")
    return n


def _samples(samples: object) -> int:
    m = _arrays.index("samples", samples)
    if not 1 <= m <= 16:
        raise ValueError(f"samples must be in 1..16, got {m}")
    return m


# ---------------------------------------------------------------------------
# Mip pyramids and bilinear reads


class _Pyramid:
    """One image (and a sphere map's per-texel coverage) with the mip levels
    the compiled resampler makes below it, made on first use and kept."""

    def __init__(self, image: np.ndarray, *, wrap_x: bool, coverage: Optional[np.ndarray] = None) -> None:
        self.wrap_x = wrap_x
        self.image, self.coverage = image, coverage
        self._compiled_levels: Optional[List[Tuple[np.ndarray, Optional[np.ndarray]]]] = None

    def compiled_levels(self) -> List[Tuple[np.ndarray, Optional[np.ndarray]]]:
        """The levels below the image as the compiled resampler makes them,
        made on first use and kept: a source resampled every frame (an
        orbit's) then makes them once, not once a frame."""
        if self._compiled_levels is None:
            from . import _core

            self._compiled_levels = _core.envmap_mip_levels((self.image, self.coverage), self.wrap_x)
        return self._compiled_levels

    def __getstate__(self) -> Dict[str, Any]:
        # The image alone: the coarser levels are remade from it on loading,
        # so a pickled environment is no larger than its source image.
        return {"image": self.image, "coverage": self.coverage, "wrap_x": self.wrap_x}

    def __setstate__(self, state: Dict[str, Any]) -> None:
        self.__init__(state["image"], wrap_x=state["wrap_x"], coverage=state["coverage"])  # type: ignore[misc]


# ---------------------------------------------------------------------------
# Sources: colour of world directions, read with a footprint


def _unit_rows(d: np.ndarray) -> np.ndarray:
    """Unit directions (rescaled first: a huge or tiny vector keeps its direction); zero stays zero."""
    return _arrays.unit_rows(np.asarray(d, dtype=np.float64))


class _Source:
    """What an Environment holds: a function, or images with their pyramids.

    The compiled core reads it (:meth:`compiled`); ``spheremap.reference``
    reads the same arrays in numpy.
    """

    channels: int

    def read(self, d: np.ndarray, spacing: float) -> np.ndarray:  # pragma: no cover - function sources only
        raise NotImplementedError("image sources are read by the compiled core (read_many)")

    def read_many(self, d: np.ndarray, spacing: float) -> np.ndarray:
        """The colours of many unit directions (n, 3) read with a footprint
        ``spacing`` radians wide: compiled and threaded for image sources
        (``_core.envmap_read``; ``spheremap.reference.environment_read`` is
        the numpy read), a function called in chunks."""
        kind, pyramids, rotation = self.compiled()
        if kind is None:
            out = np.empty((d.shape[0], self.channels), dtype=np.float32)
            for first in range(0, d.shape[0], _CHUNK):
                out[first:first + _CHUNK] = self.read(d[first:first + _CHUNK], spacing)
            return out
        from . import _core

        images = [(p.image, p.coverage) for p in pyramids]
        levels = [p.compiled_levels() for p in pyramids]
        d = np.ascontiguousarray(d, dtype=np.float64)
        return _core.envmap_read(kind, images, levels, d, float(spacing), rotation)

    def compiled(self) -> Tuple[Optional[str], List["_Pyramid"], Optional[np.ndarray]]:
        """The compiled resampler's name for this source, its pyramids and
        its rotation (None for a source it calls instead: a function)."""
        return None, [], None


class _FunctionSource(_Source):
    def __init__(self, fn: DirectionFunction) -> None:
        if not callable(fn):
            raise TypeError(f"fn must be callable, got {type(fn).__name__}")
        self.fn = fn
        probe = self._call(np.array([[0.0, 0.0, -1.0], [0.0, 1.0, 0.0]]))
        self.channels = probe.shape[1]

    def _call(self, d: np.ndarray) -> np.ndarray:
        try:
            value = np.asarray(self.fn(d))
        except Exception as exc:
            raise ValueError(f"fn failed on an array of directions: {type(exc).__name__}: {exc}") from exc
        if value.dtype == np.bool_ or value.dtype.kind not in "uif":
            raise TypeError(f"fn must return a real numeric array, got dtype {value.dtype}")
        if value.shape not in ((d.shape[0], 3), (d.shape[0], 4)):
            raise ValueError(f"fn must map (N, 3) directions to (N, 3) colours, got shape {value.shape} for N={d.shape[0]}")
        value = value.astype(np.float32)
        if not np.isfinite(value).all():
            raise ValueError("fn returned a NaN or infinite colour")
        return value

    def read(self, d: np.ndarray, spacing: float) -> np.ndarray:
        out = self._call(d)
        if out.shape[1] != self.channels:
            raise ValueError(f"fn returned {out.shape[1]} channels after returning {self.channels}")
        return out

    def read_contiguous(self, d: np.ndarray) -> np.ndarray:
        """:meth:`read` as the compiled resampler calls it: (n, 3) float64
        directions in, (n, channels) C-contiguous float32 colours out."""
        return np.ascontiguousarray(self.read(d, 0.0))

    def __getstate__(self) -> Dict[str, Any]:
        return {"fn": self.fn, "channels": self.channels}


class _EquirectSource(_Source):
    def compiled(self) -> Tuple[Optional[str], List["_Pyramid"], Optional[np.ndarray]]:
        return "equirect", [self.pyramid], None

    def __init__(self, panorama: ArrayLike, colorspace: str = "linear") -> None:
        img = _image("panorama", panorama, colorspace)
        self.channels = img.shape[2]
        self.pyramid = _Pyramid(img, wrap_x=True)


class _CubeSource(_Source):
    def compiled(self) -> Tuple[Optional[str], List["_Pyramid"], Optional[np.ndarray]]:
        return "cube", list(self.pyramids), None

    def __init__(self, faces: Union[ArrayLike, Sequence[ArrayLike]], colorspace: str = "linear") -> None:
        _colorspace(colorspace)
        if isinstance(faces, np.ndarray):
            if faces.ndim != 4 or faces.shape[0] != 6:
                raise ValueError(f"faces must be six images (6, N, N, C), got shape {faces.shape}")
            items = [faces[k] for k in range(6)]
        else:
            try:
                items = list(faces)  # type: ignore[arg-type]
            except TypeError:
                raise TypeError(f"faces must be a sequence of six images, got {type(faces).__name__}") from None
            if len(items) != 6:
                raise ValueError(f"faces must be six images (+x, -x, +y, -y, +z, -z), got {len(items)}")
        imgs = [_image(f"faces[{k}] ({CUBE_FACES[k]})", f, colorspace) for k, f in enumerate(items)]
        first = imgs[0].shape
        for k, img in enumerate(imgs):
            if img.shape[0] != img.shape[1]:
                raise ValueError(f"faces[{k}] ({CUBE_FACES[k]}) must be square, got shape {img.shape}")
            if img.shape != first:
                raise ValueError(f"faces must all have one shape, got {first} and {img.shape} (faces[{k}])")
        self.channels = first[2]
        self.size = first[0]
        self.pyramids = [_Pyramid(img, wrap_x=False) for img in imgs]


def _disk_coverage(h: int, w: int) -> np.ndarray:
    """1 where a sphere-map texel's centre lies inside the closed unit disk, else 0."""
    x = (np.arange(w) + 0.5) * (2.0 / w) - 1.0
    y = 1.0 - (np.arange(h) + 0.5) * (2.0 / h)
    return ((x[None, :] ** 2 + y[:, None] ** 2) <= 1.0).astype(np.float32)


class _SphereMapSource(_Source):
    def compiled(self) -> Tuple[Optional[str], List["_Pyramid"], Optional[np.ndarray]]:
        return "sphere", [self.pyramid], self.rotation

    def __init__(self, sphere_map: ArrayLike, eye_from_world: Optional[ArrayLike], colorspace: str = "linear") -> None:
        img = _image("sphere_map", sphere_map, colorspace)
        # A map one texel high or wide reads the same as that texel row (or column) doubled, under
        # GL's clamp to edge, nearest or linear: doubled, it is what render draws from the same map.
        img = np.repeat(np.repeat(img, 2 if img.shape[0] < 2 else 1, axis=0), 2 if img.shape[1] < 2 else 1, axis=1)
        h, w = img.shape[:2]
        self.channels = img.shape[2]
        self.rotation = _rotation(eye_from_world)
        self.pyramid = _Pyramid(img, wrap_x=False, coverage=_disk_coverage(h, w))


# ---------------------------------------------------------------------------
# Targets: which directions each output texel averages


Progress = Optional[Callable[[float], None]]


def _compiled(
    source: _Source, target: str, width: int, height: int, samples: int, rotation: Optional[np.ndarray],
    progress: "Progress" = None,
) -> np.ndarray:
    """``target`` ("sphere", "equirect" or "cube") made by the compiled resampler (rust/src/envmap/).

    A function source is called by it, a row's samples at a time
    (:meth:`_FunctionSource.read_contiguous`).
    """
    from . import _core

    if isinstance(source, _FunctionSource):
        return _core.envmap_resample(
            "function", [], target, width, height, samples, rotation, None, progress,
            function=(source.read_contiguous, source.channels),
        )
    kind, pyramids, source_rotation = source.compiled()
    if kind is None:  # pragma: no cover - every source kind is handled above
        raise TypeError(f"no compiled path for {type(source).__name__}")
    # ``progress`` is called while the work runs (every 20 ms at most, with
    # the share done); Ctrl-C stops it.
    images = [(p.image, p.coverage) for p in pyramids]
    levels = [p.compiled_levels() for p in pyramids]
    return _core.envmap_resample(
        kind, images, target, width, height, samples, rotation, source_rotation, progress, levels=levels
    )


def _done(progress: Progress) -> None:
    if progress is not None:
        progress(1.0)


def _sphere_map(
    source: _Source,
    size: int,
    samples: int,
    rotation: Optional[np.ndarray],
    progress: Progress = None,
) -> np.ndarray:
    out = _compiled(source, "sphere", size, size, samples, rotation, progress)
    _done(progress)
    return out


def equirect_directions(width: int, height: Optional[int] = None) -> NDArray[np.float64]:
    """Unit world directions of the pixel centres of an equirectangular panorama.

    Column ``j`` is longitude ``lon = 2 pi (j + 0.5) / width - pi``, row ``i``
    latitude ``lat = pi / 2 - pi (i + 0.5) / height``, and the direction is
    ``(cos lat sin lon, sin lat, -cos lat cos lon)``: the panorama's centre
    looks along ``-z``, a quarter of the way from the left edge is ``-x``,
    row 0 is straight up (``+y``).

    Parameters
    ----------
    width : int
    height : int, optional
        Default ``width // 2``.

    Returns
    -------
    ndarray, shape (height, width, 3)

    Examples
    --------
    >>> from spheremap import equirect_directions
    >>> d = equirect_directions(4, 2)
    >>> d[0, 2].round(3)  # upper row, right of centre: up, right and forward
    array([ 0.5  ,  0.707, -0.5  ])
    """
    width = _size("width", width, 1)
    height = width // 2 if height is None else _size("height", height, 1)
    lon = 2 * math.pi * (np.arange(width) + 0.5) / width - math.pi
    lat = math.pi / 2 - math.pi * (np.arange(height) + 0.5) / height
    lat, lon = np.meshgrid(lat, lon, indexing="ij")
    return np.stack([np.cos(lat) * np.sin(lon), np.sin(lat), -np.cos(lat) * np.cos(lon)], axis=-1)


def _equirect(
    source: _Source, width: int, height: int, samples: int, progress: Progress = None
) -> np.ndarray:
    out = _compiled(source, "equirect", width, height, samples, None, progress)
    _done(progress)
    return out


def cube_directions(size: int) -> NDArray[np.float64]:
    """Unit directions of the texel centres of the six faces of a cube map.

    Faces in OpenGL's order ``+x, -x, +y, -y, +z, -z``; in each, row ``i``
    and column ``j`` are the texel GL samples at ``s = (j + 0.5) / size``,
    ``t = (i + 0.5) / size`` when the face image is uploaded with its row 0
    first (how cube-map images are stored, top row first). For the side
    faces row 0 is the top (``+y``); the ``+y`` face's row 0 borders
    ``-z``, the ``-y`` face's borders ``+z``. Each face is seen as from
    inside the cube with ``s`` running as GL's table says, which for a
    right-handed world is mirrored left to right (GL kept RenderMan's
    left-handed cube-map convention).

    Parameters
    ----------
    size : int
        Texels along a face's side.

    Returns
    -------
    ndarray, shape (6, size, size, 3)

    Examples
    --------
    >>> from spheremap import cube_directions
    >>> d = cube_directions(2)
    >>> d[0, 0, 0] / d[0, 0, 0, 0]  # +x face, top-left texel: +x, up, toward +z
    array([1. , 0.5, 0.5])
    """
    size = _size("size", size, 1)
    c = (np.arange(size) + 0.5) * (2.0 / size) - 1.0
    tc, sc = np.meshgrid(c, c, indexing="ij")
    one = np.ones_like(sc)
    faces = [
        (one, -tc, -sc),
        (-one, -tc, sc),
        (sc, one, tc),
        (sc, -one, -tc),
        (sc, -tc, one),
        (-sc, -tc, -one),
    ]
    d = np.stack([np.stack(f, axis=-1) for f in faces])
    return d / np.linalg.norm(d, axis=-1, keepdims=True)


def _cube(source: _Source, size: int, samples: int, progress: Progress = None) -> np.ndarray:
    out = _compiled(source, "cube", size, size, samples, None, progress)
    _done(progress)
    return out


def _callback(progress: Any) -> Progress:
    if progress is not None and not callable(progress):
        raise TypeError(f"progress must be callable or None, got {type(progress).__name__}")
    return progress  # type: ignore[return-value]


# ---------------------------------------------------------------------------
# Public API


class Environment:
    """A distant environment: a colour for every world direction.

    Made from a function, an equirectangular panorama, the six faces of a
    cube map, or a sphere map; turned into any of them, filtered (module
    notes). Directions are in the world frame (``+y`` up, ``-z`` forward).

    Examples
    --------
    >>> import numpy as np
    >>> from spheremap import Environment
    >>> env = Environment.from_function(lambda d: 0.5 + 0.5 * d)
    >>> env.sphere_map(8).shape, env.equirect(16).shape, env.cube(4).shape
    ((8, 8, 3), (8, 16, 3), (6, 4, 4, 3))
    >>> env.sample([[0.0, 1.0, 0.0]]).round(3)  # straight up
    array([[0.5, 1. , 0.5]], dtype=float32)
    """

    def __init__(self, source: _Source, kind: str) -> None:
        if not isinstance(source, _Source):
            raise TypeError("use Environment.from_function, from_equirect, from_cube or from_sphere_map")
        self._source = source
        self.kind = kind

    def __repr__(self) -> str:
        return f"<Environment from {self.kind}, {self.channels} channels>"

    def _repr_png_(self) -> bytes:
        """The notebook preview: the 128x128 sphere map (eye along world -z, 2 samples), as PNG bytes.

        Values above 1 (HDR) are clipped, as an 8-bit PNG of them would be.
        """
        from .display import PREVIEW_SIZE, png_bytes

        return png_bytes(self.sphere_map(PREVIEW_SIZE, samples=2))

    @property
    def channels(self) -> int:
        """Colour channels: 3, or 4 when the source has alpha."""
        return self._source.channels

    @classmethod
    def from_function(cls, fn: DirectionFunction) -> "Environment":
        """An environment given by ``fn``, which maps (N, 3) unit directions to (N, 3) colours.

        ``fn`` is called on batches of directions (float64) and must return
        a real array of shape (N, 3) or (N, 4), finite; colours are usually
        in [0, 1]. Conversions (:meth:`sphere_map`, :meth:`equirect`,
        :meth:`cube`) evaluate it at every sample of their filter, as
        ``spheremap.reference`` does (module notes); for many views of one
        function, convert it to a panorama once and use that.
        """
        return cls(_FunctionSource(fn), "function")

    @classmethod
    def from_equirect(cls, panorama: ArrayLike, *, colorspace: str = "linear") -> "Environment":
        """An environment from an equirectangular (latitude-longitude) panorama.

        Any (H, W, 3|4) image; the usual aspect is 2:1. Layout: see
        :func:`equirect_directions`. ``colorspace`` is ``"linear"`` (values as stored, the default) or
        ``"srgb"`` (decoded to linear light first; module notes).
        """
        return cls(_EquirectSource(panorama, colorspace), "equirect")

    @classmethod
    def from_cube(cls, faces: Union[ArrayLike, Sequence[ArrayLike]], *, colorspace: str = "linear") -> "Environment":
        """An environment from the six faces of a cube map.

        ``faces`` is an array (6, N, N, C) or a sequence of six (N, N, C)
        images, in OpenGL's order ``+x, -x, +y, -y, +z, -z``, each oriented
        as GL samples it when uploaded row 0 first (:func:`cube_directions`
        gives the direction of every texel). ``colorspace`` is ``"linear"`` (values as stored, the default) or
        ``"srgb"`` (decoded to linear light first; module notes).
        """
        return cls(_CubeSource(faces, colorspace), "cube")

    @classmethod
    def from_sphere_map(
        cls, sphere_map: ArrayLike, *, eye_from_world: Optional[ArrayLike] = None, colorspace: str = "linear"
    ) -> "Environment":
        """An environment from a sphere map made for the eye frame ``eye_from_world``.

        Only texels whose centres lie inside the map's disk are read.
        ``colorspace`` is ``"linear"`` (values as stored, the default) or
        ``"srgb"`` (decoded to linear light first; module notes).
        """
        return cls(_SphereMapSource(sphere_map, eye_from_world, colorspace), "sphere map")

    def sample(self, directions: ArrayLike) -> NDArray[np.float32]:
        """Colours of world directions (..., 3), read at the source's finest level.

        Directions need not be unit length; a zero vector reads ``-z``.
        """
        d = _arrays.as_real_array("directions", directions)
        _arrays.check_trailing("directions", d, 3)
        flat = _unit_rows(d.reshape(-1, 3))
        flat[~(flat != 0).any(axis=1)] = (0.0, 0.0, -1.0)
        if not np.isfinite(flat).all():
            raise ValueError("directions has a NaN or infinite component")
        return self._source.read_many(flat, 0.0).reshape(d.shape[:-1] + (self.channels,))

    def view(
        self, projection: ArrayLike, size: Union[int, Sequence[int]], *, eye_from_world: Optional[ArrayLike] = None
    ) -> NDArray[np.uint8]:
        """The environment as a camera sees it: the picture behind every object.

        Each pixel shows the environment in the direction of the eye ray
        through its centre, averaged over the pixel's angular size (read
        from the matching mip level), clipped to [0, 1] and rounded to
        uint8, as ``spheremap.render`` draws its pictures.

        Parameters
        ----------
        projection : array_like, shape (4, 4)
            The camera's eye-to-clip matrix (numpy convention), as passed
            to ``spheremap.render``.
        size : int or (width, height)
        eye_from_world : array_like, shape (3, 3) or (4, 4), optional
            The camera's rotation (a view matrix; only its 3x3 part is
            used); default identity.

        Returns
        -------
        ndarray of uint8, shape (height, width, 3), row 0 at the top

        Examples
        --------
        >>> import numpy as np
        >>> from spheremap import Environment
        >>> env = Environment.from_function(lambda d: 0.5 + 0.5 * d)
        >>> ortho = np.diag([1.0, 1.0, -1.0, 1.0])  # every ray along -z
        >>> env.view(ortho, (4, 2))[0, 0].tolist()  # (0.5, 0.5, 0) in 0..255
        [128, 128, 0]
        """
        width, height = _arrays.image_size(size)
        pr = _arrays.matrix("projection", projection)
        rotation = _rotation(eye_from_world)
        try:
            inverse = np.linalg.inv(pr)
        except np.linalg.LinAlgError:
            raise ValueError("projection must be invertible") from None
        from . import _core

        # The rays made, normalised and turned in one compiled pass (no BLAS
        # product, whose spinning threads slowed the next stage of a frame).
        d, spacing = _core.envmap_pixel_directions(inverse, width, height, rotation)
        values = self._source.read_many(d, spacing)
        picture = np.clip(values[:, :3], 0.0, 1.0) * 255.0 + 0.5
        return picture.astype(np.uint8).reshape(height, width, 3)

    def sphere_map(
        self,
        size: int = 512,
        *,
        eye_from_world: Optional[ArrayLike] = None,
        samples: int = 4,
        progress: Optional[Callable[[float], None]] = None,
    ) -> NDArray[np.float32]:
        """The sphere map of this environment seen from the eye frame ``eye_from_world``.

        Parameters
        ----------
        size : int
            Side of the square map, 2..16384.
        eye_from_world : array_like, shape (3, 3) or (4, 4), optional
            Rotation from world to eye directions (a view matrix; only its
            3x3 part is used). Default: identity (the eye looks along
            world ``-z``).
        samples : int, 1..16
            Samples per texel side in the map's interior (``samples**2`` a
            texel), more along the radius toward the rim (module notes).
        progress : callable, optional
            Called now and then with the share of the work done, 0..1
            (ending with 1), e.g. to drive a progress bar.

        Returns
        -------
        ndarray of float32, shape (size, size, C)
            Row 0 is ``t = 1``. Texels outside the disk hold the rim colour
            of their radius.

        Notes
        -----
        A panorama's maps of views that differ by a turn about world
        ``y`` (an orbit's) share their sample coordinates: from the
        second map of such views on, for maps of up to 512x512 at 4
        samples (or 600x600 at 3), the coordinates are kept (58 MB at
        512x512 and 4 samples, 33 MB at 3) and each further map only
        reads the panorama, about half the time of a first map. Each map
        is the same, to the bit, whatever was made before it.
        """
        size = _size("size", size)
        return _sphere_map(self._source, size, _samples(samples), _rotation(eye_from_world), _callback(progress))

    def equirect(
        self,
        size: Union[int, Tuple[int, int]] = 1024,
        *,
        samples: int = 3,
        progress: Optional[Callable[[float], None]] = None,
    ) -> NDArray[np.float32]:
        """The environment as an equirectangular panorama.

        Parameters
        ----------
        size : int or (width, height)
            An int is the width, with height ``width // 2``.
        samples : int, 1..16
            Samples per pixel side (fewer in longitude toward the poles, where
            pixels are narrow), each read at the source's matching mip level.
        progress : callable, optional
            As for :meth:`sphere_map`.

        Returns
        -------
        ndarray of float32, shape (height, width, C)
            Layout as :func:`equirect_directions`.
        """
        if isinstance(size, (tuple, list)):
            if len(size) != 2:
                raise ValueError(f"size must be a width or (width, height), got {size!r}")
            width, height = _size("width", size[0]), _size("height", size[1], 1)
        else:
            width = _size("size", size)
            height = width // 2
        return _equirect(self._source, width, height, _samples(samples), _callback(progress))

    def cube(
        self, size: int = 256, *, samples: int = 3, progress: Optional[Callable[[float], None]] = None
    ) -> NDArray[np.float32]:
        """The environment as the six faces of a cube map, (6, size, size, C).

        Face order and orientation as :func:`cube_directions`; each texel
        averages ``samples**2`` points of its face, weighted by solid angle.
        ``progress`` as for :meth:`sphere_map`.
        """
        return _cube(self._source, _size("size", size, 1), _samples(samples), _callback(progress))


def sphere_map_from_function(
    fn: DirectionFunction,
    size: int = 512,
    *,
    eye_from_world: Optional[ArrayLike] = None,
    samples: int = 4,
) -> NDArray[np.float32]:
    """A sphere map of an environment given as a function of directions.

    Parameters
    ----------
    fn : callable
        Maps an (N, 3) float64 array of unit world directions to an (N, 3)
        (or (N, 4)) array of colours, usually in [0, 1]. Called on batches.
    size : int
        Side of the square map, 2..16384.
    eye_from_world : array_like, shape (3, 3) or (4, 4), optional
        Rotation from world to eye directions; default identity.
    samples : int, 1..16
        Samples per texel side in the map's interior; more along the radius
        toward the rim, where a texel covers a long sliver of directions.

    Returns
    -------
    ndarray of float32, shape (size, size, C)
        Row 0 is ``t = 1``; texels outside the disk hold the rim colour of
        their radius (module notes).

    Examples
    --------
    >>> import numpy as np
    >>> from spheremap import sphere_map_from_function
    >>> m = sphere_map_from_function(lambda d: 0.5 + 0.5 * d, size=64)
    >>> m.shape, m.dtype
    ((64, 64, 3), dtype('float32'))
    >>> m[32, 32].round(2)  # centre of the map: the eye's +z, behind the viewer
    array([0.52, 0.48, 1.  ], dtype=float32)
    """
    return Environment.from_function(fn).sphere_map(size, eye_from_world=eye_from_world, samples=samples)


def sphere_map_from_equirect(
    panorama: ArrayLike,
    size: int = 512,
    *,
    eye_from_world: Optional[ArrayLike] = None,
    samples: int = 4,
    colorspace: str = "linear",
) -> NDArray[np.float32]:
    """A sphere map from an equirectangular (latitude-longitude) panorama.

    Parameters
    ----------
    panorama : array_like, shape (H, W, 3) or (H, W, 4)
        uint8, uint16 or float; layout as :func:`equirect_directions` (centre
        column looks along world ``-z``, row 0 straight up).
    size, eye_from_world, samples
        As for :func:`sphere_map_from_function`. Each sample reads the
        panorama's mip level whose pixels match the sample spacing.
    colorspace : {"linear", "srgb"}
        How to read the input: values as stored (the default), or
        sRGB-encoded, decoded to linear light before filtering; the result
        is then linear light (module notes).

    Returns
    -------
    ndarray of float32, shape (size, size, C)

    Examples
    --------
    >>> import numpy as np
    >>> from spheremap import sphere_map_from_equirect
    >>> pano = np.zeros((32, 64, 3), np.uint8); pano[:16] = 255  # white sky, black ground
    >>> m = sphere_map_from_equirect(pano, size=32)
    >>> m[2, 16].round(2), m[29, 16].round(2)  # top of the map: up; bottom: down
    (array([1., 1., 1.], dtype=float32), array([0., 0., 0.], dtype=float32))
    """
    return Environment.from_equirect(panorama, colorspace=colorspace).sphere_map(size, eye_from_world=eye_from_world, samples=samples)


def sphere_map_from_cube(
    faces: Union[ArrayLike, Sequence[ArrayLike]],
    size: int = 512,
    *,
    eye_from_world: Optional[ArrayLike] = None,
    samples: int = 4,
    colorspace: str = "linear",
) -> NDArray[np.float32]:
    """A sphere map from the six faces of a cube map.

    Parameters
    ----------
    faces : array_like (6, N, N, C), or a sequence of six (N, N, C) images
        In OpenGL's order ``+x, -x, +y, -y, +z, -z`` (``CUBE_FACES``), each
        as GL samples it when uploaded row 0 first: side faces have ``+y``
        at row 0; see :func:`cube_directions` for every texel's direction.
    size, eye_from_world, samples
        As for :func:`sphere_map_from_function`.
    colorspace : {"linear", "srgb"}
        How to read the input: values as stored (the default), or
        sRGB-encoded, decoded to linear light before filtering; the result
        is then linear light (module notes).

    Returns
    -------
    ndarray of float32, shape (size, size, C)

    Examples
    --------
    >>> import numpy as np
    >>> from spheremap import sphere_map_from_cube
    >>> faces = np.zeros((6, 8, 8, 3), np.uint8)
    >>> faces[4] = (0, 0, 255)  # +z blue: behind the viewer, the map's centre
    >>> sphere_map_from_cube(faces, size=16)[8, 8]
    array([0., 0., 1.], dtype=float32)
    """
    return Environment.from_cube(faces, colorspace=colorspace).sphere_map(size, eye_from_world=eye_from_world, samples=samples)


def equirect_from_sphere_map(
    sphere_map: ArrayLike,
    size: Union[int, Tuple[int, int]] = 1024,
    *,
    eye_from_world: Optional[ArrayLike] = None,
    samples: int = 3,
    colorspace: str = "linear",
) -> NDArray[np.float32]:
    """An equirectangular panorama of a sphere map, for viewing it.

    Parameters
    ----------
    sphere_map : array_like, shape (H, W, 3) or (H, W, 4)
        Row 0 is ``t = 1``. Only texels whose centres lie inside the disk
        are read (bilinear weights renormalised over them, as
        ``spheremap.render`` does).
    size : int or (width, height)
        An int is the width, with height ``width // 2``.
    eye_from_world : array_like, optional
        The eye frame the sphere map was made for; default identity.
    samples : int, 1..16
        Samples per output pixel side.
    colorspace : {"linear", "srgb"}
        How to read the input: values as stored (the default), or
        sRGB-encoded, decoded to linear light before filtering; the result
        is then linear light (module notes).

    Returns
    -------
    ndarray of float32, shape (height, width, C)
        The directions behind the object (around world ``-z``, the middle
        of the panorama) come from the map's thin rim and are blurred
        accordingly.

    Examples
    --------
    >>> import numpy as np
    >>> from spheremap import equirect_from_sphere_map, sphere_map_from_function
    >>> m = sphere_map_from_function(lambda d: 0.5 + 0.5 * d, size=64)
    >>> pano = equirect_from_sphere_map(m, size=32)
    >>> pano.shape, round(float(pano[0, :, 1].min()), 2)  # the top row looks up: green 1
    ((16, 32, 3), 0.99)
    """
    return Environment.from_sphere_map(sphere_map, eye_from_world=eye_from_world, colorspace=colorspace).equirect(size, samples=samples)
