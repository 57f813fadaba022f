"""Box-filtered truths that judge the texture filters (issue 22); imported by bench scripts and docs scripts.

What a pixel should show is the environment averaged over the surface the
pixel covers. Every truth here is made the same way
(``tests/analytic_scenes.py``'s ``box_truth``): k x k rays per pixel (k
odd, at the centres of a regular grid of strata) cast in float64 into a
closed-form surface, each reflected with GL_SPHERE_MAP's formula at the
exact normal, looked up with GL_LINEAR in the same 8-bit sphere map every
contender gets (a numpy sampler with the renderer's in-disk rule), and
averaged unrounded. The closed-form scenes' map is the built-in sky at
2048² (``MAP_SIZE``), whose checker floor a pixel then minifies several
texels to one; the knot's is the built-in scene's own (512², world-fixed). PSNR is taken over the pixels all of whose samples hit
(and, for the knot, none of whose samples grazed a tube too closely to be
sure, see below). Meshes are fine enough that geometry is not the error.

Scenes (``SCENES``; ``--quick`` sizes are a quarter):

* ``sphere``: the issue's sphere, 512², seen from a little above.
* ``torus side`` and ``torus above``: the issue's torus views, 384².
* ``ellipsoid grazing``: a flattened ellipsoid seen about 9 degrees above
  its broad top, so most of the surface is seen at a grazing angle.
* ``torus 30 close``: a torus seen from 30 degrees up and close, with a
  62-degree lens (strong perspective; the near side's footprints are large).
* ``sphere filling``: a sphere nearly filling a 90-degree frame from 1.47
  radii away, so the rim's reflections (the map's rim) cover a wide ring.

The built-in knot has no closed form as a whole, but its tube does: the mesh
(``spheremap.knot_mesh``) is the pipe surface of radius ``tube`` around the
centre curve ``((2 + cos qt) cos pt, (2 + cos qt) sin pt, -sin qt) / 3``,
the set of points whose nearest point on the curve is ``tube`` away, and
its exact normal is the unit offset from that nearest point. ``knot_cast``
intersects a ray with it: the first hit with the balls of radius ``tube``
(inside the tube) and the slightly larger balls that cover it, centred at
2048 points of the curve (culled per cone of rays), gives a start within
about 1e-5 of the surface; Newton's method on (ray distance s, curve
parameter t) for ``|o + s d - c(t)| = tube`` and ``(o + s d - c(t)) . c'(t)
= 0`` then lands on the surface to rounding. A ray that enters the covering
balls but whose start does not converge grazes a tube within that gap: its
pixel is left out of the measure (a handful at silhouettes). Nothing of
spheremap's renderer is used; the turntable's cameras are the CLI's.

Truths are cached as ``.npz`` under ``<repo>/.cache/filter_truth/`` (git
ignores ``/.cache/``), keyed by everything they depend on.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import math
import sys
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Callable, Dict, List, Optional, Sequence, Tuple

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
if str(ROOT / "tests") not in sys.path:
    sys.path.insert(0, str(ROOT / "tests"))

import analytic_scenes as an  # noqa: E402

#: Side of the closed-form scenes' sphere map: four texels a pixel across the 512² sphere, so that one
#: bilinear tap aliases as in the issue (with a 512² map the sphere is barely minified: 42.6 dB).
MAP_SIZE = 2048
#: Samples per pixel side of the truths (odd).
K = 7
CACHE = ROOT / ".cache" / "filter_truth"
#: Bumped when the way a truth is made changes, so old caches are not used.
VERSION = 1


to_u8 = an.to_u8


def sky_map(eye_from_world=None, size: int = MAP_SIZE) -> np.ndarray:
    """The built-in sky (its checker floor aliases) as the 8-bit sphere map every contender gets."""
    return an.sky_map_u8(size, eye_from_world)


# ---------------------------------------------------------------------------
# Closed-form scenes


@dataclass(frozen=True)
class Scene:
    """A closed-form surface, its fine mesh and a camera (eye-fixed sky)."""

    name: str
    size: int
    mesh: Callable[[], Tuple[np.ndarray, np.ndarray, np.ndarray]] = field(compare=False)
    cast: Callable = field(compare=False)
    key: str  # what the mesh and the surface are, for the cache
    eye: Tuple[float, float, float]
    target: Tuple[float, float, float] = (0.0, 0.0, 0.0)
    up: Tuple[float, float, float] = (0.0, 1.0, 0.0)
    fovy: float = 40.0
    near: float = 0.5
    far: float = 20.0

    @property
    def modelview(self) -> np.ndarray:
        return an.look_at(self.eye, self.target, self.up)

    @property
    def projection(self) -> np.ndarray:
        return an.perspective(self.fovy, 1.0, self.near, self.far)

    def scaled(self, size: int) -> "Scene":
        from dataclasses import replace

        return replace(self, size=size)


def _scenes() -> Dict[str, Scene]:
    ellipsoid = (1.5, 0.3, 1.2)
    return {
        s.name: s
        for s in [
            Scene("sphere", 512, an._sphere(192, 384), an._ellipsoid((1, 1, 1)), "sphere 192x384",
                  (0.0, 0.6, 3.2)),
            Scene("torus side", 384, an._torus_mesh(384, 192), an._torus(1.0, 0.4), "torus 1/0.4 384x192",
                  (0.0, 1.0, 3.9)),
            Scene("torus above", 384, an._torus_mesh(384, 192), an._torus(1.0, 0.4), "torus 1/0.4 384x192",
                  (0.0, 4.0, 0.4), up=(0.0, 0.0, -1.0)),
            Scene("ellipsoid grazing", 384, an._sphere(192, 384, ellipsoid), an._ellipsoid(ellipsoid),
                  f"ellipsoid {ellipsoid} 192x384", (0.3, 0.6, 3.6), fovy=45.0),
            Scene("torus 30 close", 384, an._torus_mesh(384, 192), an._torus(1.0, 0.4), "torus 1/0.4 384x192",
                  (0.7, 1.15, 1.85), target=(0.1, 0.0, 0.0), fovy=62.0, near=0.2),
            Scene("sphere filling", 384, an._sphere(192, 384), an._ellipsoid((1, 1, 1)), "sphere 192x384",
                  (0.0, 0.25, 1.45), fovy=90.0, near=0.1),
        ]
    }


SCENES: Dict[str, Scene] = _scenes()


def _digest(*parts) -> str:
    return hashlib.sha256(json.dumps([VERSION, *parts], sort_keys=True, default=str).encode()).hexdigest()[:16]


def _cached(key: str, make: Callable[[], Dict[str, np.ndarray]], cache: bool = True) -> Dict[str, np.ndarray]:
    path = CACHE / f"{key}.npz"
    if cache and path.is_file():
        with np.load(path) as f:
            return {k: f[k] for k in f.files}
    made = make()
    if cache:
        CACHE.mkdir(parents=True, exist_ok=True)
        tmp = path.with_suffix(".tmp.npz")
        np.savez_compressed(tmp, **made)
        tmp.replace(path)
    return made


def truth(scene: Scene, env: np.ndarray, k: int = K, *, cache: bool = True) -> Tuple[np.ndarray, np.ndarray]:
    """(image (size, size, 3) float64 in 0..255, mask of the pixels all samples hit) of ``scene``."""
    key = _digest("scene", scene.key, scene.size, scene.eye, scene.target, scene.up, scene.fovy, k,
                  hashlib.sha256(env.tobytes()).hexdigest())

    def make():
        image, full, _ = an.box_truth(scene.cast, scene.modelview, scene.projection, scene.size, env, k)
        return {"image": image, "mask": full}

    got = _cached(key, make, cache)
    return got["image"], got["mask"]


# ---------------------------------------------------------------------------
# The built-in knot's tube


def knot_curve(t: np.ndarray, p: int = 2, q: int = 3) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The centre line of ``spheremap.knot_mesh(p, q)`` and its first two derivatives at ``t``: (..., 3) each."""
    t = np.asarray(t, np.float64)
    cq, sq, cp, sp = np.cos(q * t), np.sin(q * t), np.cos(p * t), np.sin(p * t)
    r, dr, ddr = 2 + cq, -q * sq, -q * q * cq
    c = np.stack([r * cp, r * sp, -sq], -1) / 3
    c1 = np.stack([dr * cp - p * r * sp, dr * sp + p * r * cp, -q * cq], -1) / 3
    c2 = np.stack([ddr * cp - 2 * p * dr * sp - p * p * r * cp, ddr * sp + 2 * p * dr * cp - p * p * r * sp,
                   q * q * sq], -1) / 3
    return c, c1, c2


