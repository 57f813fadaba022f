"""The numpy resampler: ``spheremap.envmap``'s filtered conversions computed
in numpy, texel group by texel group, as the reference the compiled one
(``rust/src/envmap/``) is held to.

The filter is the one ``spheremap.envmap``'s notes describe: each texel's
footprint, a grid of samples over it, each read from the source's mip level
matching the sample spacing, averaged (``resolve``). Here a function source
is evaluated at every sample. ``spheremap.reference`` exposes these as
``environment_sphere_map``, ``environment_equirect`` and
``environment_cube``; nothing in the package's own paths calls them.
Sources are read by ``_sources`` (numpy), directions made by the numpy
``sphere_directions``: nothing here calls compiled code.
"""

from __future__ import annotations

import math
from typing import Callable, Optional

import numpy as np

from ._kernels import sphere_directions
from ._sources import Source

Progress = Optional[Callable[[float], None]]

#: Samples per lookup batch: about 100 MB of float64 temporaries at most.
CHUNK = 1 << 19
#: Largest number of radial samples per texel, as a multiple of ``samples``
#: (the compiled resampler's ``RIM_FACTOR``, ``rust/src/envmap/mod.rs``).
RIM_FACTOR = 16


def resolve(source: Source, d: np.ndarray, weight: np.ndarray, spacing: float) -> np.ndarray:
    """Weighted average over the last sample axis: d (T, S, 3), weight (T, S) -> (T, C)."""
    t, s = weight.shape
    out = np.empty((t, source.channels), dtype=np.float32)
    step = max(1, CHUNK // s)
    for a in range(0, t, step):
        dd = d[a:a + step].reshape(-1, 3)
        ww = weight[a:a + step]
        keep = ww.reshape(-1) > 0
        values = np.zeros((dd.shape[0], source.channels), dtype=np.float32)
        if keep.any():
            values[keep] = source.read(dd[keep], spacing)
        grouped = values.reshape(ww.shape + (source.channels,))
        total = ww.sum(axis=1, keepdims=True)
        out[a:a + step] = (grouped * ww[..., None]).sum(axis=1) / np.where(total > 0, total, 1.0)
    return out


def sphere_map(
    source: Source, size: int, samples: int, rotation: Optional[np.ndarray], progress: Progress = None
) -> np.ndarray:
    """A ``size`` sphere map of ``source`` seen from the eye frame whose rotation is ``rotation``."""
    delta = 2.0 / size
    x = (np.arange(size) + 0.5) * delta - 1.0
    y = 1.0 - (np.arange(size) + 0.5) * delta
    xx, yy = np.meshgrid(x, y)
    rho = np.hypot(xx, yy)
    inside = rho <= 1.0
    out = np.zeros((size, size, source.channels), dtype=np.float32)

    cx, cy, r = xx[inside], yy[inside], rho[inside]
    lo = np.clip(r - delta / 2, 0.0, 1.0)
    hi = np.clip(r + delta / 2, 0.0, 1.0)
    extent_radial = 2.0 * (np.arcsin(hi) - np.arcsin(lo))
    extent_tangential = 2.0 * np.sqrt(np.clip(1.0 - r * r, 0.0, 1.0)) * delta
    spacing = 2.0 * delta / samples
    n_rad = np.clip(np.ceil(extent_radial / spacing - 1e-9), 1, RIM_FACTOR * samples).astype(int)
    n_tan = np.clip(np.ceil(extent_tangential / spacing - 1e-9), 1, samples).astype(int)
    er_x = np.where(r > 0, cx / np.where(r > 0, r, 1.0), 1.0)
    er_y = np.where(r > 0, cy / np.where(r > 0, r, 1.0), 0.0)

    values = np.empty((cx.shape[0], source.channels), dtype=np.float32)
    key = n_rad * 1024 + n_tan
    work = float(max(1, int((n_rad * n_tan).sum())))  # samples in all, the measure of work done
    done = 0.0
    for k in np.unique(key):
        group = np.nonzero(key == k)[0]
        nr, nt = int(k // 1024), int(k % 1024)
        a = ((np.arange(nr) + 0.5) / nr - 0.5) * delta
        b = ((np.arange(nt) + 0.5) / nt - 0.5) * delta
        aa, bb = (g.reshape(-1) for g in np.meshgrid(a, b, indexing="ij"))
        group_spacing = float(max((extent_radial[group] / nr).max(), (extent_tangential[group] / nt).max(), 1e-12))
        step = max(1, CHUNK // aa.size)
        for first in range(0, group.size, step):
            sel = group[first:first + step]
            ex, ey = er_x[sel, None], er_y[sel, None]
            px = cx[sel, None] + aa * ex - bb * ey
            py = cy[sel, None] + aa * ey + bb * ex
            ok = px * px + py * py <= 1.0
            st = np.stack([(px + 1.0) / 2.0, (py + 1.0) / 2.0], axis=-1)
            d = sphere_directions(np.where(ok[..., None], st, 0.5))
            if rotation is not None:
                d = d @ rotation  # world = eye_from_world.T @ eye
            values[sel] = resolve(source, d, ok.astype(np.float32), group_spacing)
            done += sel.size * aa.size
            if progress is not None:
                progress(done / work)
    out[inside] = values
    fill_outside(out, inside)
    return out


def fill_outside(image: np.ndarray, inside: np.ndarray) -> None:
    """Give each texel outside the disk the value of the nearest inside texel along its radius."""
    size = image.shape[0]
    delta = 2.0 / size
    rows, cols = np.nonzero(~inside)
    if rows.size == 0:
        return
    x = (cols + 0.5) * delta - 1.0
    y = 1.0 - (rows + 0.5) * delta
    r = np.hypot(x, y)
    todo = np.ones(rows.shape[0], dtype=bool)
    for step in range(1, 8):
        radius = 1.0 - (step - 0.5) * delta * 0.5
        j = np.clip(np.floor((x / r * radius + 1.0) / delta), 0, size - 1).astype(int)
        i = np.clip(np.floor((1.0 - y / r * radius) / delta), 0, size - 1).astype(int)
        hit = todo & inside[i, j]
        image[rows[hit], cols[hit]] = image[i[hit], j[hit]]
        todo &= ~hit
        if not todo.any():
            return
    image[rows[todo], cols[todo]] = image[size // 2, size // 2]  # unreachable for size >= 2


def equirect(source: Source, width: int, height: int, samples: int, progress: Progress = None) -> np.ndarray:
    """A ``width x height`` panorama of ``source``."""
    out = np.empty((height, width, source.channels), dtype=np.float32)
    dlon = 2 * math.pi / width
    dlat = math.pi / height
    spacing = dlat / samples
    for i in range(height):
        top = math.pi / 2 - i * dlat
        bottom = top - dlat
        widest = 0.0 if bottom < 0 < top else min(abs(top), abs(bottom))
        n_lon = max(1, min(samples, math.ceil(samples * dlon * math.cos(widest) / dlat - 1e-9)))
        # Equal steps in sin(latitude) and longitude: equal solid angles.
        sin_lat = np.sin(bottom) + (np.arange(samples) + 0.5) / samples * (np.sin(top) - np.sin(bottom))
        lat = np.arcsin(sin_lat)
        lon0 = (np.arange(width) * dlon - math.pi)[:, None]
        lon = lon0 + ((np.arange(n_lon) + 0.5) / n_lon * dlon)[None, :]
        lat_g = np.broadcast_to(lat[None, None, :], (width, n_lon, samples))
        lon_g = np.broadcast_to(lon[:, :, None], (width, n_lon, samples))
        c = np.cos(lat_g)
        d = np.stack([c * np.sin(lon_g), np.sin(lat_g), -c * np.cos(lon_g)], axis=-1).reshape(width, -1, 3)
        out[i] = resolve(source, d, np.ones(d.shape[:2], dtype=np.float32), spacing)
        if progress is not None:
            progress((i + 1) / height)
    return out


def cube(source: Source, size: int, samples: int, progress: Progress = None) -> np.ndarray:
    """The six ``size`` faces of ``source``'s cube map, in OpenGL's order."""
    delta = 2.0 / size
    c = (np.arange(size) + 0.5) * delta - 1.0
    off = ((np.arange(samples) + 0.5) / samples - 0.5) * delta
    out = np.empty((6, size, size, source.channels), dtype=np.float32)
    rows = max(1, CHUNK // (size * samples * samples))
    for first in range(0, size, rows):
        band = c[first:first + rows]
        # (texel row, texel column, sample row, sample column), flattened to (texels, samples)
        tc = np.broadcast_to(band[:, None, None, None] + off[None, None, :, None], (band.size, size, samples, samples))
        sc = np.broadcast_to(c[None, :, None, None] + off[None, None, None, :], (band.size, size, samples, samples))
        tc, sc = tc.reshape(band.size * size, -1), sc.reshape(band.size * size, -1)
        weight = ((1.0 + sc * sc + tc * tc) ** -1.5).astype(np.float32)  # solid angle of a patch of the face
        one = np.ones_like(sc)
        faces = [(one, -tc, -sc), (-one, -tc, sc), (sc, one, tc), (sc, -one, -tc), (sc, -tc, one), (-sc, -tc, -one)]
        for k, f in enumerate(faces):
            d = np.stack(f, axis=-1)
            d = d / np.linalg.norm(d, axis=-1, keepdims=True)
            values = resolve(source, d, weight, delta / samples)
            out[k, first:first + band.size] = values.reshape(band.size, size, -1)
        if progress is not None:
            progress(min(1.0, (first + band.size) / size))
    return out
