"""Environments read in numpy: mip pyramids, bilinear and trilinear reads, and
the colour of a direction in each kind of source, at a footprint.

The compiled reads (``rust/src/envmap/pyramid.rs``, ``sources.rs``) follow
these step by step. A source is made here from an :class:`spheremap.Environment`'s
own arrays (its image or faces, its eye frame, its function), never from
the compiled levels it keeps: the levels below the image are made here.
"""

from __future__ import annotations

import math
from typing import Any, List, Optional, Tuple

import numpy as np

from ._kernels import sphere_texcoords


def _bilinear(
    values: np.ndarray, weights: Optional[np.ndarray], row: np.ndarray, col: np.ndarray, wrap_x: bool
) -> np.ndarray:
    """Bilinear read at continuous pixel coordinates (pixel i's centre at i).

    Rows clamp to the edge; columns wrap (panoramas) or clamp. With
    ``weights`` (a per-texel coverage in [0, 1]) the four taps are weighted
    by it as well and renormalised, so texels of weight 0 never contribute.
    """
    h, w, _ = values.shape
    r0f = np.floor(row)
    c0f = np.floor(col)
    fr = (row - r0f)[:, None].astype(np.float32)
    fc = (col - c0f)[:, None].astype(np.float32)
    r0 = r0f.astype(np.intp)
    c0 = c0f.astype(np.intp)
    r1 = np.clip(r0 + 1, 0, h - 1)
    r0 = np.clip(r0, 0, h - 1)
    if wrap_x:
        c1 = (c0 + 1) % w
        c0 = c0 % w
    else:
        c1 = np.clip(c0 + 1, 0, w - 1)
        c0 = np.clip(c0, 0, w - 1)
    taps = ((r0, c0, (1 - fr) * (1 - fc)), (r0, c1, (1 - fr) * fc), (r1, c0, fr * (1 - fc)), (r1, c1, fr * fc))
    if weights is None:
        out = np.zeros((row.shape[0], values.shape[2]), dtype=np.float32)
        for r, c, k in taps:
            out += k * values[r, c]
        return out
    acc = np.zeros((row.shape[0], values.shape[2]), dtype=np.float32)
    total = np.zeros((row.shape[0], 1), dtype=np.float32)
    for r, c, k in taps:
        k = k * weights[r, c][:, None]
        acc += k * values[r, c]
        total += k
    empty = total[:, 0] <= 0
    if empty.any():  # only for reads outside the covered area: take the plain taps
        acc[empty] = _bilinear(values, None, row[empty], col[empty], wrap_x)
        total[empty] = 1.0
    return acc / total


