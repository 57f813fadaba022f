"""Analytic ground truth for curved refinement (not a test module).

Each scene is a coarse mesh of a surface with a closed form (a sphere, a
torus, an ellipsoid) and a camera. Its truth is the surface itself,
ray-cast in float64 through every pixel centre with its exact normal,
reflected with GL_SPHERE_MAP's formula and looked up with GL_LINEAR in the
same sphere map the renderer uses (``_core.sample_envmap``). PSNR is taken
over the pixels the true surface covers; a pixel the mesh misses there
counts with the renderer's black background.

``box_truth`` is the same ray casting at k x k samples per pixel, averaged:
the box-filtered truth that judges texture filters (issue 22), with its own
numpy GL_LINEAR (``sample_bilinear``) so that it leans on nothing it judges.

Shared by ``test_refine.py``, ``test_filter_truth.py``,
``benches/bench_refine.py``, ``benches/filter_truth.py`` and
``docs/make_images.py``.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from typing import Callable, Dict, Optional, Sequence, Tuple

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
        # Most rays: sphere tracing with the torus's exact distance function,
        # which never steps past the first hit; it settles a ray once the
        # distance is below 1e-9 (the Newton steps below polish it) or the
        # ray leaves the bounding sphere. The few it has not settled in 96
        # steps (grazing rays) get every root of the quartic instead.
        half = np.sqrt(np.maximum(near[idx] ** 2 - (np.sum(o[idx] * o[idx], -1) - (major + minor) ** 2), 0))
        tt = np.maximum(-near[idx] - half, 0)
        t_exit = -near[idx] + half
        # Compacted as rays settle: origin and direction by component.
        ox, oy, oz = (o[idx, c] for c in range(3))
        dx, dy, dz = (d[idx, c] for c in range(3))
        exit_, active = t_exit, np.arange(len(idx))
        found = np.full(len(idx), np.inf)
        for _ in range(96):
            if len(active) == 0:
                break
            x, y, z = ox + tt * dx, oy + tt * dy, oz + tt * dz
            dist = np.hypot(np.sqrt(x * x + z * z) - major, y) - minor
            done = dist < 1e-9
            found[active[done]] = tt[done]
            tt = tt + dist
            keep = ~done & (tt <= exit_)
            if not keep.all():
                ox, oy, oz, dx, dy, dz, tt, exit_, active = (
                    a[keep] for a in (ox, oy, oz, dx, dy, dz, tt, exit_, active))
        t[idx] = found
        hard = idx[active]
        comp = np.zeros((len(hard), 4, 4))
        comp[:, 0, :] = -coef[hard]
        comp[:, 1, 0] = comp[:, 2, 1] = comp[:, 3, 2] = 1
        roots = np.linalg.eigvals(comp)
        real = np.abs(roots.imag) < 1e-6 * (1 + np.abs(roots.real))
        cand = np.where(real & (roots.real > 0), roots.real, np.inf)
        t[hard] = cand.min(axis=1) if len(hard) else t[hard]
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


# ---------------------------------------------------------------------------
# Box-filtered truth: what a pixel should show (issue 22)
#
# A pixel's right value is the environment averaged over the surface it
# covers. ``box_truth`` estimates it with k x k samples per pixel at the
# centres of a regular grid of strata (k odd, so no sample of a 2x2 or 4x4
# supersampling contender coincides with one of the truth's), each ray cast
# into the closed-form surface in float64 with its exact normal, reflected
# with GL_SPHERE_MAP's formula and looked up with GL_LINEAR in the 8-bit map
# every contender is given (``sample_bilinear``, numpy, the renderer's
# in-disk rule), and the samples averaged, unrounded.


def to_u8(image: np.ndarray) -> np.ndarray:
    """A float [0, 1] map as the renderer stores it (floor(255 x + 1/2)), or a uint8 one: (h, w, 3) uint8."""
    a = np.asarray(image)
    if a.dtype == np.uint8:
        return np.ascontiguousarray(a[..., :3])
    return np.floor(np.clip(a[..., :3].astype(np.float64), 0, 1) * 255 + 0.5).astype(np.uint8)


def sky_map_u8(size: int = SIZE, eye_from_world=None) -> np.ndarray:
    """The built-in sky (its checker floor aliases when minified) as the 8-bit map every contender gets."""
    return to_u8(spheremap.default_environment(size, eye_from_world=eye_from_world))


def sample_bilinear(env: np.ndarray, s: np.ndarray, t: np.ndarray) -> np.ndarray:
    """GL_LINEAR lookups of an (h, w, 3) uint8 sphere map at float64 (s, t): (..., 3) float64 in 0..255.

    The renderer's rules (``rust/src/raster/texture.rs``), written again in
    numpy so the truth does not lean on the code it judges: row 0 of
    ``env`` is t = 1; texel centres at (i + 1/2) / w; indices clamped
    (GL_CLAMP_TO_EDGE); only texels whose centres lie in the disk
    (2s - 1)^2 + (2t - 1)^2 <= 1 carry weight, and the bilinear weights are
    renormalised over them; a point beyond the disk is first moved radially
    to half a texel inside the rim. ``test_filter_truth`` holds it to
    ``_core.sample_envmap`` (float32 there, so within float32 rounding).
    """
    return _sample_texels(_texels(env), s, t)


def _texels(env: np.ndarray) -> Tuple[np.ndarray, np.ndarray]:
    """``env`` in GL's row order (row 0 is t = 0) as float32 with the outside texels zeroed, and the inside mask."""
    h, w = env.shape[:2]
    gl = np.ascontiguousarray(env[::-1, :, :3], dtype=np.float32)
    ys = (2 * np.arange(h) + 1) / h - 1
    xs = (2 * np.arange(w) + 1) / w - 1
    inside = (xs[None, :] ** 2 + ys[:, None] ** 2 <= 1.0).astype(np.float32)
    gl *= inside[..., None]
    return gl, inside


