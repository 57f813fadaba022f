"""Rendering sphere-mapped triangle meshes on the CPU.

The rasterizer lives in the compiled core (``rust/src/raster/``); this
module checks and converts the arguments and documents the contract.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Optional, Sequence, Tuple, Union

import numpy as np
from numpy.typing import ArrayLike, NDArray

from . import _arrays, _core
from .envmap import Environment
from .precision import choose_precision
from .prepared import PreparedMesh, Texture

# envmap.py reads a picture's size through this name.
_size = _arrays.image_size

__all__ = ["render", "Material"]

# The names and limits are the core's (one source: rust/src/python/info.rs exports them).
MODES = _core.MODES
#: The longest a refined edge is on screen with ``refine="auto"``, in pixels
#: (chosen by measurement: BENCHMARKS.md, "Curved refinement").
AUTO_EDGE_PIXELS = 4.0
#: The most pieces refinement cuts an edge into.
MAX_REFINE_LEVEL = _core.MAX_REFINE_LEVEL
FILTERS = _core.FILTERS
#: The largest ``max_anisotropy`` (taps along a footprint) ``render`` takes.
MAX_ANISOTROPY = 64


@dataclass(frozen=True)
class Material:
    """A simple material mixed with the reflection.

    The colour of a pixel is
    ``reflectivity * reflection + (1 - reflectivity) * color * diffuse``,
    with ``diffuse = ambient + (1 - ambient) * max(0, n . light)`` for the
    unit eye-space normal ``n``: per vertex and interpolated in mode
    ``"vertex"`` (as GL lighting does), per pixel in mode ``"pixel"``.

    Parameters
    ----------
    color : (r, g, b), each in [0, 1]
        Base colour.
    reflectivity : float in [0, 1]
        Share of the sphere-mapped reflection.
    light : (x, y, z)
        Direction towards the light, in eye space (need not be unit length).
    ambient : float in [0, 1]
        Light that reaches every surface.
    """

    color: Tuple[float, float, float] = (1.0, 1.0, 1.0)
    reflectivity: float = 0.5
    light: Tuple[float, float, float] = (0.0, 0.0, 1.0)
    ambient: float = 0.2

    def _struct(self) -> "_core.Material":
        """The core's struct of the same fields, each checked finite (the ranges are the render's)."""
        color = tuple(float(c) for c in self.color)
        light = tuple(float(c) for c in self.light)
        if len(color) != 3 or len(light) != 3:
            raise ValueError("material color and light must have three components")
        reflectivity, ambient = float(self.reflectivity), float(self.ambient)
        if not all(np.isfinite(color + light + (reflectivity, ambient))):
            raise ValueError("material parameters must be finite")
        return _core.Material(color=color, reflectivity=reflectivity, light=light, ambient=ambient)


def _background(b: Any, width: int, height: int) -> Union[str, np.ndarray, Tuple[int, int, int]]:
    """'environment', an (height, width, 3) uint8 picture, or an (r, g, b) colour in 0..255."""
    if isinstance(b, str):
        if b != "environment":
            raise ValueError(f"background must be (r, g, b) in 0..255, an image or 'environment', got {b!r}")
        return b
    if isinstance(b, np.ndarray) and b.ndim == 3:
        if b.shape != (height, width, 3) or b.dtype != np.uint8:
            raise ValueError(
                f"background as an image must be uint8 of shape ({height}, {width}, 3) (the picture's), "
                f"got {b.dtype} {b.shape}"
            )
        return b
    if type(b) is tuple and len(b) == 3 and all(type(c) is int and 0 <= c <= 255 for c in b):
        return b  # the usual (r, g, b) of ints, as colour255 would return it
    return _arrays.colour255("background", b)


#: ``precision="auto"``'s choice per (map size, instruction set), which is all
#: it depends on: making it anew (with its sentence of reasons) was a sixth
#: of the wrapper's own time per call.
_AUTO_PRECISION: dict[tuple[int, str], str] = {}


def _auto_precision(map_size: int) -> str:
    key = (map_size, _core.isa())
    choice = _AUTO_PRECISION.get(key)
    if choice is None:
        if len(_AUTO_PRECISION) >= 64:
            _AUTO_PRECISION.clear()
        choice = _AUTO_PRECISION[key] = choose_precision(map_size).precision
    return choice


def _refined(
    refine: Any, v: np.ndarray, n: np.ndarray, t: np.ndarray, mv: np.ndarray, pr: np.ndarray, width: int, height: int
) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The mesh render draws for its ``refine`` option."""
    if refine is None:
        return v, n, t
    if isinstance(refine, str):
        if refine != "auto":
            raise ValueError(f"refine must be None, 'auto' or an integer level, got {refine!r}")
        result = _core.refine(
            v, n, t, max_edge_pixels=AUTO_EDGE_PIXELS, modelview=mv, projection=pr, width=width, height=height
        )
    else:
        if isinstance(refine, (bool, np.bool_)):
            raise TypeError("refine must be None, 'auto' or an integer level, got a bool")
        try:
            level = _arrays.index("refine", refine)
        except TypeError:
            raise TypeError(f"refine must be None, 'auto' or an integer level, got {type(refine).__name__}") from None
        if not 1 <= level <= MAX_REFINE_LEVEL:
            raise ValueError(f"refine level must be in 1..{MAX_REFINE_LEVEL}, got {level}")
        result = _core.refine(v, n, t, level=level)
    return (v, n, t) if result is None else result


