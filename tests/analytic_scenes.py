"""Analytic ground truth for curved refinement (not a test module).

Each scene is a coarse mesh of a surface with a closed form (a sphere, a
torus, an ellipsoid) and a camera. Its truth is the surface itself,
ray-cast in float64 through every pixel centre with its exact normal,
reflected with GL_SPHERE_MAP's formula and looked up with GL_LINEAR in the
same sphere map the renderer uses (``_core.sample_envmap``). PSNR is taken
over the pixels the true surface covers; a pixel the mesh misses there
counts with the renderer's black background.

Shared by ``test_refine.py``, ``benches/bench_refine.py`` and
``docs/make_images.py``.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from typing import Callable, Dict, Tuple

import numpy as np

import spheremap
from spheremap import _core

SIZE = 512


def look_at(eye, target=(0.0, 0.0, 0.0), up=(0.0, 1.0, 0.0)) -> np.ndarray:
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


def perspective(fovy_degrees: float, aspect: float, near: float, far: float) -> np.ndarray:
    top = near * np.tan(np.radians(fovy_degrees) / 2)
    right = top * aspect
    return np.array(
        [
            [near / right, 0, 0, 0],
            [0, near / top, 0, 0],
            [0, 0, -(far + near) / (far - near), -2 * far * near / (far - near)],
            [0, 0, -1, 0],
        ]
    )


# ---------------------------------------------------------------------------
# Surfaces: ray intersection in object space, returning (hit, point, normal)


def _ellipsoid(axes):
    axes = np.asarray(axes, np.float64)

    def cast(o, d):
        o2, d2 = o / axes, d / axes
        a = np.sum(d2 * d2, -1)
        b = 2 * np.sum(o2 * d2, -1)
        c = np.sum(o2 * o2, -1) - 1
        disc = b * b - 4 * a * c
        hit = disc > 0
        t = (-b - np.sqrt(np.where(hit, disc, 0))) / (2 * a)
        hit &= t > 0
        p = o + t[..., None] * d
        n = p / axes**2
        return hit, p, n / np.linalg.norm(n, axis=-1, keepdims=True)

    return cast


def _torus(major: float, minor: float):
    def cast(o, d):
        # |p|^2 + R^2 - r^2 = 2 R |p_xz| along p = o + t d (|d| = 1) is the
        # quartic below; its roots come from the companion matrices'
        # eigenvalues, and Newton steps polish the nearest positive one.
        shape = o.shape[:-1]
        o, d = o.reshape(-1, 3), d.reshape(-1, 3)
        b = 2 * np.sum(o * d, -1)
        c = np.sum(o * o, -1) + major**2 - minor**2
        dxz = d[:, 0] ** 2 + d[:, 2] ** 2
        oxz = o[:, 0] * d[:, 0] + o[:, 2] * d[:, 2]
        pxz = o[:, 0] ** 2 + o[:, 2] ** 2
        coef = np.stack([2 * b, b * b + 2 * c - 4 * major**2 * dxz, 2 * b * c - 8 * major**2 * oxz,
                         c * c - 4 * major**2 * pxz], -1)
        # Only rays that meet the bounding sphere can hit.
        near = np.sum(o * d, -1)
        reach = near**2 - (np.sum(o * o, -1) - (major + minor) ** 2) > 0
        t = np.full(len(o), np.inf)
        idx = np.nonzero(reach)[0]
        comp = np.zeros((len(idx), 4, 4))
        comp[:, 0, :] = -coef[idx]
        comp[:, 1, 0] = comp[:, 2, 1] = comp[:, 3, 2] = 1
        roots = np.linalg.eigvals(comp)
        real = np.abs(roots.imag) < 1e-6 * (1 + np.abs(roots.real))
        cand = np.where(real & (roots.real > 0), roots.real, np.inf)
        t[idx] = cand.min(axis=1)
        hit = np.isfinite(t)
        tt = np.where(hit, t, 0)
        full = np.concatenate([np.ones((len(o), 1)), coef], -1)
        for _ in range(3):
            f = (((full[:, 0] * tt + full[:, 1]) * tt + full[:, 2]) * tt + full[:, 3]) * tt + full[:, 4]
            g = ((4 * full[:, 0] * tt + 3 * full[:, 1]) * tt + 2 * full[:, 2]) * tt + full[:, 3]
            tt = np.where(hit & (np.abs(g) > 1e-12), tt - f / np.where(g == 0, 1, g), tt)
        p = o + tt[:, None] * d
        radial = np.sqrt(p[:, 0] ** 2 + p[:, 2] ** 2)
        n = p.copy()
        n[:, 0] *= 1 - major / radial
        n[:, 2] *= 1 - major / radial
        n /= np.linalg.norm(n, axis=-1, keepdims=True)
        return hit.reshape(shape), p.reshape(shape + (3,)), n.reshape(shape + (3,))

    return cast


@dataclass(frozen=True)
class Case:
    name: str
    mesh: Callable[[], Tuple[np.ndarray, np.ndarray, np.ndarray]]
    surface: Callable
    eye: Tuple[float, float, float]
    up: Tuple[float, float, float] = (0.0, 1.0, 0.0)
    fovy: float = 40.0

    @property
    def modelview(self) -> np.ndarray:
        return look_at(self.eye, up=self.up)

    def projection(self, size: int = SIZE) -> np.ndarray:
        return perspective(self.fovy, 1.0, 0.5, 20.0)


def _sphere(stacks, slices, axes=(1.0, 1.0, 1.0)):
    def make():
        m = spheremap.sphere_mesh(1.0, stacks=stacks, slices=slices)
        axes_ = np.asarray(axes)
        n = m.normals / axes_
        return (m.vertices * axes_).astype(np.float32), (n / np.linalg.norm(n, axis=1, keepdims=True)).astype(np.float32), m.triangles

    return make


def _torus_mesh(segments, sides):
    def make():
        m = spheremap.torus_mesh(1.0, 0.4, segments=segments, sides=sides)
        return m.vertices, m.normals, m.triangles

    return make


CASES: Dict[str, Case] = {
    c.name: c
    for c in [
        Case("sphere 24x12", _sphere(12, 24), _ellipsoid((1, 1, 1)), (0.0, 0.6, 3.2)),
        Case("torus 32x16, side", _torus_mesh(32, 16), _torus(1.0, 0.4), (0.0, 1.0, 3.9)),
        Case("torus 64x32, side", _torus_mesh(64, 32), _torus(1.0, 0.4), (0.0, 1.0, 3.9)),
        Case("torus 32x16, above", _torus_mesh(32, 16), _torus(1.0, 0.4), (0.0, 4.0, 0.4), up=(0.0, 0.0, -1.0)),
        Case("ellipsoid 24x12", _sphere(12, 24, (1.3, 0.7, 0.9)), _ellipsoid((1.3, 0.7, 0.9)), (0.8, 0.9, 3.4)),
    ]
}


@functools.lru_cache(maxsize=None)
def envmap(size: int = SIZE) -> np.ndarray:
    """The sky the tests reflect (the package's built-in one, attached to the eye)."""
    return spheremap.default_environment(size)


def shade(p: np.ndarray, n: np.ndarray, env: np.ndarray) -> np.ndarray:
    """GL_SPHERE_MAP of eye-space points and unit normals, GL_LINEAR in env, rounded to uint8."""
    with np.errstate(invalid="ignore", divide="ignore"):  # pixels the surface misses are masked later
        u = p / np.linalg.norm(p, axis=-1, keepdims=True)
    r = u - 2 * np.sum(n * u, -1, keepdims=True) * n
    m = 2 * np.sqrt(r[..., 0] ** 2 + r[..., 1] ** 2 + (r[..., 2] + 1) ** 2)
    st = (r[..., :2] / m[..., None] + 0.5).astype(np.float32)
    c = _core.sample_envmap(env, np.ascontiguousarray(st.reshape(-1, 2)), "bilinear")
    return np.floor(c + 0.5).astype(np.uint8).reshape(p.shape)


@functools.lru_cache(maxsize=None)
def truth(name: str, size: int = SIZE) -> Tuple[np.ndarray, np.ndarray]:
    """(image (size, size, 3) uint8 row 0 at the top, covered mask) of the analytic surface."""
    case = CASES[name]
    proj, mv = case.projection(size), case.modelview
    px, py = np.meshgrid(np.arange(size) + 0.5, np.arange(size) + 0.5)
    ndc = np.stack([2 * px / size - 1, 2 * py / size - 1, np.zeros_like(px), np.ones_like(px)], -1)
    eye = ndc @ np.linalg.inv(proj).T
    d_eye = eye[..., :3] / eye[..., 3:]
    d_eye /= np.linalg.norm(d_eye, axis=-1, keepdims=True)
    inv = np.linalg.inv(mv)
    o = np.broadcast_to(inv[:3, 3], d_eye.shape)
    d = d_eye @ inv[:3, :3].T
    hit, p, n = case.surface(o, d)
    p_eye = p @ mv[:3, :3].T + mv[:3, 3]
    n_eye = n @ np.linalg.inv(mv[:3, :3])
    n_eye /= np.linalg.norm(n_eye, axis=-1, keepdims=True)
    img = np.where(hit[..., None], shade(p_eye, n_eye, envmap(size)), 0).astype(np.uint8)
    return img[::-1].copy(), hit[::-1].copy()


def render(name: str, mode: str, refine=None, size: int = SIZE) -> np.ndarray:
    case = CASES[name]
    v, n, t = case.mesh()
    return spheremap.render(
        v, n, t, envmap(size), modelview=case.modelview, projection=case.projection(size), size=size,
        mode=mode, refine=refine,
    )


def psnr(image: np.ndarray, name: str, size: int = SIZE) -> float:
    want, mask = truth(name, size)
    mse = np.mean((image.astype(np.float64)[mask] - want.astype(np.float64)[mask]) ** 2)
    return float(10 * np.log10(255.0**2 / max(mse, 1e-12)))