def _sample_texels(texels: Tuple[np.ndarray, np.ndarray], s: np.ndarray, t: np.ndarray) -> np.ndarray:
    gl, inside = texels
    h, w = inside.shape
    s = np.where(np.isnan(s), 0.5, s)
    t = np.where(np.isnan(t), 0.5, t)
    ds, dt = s - 0.5, t - 0.5
    r = np.sqrt(ds * ds + dt * dt)
    inner = 0.5 - 0.5 / max(w, h)
    k = np.where(r * r > 0.25, inner / np.where(r > 0, r, 1), 1.0)
    s, t = 0.5 + ds * k, 0.5 + dt * k
    u, v = s * w - 0.5, t * h - 0.5
    i, j = np.floor(u), np.floor(v)
    fu, fv = u - i, v - j
    i, j = i.astype(np.int64), j.astype(np.int64)
    i0, i1 = np.clip(i, 0, w - 1), np.clip(i + 1, 0, w - 1)
    j0, j1 = np.clip(j, 0, h - 1), np.clip(j + 1, 0, h - 1)
    acc = np.zeros(s.shape + (3,))
    weight = np.zeros(s.shape)
    for jj, wv in ((j0, 1 - fv), (j1, fv)):
        for ii, wu in ((i0, 1 - fu), (i1, fu)):
            wk = wu * wv
            acc += wk[..., None] * gl[jj, ii]
            weight += wk * inside[jj, ii]
    # A point inside the disk always has an inside texel in its footprint
    # (the renderer's argument); the guard only keeps a NaN out.
    return acc / np.where(weight > 0, weight, 1)[..., None]


def sphere_map_st(p_eye: np.ndarray, n_eye: np.ndarray) -> Tuple[np.ndarray, np.ndarray]:
    """GL_SPHERE_MAP (s, t) in float64 of eye-space points and unit normals (..., 3)."""
    with np.errstate(invalid="ignore", divide="ignore"):  # missed samples are masked by the caller
        u = p_eye / np.linalg.norm(p_eye, axis=-1, keepdims=True)
        r = u - 2 * np.sum(n_eye * u, -1, keepdims=True) * n_eye
        m = 2 * np.sqrt(r[..., 0] ** 2 + r[..., 1] ** 2 + (r[..., 2] + 1) ** 2)
        return r[..., 0] / m + 0.5, r[..., 1] / m + 0.5


def sample_offsets(k: int) -> np.ndarray:
    """The k x k sample positions within a pixel, (k*k, 2) in (0, 1): the centres of a regular grid of strata."""
    a = (np.arange(k) + 0.5) / k
    x, y = np.meshgrid(a, a)
    return np.stack([x.ravel(), y.ravel()], -1)