def render(
    vertices: Union[ArrayLike, PreparedMesh],
    normals: Union[None, ArrayLike, Texture] = None,
    triangles: Optional[ArrayLike] = None,
    envmap: Union[None, ArrayLike, Texture] = None,
    *,
    modelview: ArrayLike,
    projection: ArrayLike,
    size: Union[int, Sequence[int]],
    mode: str = "vertex",
    filter: str = "bilinear",
    background: Union[str, Sequence[float], ArrayLike] = (0, 0, 0),
    cull: bool = False,
    supersample: int = 1,
    material: Optional[Material] = None,
    return_depth: bool = False,
    mapping: str = "sphere",
    precision: str = "auto",
    refine: Union[None, str, int] = None,
    out: Union[None, NDArray[np.uint8], Tuple[NDArray[np.uint8], NDArray[np.float32]]] = None,
    max_anisotropy: int = 16,
) -> Union[NDArray[np.uint8], Tuple[NDArray[np.uint8], NDArray[np.float32]]]:
    """Render a sphere-mapped triangle mesh into an RGB image.

    ``render(vertices, normals, triangles, envmap, ...)`` draws from plain
    arrays; ``render(mesh, envmap, ...)`` from a :class:`PreparedMesh`, and
    ``envmap`` may be a :class:`Texture` either way: both are converted and
    checked once, when made, which is what the frames of an animation want.

    The scene is drawn as fixed-function OpenGL draws it with
    ``glTexGen(GL_SPHERE_MAP)``, ``GL_REPLACE``, ``GL_CLAMP_TO_EDGE``, depth
    test ``GL_LESS`` against a buffer cleared to 1 and the viewport covering
    the image: pixel centres at half-integers, depth range [0, 1], triangles
    clipped against the near plane in homogeneous space, fixed-point edge
    functions with 8 sub-pixel bits and a fill rule under which two
    triangles sharing an edge never both cover a pixel and never both miss
    it, and perspective-correct interpolation.

    Parameters
    ----------
    vertices, normals : array_like, shape (N, 3); or a PreparedMesh and the envmap
        Object-space positions and normals (any real dtype; used as
        float32). Normals need not be unit length. A vertex with a NaN or
        infinite coordinate in its position or normal drops the triangles
        that use it, and no others.
    triangles : array_like of int, shape (M, 3)
        Vertex indices. Negative or out-of-range indices raise IndexError
        naming the triangle.
    envmap : array_like, shape (H, W, 3) or (H, W, 4), or Texture
        The sphere map, uint8 or float in [0, 1], row 0 at the top (t = 1).
        A fourth channel is ignored. Only texels whose centres lie inside
        the map's disk are ever used (see Notes). A float map with values
        outside [0, 1] (0..255 data, or HDR) and a 2:1 panorama are refused
        with the fix in the message.
    modelview : array_like, shape (4, 4)
        Object to eye space in numpy's convention (column vectors,
        ``eye = M @ [x, y, z, 1]``); affine with an invertible upper 3x3.
        Normals go through its inverse transpose and are renormalised
        (``GL_NORMALIZE``).
    projection : array_like, shape (4, 4)
        Eye to clip space, as ``glFrustum``/``gluPerspective`` (or
        ``glOrtho``) build it, same convention: make it with
        :func:`spheremap.camera.frustum` or :func:`spheremap.camera.ortho`,
        or from a :class:`spheremap.Camera` as
        ``camera.projection_matrix(width / height)`` (with
        ``camera.view_matrix()``, or :func:`spheremap.camera.look_at`, as the
        modelview's view part). Clip coordinates are
        homogeneous, so a projection times a positive factor, however small
        or large, draws the same image (exactly the same for a power of two:
        the matrix is brought to entries near 1 by one before use).
    size : (width, height) or int
        Image size in pixels (an int means a square image).
    mode : {"vertex", "pixel"}
        ``"vertex"``: texture coordinates generated per vertex and
        interpolated, as GL does. ``"pixel"``: the reflection computed for
        every pixel from the interpolated eye-space position and normal
        (the unit vertex normals, interpolated perspective-correctly), which
        removes the smearing of per-vertex interpolation at silhouettes.
    filter : {"bilinear", "nearest", "trilinear", "anisotropic"}
        ``GL_LINEAR`` or ``GL_NEAREST`` sampling, with GL's texel centres;
        or the map's mip pyramid (made once per :class:`Texture` and kept):
        ``"trilinear"`` is ``GL_LINEAR_MIPMAP_LINEAR`` with each pixel's
        level of detail from its footprint on the map, ``"anisotropic"``
        up to ``max_anisotropy`` trilinear taps along the footprint's long
        axis, its level from the short one. Footprints come from the
        screen-space derivatives of the interpolated (s, t) in mode
        vertex and from ray differentials in mode pixel
        (docs/rendering.md, which states each filter's measured bound
        against a box-filtered truth). Mode pixel's fake mappings are
        sampled bilinearly whatever the filter.
    background : (r, g, b) in 0..255, "environment", or an image
        What pixels no triangle covers show: a colour; ``"environment"``,
        the world the sphere map holds, in the direction of each pixel's
        eye ray (as a viewer draws the world behind a mirror object; what
        lies ahead of the camera comes from the map's rim, which has the
        least resolution, so it is blurred; ``Scene.render`` draws it from
        the world-fixed environment instead); or an (height, width, 3)
        uint8 picture. Partly covered pixels blend with it. A colour of
        floats all in [0, 1] other than black is refused (it would be
        nearly black in 0..255).
    cull : bool
        Drop back faces (clockwise in window coordinates, GL's default
        front face being counter-clockwise).
    supersample : int in 1..16
        Render ``supersample`` x ``supersample`` samples per pixel and
        average them (antialiasing).
    material : Material, optional
        Mix a base colour and a diffuse term from one directional light with
        the reflection. Default: the texture replaces the colour.
    return_depth : bool
        Also return the depth buffer.
    mapping : {"sphere", "normal", "matcap"}
        ``"sphere"``: GL_SPHERE_MAP. ``"normal"`` and ``"matcap"``: the
        cheaper lookups it is compared with (:mod:`spheremap.fakes`, which
        states their measured error), from the eye-space normal per vertex
        or per pixel as ``mode`` says.
    precision : {"auto", "exact", "fast", "approx"}
        The sphere-map kernel's precision mode, per vertex or per pixel
        (:func:`spheremap.sphere_texcoords` states each one's bound).
        ``"auto"`` (default): the cheapest mode whose bound stays within
        1/256 texel of ``envmap``'s larger side, as
        :func:`spheremap.choose_precision` chooses it.
    refine : None, "auto" or int in 1..64
        Draw the mesh's curved refinement (:func:`spheremap.refine`, PN
        triangles) instead of its flat triangles. ``"auto"`` cuts each edge
        into pieces of at most ``AUTO_EDGE_PIXELS`` pixels on screen
        (edges the frame cannot show stay whole, and a mesh finer than that
        is drawn as it is); an int cuts every edge into that many pieces.
        Default None: the mesh as given, so that ``mode="vertex"`` stays
        GL's picture.
    out : ndarray, or (ndarray, ndarray) with ``return_depth``, optional
        Where to write the image (uint8, shape (height, width, 3)) and the
        depth (float32, (height, width)) instead of new arrays: C-contiguous,
        aligned, writeable, sharing no memory with an input (``ValueError``
        otherwise, naming the rule). They are returned.

    max_anisotropy : int in 1..64
        With ``filter="anisotropic"``: the most trilinear taps one pixel
        takes along its footprint (GL's ``GL_TEXTURE_MAX_ANISOTROPY``);
        1 is trilinear.

    Returns
    -------
    image : ndarray of uint8, shape (height, width, 3)
        Row 0 is the top of the image.
    depth : ndarray of float32, shape (height, width)
        Only with ``return_depth``: window depth in [0, 1], 1 where nothing
        was drawn, row 0 at the top; with supersampling the nearest depth
        among each pixel's samples.

    Raises
    ------
    IndexError
        A triangle names a vertex that does not exist (the message names
        the triangle).
    ValueError
        Wrong shapes, an empty or NaN map, a zero size or one beyond 16384
        samples a side (``size`` times ``supersample``) or 2**26 samples in
        all, a matrix that is not 4x4 or not finite, a singular or
        non-affine modelview, an unknown mode or filter, material values out
        of range.
    TypeError
        Non-integer triangles, a map of another dtype, a material that is
        not a :class:`Material`.
    MemoryError
        The frame, the bins or the vertex buffers could not be allocated
        (the message says which and how many bytes); nothing is drawn and
        the process goes on.
    KeyboardInterrupt
        Ctrl-C (or any signal handler that raises) during a large render,
        on Python's main thread: the render stops within a few tens of
        milliseconds.

    Notes
    -----
    Near the rim of the map, GL's bilinear filter blends in texels from
    outside the map's disk, which hold no reflection. Here bilinear weights
    are renormalised over the texels inside the disk, and nearest picks the
    nearest inside texel; deep inside the disk both are exactly GL's.

    With ``mode="vertex"`` the result agrees with Mesa's llvmpipe drawing
    the same scene (the tests measure coverage and PSNR on several scenes).

    Examples
    --------
    >>> import numpy as np
    >>> from spheremap import render
    >>> verts = np.array([[-1, -1, 0], [1, -1, 0], [1, 1, 0], [-1, 1, 0]], np.float32)
    >>> norms = np.tile(np.float32([0, 0, 1]), (4, 1))
    >>> tris = np.array([[0, 1, 2], [0, 2, 3]])
    >>> env = np.zeros((8, 8, 3), np.uint8); env[...] = (200, 100, 50)
    >>> from spheremap.camera import frustum, look_at
    >>> mv = look_at(eye=[0, 0, 3], target=[0, 0, 0])  # gluLookAt: the quad 3 units ahead
    >>> proj = frustum(-1, 1, -1, 1, 1.0, 10.0)  # glFrustum; or Camera(...).projection_matrix(aspect)
    >>> image, depth = render(verts, norms, tris, env, modelview=mv, projection=proj,
    ...                       size=(16, 16), return_depth=True)
    >>> image.shape, image.dtype
    ((16, 16, 3), dtype('uint8'))
    >>> image[8, 8].tolist(), image[0, 0].tolist()  # the quad covers the middle third
    ([200, 100, 50], [0, 0, 0])
    >>> bool(depth[8, 8] < 1.0), float(depth[0, 0])
    (True, 1.0)
    """
    if not isinstance(mode, str) or mode not in MODES:
        raise ValueError(f"mode must be one of 'vertex', 'pixel', got {mode!r}")
    if not isinstance(filter, str) or filter not in FILTERS:
        raise ValueError(f"filter must be one of {', '.join(map(repr, FILTERS))}, got {filter!r}")
    if isinstance(max_anisotropy, (bool, np.bool_)):
        raise TypeError("max_anisotropy must be an integer in 1..64, got a bool")
    aniso = _arrays.index("max_anisotropy", max_anisotropy)
    if not 1 <= aniso <= MAX_ANISOTROPY:
        raise ValueError(f"max_anisotropy must be in 1..{MAX_ANISOTROPY}, got {aniso}")
    width, height = _arrays.image_size(size)
    prepared: Optional[PreparedMesh] = None
    if isinstance(vertices, PreparedMesh):
        if triangles is not None or (normals is not None and envmap is not None):
            raise TypeError("with a PreparedMesh, call render(mesh, envmap, ...): the mesh holds its normals and triangles")
        prepared, envmap = vertices, (envmap if normals is None else normals)
        if envmap is None:
            raise TypeError("render(mesh, envmap, ...) needs the envmap")
    elif normals is None or triangles is None or envmap is None:
        raise TypeError("render needs vertices, normals, triangles and envmap (or a PreparedMesh and the envmap)")
    if isinstance(envmap, Texture):
        texture: Optional[Texture] = envmap
        env: Union[np.ndarray, Any] = envmap._core
        map_size = envmap.size
    else:
        texture = None
        env = _arrays.sphere_map("envmap", envmap)
        map_size = max(env.shape[0], env.shape[1])
    mv = _arrays.matrix("modelview", modelview)
    pr = _arrays.matrix("projection", projection)
    bg = _background(background, width, height)
    k = _arrays.index("supersample", supersample)
    if not 1 <= k <= _core.MAX_SUPERSAMPLE:
        raise ValueError(f"supersample must be in 1..{_core.MAX_SUPERSAMPLE}, got {k}")
    if material is not None and not isinstance(material, Material):
        raise TypeError(f"material must be a spheremap.Material, got {type(material).__name__}")
    core_material = None if material is None else material._struct()
    if not isinstance(mapping, str) or mapping not in _core.MAPPINGS:
        raise ValueError(f"mapping must be one of 'sphere', 'normal', 'matcap', got {mapping!r}")
    if precision == "auto":
        precision = _auto_precision(map_size)
    precision = _arrays.check_precision(precision)
    image_out, depth_out = _outputs(out, bool(return_depth), width, height)
    if prepared is not None and refine is None:
        v: Any = prepared._core
        n: Any = None
        t: Any = None
    else:
        if prepared is not None:
            v, n, t = prepared.arrays()
        else:
            v, n, t = _arrays.mesh_arrays(vertices, normals, triangles)
        v, n, t = _refined(refine, v, n, t, mv, pr, width, height)

    colour: Tuple[int, int, int] = (0, 0, 0)
    behind = None
    if isinstance(bg, tuple):
        colour = bg
    elif isinstance(bg, str):
        behind = Environment.from_sphere_map(env if texture is None else texture.image).view(pr, (width, height))
    else:
        behind = np.ascontiguousarray(bg)
    # The picture behind is blended in by the rasterizer, where nothing
    # covers a sample: one pass, as drawing over a colour.
    options = _core.RenderOptions(
        modelview=mv, projection=pr, width=width, height=height, mode=mode, filter=filter, background=colour,
        cull=bool(cull), supersample=k, material=core_material, return_depth=bool(return_depth), mapping=mapping,
        precision=precision, max_anisotropy=aniso,
    )
    image, depth = _core.render(v, n, t, env, options, out=image_out, depth_out=depth_out, behind=behind)
    if image_out is not None:
        image = image_out
    if depth_out is not None:
        depth = depth_out
    assert image is not None
    if return_depth:
        assert depth is not None
        return image, depth
    return image


def _outputs(out: Any, return_depth: bool, width: int, height: int) -> Tuple[Optional[np.ndarray], Optional[np.ndarray]]:
    """``out`` as (image, depth) arrays, shapes and dtypes checked (the rest is checked in the core)."""
    if out is None:
        return None, None
    if return_depth:
        if not (isinstance(out, tuple) and len(out) == 2):
            raise TypeError("out must be a tuple (image, depth) with return_depth=True")
        image, depth = out
    else:
        if isinstance(out, tuple):
            raise TypeError("out must be one image array (a tuple (image, depth) only with return_depth=True)")
        image, depth = out, None
    for name, a, shape, dtype in (("out", image, (height, width, 3), np.uint8),
                                  ("depth out", depth, (height, width), np.float32)):
        if a is None:
            continue
        if not isinstance(a, np.ndarray):
            raise TypeError(f"{name} must be a numpy array, got {type(a).__name__}")
        if a.dtype != dtype or a.shape != shape:
            raise ValueError(f"{name} must be {np.dtype(dtype).name} of shape {shape}, got {a.dtype} {a.shape}")
    return image, depth
