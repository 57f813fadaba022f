#!/usr/bin/env python3
"""Regenerates the images of docs/rendering.md (into docs/images/).

    python docs/make_images.py

The scene: a coarse torus knot (many silhouettes) and a sphere, mirrors in a
procedural environment (sky, sun, checkered floor), drawn by
``spheremap.render`` per vertex and per pixel, and the difference between
the two, amplified. PNGs are written with a small zlib-based writer, so no
imaging library is needed.
"""

from __future__ import annotations

import struct
import sys
import zlib
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "tests"))

import render_scenes as rs  # noqa: E402
import spheremap  # noqa: E402

OUT = ROOT / "docs" / "images"


def write_png(path: Path, img: np.ndarray) -> None:
    """An 8-bit RGB PNG of an (h, w, 3) uint8 array (row 0 at the top)."""
    img = np.ascontiguousarray(img, np.uint8)
    h, w = img.shape[:2]
    raw = b"".join(b"\x00" + img[y].tobytes() for y in range(h))  # filter type 0 per row

    def chunk(kind: bytes, data: bytes) -> bytes:
        return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data) & 0xFFFFFFFF)

    header = struct.pack(">IIBBBBB", w, h, 8, 2, 0, 0, 0)  # 8 bits, RGB, no interlace
    path.write_bytes(b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", header) + chunk(b"IDAT", zlib.compress(raw, 9))
                     + chunk(b"IEND", b""))


def environment(size: int = 512) -> np.ndarray:
    """A sphere map of a sky with a sun over a checkered floor, (size, size, 3) uint8, row 0 at the top."""
    t = (np.arange(size) + 0.5) / size
    y, x = np.meshgrid(1 - t, t, indexing="ij")
    d = spheremap.sphere_directions(np.stack([x, y], -1))
    outside = np.isnan(d[..., 0])
    d = np.nan_to_num(d, nan=0.0)
    up = d[..., 1]
    sky = np.stack([0.35 + 0.3 * (1 - up), 0.55 + 0.25 * (1 - up), 0.95 + 0 * up], -1)
    sun_dir = np.array([0.4, 0.7, 0.6]) / np.linalg.norm([0.4, 0.7, 0.6])
    sun = np.clip((d @ sun_dir - 0.97) / 0.03, 0, 1)[..., None]
    sky = sky * (1 - sun) + np.array([1.0, 0.95, 0.8]) * sun
    with np.errstate(divide="ignore", invalid="ignore"):
        fx, fz = d[..., 0] / -np.minimum(up, -1e-3), d[..., 2] / -np.minimum(up, -1e-3)
    checks = ((np.floor(2 * fx) + np.floor(2 * fz)) % 2 == 0)[..., None]
    floor = np.where(checks, [0.85, 0.8, 0.7], [0.25, 0.2, 0.2]) * np.clip(1.5 + 2 * up, 0.3, 1)[..., None]
    img = np.where(up[..., None] > 0, sky, floor)
    img[outside] = 0.0  # no reflection there: the renderer never samples it
    return np.round(255 * np.clip(img, 0, 1)).astype(np.uint8)


def scene():
    kv, kn, kt = rs.knot(2, 3, 96, 8, tube=0.35)
    sv, sn, st = rs.uv_sphere(10, 16, radius=0.35)
    v = np.concatenate([kv, sv + np.float32([0.0, 0.0, 0.0])])
    n = np.concatenate([kn, sn])
    t = np.concatenate([kt, st + len(kv)])
    mv = rs.look_at((0.4, 0.9, 2.6), (0, 0, 0))
    return v, n, t, mv, rs.perspective(40, 1.0, 0.5, 20)


def main() -> None:
    OUT.mkdir(parents=True, exist_ok=True)
    env = environment()
    v, n, t, mv, pr = scene()
    kw = dict(modelview=mv, projection=pr, size=(480, 480), supersample=2, background=(40, 40, 48))
    vertex = spheremap.render(v, n, t, env, mode="vertex", **kw)
    pixel = spheremap.render(v, n, t, env, mode="pixel", **kw)
    diff = np.abs(vertex.astype(np.int16) - pixel.astype(np.int16)).max(axis=-1)
    heat = np.clip(4 * diff, 0, 255).astype(np.uint8)
    write_png(OUT / "envmap.png", env)
    write_png(OUT / "knot_vertex.png", vertex)
    write_png(OUT / "knot_pixel.png", pixel)
    write_png(OUT / "knot_difference.png", np.stack([heat] * 3, -1))
    covered = vertex.any(-1) & (vertex != kw["background"]).any(-1)
    print(f"{len(t)} triangles; mean |vertex - pixel| over covered pixels: {diff[covered].mean():.1f}, "
          f"pixels differing by more than 32 levels: {(diff[covered] > 32).mean() * 100:.1f}%")


if __name__ == "__main__":
    main()
