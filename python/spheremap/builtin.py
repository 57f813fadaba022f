"""Built-in content made from formulas: a default environment, meshes, a scene.

Nothing here is read from a file or downloaded. The environment is a
function of direction (:func:`default_sky`), turned into sphere maps by the
filtered conversion of :mod:`spheremap.envmap` and cached per size and view;
the meshes are parametric surfaces with exact unit normals, triangles
counter-clockwise seen from outside (GL's front faces), closed, every edge
shared by exactly two triangles.
"""

from __future__ import annotations

import math
from collections import OrderedDict
from typing import Optional

import numpy as np
from numpy.typing import ArrayLike, NDArray

from . import _arrays
from .envmap import Environment, _rotation
from .scene import Camera, Mesh, Scene, Transform

__all__ = [
    "default_sky",
    "default_sky_environment",
    "default_environment",
    "sphere_mesh",
    "torus_mesh",
    "knot_mesh",
    "default_scene",
    "SUN_DIRECTION",
]

#: Unit world direction towards the sun of :func:`default_sky`: up, to the
#: right of and behind a viewer looking along -z, so that it appears in the
#: reflections of objects in front of that viewer.
SUN_DIRECTION = tuple(np.array([0.45, 0.55, 0.7]) / np.linalg.norm([0.45, 0.55, 0.7]))

_ZENITH = np.array([0.16, 0.33, 0.72])
_HORIZON = np.array([0.78, 0.86, 0.95])
_HAZE = np.array([0.70, 0.74, 0.78])
_SUN = np.array([1.0, 0.96, 0.86])
_TILE_LIGHT = np.array([0.86, 0.83, 0.76])
_TILE_DARK = np.array([0.20, 0.23, 0.27])
_SUN_RADIUS = math.radians(2.5)


def default_sky(directions: ArrayLike) -> NDArray[np.float64]:
    """Colour of the built-in environment in world directions (..., 3), in [0, 1].

    A sky fading from deep blue at the zenith to pale at the horizon, a
    small sun (:data:`SUN_DIRECTION`, 2.5 degrees across in radius) with a
    glow, and below the horizon a checkered floor of unit tiles one unit
    under the viewer, fading into haze with distance. ``+y`` is up.

    Examples
    --------
    >>> from spheremap import default_sky, SUN_DIRECTION
    >>> default_sky([[0.0, 1.0, 0.0], SUN_DIRECTION]).round(2)  # zenith, sun
    array([[0.16, 0.33, 0.72],
           [1.  , 0.96, 0.86]])
    """
    d = np.asarray(directions, dtype=np.float64)
    if d.ndim < 1 or d.shape[-1] != 3:
        raise ValueError(f"directions must have shape (..., 3), got shape {d.shape}")
    lead = d.shape[:-1]
    # Whole-array arithmetic on contiguous columns: masked (N, 3) indexing
    # measured 1.5 times slower than computing both branches everywhere.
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
    chord = np.sqrt(np.maximum(2.0 - 2.0 * (x * sx + y * sy + z * sz), 0.0))
    glow = np.minimum(0.6 * np.exp(-chord / 0.12) + (chord < 2 * math.sin(_SUN_RADIUS / 2)), 1.0)

    out = np.empty((x.shape[0], 3))
    for k in range(3):
        floor = np.where(light, _TILE_LIGHT[k], _TILE_DARK[k])
        colour = np.where(y >= 0, _HORIZON[k] + (_ZENITH[k] - _HORIZON[k]) * up, floor + (_HAZE[k] - floor) * fog)
        out[:, k] = colour + (_SUN[k] - colour) * glow
    return np.clip(out, 0.0, 1.0).reshape(lead + (3,))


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


def _default_environment(size: int, rotation: Optional[bytes], samples: int) -> np.ndarray:
    key = (size, rotation, samples)
    if key in _MAPS:
        _MAPS.move_to_end(key)
        return _MAPS[key]
    eye_from_world = None if rotation is None else np.frombuffer(rotation).reshape(3, 3)
    image = _sky().sphere_map(size, eye_from_world=eye_from_world, samples=samples)
    image.flags.writeable = False
    _MAPS[key] = image
    while len(_MAPS) > _KEEP:
        _MAPS.popitem(last=False)
    return image


