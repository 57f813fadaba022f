"""Meshes, cameras and sphere maps shared by the render tests, benchmark and docs.

Everything is built from numpy alone and seeded, so a scene is the same on
every run. Matrices follow numpy's column-vector convention
(``eye = M @ [x, y, z, 1]``), as ``spheremap.render`` and ``mesa_gl`` take
them.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Dict, Tuple

import numpy as np

__all__ = [
    "Scene",
    "frustum",
    "perspective",
    "look_at",
    "uv_sphere",
    "torus",
    "grid",
    "knot",
    "sphere_map",
    "scenes",
    "BACKGROUND",
]

# A colour the test sphere map never contains, so coverage can be read off an
# image: a pixel is covered exactly when it differs from this.
BACKGROUND = (255, 0, 255)


def frustum(left, right, bottom, top, near, far) -> np.ndarray:
    """glFrustum's matrix."""
    return np.array(
        [
            [2 * near / (right - left), 0, (right + left) / (right - left), 0],
            [0, 2 * near / (top - bottom), (top + bottom) / (top - bottom), 0],
            [0, 0, -(far + near) / (far - near), -2 * far * near / (far - near)],
            [0, 0, -1, 0],
        ],
        dtype=np.float64,
    )


def perspective(fovy_degrees, aspect, near, far) -> np.ndarray:
    """gluPerspective's matrix."""
    top = near * np.tan(np.radians(fovy_degrees) / 2)
    return frustum(-top * aspect, top * aspect, -top, top, near, far)


def look_at(eye, target, up=(0.0, 1.0, 0.0)) -> np.ndarray:
    """gluLookAt's matrix."""
    eye, target, up = (np.asarray(a, np.float64) for a in (eye, target, up))
    f = target - eye
    f /= np.linalg.norm(f)
    s = np.cross(f, up)
    s /= np.linalg.norm(s)
    u = np.cross(s, f)
    m = np.eye(4)
    m[0, :3], m[1, :3], m[2, :3] = s, u, -f
    m[:3, 3] = -m[:3, :3] @ eye
    return m


def _grid_triangles(rows: int, cols: int, wrap_cols: bool) -> np.ndarray:
    """Two triangles per cell of a (rows + 1) x (cols [+ 1]) vertex grid.

    Counter-clockwise seen from the side where increasing rows run down and
    increasing columns run right (outside, for the sphere and the grid).
    """
    stride = cols if wrap_cols else cols + 1
    r, c = np.meshgrid(np.arange(rows), np.arange(cols), indexing="ij")
    a = r * stride + c
    b = r * stride + (c + 1) % stride if wrap_cols else a + 1
    d = a + stride
    e = b + stride
    t = np.stack([np.stack([a, e, b], -1), np.stack([a, d, e], -1)], axis=2)
    return t.reshape(-1, 3).astype(np.int64)


def uv_sphere(stacks: int, slices: int, radius: float = 1.0, inward: bool = False):
    """A UV sphere: (vertices, normals, triangles); normals outward (or inward)."""
    theta = np.linspace(0, np.pi, stacks + 1)
    phi = np.linspace(0, 2 * np.pi, slices, endpoint=False)
    th, ph = np.meshgrid(theta, phi, indexing="ij")
    n = np.stack([np.sin(th) * np.cos(ph), np.cos(th), -np.sin(th) * np.sin(ph)], -1).reshape(-1, 3)
    tri = _grid_triangles(stacks, slices, wrap_cols=True)
    if inward:
        n = -n
        tri = tri[:, ::-1].copy()
    return (radius * n * (-1 if inward else 1)).astype(np.float32), n.astype(np.float32), tri


def torus(major: float, minor: float, nu: int, nv: int):
    """A torus around the y axis: (vertices, normals, triangles)."""
    u = np.linspace(0, 2 * np.pi, nu, endpoint=False)
    v = np.linspace(0, 2 * np.pi, nv, endpoint=False)
    uu, vv = np.meshgrid(u, v, indexing="ij")
    n = np.stack([np.cos(vv) * np.cos(uu), np.sin(vv), -np.cos(vv) * np.sin(uu)], -1)
    centre = np.stack([major * np.cos(uu), np.zeros_like(uu), -major * np.sin(uu)], -1)
    p = centre + minor * n
    stride = nv
    r, c = np.meshgrid(np.arange(nu), np.arange(nv), indexing="ij")
    a = r * stride + c
    b = r * stride + (c + 1) % nv
    d = ((r + 1) % nu) * stride + c
    e = ((r + 1) % nu) * stride + (c + 1) % nv
    tri = np.stack([np.stack([a, d, e], -1), np.stack([a, e, b], -1)], axis=2).reshape(-1, 3)
    return p.reshape(-1, 3).astype(np.float32), n.reshape(-1, 3).astype(np.float32), tri.astype(np.int64)