def _dot(a, b):
    return np.einsum("...i,...i->...", a, b)


def knot_cast(p: int = 2, q: int = 3, tube: float = 0.14, *, samples: int = 2048, group: int = 16,
              rays_per_cone: int = 1024) -> Callable:
    """A ``cast(o, d)`` for ``box_truth``: rays against the pipe surface of the (p, q) knot (module notes).

    Returns (hit, point, unit normal, doubt): ``doubt`` marks rays that
    grazed a tube within the start's margin, whose pixels are left out.
    All rays must share one origin (a pinhole camera's).
    """
    ts = 2 * np.pi * np.arange(samples) / samples
    centres, c1, c2 = knot_curve(ts, p, q)
    dt = 2 * np.pi / samples
    # |P - c(t_i)|^2 <= tube^2 + (|c'|^2 + tube |c''|) (dt/2)^2 (to second order) for a
    # point P of the surface whose nearest curve point lies within dt/2 of t_i: balls of
    # that radius cover the surface, balls of radius tube lie inside it.
    slack = (np.max(_dot(c1, c1)) + tube * np.max(np.linalg.norm(c2, axis=-1))) * (dt / 2) ** 2
    r_out2 = tube**2 + 1.5 * slack
    r_in2 = tube**2
    groups = centres.reshape(-1, group, 3)
    g_centre = groups.mean(axis=1)
    g_radius = np.max(np.linalg.norm(groups - g_centre[:, None], axis=-1), axis=1) + math.sqrt(r_out2)
    r_out = math.sqrt(r_out2)

    def cone_hits(o, axis, half, centre, radius):
        w = centre - o
        dist = np.linalg.norm(w, axis=-1)
        cos = np.clip(_dot(w, axis) / np.maximum(dist, 1e-300), -1, 1)
        ang = np.arccos(cos)
        reach = np.arcsin(np.clip(radius / np.maximum(dist, 1e-300), 0, 1))
        return (dist <= radius) | (ang <= half + reach + 1e-9)

    def newton(o, d, s, t, steps=12):
        ok = np.ones(len(s), bool)
        t0 = t.copy()
        for _ in range(steps):
            c, d1, d2 = knot_curve(t, p, q)
            w = o + s[:, None] * d - c
            f1 = _dot(w, w) - tube**2
            f2 = _dot(w, d1)
            a11, a12 = 2 * _dot(w, d), -2 * f2
            a21, a22 = _dot(d, d1), -_dot(d1, d1) + _dot(w, d2)
            det = a11 * a22 - a12 * a21
            good = np.abs(det) > 1e-300
            det = np.where(good, det, 1)
            ds = (a22 * f1 - a12 * f2) / det
            dtt = (-a21 * f1 + a11 * f2) / det
            step = np.maximum(np.abs(dtt) / (4 * dt), 1)  # never jump far along the curve at once
            s, t = s - ds / step, t - dtt / step
            ok &= good
        c, d1, _ = knot_curve(t, p, q)
        w = o + s[:, None] * d - c
        f1, f2 = _dot(w, w) - tube**2, _dot(w, d1) / np.linalg.norm(d1, axis=-1)
        ok &= (np.abs(f1) < 1e-12) & (np.abs(f2) < 1e-9) & (s > 0) & (np.abs(t - t0) < 64 * dt)
        return ok, s, t, w

    def cast(o, d):
        shape = d.shape[:-1]
        d = d.reshape(-1, 3)
        origin = np.asarray(o, np.float64).reshape(-1, 3)
        if not np.allclose(origin, origin[0], rtol=0, atol=1e-12):
            raise ValueError("knot_cast needs rays from one origin")
        o = origin[0]
        n_rays = len(d)
        s_in = np.full(n_rays, np.inf)
        s_out = np.full(n_rays, np.inf)
        i_in = np.zeros(n_rays, np.int64)
        i_out = np.zeros(n_rays, np.int64)
        # Cones of rays: cells of the rays' gnomonic projection about their mean direction.
        a = d.mean(axis=0)
        a /= np.linalg.norm(a)
        e1 = np.cross(a, [0.0, 1.0, 0.0] if abs(a[1]) < 0.9 else [1.0, 0.0, 0.0])
        e1 /= np.linalg.norm(e1)
        e2 = np.cross(a, e1)
        along = d @ a
        x, y = (d @ e1) / along, (d @ e2) / along
        cells = max(1, n_rays // rays_per_cone)
        span_x, span_y = max(x.max() - x.min(), 1e-12), max(y.max() - y.min(), 1e-12)
        # Square cells: a chunk of rays is often a wide strip of the picture.
        side_x = max(1, int(round(math.sqrt(cells * span_x / span_y))))
        side_y = max(1, int(math.ceil(cells / side_x)))
        cx = np.minimum(((x - x.min()) / span_x * side_x).astype(np.int64), side_x - 1)
        cy = np.minimum(((y - y.min()) / span_y * side_y).astype(np.int64), side_y - 1)
        cell = cx * side_y + cy
        order = np.argsort(cell, kind="stable")
        bounds = np.searchsorted(cell[order], np.arange(side_x * side_y + 1))
        for c in range(side_x * side_y):
            idx = order[bounds[c] : bounds[c + 1]]
            if len(idx) == 0:
                continue
            dc = d[idx]
            axis = dc.mean(axis=0)
            axis /= np.linalg.norm(axis)
            half = float(np.arccos(np.clip(np.min(dc @ axis), -1, 1)))
            near_groups = np.nonzero(cone_hits(o, axis, half, g_centre, g_radius))[0]
            if len(near_groups) == 0:
                continue
            fine = (near_groups[:, None] * group + np.arange(group)).ravel()
            fine = fine[cone_hits(o, axis, half, centres[fine], r_out)]
            if len(fine) == 0:
                continue
            w = centres[fine] - o  # (m, 3)
            b = dc @ w.T  # (n, m)
            ww = _dot(w, w)[None, :]
            base = b * b - ww
            for r2, s_best, i_best in ((r_out2, s_out, i_out), (r_in2, s_in, i_in)):
                disc = base + r2
                s = b - np.sqrt(np.maximum(disc, 0))
                s[(disc <= 0) | (s <= 0)] = np.inf
                j = np.argmin(s, axis=1)
                s_best[idx] = s[np.arange(len(idx)), j]
                i_best[idx] = fine[j]
        hit = np.zeros(n_rays, bool)
        doubt = np.zeros(n_rays, bool)
        point = np.full((n_rays, 3), np.nan)
        normal = np.full((n_rays, 3), np.nan)
        outer = np.nonzero(np.isfinite(s_out))[0]
        ok, s1, _, w1 = newton(o, d[outer], s_out[outer], ts[i_out[outer]])
        inner_s = s_in[outer]
        # The surface lies between the two sets of balls, so a converged
        # first hit is never beyond the inner balls' first hit.
        ok_consistent = ok & ~(s1 > inner_s + 1e-7)
        doubt[outer[ok & ~ok_consistent]] = True
        good = outer[ok_consistent]
        hit[good] = True
        point[good] = o + s1[ok_consistent, None] * d[good]
        normal[good] = w1[ok_consistent] / np.linalg.norm(w1[ok_consistent], axis=-1, keepdims=True)
        # Entered the covering balls but no surface there: grazing within the margin.
        rest = outer[~ok]
        doubt[rest] = True
        has_inner = rest[np.isfinite(s_in[rest])]
        if len(has_inner):
            ok2, s2, _, w2 = newton(o, d[has_inner], s_in[has_inner], ts[i_in[has_inner]])
            g2 = has_inner[ok2]
            hit[g2] = True
            point[g2] = o + s2[ok2, None] * d[g2]
            normal[g2] = w2[ok2] / np.linalg.norm(w2[ok2], axis=-1, keepdims=True)
        return (hit.reshape(shape), point.reshape(shape + (3,)), normal.reshape(shape + (3,)),
                doubt.reshape(shape))

    return cast


@dataclass
class Turntable:
    """The 36-frame turntable of the built-in scene (the CLI's cameras), with a fine knot mesh."""

    size: int = 256
    frames: int = 36
    k: int = 5
    segments: int = 1536
    sides: int = 128

    def views(self):
        """(modelview, projection) of every frame, as ``spheremap turntable`` makes them."""
        import spheremap
        from spheremap.cli import _turntable_views

        scene = spheremap.default_scene()
        cameras, transforms = _turntable_views(argparse.Namespace(frames=self.frames, orbit=False), scene)
        out = []
        for camera, transform in zip(cameras, transforms):
            scene.camera, scene.transform = camera, transform
            out.append((scene.modelview(), camera.projection_matrix(1.0)))
        return out

    def sphere_map(self) -> np.ndarray:
        """The world-fixed sky's map for the (fixed) camera, 8-bit."""
        import spheremap

        scene = spheremap.default_scene()
        return to_u8(scene.sphere_map())

    def mesh(self):
        import spheremap

        m = spheremap.knot_mesh(segments=self.segments, sides=self.sides)
        return m.vertices, m.normals, m.triangles

    def truth(self, *, cache: bool = True, progress: Optional[Callable[[int], None]] = None):
        """(images (frames, size, size, 3) float64, masks (frames, size, size)) of the knot's tube."""
        env = self.sphere_map()
        views = self.views()
        cast = knot_cast()
        key = _digest("knot", self.size, self.frames, self.k, [mv.round(12).tolist() for mv, _ in views],
                      views[0][1].round(12).tolist(), hashlib.sha256(env.tobytes()).hexdigest())

        def make():
            images, masks = [], []
            for f, (mv, pr) in enumerate(views):
                image, full, _ = an.box_truth(cast, mv, pr, self.size, env, self.k)
                images.append(image.astype(np.float32))
                masks.append(full)
                if progress:
                    progress(f)
            return {"images": np.stack(images), "masks": np.stack(masks)}

        got = _cached(key, make, cache)
        return got["images"], got["masks"]


def flicker(renders: Sequence[np.ndarray], truths: np.ndarray, masks: np.ndarray) -> float:
    """Mean |(render - truth)[f + 1] - (render - truth)[f]| over consecutive frames' common pixels, in 0..255 units."""
    err = [r.astype(np.float64) - t for r, t in zip(renders, truths)]
    total, count = 0.0, 0
    for f in range(len(err) - 1):
        m = masks[f] & masks[f + 1]
        total += float(np.abs(err[f + 1][m] - err[f][m]).sum())
        count += int(m.sum()) * 3
    return total / max(count, 1)


def main(argv: Optional[Sequence[str]] = None) -> int:
    """Make (and cache) the truths: ``python benches/filter_truth.py [--quick] [--scenes a,b] [--knot]``."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--scenes", default=",".join(SCENES))
    ap.add_argument("--knot", action="store_true")
    args = ap.parse_args(argv)
    env = sky_map()
    for name in [s for s in args.scenes.split(",") if s]:
        scene = SCENES[name]
        if args.quick:
            scene = scene.scaled(scene.size // 4)
        image, mask = truth(scene, env, 5 if args.quick else K)
        print(f"{name} {scene.size}²: {int(mask.sum())} pixels fully inside")
    if args.knot:
        tt = Turntable(size=64, frames=6) if args.quick else Turntable()
        images, masks = tt.truth(progress=lambda f: print(f"knot frame {f}", file=sys.stderr))
        print(f"knot: {masks.sum(axis=(1, 2)).tolist()} pixels per frame")
    return 0


if __name__ == "__main__":
    sys.exit(main())