def default_environment(
    size: int = 512, *, eye_from_world: Optional[ArrayLike] = None, samples: int = 3
) -> NDArray[np.float32]:
    """The built-in environment as a sphere map, computed once per size and view.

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


# ---------------------------------------------------------------------------
# Meshes


def _count(name: str, value: object, low: int) -> int:
    n = _arrays.index(name, value)
    if n < low or n > 1 << 20:
        raise ValueError(f"{name} must be in {low}..{1 << 20}, got {n}")
    return n


def _wrapped_grid(rows: int, cols: int) -> np.ndarray:
    """Triangles of a grid closed in both directions, vertex ``(i, j)`` at ``i * cols + j``.

    Each cell ``a = (i, j)``, ``b = (i, j + 1)``, ``c = (i + 1, j)``,
    ``e = (i + 1, j + 1)`` gives ``(a, b, e)`` and ``(a, e, c)``, whose
    normals point along ``d(j) x d(i)`` (the column step crossed with the
    row step); the surfaces below are parametrised so that this is outward.
    """
    i, j = np.meshgrid(np.arange(rows), np.arange(cols), indexing="ij")
    a = i * cols + j
    b = i * cols + (j + 1) % cols
    c = ((i + 1) % rows) * cols + j
    e = ((i + 1) % rows) * cols + (j + 1) % cols
    return np.stack([np.stack([a, b, e], -1), np.stack([a, e, c], -1)], axis=2).reshape(-1, 3)


def sphere_mesh(radius: float = 1.0, *, stacks: int = 48, slices: int = 96) -> Mesh:
    """A UV sphere around the origin, poles on the y axis.

    ``stacks - 1`` rings of ``slices`` vertices plus one vertex at each
    pole, so no triangle is degenerate. Normals are exact (position over
    radius).

    Examples
    --------
    >>> from spheremap import sphere_mesh
    >>> m = sphere_mesh(stacks=4, slices=8)
    >>> len(m), m.triangles.shape  # 3 rings of 8 and two poles; 2 * 8 * (4 - 1) triangles
    (26, (48, 3))
    """
    radius = _arrays.positive("radius", radius)
    stacks = _count("stacks", stacks, 2)
    slices = _count("slices", slices, 3)
    theta = np.pi * np.arange(1, stacks) / stacks
    phi = 2 * np.pi * np.arange(slices) / slices
    th, ph = np.meshgrid(theta, phi, indexing="ij")
    # phi runs counter-clockwise seen from +y (x towards -z); theta runs down from the north pole.
    ring = np.stack([np.sin(th) * np.cos(ph), np.cos(th), -np.sin(th) * np.sin(ph)], -1).reshape(-1, 3)
    n = np.concatenate([[[0.0, 1.0, 0.0]], ring, [[0.0, -1.0, 0.0]]])
    north, south, first = 0, len(n) - 1, 1
    j = np.arange(slices)
    jn = (j + 1) % slices
    tris = [np.stack([np.full(slices, north), first + j, first + jn], -1)]
    rows = stacks - 1
    for r in range(rows - 1):
        a = first + r * slices + j
        b = first + r * slices + jn
        c = a + slices
        e = b + slices
        # Going down a ring (theta) then around (phi): c - a is the row step, b - a the column step.
        tris.append(np.stack([a, c, e], -1))
        tris.append(np.stack([a, e, b], -1))
    last = first + (rows - 1) * slices
    tris.append(np.stack([np.full(slices, south), last + jn, last + j], -1))
    return Mesh(radius * n, n, np.concatenate(tris), name="sphere")


def torus_mesh(major: float = 1.0, minor: float = 0.4, *, segments: int = 128, sides: int = 48) -> Mesh:
    """A torus around the y axis: tube of radius ``minor`` around a ring of radius ``major``.

    Examples
    --------
    >>> from spheremap import torus_mesh
    >>> m = torus_mesh(segments=8, sides=4)
    >>> len(m), len(m.triangles)
    (32, 64)
    """
    major = _arrays.positive("major", major)
    minor = _arrays.positive("minor", minor)
    if minor >= major:
        raise ValueError(f"minor must be below major for a ring torus, got minor={minor}, major={major}")
    segments = _count("segments", segments, 3)
    sides = _count("sides", sides, 3)
    u = 2 * np.pi * np.arange(segments) / segments
    v = 2 * np.pi * np.arange(sides) / sides
    uu, vv = np.meshgrid(u, v, indexing="ij")
    radial = np.stack([np.cos(uu), np.zeros_like(uu), -np.sin(uu)], -1)
    n = np.cos(vv)[..., None] * radial + np.sin(vv)[..., None] * np.array([0.0, 1.0, 0.0])
    p = major * radial + minor * n
    # Rows follow u (around y, counter-clockwise from above), columns v (around
    # the tube): d(v) x d(u) points inwards here, so the columns are reversed.
    tris = _wrapped_grid(segments, sides)[:, ::-1]
    return Mesh(p.reshape(-1, 3), n.reshape(-1, 3), tris, name="torus")


def _rotate_about(v: np.ndarray, axis: np.ndarray, angle: np.ndarray) -> np.ndarray:
    """Rodrigues' rotation of rows v about unit rows axis by angle (radians)."""
    c, s = np.cos(angle)[:, None], np.sin(angle)[:, None]
    return v * c + np.cross(axis, v) * s + axis * (axis * v).sum(1, keepdims=True) * (1 - c)