def knot(turns_p: int, turns_q: int, nu: int, nv: int, tube: float = 0.25):
    """A (p, q) torus knot tube: silhouette-heavy. (vertices, normals, triangles)."""
    t = np.linspace(0, 2 * np.pi, nu, endpoint=False)
    r = 2 + np.cos(turns_q * t)
    c = np.stack([r * np.cos(turns_p * t), r * np.sin(turns_p * t), -np.sin(turns_q * t)], -1)
    d = np.gradient(c, axis=0)
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    ref = np.array([0.0, 0.0, 1.0])
    b = np.cross(d, ref)
    b /= np.linalg.norm(b, axis=1, keepdims=True)
    nn = np.cross(b, d)
    v = np.linspace(0, 2 * np.pi, nv, endpoint=False)
    normal = np.cos(v)[None, :, None] * nn[:, None, :] + np.sin(v)[None, :, None] * b[:, None, :]
    p = c[:, None, :] + tube * normal
    rr, cc = np.meshgrid(np.arange(nu), np.arange(nv), indexing="ij")
    a = rr * nv + cc
    bb = rr * nv + (cc + 1) % nv
    dd = ((rr + 1) % nu) * nv + cc
    ee = ((rr + 1) % nu) * nv + (cc + 1) % nv
    tri = np.stack([np.stack([a, bb, ee], -1), np.stack([a, ee, dd], -1)], axis=2).reshape(-1, 3)
    return (p.reshape(-1, 3) / 3).astype(np.float32), normal.reshape(-1, 3).astype(np.float32), tri.astype(np.int64)


def grid(rows: int, cols: int, extent: float, y: float = 0.0):
    """A flat grid in the plane y = const, normals up: (vertices, normals, triangles)."""
    x = np.linspace(-extent, extent, cols + 1)
    z = np.linspace(-extent, extent, rows + 1)
    zz, xx = np.meshgrid(z, x, indexing="ij")
    p = np.stack([xx, np.full_like(xx, y), zz], -1).reshape(-1, 3)
    n = np.tile([0.0, 1.0, 0.0], (p.shape[0], 1))
    tri = _grid_triangles(rows, cols, wrap_cols=False)
    return p.astype(np.float32), n.astype(np.float32), tri


def sphere_map(size: int = 128) -> np.ndarray:
    """A smooth, colourful (size, size, 3) uint8 sphere map, defined over the whole square.

    Smooth so that per-implementation rounding in texture coordinates costs
    little; its green channel never drops below 16, so the magenta
    ``BACKGROUND`` never appears in it.
    """
    t = (np.arange(size) + 0.5) / size
    y, x = np.meshgrid(1 - t, t, indexing="ij")  # row 0 is t = 1
    r = 0.5 + 0.5 * np.sin(6.0 * x + 1.0) * np.cos(5.0 * y)
    g = 0.5 + 0.5 * np.cos(7.0 * (x + y))
    b = 0.5 + 0.5 * np.sin(9.0 * x * y + 2.0)
    img = np.stack([r, 16 / 255 + (1 - 16 / 255) * g, b], -1)
    return np.round(255 * img).astype(np.uint8)


@dataclass
class Scene:
    name: str
    vertices: np.ndarray
    normals: np.ndarray
    triangles: np.ndarray
    modelview: np.ndarray
    projection: np.ndarray
    size: Tuple[int, int]
    envmap: np.ndarray = field(default_factory=sphere_map)

    def kwargs(self) -> Dict:
        return dict(modelview=self.modelview, projection=self.projection, size=self.size)


def scenes(size: Tuple[int, int] = (192, 160)) -> Dict[str, Scene]:
    """The conformance scenes, by name."""
    aspect = size[0] / size[1]
    out = {}

    v, n, t = uv_sphere(24, 32)
    mv = look_at((0.3, 0.4, 3.0), (0, 0, 0))
    out["sphere"] = Scene("sphere", v, n, t, mv, perspective(45, aspect, 0.5, 20), size)

    v, n, t = torus(1.0, 0.4, 48, 24)
    rot = look_at((0.0, 2.0, 3.5), (0, 0, 0))
    scale = np.diag([1.6, 0.6, 1.0, 1.0])
    shear = np.eye(4)
    shear[0, 1] = 0.3
    out["torus_nonuniform"] = Scene(
        "torus_nonuniform", v, n, t, rot @ shear @ scale, perspective(50, aspect, 0.5, 20), size
    )

    v, n, t = uv_sphere(20, 28, radius=4.0, inward=True)
    mv = look_at((0.5, 0.3, 0.4), (2.0, 0.5, -3.0))
    out["inside_sphere"] = Scene("inside_sphere", v, n, t, mv, perspective(70, aspect, 0.1, 30), size)

    gv, gn, gt = grid(24, 24, 6.0, y=-0.5)
    kv, kn, kt = knot(2, 3, 160, 16)
    v = np.concatenate([gv, kv + np.float32([0, 0.4, -1.0])])
    n = np.concatenate([gn, kn])
    t = np.concatenate([gt, kt + len(gv)])
    mv = look_at((0.0, 0.6, 2.0), (0.0, 0.0, -1.0))
    out["near_plane"] = Scene("near_plane", v, n, t, mv, perspective(60, aspect, 0.3, 40), size)

    v, n, t = knot(2, 3, 640, 48)  # ~61k triangles, many below a pixel
    mv = look_at((0.2, 0.3, 2.2), (0, 0, 0))
    out["dense_knot"] = Scene("dense_knot", v, n, t, mv, perspective(45, aspect, 0.5, 20), size)
    return out