class Pyramid:
    """Box-filtered mip levels of one image, optionally with per-texel coverage.

    Level ``l + 1`` averages 2x2 texels of level ``l`` (an odd row count is
    padded with its last row, an odd wrapping column count with its first
    column). With coverage, averages are weighted by it and the coverage
    itself is averaged, so a sphere map's outside texels never leak in.
    """

    def __init__(self, image: np.ndarray, *, wrap_x: bool, coverage: Optional[np.ndarray] = None) -> None:
        self.wrap_x = wrap_x
        levels = [(image, coverage)]
        values, weights = image, coverage
        while min(values.shape[0], values.shape[1]) >= 2:
            values, weights = self._halve(values, weights)
            levels.append((values, weights))
        self.levels: List[Tuple[np.ndarray, Optional[np.ndarray]]] = levels

    def _halve(self, v: np.ndarray, w: Optional[np.ndarray]) -> Tuple[np.ndarray, Optional[np.ndarray]]:
        if v.shape[0] % 2:
            v = np.concatenate([v, v[-1:]], axis=0)
            w = None if w is None else np.concatenate([w, w[-1:]], axis=0)
        if v.shape[1] % 2:
            edge = 0 if self.wrap_x else -1
            v = np.concatenate([v, v[:, edge:edge + 1 or None]], axis=1)
            w = None if w is None else np.concatenate([w, w[:, edge:edge + 1 or None]], axis=1)
        h, wd, c = v.shape
        if w is None:
            return v.reshape(h // 2, 2, wd // 2, 2, c).mean(axis=(1, 3), dtype=np.float32), None
        ww = w.reshape(h // 2, 2, wd // 2, 2)
        total = ww.sum(axis=(1, 3))
        summed = (v * w[..., None]).reshape(h // 2, 2, wd // 2, 2, c).sum(axis=(1, 3))
        plain = v.reshape(h // 2, 2, wd // 2, 2, c).mean(axis=(1, 3))
        safe = np.where(total > 0, total, 1.0)[..., None]
        values = np.where(total[..., None] > 0, summed / safe, plain).astype(np.float32)
        return values, (total / 4.0).astype(np.float32)

    def read(self, u: np.ndarray, v: np.ndarray, level: float) -> np.ndarray:
        """Trilinear read at normalised coordinates (u right, v down, both 0..1 across the image)."""
        top = len(self.levels) - 1
        level = min(max(level, 0.0), float(top))
        lo = int(math.floor(level))
        frac = level - lo
        out = self._read_level(lo, u, v)
        if frac > 1e-6 and lo < top:
            out = (1 - frac) * out + frac * self._read_level(lo + 1, u, v)
        return out

    def _read_level(self, level: int, u: np.ndarray, v: np.ndarray) -> np.ndarray:
        values, weights = self.levels[level]
        h, w = values.shape[:2]
        return _bilinear(values, weights, v * h - 0.5, u * w - 0.5, self.wrap_x)


class Source:
    """A colour for every unit world direction, read with a footprint ``spacing`` radians wide."""

    channels: int
    #: angle between neighbouring texels of the finest level, radians
    texel_angle: float = 0.0

    def read(self, d: np.ndarray, spacing: float) -> np.ndarray:  # pragma: no cover - interface
        raise NotImplementedError

    def level(self, spacing: float) -> float:
        if self.texel_angle <= 0 or spacing <= self.texel_angle:
            return 0.0
        return math.log2(spacing / self.texel_angle)


class FunctionSource(Source):
    """A function of direction, evaluated at every sample (it has no levels)."""

    def __init__(self, fn: Any, channels: int) -> None:
        self.fn, self.channels = fn, channels

    def read(self, d: np.ndarray, spacing: float) -> np.ndarray:
        value = np.asarray(self.fn(d))
        if value.shape != (d.shape[0], self.channels):
            raise ValueError(f"fn must map (N, 3) directions to (N, {self.channels}) colours, got {value.shape}")
        return value.astype(np.float32)


class EquirectSource(Source):
    def __init__(self, image: np.ndarray) -> None:
        self.channels = image.shape[2]
        self.texel_angle = math.pi / image.shape[0]
        self.pyramid = Pyramid(image, wrap_x=True)

    def read(self, d: np.ndarray, spacing: float) -> np.ndarray:
        lon = np.arctan2(d[:, 0], -d[:, 2])
        lat = np.arcsin(np.clip(d[:, 1], -1.0, 1.0))
        u, v = (lon + math.pi) / (2 * math.pi), (math.pi / 2 - lat) / math.pi
        return self.pyramid.read(u, v, self.level(spacing))


def cube_face_coords(d: np.ndarray) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(face index, s, t) of unit directions by OpenGL's cube-map table.

    ======  ======  ======  =====
    face     sc      tc      ma
    ======  ======  ======  =====
    +x      -rz     -ry     rx
    -x      +rz     -ry     rx
    +y      +rx     +rz     ry
    -y      +rx     -rz     ry
    +z      +rx     -ry     rz
    -z      -rx     -ry     rz
    ======  ======  ======  =====

    ``s = (sc / |ma| + 1) / 2``, ``t = (tc / |ma| + 1) / 2`` (OpenGL 4.6,
    section 8.13, table 8.19). Ties between axes go to x, then y.
    """
    x, y, z = d[:, 0], d[:, 1], d[:, 2]
    ax, ay, az = np.abs(x), np.abs(y), np.abs(z)
    major = np.where((ax >= ay) & (ax >= az), 0, np.where(ay >= az, 1, 2))
    face = 2 * major + np.where(np.choose(major, (x, y, z)) >= 0, 0, 1)
    sc = np.choose(face, (-z, z, x, x, x, -x))
    tc = np.choose(face, (-y, -y, z, -z, -y, -y))
    ma = np.choose(major, (ax, ay, az))
    ma = np.where(ma > 0, ma, 1.0)
    return face, (sc / ma + 1.0) / 2.0, (tc / ma + 1.0) / 2.0


class CubeSource(Source):
    def __init__(self, faces: List[np.ndarray]) -> None:
        self.channels = faces[0].shape[2]
        self.texel_angle = 2.0 / faces[0].shape[0]
        self.pyramids = [Pyramid(img, wrap_x=False) for img in faces]

    def read(self, d: np.ndarray, spacing: float) -> np.ndarray:
        face, s, t = cube_face_coords(d)
        out = np.empty((d.shape[0], self.channels), dtype=np.float32)
        level = self.level(spacing)
        for k in range(6):
            sel = face == k
            if sel.any():
                # A face's row 0 is t = 0: the first row GL is given.
                out[sel] = self.pyramids[k].read(s[sel], t[sel], level)
        return out


def disk_coverage(h: int, w: int) -> np.ndarray:
    """1 where a sphere-map texel's centre lies inside the closed unit disk, else 0."""
    x = (np.arange(w) + 0.5) * (2.0 / w) - 1.0
    y = 1.0 - (np.arange(h) + 0.5) * (2.0 / h)
    return ((x[None, :] ** 2 + y[:, None] ** 2) <= 1.0).astype(np.float32)


def sphere_st(d_eye: np.ndarray) -> np.ndarray:
    """GL_SPHERE_MAP (s, t) of unit eye-space reflection directions, by the numpy index.

    A vertex straight ahead, ``u = (0, 0, -1)``, with normal ``d - u``
    reflects exactly along ``d``.
    """
    u = np.broadcast_to(np.array([0.0, 0.0, -1.0]), d_eye.shape)
    return sphere_texcoords(u, d_eye - u)


class SphereMapSource(Source):
    def __init__(self, image: np.ndarray, rotation: Optional[np.ndarray]) -> None:
        h, w = image.shape[:2]
        self.channels = image.shape[2]
        self.rotation = rotation
        self.texel_angle = 4.0 / math.sqrt(h * w)  # side of a texel's solid angle, 16 / (h w)
        self.pyramid = Pyramid(image, wrap_x=False, coverage=disk_coverage(h, w))

    def read(self, d: np.ndarray, spacing: float) -> np.ndarray:
        if self.rotation is not None:
            d = d @ self.rotation.T
        st = sphere_st(d)
        return self.pyramid.read(st[:, 0], 1.0 - st[:, 1], self.level(spacing))


def from_environment(environment: Any) -> Source:
    """The numpy source of an :class:`spheremap.Environment`, made from its own arrays.

    Read by duck typing, so that this package imports nothing of the
    compiled one: the environment's ``kind`` and its source's image(s),
    eye frame or function.
    """
    source = getattr(environment, "_source", None)
    kind = getattr(environment, "kind", None)
    if type(environment).__name__ != "Environment" or source is None:
        raise TypeError(f"environment must be a spheremap.Environment, got {type(environment).__name__}")
    if kind == "function":
        return FunctionSource(source.fn, source.channels)
    if kind == "equirect":
        return EquirectSource(source.pyramid.image)
    if kind == "cube":
        return CubeSource([p.image for p in source.pyramids])
    if kind == "sphere map":
        return SphereMapSource(source.pyramid.image, source.rotation)
    raise TypeError(f"environment of an unknown kind {kind!r}")