def knot_mesh(
    p: int = 2,
    q: int = 3,
    *,
    tube: float = 0.14,
    segments: int = 384,
    sides: int = 32,
) -> Mesh:
    """A tube around a (p, q) torus knot; the default (2, 3) is the trefoil.

    The centre line is ``((2 + cos q t) cos p t, (2 + cos q t) sin p t,
    -sin q t) / 3`` (about unit size, in the x-y plane facing a camera on
    the z axis). The tube's cross-sections follow a rotation-minimising
    frame (Wang et al.'s double reflection), with the frame's twist
    around the closed curve spread evenly so that the tube closes up without
    a seam. Normals are exact: the unit offset from the centre line.

    Examples
    --------
    >>> from spheremap import knot_mesh
    >>> m = knot_mesh(segments=64, sides=8)
    >>> len(m), len(m.triangles)
    (512, 1024)
    """
    p = _count("p", p, 1)
    q = _count("q", q, 1)
    if math.gcd(p, q) != 1:
        raise ValueError(f"p and q must be coprime for a knot, got p={p}, q={q}")
    tube = _arrays.positive("tube", tube)
    segments = _count("segments", segments, 8)
    sides = _count("sides", sides, 3)
    t = 2 * np.pi * np.arange(segments) / segments
    r = 2 + np.cos(q * t)
    centre = np.stack([r * np.cos(p * t), r * np.sin(p * t), -np.sin(q * t)], -1) / 3
    # The exact tangent, from the derivative of the centre line.
    dr = -q * np.sin(q * t)
    tangent = np.stack(
        [dr * np.cos(p * t) - p * r * np.sin(p * t), dr * np.sin(p * t) + p * r * np.cos(p * t), -q * np.cos(q * t)], -1
    )
    tangent /= np.linalg.norm(tangent, axis=1, keepdims=True)

    # Double-reflection rotation-minimising frame (Wang, Juettler, Zheng, Liu 2008).
    normal = np.empty_like(centre)
    seed = np.cross(tangent[0], [0.0, 0.0, 1.0])
    if np.linalg.norm(seed) < 1e-6:
        seed = np.cross(tangent[0], [1.0, 0.0, 0.0])
    normal[0] = seed / np.linalg.norm(seed)
    for i in range(segments):
        j = (i + 1) % segments
        v1 = centre[j] - centre[i]
        c1 = v1 @ v1
        r_l = normal[i] - (2 / c1) * (v1 @ normal[i]) * v1
        t_l = tangent[i] - (2 / c1) * (v1 @ tangent[i]) * v1
        v2 = tangent[j] - t_l
        c2 = v2 @ v2
        nxt = r_l - (2 / c2) * (v2 @ r_l) * v2 if c2 > 0 else r_l
        if j == 0:
            # The frame came back turned about the tangent: spread the
            # correction over the whole loop.
            b0 = np.cross(tangent[0], normal[0])
            twist = math.atan2(float(nxt @ b0), float(nxt @ normal[0]))
            break
        nxt -= (nxt @ tangent[j]) * tangent[j]
        normal[j] = nxt / np.linalg.norm(nxt)
    normal = _rotate_about(normal, tangent, -twist * np.arange(segments) / segments)
    binormal = np.cross(tangent, normal)

    v = 2 * np.pi * np.arange(sides) / sides
    offset = np.cos(v)[None, :, None] * normal[:, None, :] + np.sin(v)[None, :, None] * binormal[:, None, :]
    positions = centre[:, None, :] + tube * offset
    # Rows follow the curve (tangent), columns turn about it right-handedly:
    # d(v) x d(u) = (T x n) x T = n, outward.
    tris = _wrapped_grid(segments, sides)
    name = "trefoil" if (p, q) in ((2, 3), (3, 2)) else f"knot({p},{q})"
    return Mesh(positions.reshape(-1, 3), offset.reshape(-1, 3), tris, name=name)


# ---------------------------------------------------------------------------
# The default scene


def default_scene() -> Scene:
    """The scene ``spheremap render`` draws with no arguments.

    A chrome trefoil knot, turned a little towards the viewer, in the
    built-in sky (world-fixed: its sphere map is made for the camera's
    view), seen from slightly above.

    Examples
    --------
    >>> from spheremap import default_scene
    >>> scene = default_scene()
    >>> scene.mesh.name, scene.camera.fovy
    ('trefoil', 35.0)
    """
    camera = Camera.look_at([0.0, 0.9, 4.2], [0.0, 0.0, 0.0], fovy=35.0, near=0.5, far=20.0)
    transform = Transform.rotation(-20, [1.0, 0.0, 0.0])
    return Scene(knot_mesh(), camera, transform, envmap=None)

