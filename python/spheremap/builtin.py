"""Built-in content made from formulas: a default environment, meshes, a scene.

Nothing here is read from a file or downloaded. The environment is the sky
of :mod:`spheremap.sky` (re-exported here); the meshes are parametric
surfaces with exact unit normals, triangles counter-clockwise seen from
outside (GL's front faces), closed, every edge shared by exactly two
triangles.
"""

from __future__ import annotations

import math

import numpy as np

from . import _arrays
from .camera import Camera, Transform
from .mesh import Mesh
from .scene import Scene
from .sky import SUN_DIRECTION, default_environment, default_sky, default_sky_environment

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