def box_truth(
    cast: Callable,
    modelview: np.ndarray,
    projection: np.ndarray,
    size,
    env: np.ndarray,
    k: int,
    *,
    rows: Optional[Sequence[int]] = None,
    pixels: Optional[np.ndarray] = None,
    chunk: int = 1 << 17,
) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The box-filtered picture of a closed-form surface: (image, full, any).

    ``cast(o, d)`` intersects object-space rays (origin, unit direction,
    (..., 3) float64) with the surface and returns (hit, point, unit normal)
    as the surfaces above do (and may add a fourth, ``doubt``: rays it
    could not be sure of, whose pixels are then not ``full``). ``modelview`` and ``projection`` are the
    renderer's (numpy column-vector convention, affine modelview); ``size``
    an int or (width, height); ``env`` the (h, w, 3) uint8 sphere map.

    Returns ``image`` (height, width, 3) float64 in 0..255, the mean of the
    samples that hit (0 where none did), ``full`` (height, width) bool, the
    pixels all k*k samples of which hit (where PSNR is taken), and ``any``,
    the pixels at least one hit. Row 0 is the top. ``pixels`` (n, 2) of
    (column, row) instead gives only those, as (n, 3), (n,), (n,);
    ``rows`` limits the picture to those image rows (the others stay 0).
    Rays go ``chunk`` at a time, which bounds the memory.
    """
    width, height = (int(size), int(size)) if np.isscalar(size) else (int(size[0]), int(size[1]))
    k = int(k)
    if k < 1:
        raise ValueError(f"k must be at least 1, got {k}")
    env = np.asarray(env)
    if env.dtype != np.uint8 or env.ndim != 3:
        raise ValueError("env must be an (h, w, 3) uint8 sphere map")
    mv = np.asarray(modelview, np.float64)
    inv_proj = np.linalg.inv(np.asarray(projection, np.float64))
    inv_mv = np.linalg.inv(mv)
    normal_matrix = np.linalg.inv(mv[:3, :3])  # rows: n_eye = n @ inv(M3) is inv(M3).T @ n
    offsets = sample_offsets(k)
    texels = _texels(env)
    if pixels is None:
        wanted = np.arange(height) if rows is None else np.asarray(rows, np.int64)
        cols, rws = np.meshgrid(np.arange(width), wanted)
        where = np.stack([cols.ravel(), rws.ravel()], -1)
    else:
        where = np.asarray(pixels, np.int64).reshape(-1, 2)
    total = np.zeros((len(where), 3))
    hits = np.zeros(len(where), np.int64)
    doubt = np.zeros(len(where), bool)
    per = max(1, chunk // (k * k))
    for start in range(0, len(where), per):
        px = where[start : start + per]
        # Window coordinates (GL: y up, pixel centres at half-integers).
        wx = px[:, 0:1] + offsets[None, :, 0]
        wy = (height - 1 - px[:, 1:2]) + offsets[None, :, 1]
        ndc = np.stack([2 * wx / width - 1, 2 * wy / height - 1, np.zeros_like(wx), np.ones_like(wx)], -1)
        eye = ndc @ inv_proj.T
        d_eye = eye[..., :3] / eye[..., 3:]
        d = d_eye @ inv_mv[:3, :3].T
        d /= np.linalg.norm(d, axis=-1, keepdims=True)
        o = np.broadcast_to(inv_mv[:3, 3], d.shape)
        out = cast(o, d)
        hit, p, n = out[:3]
        if len(out) > 3:  # rays the caster could not be sure of: their pixels are not "full"
            doubt[start : start + per] = np.any(out[3], axis=1)
        p_eye = p @ mv[:3, :3].T + mv[:3, 3]
        n_eye = n @ normal_matrix
        with np.errstate(invalid="ignore", divide="ignore"):
            n_eye /= np.linalg.norm(n_eye, axis=-1, keepdims=True)
        s, t = sphere_map_st(p_eye, n_eye)
        colour = _sample_texels(texels, np.where(hit, s, 0.5), np.where(hit, t, 0.5))
        total[start : start + per] = np.sum(np.where(hit[..., None], colour, 0.0), axis=1)
        hits[start : start + per] = hit.sum(axis=1)
    mean = total / np.maximum(hits, 1)[:, None]
    full, anyhit = (hits == k * k) & ~doubt, hits > 0
    if pixels is not None:
        return mean, full, anyhit
    image = np.zeros((height, width, 3))
    full_img = np.zeros((height, width), bool)
    any_img = np.zeros((height, width), bool)
    image[where[:, 1], where[:, 0]] = mean
    full_img[where[:, 1], where[:, 0]] = full
    any_img[where[:, 1], where[:, 0]] = anyhit
    return image, full_img, any_img


def psnr_against(image: np.ndarray, want: np.ndarray, mask: np.ndarray) -> float:
    """PSNR in dB of an image (uint8 or float in 0..255) against a float truth, over ``mask``."""
    diff = image.astype(np.float64)[mask] - np.asarray(want, np.float64)[mask]
    mse = float(np.mean(diff**2)) if diff.size else 0.0
    return float(10 * np.log10(255.0**2 / max(mse, 1e-12)))
